"""Robots of several kinds from YAML: DH chains, shipped tasks, baselines, Dask."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import aej
from aej import parallel
from aej.driver import follow
from aej.grid import coefficient_grid
from aej.methods import make_method
from aej.methods.fixed import Fixed, score_fixed
from aej.model import load_model

ROOT = Path(__file__).resolve().parents[1]

PANDA_DH = [  # a, d, alpha (modified DH, Franka's published table), then the flange
    (0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2)]


def _modified_dh(a, d, alpha, theta):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a],
                     [st * ca, ct * ca, -sa, -d * sa],
                     [st * sa, ct * sa, ca, d * ca],
                     [0, 0, 0, 1]])


def panda_fk(q):
    T = np.eye(4)
    for (a, d, alpha), theta in zip(PANDA_DH, q):
        T = T @ _modified_dh(a, d, alpha, theta)
    return T @ _modified_dh(0.0, 0.107, 0.0, 0.0)


def test_panda_dh_expansion_matches_an_independent_forward_kinematics():
    position, pose = load_model("panda_position"), load_model("panda_pose")
    rng = np.random.default_rng(11)
    R_ref = panda_fk(pose.configurations["home"])[:3, :3]
    for _ in range(25):
        low = np.array([position.limits[j][0] for j in position.joints])
        high = np.array([position.limits[j][1] for j in position.joints])
        q = rng.uniform(low, high)
        T = panda_fk(q)
        np.testing.assert_allclose(position.task_position(q), T[:3, 3], atol=1e-12)
        R_e = R_ref.T @ T[:3, :3]
        skew = (R_e - R_e.T) / 2
        expected = np.concatenate([T[:3, 3], [skew[2, 1], skew[0, 2], skew[1, 0]]])
        np.testing.assert_allclose(pose.task_position(q), expected, atol=1e-12)


def test_panda_ready_flange_position():
    # Franka's "ready" posture, whose flange position is published.
    ready = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    for name in ("panda_position", "panda_urdf"):
        np.testing.assert_allclose(load_model(name).task_position(ready),
                                   [0.30689, 0.0, 0.59026], atol=1e-4)


def test_planar_chains_match_the_standard_dh_formula():
    for name, lengths in (("planar_3r", [1.0, 0.8, 0.6]), ("planar_8r", [0.25] * 8)):
        model = load_model(name)
        rng = np.random.default_rng(5)
        for _ in range(10):
            q = rng.uniform(-np.pi, np.pi, model.n)
            angles = np.cumsum(q)
            expected = [np.sum(np.array(lengths) * np.cos(angles)),
                        np.sum(np.array(lengths) * np.sin(angles))]
            np.testing.assert_allclose(model.task_position(q), expected, atol=1e-12)


def test_a_chain_may_take_one_orientation_component(tmp_path):
    """A SCARA-like arm: tool position and its rotation about z only ([null, null, yaw]),
    the other two components left out of the task; yaw = sin of the turn from home."""
    from codegen import cli as gen_cli

    robot = tmp_path / "scara.yaml"
    robot.write_text("""
name: scara
joints: [t1, t2, t3, z4, t5]
task: [px, py, pz, yaw]
chain:
  convention: standard
  links:
    - {a: 0.35, alpha: 0, d: 0.4, joint: t1}
    - {a: 0.3, alpha: 0, d: 0, joint: t2}
    - {a: 0.2, alpha: pi, d: 0, joint: t3}
    - {a: 0, alpha: 0, d: 0.05, joint: z4, type: prismatic}
    - {a: 0, alpha: 0, d: 0.1, joint: t5}
  position: [px, py, pz]
  orientation: [null, null, yaw]
  reference: home
constraints: [t1 + c*t3]
coefficients: {c: {range: [-2, 2], step: 0.5, fixed: 0.5}}
configurations:
  home: {t1: 0.3, t2: 0.8, t3: 0.6, z4: 0.1, t5: 0.2}
