"""The whole-task optimum: at least as good as adaptive, periodic, feasible, failing cleanly."""

import json

import casadi as ca
import numpy as np
import pytest

import aej
from aej import cli
from conftest import generated_robot

FIG4 = {"d1": 1.065, "d4": 0.0}
ARC = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 0.25, "points": 30}
LOOPS = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 3, "points": 61}


def _check_feasible(model, result):
    for target, q in zip(result.targets, result.joints):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9
    f = result.coefficients
    low = np.array([c.low for c in model.coefficients])
    high = np.array([c.high for c in model.coefficients])
    assert np.all(f >= low - 1e-12) and np.all(f <= high + 1e-12)
    # IPOPT holds the step bound; the polish onto the closure then moves each posture by its
    # correction of IPOPT's residual (2e-6 rad on the 6R chain below)
    bound = result.summary["optimal"]["max_step"]
    assert np.abs(np.diff(result.joints, axis=0)).max() <= bound * (1 + 1e-5) + 1e-8


def test_the_optimum_is_at_least_adaptive_on_the_same_path(model):
    task = aej.Task(model, path=ARC, initial=FIG4)
    adaptive = aej.solve(task, "adaptive")
    optimal = aej.solve(task, "optimal")
    assert optimal.complete, optimal.failure
    assert optimal.summary["optimal"]["status"] in ("Solve_Succeeded", "Stalled_Feasible")
    assert optimal.summary["optimal"]["cyclic"] is False
    assert optimal.gci >= adaptive.gci - 1e-9
    np.testing.assert_allclose(optimal.joints[0], adaptive.joints[0], atol=1e-9)  # same start
    _check_feasible(model, optimal)


def test_a_periodic_optimum_repeats_exactly(model):
    task = aej.Task(model, path=LOOPS, initial=FIG4)   # 20 points a lap, 3 laps
    result = aej.solve(task, "optimal")
    assert result.complete, result.failure
    info = result.summary["optimal"]
    assert info["cyclic"] is True and info["period"] == 20 and info["transient"] == 20
    figures = result.summary["cyclicity"]
    assert figures["period_points"] == 20
    assert max(figures["max_joint_difference_per_period"][1:]) <= 1e-12
    # from the end of the transient on, every posture is the one a period later
    np.testing.assert_allclose(result.joints[40:], result.joints[20:-20], atol=1e-12, rtol=0)
    _check_feasible(model, result)


def test_a_task_of_one_point_takes_the_best_coefficients_there(model):
    """One point, its posture held: the program has no steps, only the coefficients to
    choose (its smoothness terms once divided by the number of steps, 0: NaN)."""
    task = aej.Task(model, targets=np.array([[0.2, 1.0]]), initial=FIG4)
    optimal = aej.solve(task, "optimal")
    assert optimal.complete, optimal.failure
    grid = aej.solve(task.with_settings(grid_step=0.05), "adaptive-grid")
    np.testing.assert_allclose(optimal.joints, grid.joints, atol=1e-9)
    assert grid.ci[0] - 1e-3 <= optimal.ci[0] <= 1.0


def test_an_infeasible_task_fails_cleanly(tmp_path):
    task = tmp_path / "task.yaml"
    task.write_text("""
robot: planar_4p
path: {kind: points, points: [[0.5, 1.0], [0.51, 1.0], [0.5, -0.5]]}
initial: {d1: 1.065, d4: 0.0}
solver: {method: optimal}
""")
    out = tmp_path / "out"
    assert cli.main([str(task), "--out", str(out), "--no-plots", "--quiet"]) == 1
    summary = json.loads((out / "optimal" / "summary.json").read_text())
    assert summary["complete"] is False
    assert "warm start" in summary["failure"]["reason"]
    assert summary["solved_points"] == 0


def test_a_program_that_fails_is_reported_as_a_whole_path_failure(tmp_path):
    task = tmp_path / "task.yaml"
    task.write_text("""
robot: planar_4p
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 0.25, points: 30}
initial: {d1: 1.065, d4: 0.0}
solver: {method: optimal, optimal: {max_iterations: 1}}
""")
    out = tmp_path / "out"
    assert cli.main([str(task), "--out", str(out), "--no-plots", "--quiet"]) == 1
    summary = json.loads((out / "optimal" / "summary.json").read_text())
    assert summary["complete"] is False and summary["solved_points"] == 30   # the warm start
    assert summary["failure"]["target"] is None
    table = (out / "table.txt").read_text()
    assert "optimal: failed as a whole: IPOPT: Maximum_Iterations_Exceeded" in table
    assert "stopped at point" not in table
    # The warm start meets every target inside the limits within the step bound: IPOPT, not
    # the path, is to blame.
    assert "the program is feasible" in summary["failure"]["reason"]


