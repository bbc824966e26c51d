"""Following paths: the pose reached, the GCI, and what happens on failure."""

import numpy as np
import pytest

import aej
from aej.conditioning import ci_of
from aej.driver import PathResult, follow
from aej.errors import PointFailure
from aej.grid import grid_values
from aej.methods import SolverSettings, make_method
from aej.paths import circle, raster
from aej.rmc import resolve

SETTINGS = SolverSettings(tolerance=1e-10, max_iterations=100)


def _start(model, target, d1=1.065, d4=0.0):
    x, y = target
    return np.array([d1, np.hypot(y, d1 - x), d4, np.hypot(y, x - d4)])


# The paper's method does not reach every point of every path (see docs/results/paper.md); these
# stretches of the paper's own paths are ones it does follow from Fig. 4's posture.
STRETCHES = {
    "fixed": circle([0.5325, 0.8], 0.5, 0.25, 60, (0, 1)),
    "adaptive-grid": raster(("x", (-0.2675, 1.3325)), ("y", (1.4, 0.2)), 40, 40, {},
                            ["x", "y"])[:120],
}


@pytest.mark.parametrize("method", ["fixed", "adaptive-grid"])
def test_paths_reach_every_target(model, method):
    targets = STRETCHES[method]
    result = follow(model, make_method(method, model, SETTINGS), targets, _start(model, targets[0]))
    assert result.complete, result.failure
    for target, q in zip(targets, result.q):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9
        assert np.linalg.norm(model.task_position(q) - target) <= 1e-9
    assert max(result.residual) <= 1e-9


def test_point_ci_is_the_ci_at_the_reached_posture(model):
    targets = STRETCHES["adaptive-grid"][:40]
    result = follow(model, make_method("adaptive-grid", model, SETTINGS), targets,
                    _start(model, targets[0]))
    assert result.complete
    for q, f, ci in zip(result.q, result.f, result.ci):
        _, J_q, rows = model.linearize(model.task_position(q), q)
        assert ci == pytest.approx(float(ci_of(model, J_q, rows, f)), abs=1e-14)
    assert np.mean(result.ci) == pytest.approx(sum(result.ci) / len(result.ci))


def test_adaptive_grid_coefficients_lie_on_the_grid(model):
    targets = STRETCHES["adaptive-grid"][:20]
    result = follow(model, make_method("adaptive-grid", model, SETTINGS), targets,
                    _start(model, targets[0]))
    grid = grid_values(-4, 4, 0.5)
    for f in result.f:
        assert all(np.min(np.abs(grid - v)) < 1e-15 for v in f)


def test_resolve_keeps_the_constraint_functions_to_first_order(model):
    q0 = _start(model, (0.5, 1.0))
    f = model.fixed_coefficients()
    h = model.functions["constraints"]
    reached = resolve(model, q0, np.array([0.51, 1.0]), f, 1e-12, 50)
    change = np.ravel(np.array(h(reached.q, f)) - np.array(h(q0, f)))
    assert np.max(np.abs(change)) < 1e-3  # O(|dx|^2) drift, dx = 0.01
    assert np.linalg.norm(model.task_position(reached.q) - [0.51, 1.0]) < 1e-10


def test_unreachable_target_is_reported_and_earlier_points_kept(model):
    targets = np.array([[0.5, 1.0], [0.52, 1.0], [0.5, -0.5]])
    result = follow(model, make_method("fixed", model, SETTINGS), targets,
                    _start(model, targets[0]))
    assert result.solved == 2
    assert result.failure["point"] == 2
    assert result.failure["target"] == [0.5, -0.5]
    assert result.failure["reason"]
    assert not result.complete


def test_resolve_raises_when_iterations_run_out(model):
    q0 = _start(model, (0.5, 1.0))
    with pytest.raises(PointFailure, match="no convergence in 1 iterations"):
        resolve(model, q0, np.array([0.9, 0.5]), model.fixed_coefficients(), 1e-12, 1)


def test_raster_order_matches_the_paper():
    t = raster(("x", (-0.2675, 1.3325)), ("y", (1.4, 0.2)), 40, 40, {}, ["x", "y"])
    assert t.shape == (1600, 2)
    np.testing.assert_allclose(t[0], [-0.2675, 1.4])     # upper-left corner
    np.testing.assert_allclose(t[39], [1.3325, 1.4])     # first row left to right
    np.testing.assert_allclose(t[40], [1.3325, 1.4 - 1.2 / 39])  # second row right to left
    np.testing.assert_allclose(t[-1], [-0.2675, 0.2])    # 40 rows: ends bottom-left


def test_circle_is_counter_clockwise_from_angle_zero():
    t = circle([0.5325, 0.8], 0.5, 12, 4000, (0, 1))
    np.testing.assert_allclose(t[0], [1.0325, 0.8])
    np.testing.assert_allclose(t[-1], [1.0325, 0.8], atol=1e-12)
    assert t[1, 1] > 0.8  # moving up first: counter-clockwise
    np.testing.assert_allclose(np.hypot(t[:, 0] - 0.5325, t[:, 1] - 0.8), 0.5)