""")
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen")]) == 0
    model = load_model(str(robot), tmp_path / "gen")
    home = np.array([0.3, 0.8, 0.6, 0.1, 0.2])
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1, 1, (5, 5)):
        a1, a2, a3 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
        reach = [0.35 * np.cos(a1) + 0.3 * np.cos(a2) + 0.2 * np.cos(a3),
                 0.35 * np.sin(a1) + 0.3 * np.sin(a2) + 0.2 * np.sin(a3),
                 0.4 - 0.05 - q[3] - 0.1]
        # R_ref^T R is the rotation in the tool's frame, whose z points down (alpha = pi):
        # about it the tool turns by t5 less the turn of t1..t3 about the base's z
        angle = (q[4] - a3) - (home[4] - home[0] - home[1] - home[2])
        np.testing.assert_allclose(model.task_position(q), reach + [np.sin(angle)], atol=1e-12)
    robot.write_text(robot.read_text().replace("[null, null, yaw]", "[null, null, null]"))
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen2")]) == 2


def test_singular_configurations_are_singular():
    for name in ("planar_3r", "panda_position", "planar_8r"):
        model = load_model(name)
        q = model.configurations["singular"]
        x = model.task_position(q)
        _, J_q, _ = model.linearize(x, q)
        sigma = np.linalg.svd(J_q, compute_uv=False)
        assert sigma[-1] / sigma[0] < 1e-9, name


TASKS = ["paper_test2", "planar_3r_circle", "planar_8r_circle", "panda_position_circle",
         "panda_pose_circle"]
METHODS = ["pinv", "dls", "nullspace", "fixed", "adaptive"]
# Every method follows the first 300 points of every shipped task, but for one: the 8R
# chain's fixed coefficients (all 1) lose its circle at point 3.
INCOMPLETE = {("planar_8r_circle", "fixed")}


@pytest.fixture(scope="module")
def task_runs():
    runs = {}
    for name in TASKS:
        task = aej.load_task(ROOT / "tasks" / f"{name}.yaml")
        model = task.model()
        targets = task.path(model).targets[:300]
        runs[name] = (task, model, targets, aej.start_posture(task).q)
    return runs


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", TASKS)
def test_every_method_that_claims_success_reached_every_target(task_runs, name, method):
    task, model, targets, q0 = task_runs[name]
    result = follow(model, make_method(method, model, task.settings), targets, q0)
    assert result.solved == len(result.q) == len(result.ci)
    for target, q in zip(targets, result.q):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9
        assert np.linalg.norm(model.task_position(q, target) - target) <= 1e-9
    assert all(0.0 <= ci <= 1.0 + 1e-12 for ci in result.ci)
    if (name, method) in INCOMPLETE:
        assert not result.complete and result.failure["reason"]
    else:
        assert result.complete, result.failure


def test_every_shipped_closed_path_repeats_its_targets_within_its_length():
    # A circle of `points` over `laps` repeats only when a whole number of laps spans a whole
    # number of steps: 800 points over two laps repeat only at the very last point.
    for path in sorted((ROOT / "tasks").glob("*.yaml")):
        task = aej.load_task(path)
        track = task.path(task.model())
        if track.period is not None:
            assert 2 * track.period <= len(track.targets) - 1, path.name


def test_adaptive_settles_on_the_panda_circle():
    task = aej.load_task(ROOT / "tasks" / "panda_position_circle.yaml")
    result = aej.solve(task, "adaptive")
    cyclicity = result.summary["cyclicity"]
    assert cyclicity["period_points"] == 400          # one lap
    assert cyclicity["transient_points"] <= 2 * 400 and cyclicity["last_period"] <= 1e-9


def test_adaptive_beats_the_classic_solvers_on_the_hyper_redundant_chain(task_runs):
    task, model, targets, q0 = task_runs["planar_8r_circle"]
    gci = {m: np.mean(follow(model, make_method(m, model, task.settings), targets, q0).ci)
           for m in ("pinv", "adaptive")}
    assert gci["adaptive"] > gci["pinv"]


def test_fixed_search_through_a_two_worker_dask_cluster(task_runs):
    task, model, targets, q0 = task_runs["paper_test2"]
    targets = targets[:120]
    settings = dataclasses.replace(task.settings, grid_step=2.0)
    parallel.configure(workers=2)
    try:
        method = make_method("fixed-search", model, settings)
        result = follow(model, method, targets, q0)
        assert len(parallel.client().scheduler_info()["workers"]) == 2
    finally:
        parallel.close()
        parallel.configure()
    candidates = coefficient_grid(model.coefficients, 2.0)
    # Each candidate afresh, as the paper's footnote defines it (a worker reuses one method).
    serial = []
    for f in candidates:
        fresh = follow(model, Fixed(model, settings, coefficients=f), targets, q0)
        serial.append((float(np.sum(fresh.ci)) / len(targets), fresh.solved))
    assert serial == [score_fixed(model.name, str(model.path.parent), targets, q0, f, settings)
                      for f in candidates]
    scores = np.array([score for score, _ in serial])
    best = int(np.argmax(scores >= scores.max() - 1e-12))
    np.testing.assert_array_equal(method.f, candidates[best])
    assert method.report()["fixed_search"]["candidates"] == 25
    assert result.solved == serial[best][1]
    assert np.sum(result.ci) / len(targets) == pytest.approx(scores.max(), abs=1e-9)
