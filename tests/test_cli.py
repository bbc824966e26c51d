"""aej-run end to end on short paths."""

import csv
import json

import pytest

from aej import cli, runs

SUMMARY_KEYS = {"robot", "task", "method", "points", "solved_points", "gci", "ci_min", "ci_max",
                "time_per_point_s", "max_closure_residual", "joint_step_min", "joint_step_max",
                "coefficient_min", "coefficient_max", "iterations_total", "failure"}


def _task(tmp_path, text, name="short.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


SHORT = """
robot: planar_4p
path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 1.3692307692307693], rows: 2, points_per_row: 40}
initial: {d1: 1.065, d4: 0.0}
solver: {method: adaptive-grid, tolerance: 1.0e-10, max_iterations: 100}
"""


def test_run_writes_summary_trajectory_plots_and_table(tmp_path, capsys):
    task = _task(tmp_path, SHORT)
    out = tmp_path / "out"
    code = cli.main([str(task), "--method", "fixed,adaptive-grid", "--out", str(out)])
    printed = capsys.readouterr().out
    for method in ("fixed", "adaptive-grid"):
        summary = json.loads((out / method / "summary.json").read_text())
        assert SUMMARY_KEYS <= set(summary)
        assert summary["method"] == method and summary["points"] == 80
        rows = list(csv.DictReader((out / method / "trajectory.csv").read_text().splitlines()))
        assert len(rows) == summary["solved_points"]
        assert {"index", "target_x", "target_y", "d1", "d3", "d4", "d6", "f4", "f6", "ci",
                "iterations", "residual"} <= set(rows[0])
        if summary["solved_points"]:
            ci = [float(r["ci"]) for r in rows]
            assert summary["gci"] == pytest.approx(sum(ci) / len(ci), rel=1e-12)
            assert max(float(r["residual"]) for r in rows) <= 1e-9
            for png in ("joints.png", "ci.png", "coefficients.png", "path.png"):
                assert (out / method / png).stat().st_size > 1000
    adaptive = json.loads((out / "adaptive-grid" / "summary.json").read_text())
    assert adaptive["solved_points"] == 80 and adaptive["failure"] is None
    fixed = json.loads((out / "fixed" / "summary.json").read_text())
    # From Fig. 4's posture the fixed coefficients (1, -1) lose the path at point 1: d4 = 0 is
    # a fold of h1, where position-level RMC does not converge (tests/test_held_level.py).
    assert fixed["failure"]["point"] == 1 and fixed["solved_points"] == 1
    assert code == 1
    assert "fixed" in printed and "adaptive-grid" in printed and "GCI" in printed
    assert json.loads((out / "compare.json").read_text())["task"] == "short"


def test_ci_map_command(tmp_path, capsys):
    out = tmp_path / "map"
    assert cli.main(["ci-map", "planar_4p", "--at", "d1=-0.74,d3=2,d4=1,d6=2", "--step", "0.05",
                     "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "max CI 0.98" in text
    assert (out / "ci_map.png").stat().st_size > 1000
    lines = (out / "ci_map.csv").read_text().splitlines()
    assert lines[0] == "f4,f6,ci" and len(lines) == 1 + 161 * 161


@pytest.mark.parametrize("argv, message", [
    (["ci-map", "planar_4p", "--at", "d1=1,d3=2"], "give every joint"),
    (["ci-map", "planar_4p", "--at", "d1=x,d3=2,d4=1,d6=2"], "not a number"),
    (["ci-map", "nosuchrobot", "--at", "d1=1"], "no generated model"),
    (["--method", "magic", "tasks/paper_test1.yaml"], "unknown method 'magic'"),
    (["nosuchtask.yaml"], "no such task file"),
])
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys, root, monkeypatch):
    monkeypatch.chdir(root)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("text", [
    "y,x\n1.4,-0.2675\n1.4,-0.2264\n1.4,-0.1854\n",
    "\ufeffx,y\r\n-0.2675,1.4\r\n-0.2264,1.4\r\n-0.1854,1.4\r\n\r\n",   # a spreadsheet's
])
def test_points_path_from_csv(tmp_path, text):
    (tmp_path / "targets.csv").write_text(text, encoding="utf-8")
    task = _task(tmp_path, SHORT.replace(
        "path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 1.3692307692307693], rows: 2, "
        "points_per_row: 40}", "path: {kind: points, file: targets.csv}"))
    out = tmp_path / "out"
    assert cli.main([str(task), "--out", str(out), "--no-plots", "--quiet"]) == 0
    rows = list(csv.DictReader((out / "adaptive-grid" / "trajectory.csv").read_text().splitlines()))
    assert [float(r["target_x"]) for r in rows] == [-0.2675, -0.2264, -0.1854]


def test_points_outside_the_joint_limits_are_warned_about(tmp_path, capsys):
    inside = _task(tmp_path, "robot: planar_3r\npath: {kind: circle, center: [0.9, 1.2], "
                   "radius: 0.2, laps: 1, points: 30}\ninitial: {q1: 0.3}\n", "inside.yaml")
    # Limits only reported (solver.limits: report): the points outside are counted and warned
    # about; held as bounds (the default) none is returned outside.
    outside = _task(tmp_path, "robot: planar_3r\npath: {kind: circle, center: [-0.9, -1.2], "
                    "radius: 0.2, laps: 1, points: 30}\ninitial: {q1: 3.3}\n"
                    "solver: {limits: report}\n", "outside.yaml")
    bounded = _task(tmp_path, "robot: planar_3r\npath: {kind: circle, center: [-0.9, -1.2], "
                    "radius: 0.2, laps: 1, points: 30}\ninitial: {q1: 3.3}\n", "bounded.yaml")
    out = tmp_path / "bounded"
    cli.main([str(bounded), "--method", "fixed", "--out", str(out), "--no-plots"])
    capsys.readouterr()
    summary = json.loads((out / "fixed" / "summary.json").read_text())
    assert summary["solved_points"] > 0 and summary["limit_violations"]["points"] == 0
    for task, warned in ((inside, False), (outside, True)):
        out = tmp_path / task.stem
        assert cli.main([str(task), "--method", "fixed", "--out", str(out), "--no-plots"]) == 0
        err = capsys.readouterr().err
        summary = json.loads((out / "fixed" / "summary.json").read_text())
        assert (summary["limit_violations"]["points"] > 0) == warned
        lines = [line for line in err.splitlines() if "joint limits" in line]
        assert lines == ([f"warning: {task.stem}: the start posture is outside the joint "
                          "limits: q1 = 3.3 (limits [-3.1416, 3.1416])",
                          f"warning: {task.stem} fixed: {summary['limit_violations']['points']} "
                          "of 30 point(s) outside the joint limits (q1)"] if warned else [])


def test_each_method_is_checked_once_before_any_runs(tmp_path, monkeypatch):
    """aej-run checks every method's settings before the first starts, and the run itself
    does not check them again."""
    from aej.methods import method_class
    checked = []
    for name in ("fixed", "adaptive-grid"):
        cls = method_class(name)
        original = cls.check_task.__func__
        monkeypatch.setattr(cls, "check_task", classmethod(
            lambda c, task, path, original=original, name=name:
            (checked.append(name), original(c, task, path))[1]))
    code = cli.main([str(_task(tmp_path, SHORT)), "--method", "fixed,adaptive-grid",
                     "--out", str(tmp_path / "out"), "--no-plots", "--quiet"])
    assert code in (0, 1)
    assert checked == ["fixed", "adaptive-grid"]


def test_the_summary_records_the_settings_used(tmp_path):
    """summary.json keeps the solver settings a run used, the method's section included, with
    the defaults of what the task file left out."""
    given = "solver: {method: adaptive-grid, tolerance: 1.0e-10, max_iterations: 100}"
    text = SHORT.replace(given, "solver: {method: adaptive, max_iterations: 50, "
                         "adaptive: {steer_speed: 2.5, steer_limits: true}}")
    out = tmp_path / "out"
    assert cli.main([str(_task(tmp_path, text)), "--out", str(out), "--no-plots",
                     "--quiet"]) in (0, 1)
    settings = json.loads((out / "adaptive" / "summary.json").read_text())["settings"]
    assert settings["max_iterations"] == 50 and settings["tolerance"] == 1e-10
    assert settings["adaptive"]["steer_speed"] == 2.5 and settings["adaptive"]["steer_limits"]
    assert settings["adaptive"]["steer_measure"] == "auto"
    # the paper robot's constraint rows depend on the posture: J_eq, no task term
    steering = json.loads((out / "adaptive" / "summary.json").read_text())["steering"]
    assert steering == {"measure": "task", "task": False, "speed": 2.5, "task_weight": 1.0}
    assert "optimal" not in settings


def test_off_a_terminal_progress_is_plain_lines(tmp_path, capsys, monkeypatch):
    # Logs and pipes get a line when the points start, one per interval of a long run (here
    # every call) and the end line; no bar control characters.
    monkeypatch.setattr(runs.Progress, "LOG_EVERY_S", 0.0)
    task = _task(tmp_path, SHORT.replace("adaptive-grid", "adaptive"))
    assert cli.main([str(task), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    lines = capsys.readouterr().err.splitlines()
    mine = [line for line in lines if line.startswith("short adaptive: ")]
    assert any(line.startswith("short adaptive: solving 80 points") for line in mine)
    counts = [int(line.split(": ")[1].split("/")[0]) for line in mine if " points, " in line]
    assert counts and counts == sorted(counts) and counts[-1] == 80
    assert mine[-1].startswith("short adaptive: 80/80 points in ") and "\r" not in "".join(lines)
