"""What a run gives back: ``Result``, one method's run over a task.

Below the interface (``aej.api``) and the plots (``aej.plots``), which both use it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .driver import PathResult
from .model import Model
from .report import write_run
from .tasks import Task


@dataclass
class Result:
    """One method's run over a task: arrays over the solved points, summary and failure.

    ``summary`` holds every figure ``summary.json`` holds (see the outputs reference);
    ``failure`` is None, or the point, target and reason where the run stopped.
    """

    robot: Model
    task: Task
    method: str
    targets: np.ndarray           # (points, m): every target of the path
    joints: np.ndarray            # (solved, n)
    coefficients: np.ndarray | None   # (solved, p); None for methods without coefficients
    ci: np.ndarray                # (solved,): the CI of the method's own matrix (ci_matrix)
    task_ci: np.ndarray           # (solved,): the CI of the robot's task Jacobian (task_ci_of)
    iterations: np.ndarray        # (solved,)
    residuals: np.ndarray         # (solved,): |F(target, q)|
    failure: dict | None
    summary: dict
    start: np.ndarray
    elapsed_s: float
    path_result: PathResult = field(repr=False)

    @property
    def solved(self) -> int:
        """How many points were solved."""
        return len(self.joints)

    @property
    def complete(self) -> bool:
        """Whether every point was solved."""
        return self.path_result.complete

    @property
    def gci(self) -> float | None:
        """The GCI of the method's own matrix (``summary["gci"]``)."""
        return self.summary["gci"]

    @property
    def task_gci(self) -> float | None:
        """The mean CI of the robot's task Jacobian: the one measure for every method."""
        return self.summary["task_gci"]

    def save(self, directory: str | os.PathLike, figures: bool = True) -> Path:
        """Write what ``aej-run`` writes for one method into ``directory`` (made if
        missing): ``trajectory.csv``, ``trajectory.npz``, ``summary.json`` and, with
        ``figures``, the run's PNG figures. ``aej.load_result(directory)`` reads it back.
        Returns the directory."""
        from .plots import save_run_figures   # matplotlib, only where figures are drawn

        directory = Path(directory)
        write_run(directory, self)
        if figures and self.solved:
            save_run_figures(self, directory, f"{self.task.name} ({self.method})",
                             self.task.held_joints)
        return directory
