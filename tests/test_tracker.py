"""aej.Tracker: one target at a time gives solve's joints, repeats online, holds the limits."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import aej
from aej import c_library
from aej.errors import SpecError
from conftest import generated_robot, paper_task
from test_limits import ARM, HIGH, LOW, outward_line


def _tracked(tracker, targets):
    return np.array([tracker.step(t) for t in targets])


@pytest.mark.parametrize("task_name, method", [("paper_test2", "fixed"),
                                               ("paper_test1", "pinv"),
                                               ("paper_test1", "dls"),
                                               ("paper_test2", "nullspace"),
                                               ("paper_test1", "adaptive")])
def test_a_tracker_gives_solves_joints(task_name, method):
    """Fed a shipped task's targets one at a time, the joints of solve to 1e-9 (the
    rectangle has no period: adaptive's run is free throughout)."""
    task = paper_task(task_name)
    result = aej.solve(task, method)
    assert result.solved > 100
    joints = _tracked(aej.Tracker(task, method=method), result.targets[:result.solved])
    np.testing.assert_allclose(joints, result.joints, atol=1e-9, rtol=0)


@pytest.mark.parametrize("hint", [None, 1333])
def test_adaptive_repeats_online_with_the_period_unknown(hint):
    """The paper's circle (period 1333 points), four periods of targets: over its first lap
    the Tracker's adaptive is solve's; it finds the period in the targets (or is told it),
    closes onto it, and its fourth period repeats the third exactly."""
    task = paper_task("paper_test2")
    targets = task.path(task.model()).targets
    period = 1333
    solved = aej.solve(task, "adaptive")
    tracker = aej.Tracker(task, method="adaptive", period=hint)
    joints = _tracked(tracker, np.vstack([targets[:period]] * 4))
    lap = 333
    np.testing.assert_allclose(joints[:lap], solved.joints[:lap], atol=1e-9, rtol=0)
    np.testing.assert_allclose(joints[3 * period:], joints[2 * period:3 * period], atol=1e-9,
                               rtol=0)
    assert tracker.repeated >= period - 1
    model = task.model()
    for target, q in zip(targets[:period], joints[3 * period:]):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9


def test_a_lock_is_dropped_where_the_targets_leave_the_period():
    """Two periods of the circle, then a shifted circle: the Tracker goes on (free again)
    and meets every new target."""
    task = paper_task("paper_test2")
    model = task.model()
    targets = task.path(model).targets[:1333]
    tracker = aej.Tracker(task, method="adaptive")
    _tracked(tracker, np.vstack([targets, targets]))
    assert tracker.method.run.lock is not None
    shifted = targets[:200] + np.array([0.0, -0.05])
    joints = _tracked(tracker, shifted)
    assert tracker.method.run.lock is None
    for target, q in zip(shifted, joints):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    return generated_robot(tmp_path_factory.mktemp("tracked_elbow"), ARM, "elbow_3r")


@pytest.mark.parametrize("method", ["pinv", "nullspace", "adaptive"])
def test_a_step_never_leaves_the_limits_and_a_refused_one_changes_nothing(arm, method):
    """Out along a ray past the elbow's limits: every returned posture is inside them; the
    first target out of reach raises PointFailure naming the elbow's limit, and leaves the
    Tracker where it was (the next reachable target is solved from there)."""
    targets = outward_line(arm, 2.38)
    tracker = aej.Tracker(arm, q0=[0.3, 0.9, 0.8], method=method)
    tracker.step(arm.task_position(np.array([0.3, 0.9, 0.8])))
    reached = []
    with pytest.raises(aej.PointFailure) as caught:
        for target in targets:
            reached.append(tracker.step(target))
    assert len(reached) > 10
    assert np.all((np.array(reached) >= LOW) & (np.array(reached) <= HIGH))
    assert "q2" in caught.value.reason and "limit 0.6" in caught.value.reason
    np.testing.assert_array_equal(tracker.q, reached[-1])
    back = tracker.step(targets[len(reached) - 2])
    assert np.linalg.norm(arm.closure(targets[len(reached) - 2], back)) <= 1e-9


def test_a_step_faster_than_the_joints_is_refused(arm):
    """With a tick, a step whose joint moves pass a velocity limit (robot file: q1 2.0, q2
    1.5, q3 3.0 per second) within it is refused with the joint and leaves the state."""
    home = np.array([0.3, 0.9, 0.8])
    tip = arm.task_position(home)
    tracker = aej.Tracker(arm, q0=home, method="pinv", dt=0.001)
    tracker.step(tip)
    near = tracker.step(tip + [0.0005, 0.0])
    assert np.all(np.abs(near - home) / 0.001 <= [2.0, 1.5, 3.0])
    with pytest.raises(aej.PointFailure, match=r"too fast for one tick of 0.001 s: q\d would "
                                               r"move at [\d.]+ per second, above its velocity"):
        tracker.step(tip + [0.05, 0.0])
    np.testing.assert_array_equal(tracker.q, near)


