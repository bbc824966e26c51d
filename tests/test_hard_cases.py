"""Hard cases of solving: unreachable targets, singular starts, interrupts, warnings."""

import json

import numpy as np
import pytest

import aej
from aej import cli
from codegen import cli as gen_cli
from conftest import generated_robot
from aej.driver import follow
from aej.methods import SolverSettings, make_method
from aej.methods.fixed import Fixed

SETTINGS = SolverSettings()


def _run(tmp_path, text, *extra):
    task = tmp_path / "task.yaml"
    task.write_text(text)
    out = tmp_path / "out"
    code = cli.main([str(task), "--out", str(out), "--no-plots", "--quiet", *extra])
    return code, out


@pytest.mark.parametrize("method", ["fixed", "adaptive-grid", "adaptive"])
def test_unreachable_target_reports_and_keeps_the_solved_points(tmp_path, method):
    # y < 0 is outside the robot's assembly branch (y = +sqrt(...)): never reached.
    code, out = _run(tmp_path, f"""
robot: planar_4p
path: {{kind: points, points: [[0.5, 1.0], [0.51, 1.0], [0.52, 1.0], [0.5, -0.5], [0.5, 1.0]]}}
initial: {{d1: 1.065, d4: 0.0}}
solver: {{method: {method}}}
""")
    assert code == 1
    summary = json.loads((out / method / "summary.json").read_text())
    assert summary["solved_points"] == 3 and summary["complete"] is False
    failure = summary["failure"]
    assert failure["point"] == 3 and failure["target"] == [0.5, -0.5]
    assert failure["reason"] and "joints" in failure and "coefficients" in failure
    rows = (out / method / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 3
    assert "nan" not in (out / method / "trajectory.csv").read_text().lower()


@pytest.mark.parametrize("initial, first, kind", [
    ("{d1: 0.5, d4: 0.5}", "[1.0, 0.8]", "not defined"),                     # type III: d1 = d4
    ("{d1: 1.065, d3: 1.065, d4: 0.0, d6: 0.0}", "[0.0, 0.0]", "loses rank"),  # type I: d6 = 0
])
def test_singular_start_is_reported_at_point_0(tmp_path, initial, first, kind):
    code, out = _run(tmp_path, f"""
robot: planar_4p
path: {{kind: points, points: [{first}, [0.9, 0.8]]}}
initial: {initial}
""", "--method", "fixed,adaptive")
    assert code == 1
    for method in ("fixed", "adaptive"):
        summary = json.loads((out / method / "summary.json").read_text())
        assert summary["solved_points"] == 0
        assert summary["failure"]["point"] == 0
        assert "singular start" in summary["failure"]["reason"] and kind in summary["failure"]["reason"]
        assert summary["gci"] is None


def test_eliminate_block_singular_at_the_start_is_refused(tmp_path, capsys):
    code, _ = _run(tmp_path, """
robot: planar_4p
path: {kind: points, points: [[0.5, 1.0], [0.52, 1.0]]}
initial: {d1: 0.0, d4: -0.5}
""")
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "robots/planar_4p.yaml:" in err and "conditioning.eliminate" in err and "singular" in err


def test_a_start_singular_for_every_coefficient_is_named_so():
    """The planar 4R chain at q3 = q4 = 0: its constraint rows' coefficient terms vanish
    (f q3, f q4) and links 3 and 4 are aligned, so S is singular for every coefficient."""
    model = aej.load_robot("planar_4r")
    q0 = np.array([0.3, 0.3, 0.0, 0.0])
    x0 = model.task_position(q0)
    targets = x0 + 0.01 * np.array([[0.0, 0.0], [-0.1, 0.2], [-0.2, 0.4]])
    task = aej.Task(model, targets=targets, initial={"q1": 0.3, "q2": 0.3},
                    guess={"q3": 0.0, "q4": 0.0})
    result = aej.solve(task, "adaptive")
    assert result.solved == 0 and result.failure["point"] == 0
    assert "singular or nearly so at the posture the point starts from, for every candidate" in \
        result.failure["reason"]
    q0[2] = 0.4                                      # away from it: no such words
    task = aej.Task(model, targets=np.array([model.task_position(q0)] * 2),
                    initial={"q1": 0.3, "q2": 0.3}, guess={"q3": 0.4, "q4": 0.0})
    assert aej.solve(task, "adaptive").complete


def test_a_near_singular_start_is_warned_of_and_no_jump_is_claimed(tmp_path, capsys):
    """The planar 4R chain at q3 = 1e-7, q4 = 0 (best CI 2.4e-8 over the box): Newton from
    there does not reach the next target at the level the point starts from (a step larger
    than a joint's whole range would be refused), and adaptive stops cleanly, naming the
    near-singular posture, instead of claiming a point."""
    model = aej.load_robot("planar_4r")
    q0 = np.array([0.3, 0.3, 1e-7, 0.0])
    x0 = model.task_position(q0)
    targets = [list(map(float, x0 + d)) for d in ([0, 0], [-0.01, 0.005], [-0.02, 0.01])]
    code, out = _run(tmp_path, f"""
robot: planar_4r
path: {{kind: points, points: {targets}}}
initial: {{q1: 0.3, q2: 0.3}}
guess: {{q3: 1.0e-7, q4: 0.0}}
solver: {{method: adaptive}}
""")
    assert code == 1
    summary = json.loads((out / "adaptive" / "summary.json").read_text())
    assert summary["solved_points"] == 1 and summary["failure"]["point"] == 1
    assert ("singular or nearly so at the posture the point starts from, for every candidate "
            "of the coefficient box (best CI 2.4e-08") in summary["failure"]["reason"]
    assert capsys.readouterr().err == ""                    # --quiet
    cli.main([str(tmp_path / "task.yaml"), "--out", str(tmp_path / "again"), "--no-plots"])
    assert ("near a singularity of the extended Jacobian for every coefficient of the box "
            "(best CI 2.4e-08)") in capsys.readouterr().err


def test_interrupt_keeps_the_solved_points(tmp_path, monkeypatch, capsys):
    original = Fixed.solve_points
    calls = {"n": 0}

    def one_at_a_time_then_interrupt(self, q, x, k, f_previous):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return original(self, q, x, k, f_previous)[:1]

    monkeypatch.setattr(Fixed, "solve_points", one_at_a_time_then_interrupt)
    code, out = _run(tmp_path, """
robot: planar_4p
path: {kind: points, points: [[0.5, 1.0], [0.51, 1.0], [0.52, 1.0], [0.53, 1.0], [0.54, 1.0]]}
initial: {d1: 1.065, d4: 0.0}
solver: {method: fixed}
""")
    assert code == 130
    summary = json.loads((out / "fixed" / "summary.json").read_text())
    assert summary["solved_points"] == 3 and summary["failure"]["reason"] == "interrupted"
    assert summary["complete"] is False
    assert len((out / "fixed" / "trajectory.csv").read_text().splitlines()) == 4
    assert not list(out.rglob(".*"))  # no temporary files left behind
    assert "interrupted" in capsys.readouterr().err


def test_ci_warning_counts_points_below_the_threshold(tmp_path, capsys):
    code, out = _run(tmp_path, """
robot: planar_4p
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 0.2, points: 30}
initial: {d1: 1.065, d4: 0.0}
solver: {method: fixed, ci_warning: 0.99}
""")
    summary = json.loads((out / "fixed" / "summary.json").read_text())
    assert code == 0
    assert summary["points_below_ci_warning"] == 30  # fixed CI stays near 0.3 here


def test_nonfinite_kernel_values_never_reach_the_results(model):
    targets = np.array([[0.5, 1.0], [np.inf, 1.0]])
    q0 = np.array([1.065, np.hypot(1.0, 0.565), 0.0, np.hypot(1.0, 0.5)])
    for name in ("fixed", "adaptive"):
        result = follow(model, make_method(name, model, SETTINGS), targets, q0)
        assert result.solved == 1 and result.failure["point"] == 1
        assert all(np.isfinite(q).all() for q in result.q)


@pytest.mark.parametrize("method", ["fixed", "adaptive", "adaptive-grid"])
def test_a_robot_without_a_forward_map_follows_as_the_one_with_it(root, tmp_path, method):
    # The same mechanism with x(q) found by Newton on F(x, q) = 0: the same joints.
    text = (root / "robots" / "planar_4p.yaml").read_text()
    head, rest = text.split("\nforward:", 1)
    implicit = head + "\nconstraints:" + rest.split("\nconstraints:", 1)[1]
    robot = tmp_path / "implicit_4p.yaml"
    robot.write_text(implicit.replace("name: planar_4p", "name: implicit_4p"))
    assert gen_cli.main([str(robot), "--out", str(tmp_path)]) == 0
    path = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 1, "points": 60}
    # adaptive steered by S and J_eq at the target's pace: a self-motion that does not
    # amplify the rounding in which the two forms differ (the default, climbing the task
    # Jacobian at twice the pace, carries it to 4e-5 over these 60 points; both whole)
    solver = {"method": method, "compile": False,
              "adaptive": {"steer_measure": "extended", "steer_speed": 1.0}}
    runs = [aej.solve(aej.Task(aej.load_robot(r, g), path=path, solver=solver,
                               initial={"d1": 1.065, "d4": 0.0}))
            for r, g in ((str(robot), tmp_path), ("planar_4p", None))]
    assert not runs[0].robot.has_forward and runs[1].robot.has_forward
    assert all(run.failure is None and run.solved == 60 for run in runs)
    assert np.max(np.abs(runs[0].joints - runs[1].joints)) < 1e-8
    if method == "adaptive":
        defaults = [aej.solve(aej.Task(aej.load_robot(r, g), path=path, initial={
            "d1": 1.065, "d4": 0.0}, solver={"method": method, "compile": False}))
            for r, g in ((str(robot), tmp_path), ("planar_4p", None))]
        assert all(run.failure is None and run.solved == 60 for run in defaults)
        assert np.max(np.abs(defaults[0].joints - defaults[1].joints)) < 1e-3


