"""Writing solved paths: trajectories, summaries and side-by-side tables.

``write_run`` writes ``summary.json``, ``trajectory.csv`` and its binary twin
``trajectory.npz`` (atomically; ``aej.load_result`` reads them back);
``comparison_table`` prints methods side by side, with published figures
from the task file's ``reference`` beside ours.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .atomic import atomic_file, write_chunks, write_text
from .metrics import TASK_CI_OF


CSV_ROWS = 50_000


def trajectory_rows(result):
    """CSV text in pieces: a header, then index, target, joints, coefficients, CI (of the
    method's own matrix), task CI (of the robot's task Jacobian), iterations, residual per
    point (floats written in full, as Python's repr)."""
    model = result.robot
    uses_f = result.coefficients is not None
    yield ",".join(["index"] + [f"target_{t}" for t in model.task] + list(model.joints)
                   + [c.name for c in model.coefficients]
                   + ["ci", "task_ci", "iterations", "residual"]) + "\n"
    width = model.m + model.n + (model.p if uses_f else 0) + 2
    line = ("%d," + ",".join(["%r"] * (width - 2)) + ("," * model.p if not uses_f else "")
            + ",%r,%r,%d,%r\n")
    for start in range(0, result.solved, CSV_ROWS):
        stop = min(start + CSV_ROWS, result.solved)
        columns = [np.arange(start, stop, dtype=float), result.targets[start:stop],
                   result.joints[start:stop]]
        if uses_f:
            columns.append(result.coefficients[start:stop])
        columns += [result.ci[start:stop], result.task_ci[start:stop],
                    result.iterations[start:stop], result.residuals[start:stop]]
        block = np.column_stack(columns)
        values = block.tolist()
        for row in values:           # index and iterations as whole numbers
            row[0] = int(row[0])
            row[-2] = int(row[-2])
        yield (line * len(values)) % tuple(v for row in values for v in row)


def finite_or_null(value):
    """``value`` with every non-finite float replaced by None (JSON null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    if isinstance(value, np.generic):
        return finite_or_null(value.item())
    return value


def to_json(value):
    return json.dumps(finite_or_null(value), indent=2, allow_nan=False) + "\n"


def trajectory_arrays(result):
    """The arrays of ``trajectory.npz``: the columns of ``trajectory.csv`` as arrays (every
    target of the path, the solved points' rows of the rest) and the names of their columns."""
    model = result.robot
    coefficients = (result.coefficients if result.coefficients is not None
                    else np.zeros((0, model.p)))
    return {
        "targets": np.asarray(result.targets, dtype=float),
        "joints": np.asarray(result.joints, dtype=float),
        "coefficients": np.asarray(coefficients, dtype=float),
        "ci": np.asarray(result.ci, dtype=float),
        "task_ci": np.asarray(result.task_ci, dtype=float),
        "iterations": np.asarray(result.iterations, dtype=np.int64),
        "residuals": np.asarray(result.residuals, dtype=float),
        "start": np.asarray(result.start, dtype=float),
        "task_names": np.array(model.task, dtype=str),
        "joint_names": np.array(model.joints, dtype=str),
        "coefficient_names": np.array([c.name for c in model.coefficients], dtype=str),
    }


def write_npz(path, arrays):
    """``arrays`` as an uncompressed ``.npz`` (no pickled objects), atomically."""
    with atomic_file(path) as handle:
        np.savez(handle, **arrays)


def write_run(directory, result):
    """``trajectory.csv``, ``trajectory.npz`` and ``summary.json`` of one run, in
    ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    # The trajectory first: a summary is there only beside the trajectory it describes.
    write_chunks(directory / "trajectory.csv", trajectory_rows(result))
    write_npz(directory / "trajectory.npz", trajectory_arrays(result))
    write_text(directory / "summary.json", to_json(result.summary))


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
    optimal = next((s for s in summaries if s["method"] == "optimal" and s.get("task_gci")),
                   None)

    def fraction_of_optimal(s):
        # The common measure: every method's task GCI against the optimum's.
        if s.get("_ref") or s.get("task_gci") is None:
            return "-"
        return f"{s['task_gci'] / optimal['task_gci']:.4f}"

    rows = [
        ("solved points", lambda s: "-" if s.get("_ref") else f"{s['solved_points']}/{s['points']}"),
        ("task GCI", lambda s: _fmt(s.get("task_gci"))),
        ("task CI min", lambda s: _fmt(s.get("task_ci_min"))),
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
        ("drift, last period", lambda s: "-" if not s.get("cyclicity")
         else _fmt(s["cyclicity"]["last_period"])),
        ("settles from point", lambda s: "-" if not s.get("cyclicity")
         else _fmt(s["cyclicity"]["settled_from_point"], "int")),
        ("closure", lambda s: s.get("closure") or "-"),
        ("CI of", lambda s: s.get("ci_matrix") or "-"),
    ]
    if optimal:
        rows.insert(3, ("task GCI / optimal", fraction_of_optimal))
    for joint in first["initial_posture"]:
        rows.append((f"step {joint} min", _getter("joint_step_min", joint)))
        rows.append((f"step {joint} max", _getter("joint_step_max", joint)))
    for name in (first["coefficient_min"] or {}):
        rows.append((f"{name} range", _range_getter(name)))
        rows.append((f"{name} total variation", _getter("coefficient_total_variation", name)))
    rows.append(("failure", lambda s: "-" if s.get("_ref") or not s.get("failure")
                 else f"point {s['failure']['point']}" if s["failure"].get("target") is not None
                 else "as a whole"))
    width0 = max(len(r[0]) for r in rows)
    cells = [[fn(s) for _, s in columns] for _, fn in rows]
    widths = [max(len(name), *(len(row[i]) for row in cells)) for i, (name, _) in enumerate(columns)]
    lines = [f"{task.name} ({first['robot']}, {first['points']} points); task CI: the CI of "
             f"{first.get('task_ci_of', TASK_CI_OF)}; GCI and CI: of each method's own matrix "
             f"(CI of)"]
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
            if fl.get("target") is None:     # not at a point: a step over the whole path
                lines.append(f"{s['method']}: failed as a whole: {fl['reason']}{extra}")
            else:
                lines.append(f"{s['method']}: stopped at point {fl['point']} "
                             f"(target {_vector(fl.get('target'))}): {fl['reason']}{extra}")
    return "\n".join(lines)


def html_report(task_name, robot, table, runs):
    """One self-contained page: the side-by-side table and every run's figures, embedded.

    ``runs``: (method, {figure name: PNG or GIF bytes}) in order."""
    import base64
    import html

    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(task_name)}"
             f"</title><style>body{{font-family:sans-serif;margin:2em}}pre{{background:#f4f4f4;"
             f"padding:1em;overflow-x:auto}}img{{max-width:48%;margin:0.5%}}</style></head><body>",
             f"<h1>{html.escape(task_name)} ({html.escape(robot)})</h1>",
             f"<pre>{html.escape(table)}</pre>"]
    for method, figures in runs:
        parts.append(f"<h2>{html.escape(method)}</h2>")
        for name, data in figures.items():
            kind = "gif" if name.endswith(".gif") else "png"
            parts.append(f"<img alt='{html.escape(name)}' src='data:image/{kind};base64,"
                         f"{base64.b64encode(data).decode('ascii')}'>")
    parts.append("</body></html>\n")
    return "".join(parts)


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
