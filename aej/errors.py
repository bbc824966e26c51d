"""One exception hierarchy, caught once by the command-line tools.

``SpecError`` is a mistake in a user's file (exit code 2); ``SolveError`` is a
path the solver could not follow (exit code 1), and ``PointFailure`` the
numerical failure of one point, which the path driver catches to keep the
points solved before it. Each carries a one-line message that names where the
problem is and what is allowed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np



class AejError(Exception):
    """Base of every error aej reports to a user."""

    exit_code = 1


class SpecError(AejError):
    """Invalid input: a robot or task file, an option, or a stale model."""

    exit_code = 2


class OutputError(AejError):
    """An output file could not be written (a full disk, a file size limit, a folder in the
    way, no permission): what was written before it is complete."""

    exit_code = 3


class StaleModelError(SpecError):
    """A generated model no longer matches the robot file it came from."""


class SolveError(AejError):
    """A path point could not be solved; the points before it are kept."""

    exit_code = 1


class PointFailure(SolveError):
    """One target could not be reached; carries why, and the posture and iterations reached."""

    def __init__(self, reason: str, q: np.ndarray | None = None, iterations: int = 0):
        super().__init__(reason)
        self.reason = reason
        self.q = q
        self.iterations = iterations
