"""A user's folder is a project: where its robot files' models are written and looked for.

The rule: a robot or task file in a folder named ``robots`` or ``tasks`` belongs to the
project that holds that folder; any other file belongs to the project of its own folder. A
project's models are its ``generated/`` folder:

    arm-project/                 the project
      arm.urdf
      robots/arm.yaml            aej-gen robots/arm.yaml writes generated/arm.py
      generated/arm.py
      tasks/arm_circle.yaml      robot: arm finds generated/arm.py

The shipped robots follow the same rule (their project is aej's own data folder), so nothing a
user generates is written into the installed package. A task's ``robot: NAME`` is looked for
in ``--generated`` where given, else in the task file's project, the current folder's
project, then among the shipped models (``models_for``).
"""

from __future__ import annotations

import os
from pathlib import Path

from . import resources

GROUPED = ("robots", "tasks")      # folders whose files belong to the folder above


def project_of(path: str | os.PathLike) -> Path:
    """The project folder of a robot or task file at ``path`` (the module's rule)."""
    folder = Path(os.path.abspath(path)).parent
    return folder.parent if folder.name in GROUPED else folder


def models_dir(robot_file: str | os.PathLike) -> Path:
    """Where ``aej-gen`` writes the model of ``robot_file``: its project's ``generated/``."""
    return project_of(robot_file) / "generated"


def models_for(task_file: str | os.PathLike | None = None,
               generated: str | os.PathLike | None = None) -> list[Path]:
    """The folders a robot name is looked for in, in order: ``generated`` alone where given;
    else the task file's project, the current folder's, and the shipped models."""
    if generated is not None:
        return [Path(generated).expanduser()]
    folders = []
    if task_file is not None:
        folders.append(project_of(task_file) / "generated")
    folders += [Path.cwd() / "generated", resources.generated_dir()]
    unique = []
    for folder in folders:
        if all(os.path.abspath(folder) != os.path.abspath(seen) for seen in unique):
            unique.append(folder)
    return unique
