"""Where the shipped robot files, generated models and task files are.

In a source checkout (an editable install) they are the project's ``robots/``
and ``generated/``; an installed wheel carries copies of the three as package data
under ``aej/_data/``. Generated modules name their robot file relative to this
root (``robots/<name>.yaml``), so the same module verifies in either place.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent


def data_root() -> Path:
    """The directory holding ``robots/`` and ``generated/``."""
    if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "robots").is_dir():
        return _CHECKOUT
    return _PACKAGE / "_data"


def robots_dir() -> Path:
    return data_root() / "robots"


def generated_dir() -> Path:
    return data_root() / "generated"


def tasks_dir() -> Path:
    """The shipped task files (``tasks/``)."""
    return data_root() / "tasks"

