"""A robot file from a URDF that works out of the box (codegen/design.py), checked on a small
7-joint arm written here (the real arms of example-robot-data run in the slow test below).

The principle, checked against what it promises: home within the limits and the robot well
conditioned there; the constraint rows at their fixed coefficients span the null space of the
task Jacobian at home (J H^T = 0), so that the extended Jacobian is well conditioned there;
and adaptive, with the package defaults, follows a circle about the tip at home with every
point solved, no joint outside its limits, its own matrix far from singular, and a mean task
CI no lower than that of the classic solvers."""

import numpy as np
import pytest

import aej
from aej.grid import best_ci_at
from codegen import cli as gen_cli

HEADER = '<?xml version="1.0"?>\n'
# (axis, origin of the joint in its parent, limits): a 7-joint arm of the KUKA iiwa's layout
ARM = [("0 0 1", "0 0 0.15", 2.96), ("0 1 0", "0 0 0.19", 2.09), ("0 0 1", "0 0 0.21", 2.96),
       ("0 -1 0", "0 0 0.19", 2.09), ("0 0 1", "0 0 0.21", 2.96), ("0 1 0", "0 0 0.19", 2.09),
       ("0 0 1", "0 0 0.08", 3.05)]


def arm_urdf(path):
    joints = "".join(
        f'<joint name="j{k + 1}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/>'
        f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="{-limit}" upper="{limit}"/></joint>\n'
        for k, (axis, xyz, limit) in enumerate(ARM))
    tool = ('<joint name="tool" type="fixed"><parent link="l7"/><child link="tool0"/>'
            '<origin xyz="0 0 0.05" rpy="0 0 0"/></joint>\n')
    links = "".join(f'<link name="l{k}"/>' for k in range(8)) + '<link name="tool0"/>'
    path.write_text(HEADER + f'<robot name="arm7">{links}\n{joints}{tool}</robot>\n')
    return path


@pytest.fixture(scope="module", params=["position", "pose"])
def designed(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"arm_{request.param}")
    urdf = arm_urdf(folder / "arm7.urdf")
    robot = folder / "arm7.yaml"
    assert gen_cli.main(["--from-urdf", str(urdf), "--base", "l0", "--tip", "tool0",
                         "--task", request.param, "--out", str(robot)]) == 0
    assert gen_cli.main([str(robot), "--out", str(folder / "gen")]) == 0
    return request.param, aej.load_robot(str(robot), folder / "gen")


def test_home_is_within_the_limits_and_well_conditioned(designed):
    kind, model = designed
    home = model.configurations["home"]
    assert not model.outside_limits(home)
    x = model.task_position(home)
    assert model.task_ci(x, home) >= 0.05
    # The extended Jacobian at home, at some coefficients of the box.
    assert best_ci_at(model, home, x) >= 0.05


def test_the_fixed_rows_span_the_null_space_at_home(designed):
    kind, model = designed
    home = model.configurations["home"]
    x = model.task_position(home)
    _, J_q, rows = model.linearize(x, home)
    H = model.constraint_jacobian(rows, model.fixed_coefficients())
    assert np.abs(J_q @ H.T).max() <= 1e-3 * np.abs(J_q).max() * np.abs(H).max()
    assert np.linalg.matrix_rank(np.vstack([J_q, H]), tol=1e-6) == model.n


