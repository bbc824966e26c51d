"""Writing solved paths: trajectories, summaries and side-by-side tables.

``write_run`` writes ``summary.json``, ``trajectory.csv`` and its binary twin
``trajectory.npz`` (atomically; ``aej.load_result`` reads them back);
``comparison_cells`` puts the methods side by side (``comparison_table`` as text,
``html_report`` as a page), with published figures
from the task file's ``reference`` beside ours.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_file, write_text
from .metrics import TASK_CI_OF

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from .plots import Run
    from .tasks import Task
    from .timing import Timed


CSV_ROWS = 1 << 18      # rows formatted at a time: the CSV's memory, whatever the run's size


def trajectory_columns(result: Run, start: int, stop: int) -> list[np.ndarray]:
    """{column: array} of ``trajectory.csv``'s rows ``start:stop``: index, target, joints,
    coefficients (empty for methods without), CI (of the method's own matrix), task CI (of
    the robot's task Jacobian), iterations, residual."""
    model = result.robot
    columns = {"index": np.arange(start, stop, dtype=np.int64)}
    for i, name in enumerate(model.task):
        columns[f"target_{name}"] = result.targets[start:stop, i]
    for i, name in enumerate(model.joints):
        columns[name] = result.joints[start:stop, i]
    for i, c in enumerate(model.coefficients):
        columns[c.name] = (result.coefficients[start:stop, i] if result.coefficients is not None
                           else None)
    columns.update(ci=result.ci[start:stop], task_ci=result.task_ci[start:stop],
                   iterations=result.iterations[start:stop], residual=result.residuals[start:stop])
    return columns


def write_trajectory_csv(path: str | os.PathLike, result: Run) -> None:
    """``trajectory.csv``, atomically, a block of ``CSV_ROWS`` rows at a time. Floats are
    written in their shortest form that reads back to the same double (polars' writer: about
    40 times Python's own formatting)."""
    import polars as pl

    with atomic_file(path) as handle:
        for start in range(0, max(result.solved, 1), CSV_ROWS):
            stop = min(start + CSV_ROWS, result.solved)
            columns = trajectory_columns(result, start, stop)
            # Each column as its array's type (whole numbers stay whole); an empty one as null.
            frame = pl.DataFrame([pl.Series(name, values) if values is not None
                                  else pl.Series(name, [None] * (stop - start), dtype=pl.Float64)
                                  for name, values in columns.items()])
            frame.write_csv(handle, include_header=start == 0)


def write_timed_csv(path: str | os.PathLike, timed: Timed, joints: Sequence[str]) -> None:
    """``timed.csv``: the point, its time in seconds and the joints (``aej.timing``)."""
    import polars as pl

    columns = {"point": np.arange(len(timed.t)), "t_s": timed.t,
               **{joint: timed.q[:, i] for i, joint in enumerate(joints)}}
    with atomic_file(path) as handle:
        pl.DataFrame(columns).write_csv(handle)


def finite_or_null(value: object) -> object:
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


def to_json(value: object) -> str:
    return json.dumps(finite_or_null(value), indent=2, allow_nan=False) + "\n"


def trajectory_arrays(result: Run) -> dict[str, np.ndarray]:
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
        "iterations": np.asarray(result.iterations),
        "residuals": np.asarray(result.residuals, dtype=float),
        "start": np.asarray(result.start, dtype=float),
        "task_names": np.array(model.task, dtype=str),
        "joint_names": np.array(model.joints, dtype=str),
        "coefficient_names": np.array([c.name for c in model.coefficients], dtype=str),
    }


def write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """``arrays`` as an uncompressed ``.npz`` (no pickled objects), atomically."""
    with atomic_file(path) as handle:
        np.savez(handle, **arrays)


def write_run(directory: Path, result: Run) -> None:
    """``trajectory.csv``, ``trajectory.npz`` and ``summary.json`` of one run, in
    ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    # The trajectory first: a summary is there only beside the trajectory it describes.
    write_trajectory_csv(directory / "trajectory.csv", result)
    write_npz(directory / "trajectory.npz", trajectory_arrays(result))
    write_text(directory / "summary.json", to_json(result.summary))


@dataclass
class Comparison:
    """The side-by-side table: a title, its columns (methods and published references), its
    rows (label, one cell per column) and the runs' failure lines."""

    title: str
    columns: list
    rows: list
    notes: list

    def text(self) -> str:
        width0 = max(len(label) for label, _ in self.rows)
        widths = [max(len(name), *(len(row[i]) for _, row in self.rows))
                  for i, name in enumerate(self.columns)]
        lines = [self.title,
                 "  ".join([" " * width0] + [n.rjust(w) for n, w in zip(self.columns, widths)])]
        for label, row in self.rows:
            lines.append("  ".join([label.ljust(width0)]
                                   + [c.rjust(w) for c, w in zip(row, widths)]))
        return "\n".join(lines + self.notes)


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


