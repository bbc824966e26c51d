"""The figures of a solved path: GCI, joint steps, coefficients, limits, cyclicity.

``summarize`` computes every figure of a run from its ``PathResult`` (see
the docs, reference/outputs.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .conditioning import global_conditioning_index
from .speeds import joint_speeds

if TYPE_CHECKING:
    from .driver import PathResult
    from .methods.base import SolverSettings
    from .model import Model
    from .paths import TaskPath


def _per_name(names, values):
    return {n: float(v) for n, v in zip(names, values)}


TASK_CI_OF = ("the task Jacobian J_x^-1 J_q (dx/dq), its translational rows divided by the "
              "base-to-tip distance at home for a pose task")


def task_ci_of_run(model: Model, result: PathResult) -> np.ndarray:
    """The CI of the robot's own task Jacobian at each solved posture (``Model.task_ci``),
    its target being the task position there."""
    if not result.solved:
        return np.zeros(0)
    return model.task_ci(result.targets[:result.solved], result.q)


def summarize(model: Model, task_name: str, result: PathResult, settings: SolverSettings,
              path: TaskPath | None = None, hold: str | None = None,
              task_ci: np.ndarray | None = None, pace: dict | None = None) -> dict:
    """The summary dictionary of one run (see the docs, reference/outputs.md); ``task_ci``, the task
    measure at its points, is computed where not given."""
    task_ci = task_ci_of_run(model, result) if task_ci is None else task_ci
    cyclic, cyclic_reason = cyclicity(result.q, path.period if path else None,
                                      path.period_reason if path else "no path given")
    ci_warning = settings.ci_warning
    q, f, ci = result.q, result.f, result.ci
    solved = result.solved
    steps = _StepFigures(q, f)
    names = [c.name for c in model.coefficients]
    uses_f = getattr(result, "uses_coefficients", True)

    def extreme(array, fn, labels):
        return _per_name(labels, fn(array, axis=0)) if len(array) and labels else None

    if not uses_f:
        names = []
    return {
        "robot": model.name,
        "task": task_name,
        "method": result.method,
        "points": int(len(result.targets)),
        "solved_points": int(solved),
        "complete": bool(result.complete),
        # One measure for every method: the robot's own task Jacobian at the postures reached.
        "task_gci": global_conditioning_index(task_ci) if solved else None,
        "task_ci_min": float(task_ci.min()) if solved else None,
        "task_ci_of": TASK_CI_OF,
        "task_length": model.task_length,
        # The method's own matrix (``ci_matrix``): what it inverts, or maximizes.
        "gci": global_conditioning_index(ci) if solved else None,
        "ci_min": float(ci.min()) if solved else None,
        "ci_max": float(ci.max()) if solved else None,
        "time_per_point_s": result.elapsed_s / solved if solved else None,
        "elapsed_s": result.elapsed_s,
        "max_closure_residual": float(np.max(result.residual)) if solved else None,
        "joint_step_min": _per_name(model.joints, steps.low) if solved > 1 else None,
        "joint_step_max": _per_name(model.joints, steps.high) if solved > 1 else None,
        "coefficient_min": extreme(f, np.min, names),
        "coefficient_max": extreme(f, np.max, names),
        "coefficient_total_variation": (_per_name(names, steps.f_variation)
                                        if solved > 1 and names else None),
        "joint_path_length": steps.length if solved > 1 else None,
        "max_joint_step": float(max(np.abs(steps.low).max(), np.abs(steps.high).max()))
        if solved > 1 else None,
        "limit_violations": limit_violations(model, q),
        # How the limits were held (solver.limits) and the points moved inside them.
        "limits": result.limits,
        # The joint speeds the path needs at the task's pace, against the speed limits.
        "joint_speeds": joint_speeds(model, q, result.targets, pace),
        "hold": hold,
        "cyclicity": cyclic,
        "cyclicity_reason": cyclic_reason,
        "iterations_total": int(np.sum(result.iterations)),
        "iterations_max": int(np.max(result.iterations)) if solved else None,
        "ci_warning": ci_warning,
        "points_below_ci_warning": int(np.sum(ci < ci_warning)) if ci_warning > 0 else 0,
        "initial_posture": _per_name(model.joints, result.q0),
        "tolerance": settings.tolerance,
        "max_iterations": settings.max_iterations,
        "failure": result.failure,
    }


BLOCK = 1 << 18     # rows at a time: a summary's working memory, whatever the run's size


class _StepFigures:
    """The joint steps ``q[k+1] - q[k]``, taken a block of rows at a time: per joint their
    least and largest (``low``, ``high``), the joint path's length, and each coefficient's
    total variation (the sum of ``|f[k+1] - f[k]|``)."""

    def __init__(self, q, f):
        n, p = q.shape[1], f.shape[1]
        self.low, self.high = np.full(n, np.inf), np.full(n, -np.inf)
        self.length, self.f_variation = 0.0, np.zeros(p)
        for start in range(0, max(len(q) - 1, 0), BLOCK):
            stop = min(start + BLOCK, len(q) - 1)
            steps = q[start + 1:stop + 1] - q[start:stop]
            self.low = np.minimum(self.low, steps.min(axis=0))
            self.high = np.maximum(self.high, steps.max(axis=0))
            self.length += float(np.linalg.norm(steps, axis=1).sum())
            if p:
                self.f_variation += np.abs(f[start + 1:stop + 1] - f[start:stop]).sum(axis=0)


def limit_violations(model: Model, q: np.ndarray) -> dict | None:
    """Points outside the robot's joint limits, in all and per joint (None: no limits)."""
    if not model.limits:
        return None
    per_joint = {}
    outside = np.zeros(len(q), dtype=bool)
    for j, (low, high) in model.limits.items():
        column = q[:, model.joints.index(j)] if len(q) else np.zeros(0)
        bad = (column < low) | (column > high)
        per_joint[j] = int(bad.sum())
        outside |= bad
    return {"points": int(outside.sum()), "per_joint": per_joint}


