"""Choosing the start posture: the self-motion at the first target with the best GCI.

With ``initial: {d1: auto, d4: auto}`` the given-as-auto joints are searched
inside their bounds (``initial_search.bounds``, else the robot's joint limits):
a grid of ``grid`` values per joint, then ``refinements`` rounds of a 3-point
grid at half the spacing around the best so far. Each candidate solves the
other joints at the first target and follows the whole task; its score is the
sum of the CI over the solved points divided by the number of points (so an
incomplete run counts its unsolved points as CI 0). A candidate's run ends as soon as it
can no longer beat the best start so far (its points left counted at CI 1), which
chooses the same start in a fraction of the time.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from .driver import STOPPED, follow
from .errors import SpecError
from .tasks import auto_joints, eliminated_block_singular, initial_posture

if TYPE_CHECKING:
    from collections.abc import Callable

    from .methods.base import Method
    from .model import Model
    from .tasks import Task

MAX_START_CANDIDATES = 10_000


def check_search(task: Task, model: Model) -> dict[str, tuple[float, float]]:
    """The search's joints and bounds, refused up front where it would be too large."""
    bounds = auto_joints(task, model)
    grid = task.initial_search.get("grid", 5)
    refinements = task.initial_search.get("refinements", 2)
    candidates = grid ** len(bounds) + refinements * 3 ** len(bounds)
    if candidates > MAX_START_CANDIDATES:
        raise task.initial_search_field.error(
            f"grid {grid} over {len(bounds)} 'auto' joints makes {candidates:.3g} candidate "
            f"starts, each a whole run of the task; at most {MAX_START_CANDIDATES} are searched")
    return bounds


OUTSIDE_LIMITS = 2.0    # more than any score spans (a mean CI, in [0, 1])


def search_start(task: Task, model: Model, targets: np.ndarray, method: Method,
                 progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, dict]:
    """(q0, report) for the task's 'auto' joints, followed with ``method``."""
    bounds = check_search(task, model)
    names = list(bounds)
    grid = task.initial_search.get("grid", 5)
    refinements = task.initial_search.get("refinements", 2)
    tried = {}

    def ceiling(ci_sum, solved):
        # The most a start can score with ``solved`` points of CI sum ``ci_sum``: every
        # point left at CI 1.
        return (ci_sum + len(targets) - solved) / len(targets)

    def score(values):
        key = tuple(round(v, 12) for v in values)
        if key in tried:
            return tried[key][0]
        try:
            q0 = initial_posture(task, model, targets[0], assigned=dict(zip(names, values)))
        except SpecError:
            q0 = None
        # A start where the eliminated joints' block is singular is refused as a start
        # (``check_eliminate``): never a candidate.
        if q0 is None or eliminated_block_singular(model, q0, model.task_position(
                q0, targets[0])):
            tried[key] = (-1.0 - OUTSIDE_LIMITS, None, None, None)
            return tried[key][0]
        # A start outside the joint limits ranks after every start within them.
        penalty = OUTSIDE_LIMITS if model.outside_limits(q0) else 0.0
        best_rank = max((t[0] for t in tried.values()), default=-np.inf)
        total = [0.0, 0]      # the sum of the CI over the points solved so far, and their count

        def hopeless(run):
            # The most this start can still score below the best start's score: it cannot be
            # chosen, and its run ends (the choice is the same).
            total[0] += float(np.sum(run.ci[total[1]:]))
            total[1] = run.solved
            return ceiling(total[0], run.solved) - penalty < best_rank

        result = follow(model, method, targets, q0, stop=hopeless, explain=False)
        if result.failure and result.failure.get("reason") == "interrupted":
            raise KeyboardInterrupt   # an interrupt ends the search, never just one candidate
        value = float(np.sum(result.ci)) / len(targets)
        if result.failure and result.failure.get("reason") == STOPPED:
            # Ranked by the most it could have scored, still below the best: never chosen.
            value = ceiling(float(np.sum(result.ci)), result.solved)
        rank = value - penalty
        tried[key] = (rank, q0, result, value)
        if progress is not None:
            progress(1)
        return rank

    axes = [np.linspace(lo, hi, grid) for lo, hi in bounds.values()]
    spacing = np.array([(hi - lo) / (grid - 1) for lo, hi in bounds.values()])
    best = max(itertools.product(*axes), key=score)
    for _ in range(refinements):
        spacing = spacing / 2
        low = np.array([lo for lo, _ in bounds.values()])
        high = np.array([hi for _, hi in bounds.values()])
        local = [sorted({float(np.clip(b - s, lo, hi)), float(b), float(np.clip(b + s, lo, hi))})
                 for b, s, lo, hi in zip(best, spacing, low, high)]
        best = max(itertools.product(*local), key=score)
    _, q0, result, value = tried[tuple(round(v, 12) for v in best)]
    if q0 is None:
        raise SpecError(f"{task.source}: initial_search: no candidate start posture satisfies "
                        f"the closure at the first target")
    report = {"auto_joints": {n: float(v) for n, v in zip(names, best)},
              "bounds": {n: list(b) for n, b in bounds.items()},
              "candidates_tried": len(tried),
              "candidates_stopped": sum(1 for t in tried.values() if t[2] is not None and
                                        (t[2].failure or {}).get("reason") == STOPPED),
              "best_score": value}
    return q0, report
