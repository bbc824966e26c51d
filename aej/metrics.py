"""The figures of a solved path: GCI, joint steps, coefficients, limits, cyclicity.

``summarize`` computes every figure of a run from its ``PathResult`` (see
README, "Outputs").
"""

from __future__ import annotations

import numpy as np

from .conditioning import global_conditioning_index


def _per_name(names, values):
    return {n: float(v) for n, v in zip(names, values)}


def summarize(model, task_name, result, settings, laps=None):
    """The summary dictionary of one run (see README, "Outputs")."""
    ci_warning = settings.ci_warning
    q = np.array(result.q) if result.q else np.zeros((0, model.n))
    f = np.array(result.f) if result.f else np.zeros((0, model.p))
    ci = np.array(result.ci, dtype=float)
    solved = result.solved
    steps = np.diff(q, axis=0) if solved > 1 else np.zeros((0, model.n))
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
        "gci": global_conditioning_index(ci) if solved else None,
        "ci_min": float(ci.min()) if solved else None,
        "ci_max": float(ci.max()) if solved else None,
        "time_per_point_s": result.elapsed_s / solved if solved else None,
        "elapsed_s": result.elapsed_s,
        "max_closure_residual": float(max(result.residual)) if solved else None,
        "joint_step_min": extreme(steps, np.min, model.joints),
        "joint_step_max": extreme(steps, np.max, model.joints),
        "coefficient_min": extreme(f, np.min, names),
        "coefficient_max": extreme(f, np.max, names),
        "coefficient_total_variation": (_per_name(names, np.abs(np.diff(f, axis=0)).sum(axis=0))
                                        if solved > 1 else None),
        "joint_path_length": float(np.linalg.norm(steps, axis=1).sum()) if solved > 1 else None,
        "max_joint_step": float(np.abs(steps).max()) if solved > 1 else None,
        "limit_violations": limit_violations(model, q),
        "cyclicity": cyclicity(q, len(result.targets), laps),
        "iterations_total": int(sum(result.iterations)),
        "iterations_max": int(max(result.iterations)) if solved else None,
        "ci_warning": ci_warning,
        "points_below_ci_warning": int(np.sum(ci < ci_warning)) if ci_warning > 0 else 0,
        "initial_posture": _per_name(model.joints, result.q0),
        "tolerance": settings.tolerance,
        "max_iterations": settings.max_iterations,
        "failure": result.failure,
    }


def limit_violations(model, q):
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


def cyclicity(q, points, laps, last=3):
    """Joint-space drift |q(end of lap k) - q(end of lap k-1)| over the last laps.

    The end of lap k is the point of index round(k (points - 1) / laps). None
    unless the path is a closed one of at least two whole laps, all solved.
    """
    if not laps or len(q) < points:
        return None
    ends = [int(round(k * (points - 1) / laps)) for k in range(laps + 1)]
    drift = [float(np.linalg.norm(q[ends[k]] - q[ends[k - 1]])) for k in range(1, laps + 1)]
    return {"laps": laps, "drift_per_lap": drift, "last_laps_drift": drift[-last:],
            "last_lap_drift": drift[-1]}