CYCLIC_TOLERANCE = 1e-9


def cyclicity(q: np.ndarray, period: int | None, reason: str | None = None,
              tolerance: float = CYCLIC_TOLERANCE) -> tuple[dict | None, str | None]:
    """How the joints repeat at equal targets: (figures, None) or (None, why not).

    Point i is compared with point i - ``period`` (the same target). Period j >= 1
    is the run of points [j P, (j + 1) P); its figure is the largest joint
    difference max_i max_joint |q[i] - q[i - P]| over it. ``settled_from_point``
    is the first point from which every difference stays at most ``tolerance``
    (None if the last does not), ``transient_points`` that point less one period
    (every posture from there on is repeated one period later), and
    ``transient_periods`` the number of periods before the first that stays below.
    """
    if period is None:
        return None, reason
    q = np.asarray(q, dtype=float)
    if len(q) <= period:
        return None, f"fewer than {period + 1} points solved: no target was reached twice"
    # The difference of point i = index + P with point index, a block of rows at a time:
    # each period's largest, and the last index above the tolerance.
    count = len(q) - period
    per_period = np.full(int(np.ceil(count / period)), -np.inf)
    last_above = -1
    for a in range(0, count, BLOCK):
        b = min(a + BLOCK, count)
        difference = np.max(np.abs(q[period + a:period + b] - q[a:b]), axis=1)
        np.maximum.at(per_period, np.arange(a, b) // period, difference)
        above = np.flatnonzero(difference > tolerance)
        if above.size:
            last_above = a + int(above[-1])
    per_period = [float(d) for d in per_period]
    settled = period if last_above < 0 else (last_above + 1 + period
                                             if last_above + 1 < count else None)
    periods_above = [j for j, d in enumerate(per_period) if d > tolerance]
    return {
        "period_points": int(period),
        "tolerance": tolerance,
        "max_joint_difference_per_period": per_period,
        "last_period": per_period[-1],
        "settled_from_point": settled,
        "transient_points": None if settled is None else settled - period,
        "transient_periods": (None if per_period[-1] > tolerance
                              else (periods_above[-1] + 1 if periods_above else 0)),
    }, None
