"""Joint limits held as bounds, and the joint speeds a path needs against the speed limits."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

import aej
from aej.errors import SpecError
from conftest import ROOT, generated_robot

# A planar 3R arm whose elbow may bend only between 0.6 and 1.6 rad: with the wrist free in
# [-2.6, 2.6] the tip reaches at most 2.3206 from the base (a brute-force grid below), where
# the arm without limits reaches 2.4.
ELBOW = (0.6, 1.6)
ARM = f"""
name: elbow_3r
joints: [q1, q2, q3]
task: [px, py]
chain:
  convention: standard
  links:
    - {{a: 1.0, joint: q1}}
    - {{a: 0.8, joint: q2}}
    - {{a: 0.6, joint: q3}}
  position: [px, py]
constraints:
  - ((q3 - 0.5)/2)**2 + f1*((q1 - 0.0)/3)**2
coefficients:
  f1: {{range: [-4, 4], step: 0.5, fixed: 1}}
limits:
  q1: [-3.1416, 3.1416]
  q2: [{ELBOW[0]}, {ELBOW[1]}]
  q3: [-2.6, 2.6]
velocity_limits: {{q1: 2.0, q2: 1.5, q3: 3.0}}
configurations:
  home: {{q1: 0.3, q2: 0.9, q3: 0.8}}
"""
LOW = np.array([-3.1416, ELBOW[0], -2.6])
HIGH = np.array([3.1416, ELBOW[1], 2.6])


def reach_inside_limits():
    """The farthest the tip gets with the elbow and wrist inside their limits (a grid)."""
    q2, q3 = np.meshgrid(np.linspace(*ELBOW, 1001), np.linspace(-2.6, 2.6, 2001))
    return float(np.abs(1 + 0.8 * np.exp(1j * q2) + 0.6 * np.exp(1j * (q2 + q3))).max())


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    return generated_robot(tmp_path_factory.mktemp("elbow"), ARM, "elbow_3r")


def outward_line(model, radius, points=60):
    """Targets along the ray through the tip at home, out to ``radius`` from the base."""
    tip = model.task_position(model.configurations["home"])
    direction = tip / np.linalg.norm(tip)
    return np.outer(np.linspace(np.linalg.norm(tip), radius, points), direction)


@pytest.mark.parametrize("method", ["fixed", "pinv", "dls", "nullspace", "adaptive",
                                    "adaptive-grid"])
def test_no_method_leaves_the_limits_and_the_stop_names_the_elbow(arm, method):
    """Out along a ray beyond what the elbow's limits allow: every returned posture is inside
    the limits (counted here from the robot file's numbers), the run stops before a target
    out of reach inside them, and the reason names the point's joint, its limit and the reach;
    with the limits only reported, the same run leaves them."""
    reach = reach_inside_limits()
    targets = outward_line(arm, 2.38)
    task = aej.Task(arm, targets=targets, initial={"q1": 0.3}, solver={"method": method})
    result = aej.solve(task)
    q = result.joints
    assert result.solved > 0
    assert np.all((q >= LOW) & (q <= HIGH))
    assert result.summary["limit_violations"]["points"] == 0
    assert result.failure is not None
    stop = result.failure["point"]
    reason = result.failure["reason"]
    if method == "fixed":
        # Its constraint held at fixed coefficients leaves no redundancy to reach further:
        # it stops earlier, inside the limits, with its own reason.
        assert reason
    else:
        # Every target within the reach inside the limits, with a margin of 2 mm, was solved,
        # and the stop names the elbow, its limit and the reach.
        radii = np.linalg.norm(targets, axis=1)
        assert radii[stop] > reach - 0.002
        assert "q2" in reason and "lower limit 0.6" in reason
        assert "out of reach inside the limits" in reason
    reported = aej.solve(task.with_settings(limits="report"))
    assert reported.summary["limit_violations"]["points"] > 0 or not reported.complete


def test_points_moved_inside_the_limits_meet_the_closure(arm):
    """A circle that opens the elbow below 0.6 on half its points: held as bounds, every posture
    is inside the limits, meets F(target, q) = 0 to 1e-10, and the summary counts the points
    moved; only reported, some postures are outside."""
    tip = arm.task_position(arm.configurations["home"])
    task = aej.Task(arm, path={"kind": "circle", "center": list(map(float, tip - [0, 0.25])),
                               "radius": 0.25, "laps": 1, "points": 80},
                    initial={"q1": 0.3}, solver={"method": "pinv"})
    reported = aej.solve(task.with_settings(limits="report"))
    assert reported.summary["limit_violations"]["points"] > 0
    bounded = aej.solve(task)
    assert bounded.solved > 0
    assert np.all((bounded.joints >= LOW) & (bounded.joints <= HIGH))
    assert bounded.summary["limits"]["points_held"] > 0
    for target, q in zip(bounded.targets, bounded.joints):
        assert np.linalg.norm(arm.closure(target, q)) <= 1e-10


def test_the_paper_robots_stroke_holds():
    """The paper's circle with package defaults: d3 stays in its [0, 2] for every method."""
    task = aej.Task("planar_4p", path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                       "laps": 1, "points": 334},
                    initial={"d1": 1.065, "d4": 0.0})
    d3 = task.model().joints.index("d3")
    for method in ("pinv", "adaptive"):
        result = aej.solve(task, method)
        assert result.solved > 0
        assert np.all((result.joints[:, d3] >= 0) & (result.joints[:, d3] <= 2))