def test_the_compiled_methods_keep_to_max_iterations(model):
    # A kernel call runs up to `unroll` (6) iterations; with max_iterations below that, a
    # point needing more must fail as the plain numpy RMC (fixed-plain) fails, not be kept.
    path = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 1, "points": 50}
    runs = {method: aej.solve(aej.Task(model, path=path, initial={"d1": 1.065, "d4": 0.0},
                                       solver={"max_iterations": 4}), method)
            for method in ("fixed", "fixed-plain", "adaptive", "pinv")}
    assert runs["fixed"].solved == runs["fixed-plain"].solved < 50
    np.testing.assert_allclose(runs["fixed"].joints, runs["fixed-plain"].joints, atol=1e-12)
    for method, run in runs.items():
        assert run.failure is not None and run.iterations.max() <= 4, method
        assert ("not reached" if method == "adaptive" else "in 4 iterations") in \
            run.failure["reason"]


ONE_COORDINATE = """\
name: reach1
joints: [a, b]
task: [X]
forward:
  X: cos(a) + cos(a + b)
closure:
  - X - (cos(a) + cos(a + b))
constraints:
  - b + k*a**2
coefficients:
  k: {range: [-2, 2], step: 0.5, fixed: 1}
configurations:
  home: {a: 0.5, b: 0.7}
"""


@pytest.mark.parametrize("method", ["fixed", "adaptive", "adaptive-grid", "pinv", "optimal"])
def test_a_task_of_one_coordinate_is_followed(tmp_path, method):
    # J_x is 1 x 1: a one-column CasADi output came back flat and the start check raised.
    model = generated_robot(tmp_path, ONE_COORDINATE, "reach1")
    targets = [[1.2], [1.15], [1.1], [1.05], [1.0]]
    result = aej.solve(aej.Task(model, targets=targets, initial={"a": 0.5},
                                solver={"compile": False}), method)
    assert result.failure is None and result.solved == 5
    for target, q in zip(targets, result.joints):
        assert abs(np.cos(q[0]) + np.cos(q[0] + q[1]) - target[0]) <= 1e-9