def test_a_step_bound_too_tight_for_the_path_is_named(model):
    """A joint-step bound below what the path needs in one step: IPOPT finds no solution and
    the reason names the step bound, the joint and the step of the warm start past it."""
    task = aej.Task(model, path=ARC, initial=FIG4,
                    solver={"method": "optimal", "optimal": {"max_step": 1e-4}})
    result = aej.solve(task)
    assert result.failure is not None
    reason = result.failure["reason"]
    assert "the step bound is to blame" in reason and "max_step = 0.0001" in reason
    warm = aej.solve(task, "adaptive")
    steps = np.abs(np.diff(warm.joints, axis=0))
    joint = model.joints[int(np.unravel_index(steps.argmax(), steps.shape)[1])]
    assert f"moves {joint} by {steps.max():.4g}" in reason


def test_cyclic_on_a_path_without_a_period_is_refused_before_any_run(tmp_path, capsys):
    task = tmp_path / "task.yaml"
    task.write_text("""
robot: planar_4p
path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 4, points_per_row: 5}
initial: {d1: 1.065, d4: 0.0}
solver: {method: "fixed,optimal", optimal: {cyclic: true}}
""")
    out = tmp_path / "out"
    assert cli.main([str(task), "--out", str(out), "--no-plots", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "task.yaml:5:" in err
    assert "solver.optimal.cyclic" in err and "not a closed one" in err
    assert not (out / "fixed").exists()                        # nothing ran
    api_task = aej.Task("planar_4p", path=ARC, initial=FIG4, solver={"optimal": {"cyclic": True}})
    with pytest.raises(aej.SpecError, match="solver.optimal.cyclic"):
        aej.solve(api_task, "optimal")


def test_the_table_gives_each_task_gci_as_a_fraction_of_the_optimum(model):
    from aej.report import comparison_table

    task = aej.Task(model, path=ARC, initial=FIG4)
    results = [aej.solve(task, m) for m in ("fixed", "pinv", "optimal")]
    summaries = [r.summary for r in results]
    assert [s["ci_matrix"] for s in summaries] == ["S", "J_q", "S"]
    # One measure for every method: the CI of dx/dq = J_x^-1 J_q at each posture reached,
    # computed here with numpy from the model's own Jacobians.
    for result in results:
        expected = []
        for target, q in zip(result.targets, result.joints):
            J_x, J_q, _ = model.linearize(target, q)
            sigma = np.linalg.svd(np.linalg.solve(J_x, J_q), compute_uv=False)
            expected.append(sigma[-1] / sigma[0])
        assert result.summary["task_gci"] == pytest.approx(np.mean(expected), abs=1e-12)
        assert result.summary["task_ci_min"] == pytest.approx(np.min(expected), abs=1e-12)
    table = comparison_table(task, summaries)
    row = next(line for line in table.splitlines() if line.startswith("task GCI / optimal"))
    fractions = [s["task_gci"] / summaries[2]["task_gci"] for s in summaries]
    assert row.split()[4:] == [f"{f:.4f}" for f in fractions]
    row = next(line for line in table.splitlines() if line.startswith("CI of"))
    assert row.split()[2:] == ["S", "J_q", "S"]


def test_a_start_outside_the_joint_limits_is_named_when_the_program_fails():
    robot = aej.load_robot("planar_3r")
    task = aej.Task(robot, path={"kind": "circle", "center": [-0.9, -1.2], "radius": 0.2,
                                 "laps": 1, "points": 30}, initial={"q1": 3.3})
    result = aej.solve(task, "optimal")
    assert result.failure is not None
    assert "start posture is outside the joint limits of q1" in result.failure["reason"]
    inside = aej.Task(robot, path={"kind": "circle", "center": [0.9, 1.2], "radius": 0.2,
                                   "laps": 1, "points": 30}, initial={"q1": 0.3})
    assert aej.solve(inside, "optimal").failure is None


def test_postures_are_polished_onto_the_closure_within_the_joint_limits():
    from aej.methods import SolverSettings, make_method

    robot = aej.load_robot("planar_3r")
    method = make_method("optimal", robot, SolverSettings())
    low, high = robot.limits["q2"]
    at_limit = np.array([0.3, high, 0.4])
    target = robot.task_position(at_limit) + np.array([1e-8, -1e-8])  # IPOPT's tolerance
    past = at_limit + np.array([0.0, 7e-9, 0.0])                     # IPOPT's bound relaxation
    q, _ = method._onto_closure(past, target)
    assert np.linalg.norm(robot.closure(target, q)) <= 1e-10
    assert low <= q[1] <= high
    free, _ = method._onto_closure(at_limit - np.array([0.0, 0.5, 0.0]), target)
    assert free is not None and np.linalg.norm(robot.closure(target, free)) <= 1e-10


def test_the_programs_measure_has_the_ci_of_s_and_stays_finite_where_h_a_is_singular(model):
    """det(H_a) S has S's CI with no division; psi is smooth and finite at a singular S."""
    from aej.conditioning import ci_of
    from aej.kernels.symbolic import (constraint_rows, log_psi_sx, rows_matrix,
                                      scaled_conditioning_matrix_sx, smooth_psi_sx)

    q, f, x = ca.SX.sym("q", 4), ca.SX.sym("f", 2), ca.SX.sym("x", 2)
    _, J_q = model.functions["jacobians"](x, q)
    S = scaled_conditioning_matrix_sx(model, J_q, rows_matrix(constraint_rows(model, q), f))
    sigma = ca.Function("sigma", [q, f, x], [S, smooth_psi_sx(S, 1e-6), log_psi_sx(S)[1]])
    rng = np.random.default_rng(4)
    for _ in range(20):
        qk, fk = rng.uniform(-2, 2, 4), rng.uniform(-4, 4, 2)
        target = model.task_position(qk)
        if not np.all(np.isfinite(target)):
            continue
        scaled, smooth, psi = (np.array(v, dtype=float) for v in sigma(qk, fk, target))
        _, Jq, rows = model.linearize(target, qk)
        s = np.linalg.svd(scaled, compute_uv=False)
        np.testing.assert_allclose(s[-1] / s[0], ci_of(model, Jq, rows, fk), rtol=1e-9)
        assert abs(smooth.item() - psi.item()) <= 1e-9
    from aej.kernels.symbolic import adjugate_sx

    for size in (1, 2, 3):
        A = rng.normal(size=(size, size))
        adjugate = np.array(ca.evalf(adjugate_sx(ca.SX(A))), dtype=float)
        np.testing.assert_allclose(A @ adjugate, np.linalg.det(A) * np.eye(size), atol=1e-12)
    singular = np.array([0.0, 1.3, -0.4, 1.1])          # d1 = 0: H_a = diag(d1, d3) singular
    target = model.task_position(singular)
    scaled, smooth, _ = (np.array(v, dtype=float) for v in sigma(singular, [1.0, -1.0], target))
    assert np.all(np.isfinite(scaled)) and 0 <= smooth.item() <= 1


CONSTANT_ROWS = """
name: planar_3r_rows
description: planar 3R arm whose constraint row is constant
parameters: {l1: 1.0, l2: 0.8, l3: 0.6}
joints: [q1, q2, q3]
task: [px, py]
chain:
  convention: standard
  links:
    - {a: l1, joint: q1}
    - {a: l2, joint: q2}
    - {a: l3, joint: q3}
  position: [px, py]
constraints:
  - q3 + f1*q1
coefficients:
  f1: {range: [-2, 2], step: 0.5, fixed: 0.5}
limits: {q1: [-3.1, 3.1], q2: [-2.6, 2.6], q3: [-2.6, 2.6]}
configurations:
  home: {q1: 0.3, q2: 0.9, q3: 0.8}
"""


def test_the_hessian_given_to_ipopt_is_the_lagrangians(model, tmp_path, monkeypatch):
    """The Lagrangian's Hessian the program hands IPOPT, assembled from each point's second
    derivatives and the smoothness terms' constant part, equals CasADi's own Hessian of the
    whole program at random points and multipliers: the paper's robot's periodic path, the
    transient onto it and a non-periodic path, and a robot whose measure is its task
    Jacobian's (constant constraint rows)."""
    from aej.methods.adaptive import AdaptiveOptions, steering

    programs, nlpsol = [], ca.nlpsol

    def recording(name, plugin, nlp, options):
        programs.append((nlp, dict(options)))
        return nlpsol(name, plugin, nlp, options)

    monkeypatch.setattr(ca, "nlpsol", recording)
    aej.solve(aej.Task(model, path=LOOPS, initial=FIG4), "optimal")
    aej.solve(aej.Task(model, path=ARC, initial=FIG4), "optimal")
    arm = generated_robot(tmp_path, CONSTANT_ROWS)
    assert steering(arm, AdaptiveOptions()).task
    aej.solve(aej.Task(arm, path={"kind": "circle", "center": [1.4, 0.9], "radius": 0.1,
                                  "laps": 0.5, "points": 12}), "optimal")
    monkeypatch.undo()
    assert len(programs) >= 3
    rng = np.random.default_rng(7)
    for nlp, options in programs:
        given = options.pop("hess_lag")
        own = ca.nlpsol("own", "ipopt", nlp, options).get_function("nlp_hess_l")
        size, constraints = nlp["x"].numel(), nlp["g"].numel()
        for _ in range(3):
            x = rng.normal(0.8, 0.3, size)
            lam_f, lam_g = rng.uniform(0.5, 2.0), rng.normal(size=constraints)
            expected = np.array(own(x, [], lam_f, lam_g).full())
            np.testing.assert_allclose(np.array(given(x, [], lam_f, lam_g).full()), expected,
                                       rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_a_transient_it_cannot_solve_gives_way_to_the_whole_task_as_one_program(model,
                                                                                 monkeypatch):
    """From (0.5, -1) on six laps of 100 points, the transient onto the periodic path once had
    no solution IPOPT found from its warm-start initialization (the cold one, the transient's
    now, finds one: solved, or stalled at a feasible point, which is kept). Made to fail, the
    whole task is solved as one program instead."""
    from aej.methods.optimal import SOLVED, Optimal
    from aej.methods.optimal_program import Outcome

    laps = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 6, "points": 601}
    task = aej.Task(model, path=laps, initial={"d1": 0.5, "d4": -1.0})
    staged = aej.solve(task, "optimal")
    assert staged.complete, staged.failure
    assert staged.summary["optimal"]["transient_path"]["status"] in SOLVED
    assert "staged" not in staged.summary["optimal"]        # the staged programs were kept
    assert staged.gci >= staged.summary["optimal"]["warm_start_gci"] - 1e-6
    program = Optimal._program

    def no_transient(self, *args, solved_start=True, **kwargs):
        if not solved_start:               # the transient's program, from a straight line
            return Outcome("Infeasible_Problem_Detected", 0, 0.0, 0.0, None, None, 1.0)
        return program(self, *args, solved_start=solved_start, **kwargs)

    monkeypatch.setattr(Optimal, "_program", no_transient)
    result = aej.solve(task, "optimal")
    assert result.complete, result.failure
    info = result.summary["optimal"]
    assert info["staged"]["transient_path"]["status"] == "Infeasible_Problem_Detected"
    assert info["cyclic"] is True and info["points_optimized"] == 100 + info["transient"]
    assert result.gci >= info["warm_start_gci"] - 1e-6
    _check_feasible(model, result)



def test_the_measure_above_two_by_two_is_the_frobenius_conditioning_index():
    """For k > 2 the program's measure is k / (|S|_F |S^-1|_F), within [CI, k CI]; for
    k = 2 it is psi; at a singular 3 x 3 it is the floor, finite."""
    from aej.kernels.symbolic import log_psi_sx, smooth_kci_sx

    rng = np.random.default_rng(11)
    for k in (2, 3, 4, 6):
        S = ca.SX.sym("S", k, k)
        measure = ca.Function("mu", [S], [smooth_kci_sx(S, 1e-6), log_psi_sx(S)[1]])
        for _ in range(10):
            A = rng.normal(size=(k, k)) @ np.diag(rng.uniform(0.05, 3.0, k))
            mu, psi = (float(v) for v in measure(A))
            kci = k / (np.linalg.norm(A) * np.linalg.norm(np.linalg.inv(A)))
            assert abs(mu - kci) <= 1e-9
            s = np.linalg.svd(A, compute_uv=False)
            assert s[-1] / s[0] - 1e-12 <= mu <= k * s[-1] / s[0] + 1e-12
            if k == 2:
                assert abs(mu - psi) <= 1e-9
    S = ca.SX.sym("S", 3, 3)
    singular = np.array([[1.0, 2.0, 3.0], [0.5, -1.0, 2.0], [1.5, 1.0, 5.0]])
    floor = float(ca.Function("mu", [S], [smooth_kci_sx(S, 1e-6)])(singular))
    assert np.isfinite(floor) and abs(floor - 1e-6) <= 1e-12


def test_the_optimum_beats_the_papers_grid_where_its_matrix_is_larger_than_two(tmp_path):
    """A planar 6R chain with no joints eliminated (k = 6): the grid's pointwise-best CI
    (adaptive-grid) is beaten by the whole-path optimum. With psi as the program's measure,
    whose mean ranked paths apart from their GCI, it was not (0.108 against 0.143)."""
    chain = generated_robot(tmp_path, """
name: chain6
joints: [j0, j1, j2, j3, j4, j5]
task: [x, y]
chain:
  convention: standard
  links:
    - {a: 0.416, alpha: 0, d: 0, joint: j0}
    - {a: 0.233, alpha: 0, d: 0, joint: j1}
    - {a: 0.213, alpha: 0, d: 0, joint: j2}
    - {a: 0.851, alpha: 0, d: 0, joint: j3}
    - {a: 0.930, alpha: 0, d: 0, joint: j4}
    - {a: 0.685, alpha: 0, d: 0, joint: j5}
  position: [x, y]
constraints: [j0 + c0*sin(j2), j1 + c1*sin(j3), j2 + c2*j4, j3 + c3*j5**2/2]
coefficients:
  c0: {range: [-2, 2], step: 0.5, fixed: 1}
  c1: {range: [-2, 2], step: 0.5, fixed: 1}
  c2: {range: [-2, 2], step: 0.5, fixed: 1}
  c3: {range: [-2, 2], step: 0.5, fixed: 1}
configurations:
  home: {j0: 0.202, j1: 0.714, j2: 0.22, j3: 0.638, j4: 0.305, j5: 0.718}
""")
    x0 = chain.task_position(np.array([0.202, 0.714, 0.22, 0.638, 0.305, 0.718]))
    raster = {"kind": "raster", "x": [float(x0[0]), float(x0[0]) - 0.33],
              "y": [float(x0[1]), float(x0[1]) - 0.33], "rows": 5, "points_per_row": 8}
    task = aej.Task(chain, path=raster,
                    initial={"j0": 0.202, "j1": 0.714, "j2": 0.22, "j3": 0.638})
    grid = aej.solve(task, "adaptive-grid")
    optimal = aej.solve(task, "optimal")
    assert grid.complete and optimal.complete, (grid.failure, optimal.failure)
    _check_feasible(chain, optimal)
    assert optimal.gci > grid.gci


def test_a_program_that_ends_below_its_warm_start_is_solved_again_from_the_other_initialization(
        tmp_path, monkeypatch):
    """A spatial 5-joint chain on a raster. With the objective unscaled, IPOPT's cold
    initialization ended this program at a path worse than its warm start (GCI 0.1967 against
    0.2003), and the retry from IPOPT's warm-start initialization reached 0.2175. Its first
    solve, from the warm-start initialization (a program started from a solved path), reaches
    0.2175 itself; the retry is checked by making the first verdict a failure: it is then
    solved from IPOPT's cold initialization, the first attempt kept in the summary."""
    chain = generated_robot(tmp_path, """
name: spatial5
joints: [j0, j1, j2, j3, j4]
task: [x, y, z]
chain:
  convention: standard
  links:
    - {a: 0.981, alpha: 0.0000, d: 0.103, joint: j0}
    - {a: 0.821, alpha: 1.5708, d: 0.298, joint: j1}
    - {a: 0.447, alpha: -1.5708, d: 0.055, joint: j2}
    - {a: 0.416, alpha: 0.0000, d: 0.264, joint: j3}
    - {a: 0.890, alpha: 0.0000, d: 0.200, joint: j4}
  position: [x, y, z]
constraints: [j0 + c0*j3, j1 + c1*sin(j4)]
coefficients:
  c0: {range: [-2, 2], step: 0.5, fixed: 1}
  c1: {range: [-2, 2], step: 0.5, fixed: 1}
configurations:
  home: {j0: 0.649, j1: 0.716, j2: 0.348, j3: 0.285, j4: 0.602}
""")
    raster = {"kind": "raster", "x": [0.4515448121052632, 0.096027383109483],
              "y": [2.6914326683089085, 2.3359152393131284], "rows": 5, "points_per_row": 8,
              "z": 1.3174997949205536}
    task = aej.Task(chain, path=raster, initial={"j0": 0.649, "j1": 0.716})
    result = aej.solve(task, "optimal")
    assert result.complete, result.failure
    info = result.summary["optimal"]
    assert "first_initialization" not in info
    assert result.gci > info["warm_start_gci"] + 0.01
    _check_feasible(chain, result)

    from aej.methods.optimal import WARM_INITIALIZATION, Optimal
    original, initializations = Optimal._compare_with_warm_start, []

    def first_is_worse(self):
        original(self)
        initializations.append(self._initialization(True))
        if len(initializations) == 1:
            self.failure_reason = "IPOPT ended at a path worse than its warm start (made so)"
            self.solution = self._warm_points()

    monkeypatch.setattr(Optimal, "_compare_with_warm_start", first_is_worse)
    again = aej.solve(task, "optimal")
    assert initializations == [WARM_INITIALIZATION, {}]
    assert again.complete and "made so" in again.summary["optimal"]["first_initialization"]["reason"]
    assert again.gci > info["warm_start_gci"]
    _check_feasible(chain, again)


# adaptive's steering where the constraint rows depend on the posture, before the front
# between the two measures was measured (docs/results/front.md): these cases were found with it.
EARLIER_STEERING = {"steer_measure": "extended", "steer_speed": 1.0}


def test_a_second_warm_start_from_the_papers_grid_finds_a_better_optimum(tmp_path):
    """IPOPT's optimum is a local one. On a planar 4R chain's two-lap circle the program from
    adaptive's solution (steered as by the defaults before the front was measured, which
    this case was found with) ends at GCI 0.165, its warm start's; from adaptive-grid's it ends at
    0.208 (adaptive-grid itself: 0.216, a path that does not repeat). With
    ``grid_warm_start`` both are solved and the better is kept."""
    chain = generated_robot(tmp_path, """
name: chain4
joints: [j0, j1, j2, j3]
task: [x, y]
chain:
  convention: standard
  links:
    - {a: 0.960, alpha: 0, d: 0, joint: j0}
    - {a: 0.315, alpha: 0, d: 0, joint: j1}
    - {a: 0.959, alpha: 0, d: 0, joint: j2}
    - {a: 0.449, alpha: 0, d: 0, joint: j3}
  position: [x, y]
constraints: [j0 + c0*sin(j2), j1 + c1*j3**2/2]
coefficients:
  c0: {range: [-2, 2], step: 0.5, fixed: 1}
  c1: {range: [-2, 2], step: 0.5, fixed: 1}
configurations:
  home: {j0: 0.53, j1: 0.217, j2: 0.652, j3: 0.523}
""")
    circle = {"kind": "circle", "center": [0.8004863227141059, 2.0658113495722774],
              "radius": 0.2684083366554639, "laps": 2, "points": 121}
    initial = {"j0": 0.53, "j1": 0.217}
    alone = aej.solve(aej.Task(chain, path=circle, initial=initial,
                               solver={"adaptive": EARLIER_STEERING}), "optimal")
    both = aej.solve(aej.Task(chain, path=circle, initial=initial,
                              solver={"adaptive": EARLIER_STEERING,
                                      "optimal": {"grid_warm_start": True}}), "optimal")
    assert alone.complete and both.complete, (alone.failure, both.failure)
    info = both.summary["optimal"]
    assert info["warm_start"] == "adaptive-grid" and info["grid_warm_start"]["complete"]
    assert both.gci > alone.gci + 0.02
    assert info["mean_measure"] > alone.summary["optimal"]["mean_measure"]
    _check_feasible(chain, both)
    assert both.summary["cyclicity"]["last_period"] <= 1e-9      # the periodic program's joints


@pytest.mark.parametrize("path, grid_completes", [(ARC, True), (LOOPS, False)])
def test_the_second_warm_start_keeps_adaptives_optimum_where_it_is_no_better(model, path,
                                                                             grid_completes):
    """On a quarter circle the program from adaptive-grid's solution ends lower than from
    adaptive's; on three laps adaptive-grid stops at point 4. Either way adaptive's optimum is
    the result, the same as without the option (adaptive steered as by the defaults before
    the front was measured, which these cases were found with)."""
    alone = aej.solve(aej.Task(model, path=path, initial=FIG4,
                               solver={"adaptive": EARLIER_STEERING}), "optimal")
    both = aej.solve(aej.Task(model, path=path, initial=FIG4,
                              solver={"adaptive": EARLIER_STEERING,
                                      "optimal": {"grid_warm_start": True}}), "optimal")
    info = both.summary["optimal"]
    assert info["warm_start"] == "adaptive"
    assert info["grid_warm_start"]["complete"] is grid_completes
    if grid_completes:
        assert info["grid_warm_start"]["mean_measure"] < info["mean_measure"]
    np.testing.assert_array_equal(both.joints, alone.joints)


def test_a_task_steering_that_ipopt_does_not_solve_from_is_solved_again_from_the_defaults(
        model, monkeypatch):
    """Where the task steers adaptive otherwise than the package defaults and IPOPT fails
    from that warm start, the program is solved again from adaptive at the defaults'
    steering and the better kept (here the second, the first having failed): the same joints
    as optimal on the task steered by the defaults. A stall at a feasible point better than
    the warm start is a result, not a failure: it is kept."""
    from aej.methods.adaptive import AdaptiveOptions
    from aej.methods.optimal import Optimal
    base = aej.Task(model, path=ARC, initial=FIG4)
    steered = base.with_settings(method_options={
        "adaptive": AdaptiveOptions(steer_measure="eliminated", steer_speed=10.0)})
    original = Optimal._optimize_from
    seen = []

    def failed_first(self, run):
        original(self, run)
        seen.append(self.stats.get("status"))
        if len(seen) == 1:
            self.stats["status"] = "Error_In_Step_Computation"
            self.failure_reason = "IPOPT: Error_In_Step_Computation"

    monkeypatch.setattr(Optimal, "_optimize_from", failed_first)
    result = aej.solve(steered, "optimal")
    info = result.summary["optimal"]
    assert len(seen) == 2
    assert info["task_steering_warm_start"]["status"] == "Error_In_Step_Computation"
    assert info["warm_start"] == "adaptive, the package defaults' steering"
    monkeypatch.setattr(Optimal, "_optimize_from", original)
    expected = aej.solve(base, "optimal")
    np.testing.assert_array_equal(result.joints, expected.joints)
    assert "task_steering_warm_start" not in expected.summary["optimal"]
    # solved from the task's steering (or stalled there), it is kept
    def stalled_first(self, run):
        original(self, run)
        self.stats["status"] = "Stalled_Feasible"

    monkeypatch.setattr(Optimal, "_optimize_from", stalled_first)
    stalled = aej.solve(steered, "optimal")
    assert "task_steering_warm_start" not in stalled.summary["optimal"]
    monkeypatch.setattr(Optimal, "_optimize_from", original)
    kept = aej.solve(steered, "optimal")
    assert "task_steering_warm_start" not in kept.summary["optimal"]
    assert not np.array_equal(kept.joints, expected.joints)


@pytest.mark.parametrize("where", ["callback", "ipopt"])
def test_an_interrupt_while_ipopt_runs_ends_the_run(root, monkeypatch, where):
    # CasADi's IPOPT interface catches a KeyboardInterrupt raised while IPOPT runs and ends
    # IPOPT as with an error, which optimal's retry would solve again: the run must stop.
    import os
    import signal
    import threading

    from aej.methods import optimal_program as optimal

    calls = {"n": 0}
    original = optimal.Stall._eval

    def interrupting(self, arg):
        calls["n"] += 1
        if calls["n"] == 2:
            if where == "callback":             # raised in the Python callback itself
                os.kill(os.getpid(), signal.SIGINT)
            else:                               # while IPOPT's own code runs
                threading.Timer(0.01, os.kill, (os.getpid(), signal.SIGINT)).start()
        return original(self, arg)

    monkeypatch.setattr(optimal.Stall, "_eval", interrupting)
    task = aej.load_task(root / "tasks" / "paper_test2.yaml")
    with pytest.raises(KeyboardInterrupt):
        aej.solve(task, "optimal")
    assert calls["n"] >= 2