def test_a_urdfs_velocity_limits_reach_the_robot_file(tmp_path):
    """aej-gen --from-urdf writes each moving joint's <limit velocity> into velocity_limits,
    and the generated model carries them (read here from the URDF with ElementTree)."""
    from codegen import cli as gen_cli

    urdf = ROOT / "robots" / "panda.urdf"
    expected = {}
    for joint in ElementTree.parse(urdf).getroot().iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "continuous", "prismatic") and limit is not None:
            expected[joint.get("name")] = float(limit.get("velocity"))
    robot = tmp_path / "panda.yaml"
    assert gen_cli.main(["--from-urdf", str(urdf), "--base", "panda_link0", "--tip",
                         "panda_link8", "--out", str(robot)]) == 0
    assert "velocity_limits:" in robot.read_text()
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen")]) == 0
    model = aej.load_robot(str(robot), tmp_path / "gen")
    assert model.velocity_limits == {j: expected[j] for j in model.joints}


def test_the_joint_speeds_are_the_moves_over_the_paces_times(arm):
    """duration: equal steps of T / (N - 1); tip_speed: each step's length over the speed.
    The worst ratio to the limits, whether they hold, and the shortest duration are checked
    against the joints' moves computed here."""
    tip = arm.task_position(arm.configurations["home"])
    path = {"kind": "circle", "center": list(map(float, tip - [0.05, 0])), "radius": 0.05,
            "laps": 1, "points": 41}
    limits = np.array([2.0, 1.5, 3.0])
    for pace in ({"duration": 0.5}, {"tip_speed": 0.2}, None):
        task = aej.Task(arm, path=path, initial={"q1": 0.3}, solver={"method": "pinv"},
                        pace=pace)
        result = aej.solve(task)
        assert result.complete
        moves = np.abs(np.diff(result.joints, axis=0))
        if pace is None:
            dt = np.ones(len(moves))
        elif "duration" in pace:
            dt = np.full(len(moves), 0.5 / 40)
        else:
            dt = np.linalg.norm(np.diff(result.targets, axis=0), axis=1) / 0.2
        ratio = moves / dt[:, None] / limits
        record = result.summary["joint_speeds"]
        assert record["worst"]["ratio"] == pytest.approx(ratio.max(), rel=1e-12)
        assert record["worst"]["joint"] == arm.joints[np.unravel_index(ratio.argmax(),
                                                                        ratio.shape)[1]]
        assert record["shortest_duration_s"] == pytest.approx(dt.sum() * ratio.max(), rel=1e-12)
        if pace is not None:
            assert record["within_limits"] == bool(ratio.max() <= 1)
            assert record["duration_s"] == pytest.approx(dt.sum(), rel=1e-12)


def test_bad_paces_and_speed_limits_are_refused_in_one_line(arm, tmp_path):
    with pytest.raises(SpecError, match="give one of duration"):
        aej.Task(arm, path={"kind": "circle", "center": [1, 1], "radius": 0.1, "laps": 1,
                            "points": 10}, pace={"duration": 1.0, "tip_speed": 1.0})
    with pytest.raises(SpecError, match="must be greater than 0"):
        aej.Task(arm, path={"kind": "circle", "center": [1, 1], "radius": 0.1, "laps": 1,
                            "points": 10}, pace={"duration": -1.0})
    from codegen import cli as gen_cli

    bad = tmp_path / "bad.yaml"
    bad.write_text(ARM.replace("q2: 1.5", "q2: -1.5"))
    assert gen_cli.main([str(bad), "--out", str(tmp_path / "gen")]) != 0