def check_out_of_the_box(model, kind, per_lap):
    """Three laps of a 5 cm circle about the tip at home, with pinv, nullspace and adaptive at
    the package defaults: adaptive solves every point, within the limits, its own matrix far
    from singular, its last lap repeating the one before, and a task GCI no lower than that of
    each classic solver whose own run stays within the joint limits (every run is held inside
    them; one the driver had to bring back is a clamped variant of the method)."""
    home = model.configurations["home"]
    centre = list(map(float, model.task_position(home)))
    path = {"kind": "circle", "center": centre, "radius": 0.05, "laps": 3,
            "points": 3 * per_lap + 1}
    runs = {m: aej.solve(aej.Task(model, path=path, solver={"method": m}))
            for m in ("pinv", "nullspace", "adaptive")}
    adaptive = runs["adaptive"]
    assert adaptive.complete, adaptive.failure
    assert adaptive.residuals.max() <= 1e-9
    assert adaptive.summary["limit_violations"]["points"] == 0
    assert adaptive.ci.min() >= 0.01
    assert adaptive.summary["steering"] == {"measure": "eliminated", "task": True, "speed": 10.0,
                                          "task_weight": 1.0}
    q = adaptive.joints
    assert np.abs(q[-per_lap:] - q[-2 * per_lap:-per_lap]).max() <= 1e-9
    for method in ("pinv", "nullspace"):
        # Against the classic solvers' own runs inside the limits: a run the driver had to
        # bring back inside them (limits.points_held) is a clamped variant of the method.
        summary = runs[method].summary
        assert summary["limit_violations"]["points"] == 0
        if summary["limits"]["points_held"] == 0:
            assert adaptive.summary["task_gci"] >= summary["task_gci"], method


def test_adaptive_with_the_defaults_is_ahead_of_the_classic_solvers(designed):
    kind, model = designed
    check_out_of_the_box(model, kind, 120)


ERD_ARMS = [
    ("panda_description/urdf/panda.urdf", "panda_link0", "panda_link8"),
    ("xarm_description/urdf/xarm7.urdf", "link_base", "link7"),
    ("baxter_description/urdf/baxter.urdf", "left_arm_mount", "left_wrist"),
    ("talos_data/robots/talos_reduced.urdf", "torso_2_link", "arm_left_7_link"),
    ("tiago_description/robots/tiago.urdf", "torso_fixed_link", "arm_7_link"),
    ("pr2_description/urdf/pr2.urdf", "torso_lift_link", "l_wrist_roll_link"),
]
ERD_CASES = [pytest.param(*arm, kind) for kind in ("position", "pose") for arm in ERD_ARMS]


@pytest.mark.slow
@pytest.mark.parametrize("urdf, base, tip, kind", ERD_CASES)
def test_real_arms_out_of_the_box(tmp_path, urdf, base, tip, kind):
    import sys
    from pathlib import Path
    folder = next((Path(p) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
                   for p in sys.path
                   if (Path(p) / "cmeel.prefix" / "share" / "example-robot-data").is_dir()),
                  None)
    if folder is None:
        pytest.skip("example-robot-data (an optional development dependency, the 'arms' "
                    "extra) is not installed")
    robot = tmp_path / "arm.yaml"
    assert gen_cli.main(["--from-urdf", str(folder / urdf), "--base", base, "--tip", tip,
                         "--task", kind, "--out", str(robot)]) == 0
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen")]) == 0
    model = aej.load_robot(str(robot), tmp_path / "gen")
    home = model.configurations["home"]
    assert best_ci_at(model, home, model.task_position(home)) >= 0.05
    check_out_of_the_box(model, kind, 400)


def test_optimal_is_the_ceiling_of_the_common_measure(designed):
    """Where adaptive climbs the robot's own task Jacobian, the whole-task optimum maximizes the
    common measure, S kept off its singularities: its task GCI is at least adaptive's."""
    kind, model = designed
    home = model.configurations["home"]
    path = {"kind": "circle", "center": list(map(float, model.task_position(home))),
            "radius": 0.05, "laps": 1, "points": 61}
    runs = {m: aej.solve(aej.Task(model, path=path, solver={"method": m}))
            for m in ("pinv", "adaptive", "optimal")}
    optimal = runs["optimal"]
    assert optimal.complete, optimal.failure
    assert optimal.ci.min() >= 0.01
    assert optimal.summary["task_gci"] >= runs["adaptive"].summary["task_gci"]
    assert optimal.summary["task_gci"] >= runs["pinv"].summary["task_gci"]


