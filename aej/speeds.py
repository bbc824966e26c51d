"""The joint speeds a solved path needs, against the robot's speed limits.

A task's ``pace`` gives the time of each target: ``duration`` spreads it equally over the
steps between targets, ``tip_speed`` makes each step last the length of its move along the
task's position coordinates (the orientation ones left out) divided by that speed. A joint's
speed over a step is its move divided by the step's time. The same timing slowed by one
factor keeps every joint within its limit at ``shortest_duration_s``, the duration times
the worst ratio of a speed to its limit. Without a pace the steps take equal times, and
``shortest_duration_s`` is still that of the fastest such timing within the limits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .model import Model


def step_times(model: Model, targets: ArrayLike, pace: dict | None) -> np.ndarray:
    """(N - 1,) the time of each step between the ``targets`` at ``pace``; equal steps of
    one unit without a pace."""
    targets = np.asarray(targets, dtype=float)
    steps = max(len(targets) - 1, 0)
    if not pace:
        return np.ones(steps)
    if "duration" in pace:
        return np.full(steps, pace["duration"] / max(steps, 1))
    position = [i for i in range(model.m) if i not in model.orientation]
    moves = np.linalg.norm(np.diff(targets[:, position], axis=0), axis=1)
    return moves / pace["tip_speed"]


def joint_speeds(model: Model, q: ArrayLike, targets: np.ndarray,
                 pace: dict | None) -> dict | None:
    """The summary's ``joint_speeds`` (None without a pace and without speed limits)."""
    limited = np.isfinite(model.max_speeds)
    if not pace and not limited.any():
        return None
    q = np.asarray(q, dtype=float)
    solved = len(q)
    record = {"pace": dict(pace) if pace else None}
    if solved < 2:
        return record
    dt = step_times(model, targets[:solved], pace)
    moves = np.abs(np.diff(q, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        speeds = np.where(moves > 0, moves / dt[:, None], 0.0)
    if pace:
        record["duration_s"] = float(np.sum(dt))
        record["max_speed"] = {j: float(v) for j, v in zip(model.joints, speeds.max(axis=0))}
    if limited.any():
        ratios = speeds[:, limited] / model.max_speeds[limited]
        step, column = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
        joint = int(np.flatnonzero(limited)[column])
        worst = float(ratios[step, column])
        record["velocity_limits"] = {model.joints[i]: float(model.max_speeds[i])
                                     for i in np.flatnonzero(limited)}
        record["worst"] = {"joint": model.joints[joint], "ratio": worst, "point": int(step) + 1}
        record["shortest_duration_s"] = float(np.sum(dt) * worst)
        if pace:
            record["within_limits"] = bool(worst <= 1.0)
    return record


def describe(record: dict | None) -> str | None:
    """One line for the command's output, or None where there is nothing to say."""
    if not record or "worst" not in record:
        return None
    worst = record["worst"]
    ratio, joint = worst["ratio"], worst["joint"]
    limit = record["velocity_limits"][joint]
    shortest = record["shortest_duration_s"]
    if record.get("pace"):
        state = "within" if record.get("within_limits") else "beyond"
        return (f"joint speeds at the task's pace ({record['duration_s']:.3g} s): {state} the "
                f"limits, {joint} at {ratio:.3g} times its {limit:g} at point {worst['point']}; "
                f"the same timing fits the limits from {shortest:.3g} s")
    return (f"joint speeds: with equal time between points the path fits the speed limits "
            f"from {shortest:.3g} s ({joint} sets it, at point {worst['point']})")
