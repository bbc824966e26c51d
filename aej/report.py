"""Summaries, trajectories and side-by-side tables of solved paths.

``summarize`` computes every figure of a run from its ``PathResult``;
``write_run`` writes ``summary.json`` and ``trajectory.csv`` (atomically);
``comparison_table`` prints methods side by side, with published figures
from the task file's ``reference`` beside ours.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from .atomic import write_text
from .conditioning import global_conditioning_index


def _per_name(names, values):
    return {n: float(v) for n, v in zip(names, values)}


def summarize(model, task, result, settings, ci_warning=0.0):
    """The summary dictionary of one run (see README, "Outputs")."""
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
        "task": task.name,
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
        "cyclicity": cyclicity(q, len(result.targets), getattr(task, "laps", None)),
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


def trajectory_csv(model, result):
    """CSV text: index, target, joints, coefficients, CI, iterations, residual per point."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["index"] + [f"target_{t}" for t in model.task] + list(model.joints)
                    + [c.name for c in model.coefficients] + ["ci", "iterations", "residual"])
    uses_f = getattr(result, "uses_coefficients", True)
    for k in range(result.solved):
        writer.writerow([k] + [repr(float(v)) for v in result.targets[k]]
                        + [repr(float(v)) for v in result.q[k]]
                        + ([repr(float(v)) for v in result.f[k]] if uses_f
                           else [""] * len(model.coefficients))
                        + [repr(float(result.ci[k])), result.iterations[k],
                           repr(float(result.residual[k]))])
    return buffer.getvalue()


def write_run(directory, model, result, summary):
    directory.mkdir(parents=True, exist_ok=True)
    write_text(directory / "trajectory.csv", trajectory_csv(model, result))
    write_text(directory / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")


def _fmt(value, kind="g"):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if kind == "ms":
        return f"{value * 1e3:.4g}"
    if kind == "us":
        return f"{value * 1e6:.4g}"
    if kind == "int":
        return str(int(value))
    return f"{value:.5g}"


def comparison_table(task, summaries):
    """A plain-text table: one column per method, and the reference's figures beside."""
    reference = task.reference.get("methods", {}) if task.reference else {}
    source = task.reference.get("source", "reference") if task.reference else ""
    columns = []
    for s in summaries:
        columns.append((s["method"], s))
        if s["method"] in reference:
            columns.append((f"{s['method']} [{source}]", {**reference[s["method"]], "_ref": True}))
    first = summaries[0]
    rows = [
        ("solved points", lambda s: "-" if s.get("_ref") else f"{s['solved_points']}/{s['points']}"),
        ("GCI", lambda s: _fmt(s.get("gci"))),
        ("CI min", lambda s: _fmt(s.get("ci_min"))),
        ("CI max", lambda s: _fmt(s.get("ci_max"))),
        ("time/point [ms]", lambda s: _fmt(s.get("time_per_point_s"), "ms")),
        ("max |F(target, q)|", lambda s: _fmt(s.get("max_closure_residual"))),
        ("iterations (total)", lambda s: _fmt(s.get("iterations_total"), "int")
         if not s.get("_ref") else "-"),
        ("joint path length", lambda s: _fmt(s.get("joint_path_length"))),
        ("max joint step", lambda s: _fmt(s.get("max_joint_step"))),
        ("limit violations", lambda s: "-" if not s.get("limit_violations")
         else str(s["limit_violations"]["points"])),
        ("drift, last lap", lambda s: "-" if not s.get("cyclicity")
         else _fmt(s["cyclicity"]["last_lap_drift"])),
    ]
    for joint in first["initial_posture"]:
        rows.append((f"step {joint} min", _getter("joint_step_min", joint)))
        rows.append((f"step {joint} max", _getter("joint_step_max", joint)))
    for name in (first["coefficient_min"] or {}):
        rows.append((f"{name} range", _range_getter(name)))
        rows.append((f"{name} total variation", _getter("coefficient_total_variation", name)))
    rows.append(("failure", lambda s: "-" if s.get("_ref") or not s.get("failure")
                 else f"point {s['failure']['point']}"))
    width0 = max(len(r[0]) for r in rows)
    cells = [[fn(s) for _, s in columns] for _, fn in rows]
    widths = [max(len(name), *(len(row[i]) for row in cells)) for i, (name, _) in enumerate(columns)]
    lines = [f"{task.name} ({first['robot']}, {first['points']} points)"]
    lines.append("  ".join([" " * width0] + [n.rjust(w) for (n, _), w in zip(columns, widths)]))
    for (label, _), row in zip(rows, cells):
        lines.append("  ".join([label.ljust(width0)] + [c.rjust(w) for c, w in zip(row, widths)]))
    for s in summaries:
        if s.get("failure"):
            fl = s["failure"]
            extra = ""
            if fl.get("residual") is not None:
                extra += f"; |F| = {fl['residual']:.3g}"
            if fl.get("ci") is not None:
                extra += f", CI = {fl['ci']:.3g}"
            lines.append(f"{s['method']}: stopped at point {fl['point']} "
                         f"(target {_vector(fl.get('target'))}): {fl['reason']}{extra}")
    return "\n".join(lines)


def _vector(values):
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]" if values else "-"


def _getter(key, name):
    return lambda s: "-" if s.get("_ref") or not s.get(key) else _fmt(s[key][name])


def _range_getter(name):
    def get(s):
        if s.get("_ref") or not s.get("coefficient_min"):
            return "-"
        return f"[{s['coefficient_min'][name]:.4g}, {s['coefficient_max'][name]:.4g}]"
    return get