def test_the_start_is_solved_within_the_joint_limits_where_it_can_be():
    robot = aej.load_robot("planar_3r")
    low, high = np.array([robot.limits[j] for j in robot.joints]).T
    for target in ([0.4692, 1.0098], [1.598, 0.1824], [1.9754, -0.1758]):
        task = aej.Task(robot, targets=[target], initial={"q1": 0.3})
        q = aej.start_posture(task).q
        assert np.linalg.norm(robot.closure(np.array(target), q)) <= 1e-12
        assert np.all((low <= q) & (q <= high)), q        # least-norm Newton left them
    # Where Newton within the limits does not reach the target, the start is still solved
    # (here q3 = 3.02 past its 2.6), and aej-run warns of it.
    target = [-1.0925, -0.3625]
    task = aej.Task(robot, targets=[target], initial={"q1": -2.9651})
    q = aej.start_posture(task).q
    assert np.linalg.norm(robot.closure(np.array(target), q)) <= 1e-12 and q[2] > high[2]


def test_the_start_solve_does_not_jump_to_a_far_root():
    # From home (q3 = q4 = 0.3, near the stretched singularity) the first Newton step is
    # (-4.1, 7.2); taken whole, Newton ends at the root q3 = -7.50, q4 = 14.34. Halved until
    # |F| decreases, it ends at the root near home: q3 = -1.214, q4 = 1.771.
    robot = aej.load_robot("planar_4r")
    task = aej.Task(robot, targets=[[1.5, 0.6]], initial={"q1": 0.3, "q2": 0.3})
    q = aej.start_posture(task).q
    assert np.linalg.norm(robot.closure(np.array([1.5, 0.6]), q)) <= 1e-12
    np.testing.assert_allclose(q[2:], [-1.214, 1.771], atol=1e-3)


def test_the_start_search_prefers_starts_within_the_joint_limits():
    robot = aej.load_robot("planar_3r")
    low, high = np.array([robot.limits[j] for j in robot.joints]).T

    def searched(center):
        task = aej.Task(robot, path={"kind": "circle", "center": center, "radius": 0.2,
                                     "laps": 1, "points": 30}, initial={"q1": "auto"},
                        initial_search={"bounds": {"q1": [2.6, 3.6]}, "grid": 5,
                                        "refinements": 1})
        return aej.start_posture(task)

    start = searched([-1.4, 0.6])
    assert np.all((low <= start.q) & (start.q <= high)), start.q
    assert 0 < start.search["best_score"] <= 1            # the mean CI, not the rank
    start = searched([-1.2, 0.3])          # every candidate has q3 past its limit 2.6
    assert start.q[2] > high[2] and 0 < start.search["best_score"] <= 1


def test_the_start_search_never_chooses_a_start_the_eliminated_block_refuses():
    """On ten rows of the paper's rectangle, with the package defaults, the best-scoring
    candidate of a 3 x 3 grid is d1 = 0, where the block H_a of the eliminated joints (d1, d3)
    is singular: a start ``check_eliminate`` refuses. The search passes it over and chooses
    among the others."""
    from aej.tasks import eliminated_block_singular

    robot = aej.load_robot("planar_4p")
    task = aej.Task(robot, path={"kind": "raster", "x": [-0.2675, 1.3325], "y": [1.4, 0.2],
                                 "rows": 10, "points_per_row": 40},
                    initial={"d1": "auto", "d4": "auto"},
                    initial_search={"bounds": {"d1": [-0.5, 0.5], "d4": [0.5, 1.5]},
                                    "grid": 3, "refinements": 0})
    start = aej.start_posture(task)
    assert start.search["auto_joints"]["d1"] != 0.0
    targets = task.path(robot).targets
    assert not eliminated_block_singular(robot, start.q, robot.task_position(start.q,
                                                                             targets[0]))
    assert aej.solve(task, "adaptive", start=start).complete


def test_a_start_that_stalls_at_a_singularity_says_so():
    # q1 = 0 puts joint 2 at (1, 0); the last two links reach 1.4, so (2.401, 0) is just
    # out of reach and Newton ends stretched out, q2 = q3 = 0, where their Jacobian is singular.
    robot = aej.load_robot("planar_3r")
    task = aej.Task(robot, targets=[[2.401, 0.0]], initial={"q1": 0.0})
    with pytest.raises(aej.SpecError, match=r"where Newton stopped, the Jacobian of the joints "
                                            r"solved for \(q2, q3\) has sigma_min/sigma_max = ") \
            as caught:
        aej.start_posture(task)
    ratio = float(str(caught.value).split("sigma_min/sigma_max = ")[1].split()[0])
    assert ratio < 0.05                                      # nearly stretched out
    task = aej.Task(robot, targets=[[3.0, 0.0]], initial={"q1": 0.0, "q2": 0.0, "q3": 0.0})
    with pytest.raises(aej.SpecError, match="give at most 1"):
        aej.start_posture(task)


def test_a_run_holds_one_coefficient_row_while_every_point_has_the_same():
    run = PathResult("fixed", np.zeros((5, 2)), n=3, p=2)
    same, other = np.array([0.25, -1.5]), np.array([0.25, -1.25])
    for f in (same, same.copy(), same):
        run.append(np.ones(3), f, 0.5, 2, 1e-12)
    assert run.f.shape == (3, 2) and run.f.strides[0] == 0     # one row, not three
    run.append(np.ones(3), other, 0.5, 2, 1e-12)
    run.append(np.ones(3), same, 0.5, 2, 1e-12)
    np.testing.assert_array_equal(run.f, [same, same, same, other, same])
    assert PathResult("pinv", np.zeros((2, 2)), n=3, p=2).f.shape == (0, 2)