def test_the_steered_task_measure_is_within_its_bound_of_the_ci():
    """The self-motion climbs log kappa_32 of the task Jacobian: within [CI, m^(1/32) CI] of
    the CI the methods are compared on (numpy's SVD here), 1 at equal singular values, and
    finite for matrices of any scale."""
    import casadi as ca

    from aej.kernels.symbolic import TASK_INDEX_ORDER, log_order_index_sx

    rng = np.random.default_rng(5)
    for m, n in ((3, 7), (6, 7), (6, 8), (2, 3)):
        J = ca.SX.sym("J", m, n)
        index = ca.Function("index", [J], [log_order_index_sx(J)])
        for scale in (1e-3, 1.0, 1e4):
            for _ in range(5):
                A = scale * rng.normal(size=(m, n)) @ np.diag(rng.uniform(0.1, 2.0, n))
                s = np.linalg.svd(A, compute_uv=False)
                ci, kappa = s[-1] / s[0], float(np.exp(float(index(A))))
                assert ci * (1 - 1e-9) <= kappa <= m ** (1 / TASK_INDEX_ORDER) * ci * (1 + 1e-9)
        equal = np.hstack([2.5 * np.eye(m), np.zeros((m, n - m))])
        assert abs(float(index(equal))) <= 1e-12


def test_the_task_terms_closed_form_gradient_is_the_derivative_of_its_value(root):
    """The steering gradient takes the task term's derivative in closed form (-M J_t) and
    differentiates only J_t's expression: it equals CasADi's derivative of the measure's
    value, through every squaring, for a matrix (any shape, any scale) and for the steering
    measure of the shipped Panda pose task (its eliminated block, the near-limit barrier and
    the task term together) at postures about home."""
    import casadi as ca

    from aej.kernels import steering
    from aej.kernels.symbolic import log_order_index_sx, log_order_index_with_slope

    rng = np.random.default_rng(11)
    for m, n in ((3, 7), (6, 7), (2, 3)):
        J = ca.SX.sym("J", m, n)
        value, slope = log_order_index_with_slope(J)
        both = ca.Function("both", [J], [slope, ca.jacobian(log_order_index_sx(J), J)])
        for scale in (1e-3, 1.0, 1e4):
            A = scale * rng.normal(size=(m, n))
            closed, derived = (np.array(v).reshape(-1, order="F") for v in both(A))
            assert np.max(np.abs(closed - derived)) <= 1e-9 * np.max(np.abs(derived))
    model = aej.load_task(root / "tasks" / "panda_pose_circle.yaml").model()
    gradient = steering.steering_measure(model, "eliminated", 0.1, True)
    value = steering.steering_value(model, "eliminated", 0.1, True)
    q, f, x_guess = ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x", model.m)
    derived = ca.Function("derived", [q, f, x_guess], [ca.gradient(value(q, f, x_guess), q)])
    home = np.array(model.configurations["home"])
    for _ in range(5):
        at = (home + rng.uniform(-0.3, 0.3, model.n), model.fixed_coefficients(),
              np.zeros(model.m))
        closed, expected = np.array(gradient(*at)), np.array(derived(*at))
        assert np.max(np.abs(closed - expected)) <= 1e-10 * np.max(np.abs(expected))


def test_the_task_terms_weight_scales_its_share_of_the_measure(root):
    """steer_task_weight w: the measure is the other terms plus w times the task term, and
    its gradient likewise (w = 0: the measure without the task term)."""
    from aej.kernels import steering

    model = aej.load_task(root / "tasks" / "panda_pose_circle.yaml").model()
    home = np.array(model.configurations["home"])
    at = (home + 0.2, model.fixed_coefficients(), np.zeros(model.m))
    without = [float(steering.steering_value(model, "eliminated", 0.1, False)(*at))]
    without.append(np.array(steering.steering_measure(model, "eliminated", 0.1, False)(*at)))
    whole = [float(steering.steering_value(model, "eliminated", 0.1, True)(*at))]
    whole.append(np.array(steering.steering_measure(model, "eliminated", 0.1, True)(*at)))
    for w in (0.0, 0.3, 2.0):
        value = float(steering.steering_value(model, "eliminated", 0.1, True, w)(*at))
        gradient = np.array(steering.steering_measure(model, "eliminated", 0.1, True, w)(*at))
        assert abs(value - (without[0] + w * (whole[0] - without[0]))) <= 1e-12
        np.testing.assert_allclose(gradient, without[1] + w * (whole[1] - without[1]),
                                   atol=1e-10, rtol=0)