def test_bad_tracker_input_is_refused_in_one_line(arm):
    with pytest.raises(SpecError, match="needs the whole path"):
        aej.Tracker(arm, method="optimal")
    tracker = aej.Tracker(arm, method="pinv")
    with pytest.raises(SpecError, match="a target is 2 finite task coordinates"):
        tracker.step([1.0, 2.0, 3.0])
    with pytest.raises(SpecError, match="q0 needs 3 finite joints"):
        aej.Tracker(arm, q0=[0.0, 1.0])
    with pytest.raises(SpecError, match="dt"):
        aej.Tracker(arm, dt=-1.0)


def test_a_step_too_fast_for_the_joints_gives_up_its_self_motion():
    """The Panda (Franka's velocity limits in its robot file), a 4 cm figure-eight a second at
    1 kHz: adaptive's self-motion would pass the limits; those steps are solved again without
    it, and every step keeps every joint within its limit (checked from the joints here)."""
    robot = aej.load_robot("panda_position")
    home = robot.configurations["home"]
    tip = robot.task_position(home)
    tracker = aej.Tracker(robot, q0=home, method="adaptive", dt=0.001)
    phase = 2 * np.pi * np.arange(300) / 1000
    targets = tip + 0.04 * np.c_[np.sin(phase), 0.5 * np.sin(2 * phase), 0 * phase]
    joints = _tracked(tracker, targets)
    assert tracker.slowed > 0
    speeds = np.abs(np.diff(np.vstack([home, joints]), axis=0)) / 0.001
    assert np.all(speeds <= robot.max_speeds)
    for target, q in zip(targets, joints):
        assert np.linalg.norm(robot.closure(target, q)) <= 1e-9


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler on this machine")
def test_a_compiled_tracker_steps_as_the_python_tracker(monkeypatch):
    """compiled=True steps with the robot's C Tracker (built at -O0 here: the arithmetic of
    its -O2, no fused multiply-add). Over two and a half periods of the paper's circle its
    joints are the Python Tracker's, bit for bit, and solve's over the first lap; it answers
    as many steps from its memory; a target out of reach is refused with the C Tracker's
    reason and changes nothing; a method the C Tracker does not have is refused."""
    monkeypatch.setattr(c_library, "LEVEL", "-O0")
    task = paper_task("paper_test2")
    targets = task.path(task.model()).targets
    steps = np.vstack([targets[:1333]] * 3)[:3333]
    compiled = aej.Tracker(task, method="adaptive", compiled=True)
    python = aej.Tracker(task, method="adaptive")
    joints = _tracked(compiled, steps)
    np.testing.assert_array_equal(joints, _tracked(python, steps))
    solved = aej.solve(task, "adaptive")
    np.testing.assert_allclose(joints[:333], solved.joints[:333], atol=1e-9, rtol=0)
    assert compiled.repeated == python.repeated > 0 and compiled.k == 3333
    np.testing.assert_array_equal(compiled.f, python.f)
    with pytest.raises(aej.PointFailure) as caught:
        compiled.step(targets[0] + 100.0)
    assert caught.value.reason
    assert compiled.k == 3333
    np.testing.assert_array_equal(compiled.q, joints[-1])
    np.testing.assert_array_equal(compiled.step(steps[-1]), python.step(steps[-1]))
    with pytest.raises(SpecError, match="not in the C Tracker"):
        aej.Tracker(task, method="adaptive-grid", compiled=True)


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler on this machine")
@pytest.mark.parametrize("task_name, method, count", [("paper_test1", "pinv", 800),
                                                      ("paper_test1", "dls", 800),
                                                      ("paper_test2", "nullspace", 1300)])
def test_the_compiled_classic_solvers_step_as_the_python_tracker(monkeypatch, task_name,
                                                                  method, count):
    """pinv, dls and nullspace in the C Tracker: their joints are the Python Tracker's bit
    for bit; where nullspace loses the paper's circle (no convergence at point 1238), the C
    step is refused at the same target with the same reason."""
    monkeypatch.setattr(c_library, "LEVEL", "-O0")
    task = paper_task(task_name)
    compiled = aej.Tracker(task, method=method, compiled=True)
    python = aej.Tracker(task, method=method)
    for k, target in enumerate(task.path(task.model()).targets[:count]):
        try:
            expected = python.step(target)
        except aej.PointFailure as failure:
            with pytest.raises(aej.PointFailure) as caught:
                compiled.step(target)
            assert failure.reason.startswith(caught.value.reason)
            assert (task_name, k) == ("paper_test2", 1238)
            break
        np.testing.assert_array_equal(compiled.step(target), expected)
    else:
        assert task_name == "paper_test1"