def comparison_cells(task: Task, summaries: list[dict]) -> Comparison:
    """The side-by-side table's cells: one column per method, and the task file's published
    figures beside."""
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
        ("hold", lambda s: s.get("hold") or "-"),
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
    cells = [[fn(s) for _, s in columns] for _, fn in rows]
    title = (f"{task.name} ({first['robot']}, {first['points']} points); task CI: the CI of "
             f"{first.get('task_ci_of', TASK_CI_OF)}; GCI and CI: of each method's own matrix "
             f"(CI of)")
    return Comparison(title, [name for name, _ in columns],
                      [(label, row) for (label, _), row in zip(rows, cells)],
                      _failure_lines(summaries))


def _failure_lines(summaries):
    lines = []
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
    return lines


def comparison_table(task: Task, summaries: list[dict]) -> str:
    """The methods side by side as text: one column per method (and per published
    reference), one row per figure; then why each run that stopped did."""
    return comparison_cells(task, summaries).text()


_SORT_SCRIPT = """
document.querySelectorAll("table.sortable th").forEach(function (th, column) {
  th.addEventListener("click", function () {
    var body = th.closest("table").tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var up = th.getAttribute("data-order") !== "up";
    th.parentNode.querySelectorAll("th").forEach(function (h) { h.removeAttribute("data-order"); });
    th.setAttribute("data-order", up ? "up" : "down");
    function key(row) {
      var text = row.cells[column].textContent.trim();
      var number = parseFloat(text);
      return isNaN(number) ? text : number;
    }
    rows.sort(function (a, b) {
      var x = key(a), y = key(b);
      if (typeof x !== typeof y) { return typeof x === "number" ? -1 : 1; }
      return (x < y ? -1 : x > y ? 1 : 0) * (up ? 1 : -1);
    });
    rows.forEach(function (row) { body.appendChild(row); });
  });
});
"""

_STYLE = ("body{font-family:sans-serif;margin:2em;color:#222}"
          "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}"
          "th,td{border:1px solid #ccc;padding:0.3em 0.6em;text-align:right;white-space:nowrap}"
          "th{background:#eee;cursor:pointer}th[data-order=up]::after{content:' \\25b2'}"
          "th[data-order=down]::after{content:' \\25bc'}td:first-child,th:first-child"
          "{text-align:left}.wide{overflow-x:auto}p.note{color:#555}"
          "figure{display:inline-block;margin:0.5%;width:48%}figure img{width:100%}"
          "figcaption{font-size:0.8em;color:#555}")


def html_report(task_name: str, robot: str, comparison: Comparison | None, runs: list,
                compare_figure: bytes | None = None) -> str:
    """One self-contained page: the side-by-side table as an HTML table (one row per method,
    sorted by a click on a column's header), the methods' CI side by side, and every run's
    figures and animation, embedded.

    ``runs``: (method, {figure name: PNG or GIF bytes}) in order."""
    import base64
    import html

    def image(name, data):
        kind = "gif" if name.endswith(".gif") else "png"
        return (f"<figure><img alt='{html.escape(name)}' src='data:image/{kind};base64,"
                f"{base64.b64encode(data).decode('ascii')}'><figcaption>{html.escape(name)}"
                f"</figcaption></figure>")

    comparison = comparison or Comparison(f"{task_name}: nothing solved", [], [], [])
    head = "".join(f"<th scope='col'>{html.escape(label)}</th>" for label, _ in comparison.rows)
    body = []
    for i, column in enumerate(comparison.columns):
        cells = "".join(f"<td>{html.escape(row[i])}</td>" for _, row in comparison.rows)
        body.append(f"<tr><th scope='row'>{html.escape(column)}</th>{cells}</tr>")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(task_name)}</title><style>{_STYLE}</style></head><body>",
             f"<h1>{html.escape(task_name)} ({html.escape(robot)})</h1>",
             f"<p class='note'>{html.escape(comparison.title)}</p>"]
    if comparison.rows:
        parts.append(f"<div class='wide'><table class='sortable'><thead><tr><th scope='col'>"
                     f"method</th>{head}</tr></thead><tbody>{''.join(body)}</tbody></table></div>")
    parts += [f"<p class='note'>{html.escape(line)}</p>" for line in comparison.notes]
    if compare_figure:
        parts.append("<h2>CI by method</h2>" + image("compare_ci.png", compare_figure))
    for method, figures in runs:
        parts.append(f"<h2>{html.escape(method)}</h2>")
        parts += [image(name, data) for name, data in figures.items()]
    parts.append(f"<script>{_SORT_SCRIPT}</script></body></html>\n")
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
