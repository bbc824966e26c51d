"""Which targets can be reached inside the limits (aej-run --reach), and a timed trajectory
within the joint velocity and acceleration limits (aej-run --timed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import aej
from aej import cli as run_cli
from aej import reach
from aej.errors import SpecError
from conftest import generated_robot
from test_limits import ARM, HIGH, LOW, outward_line, reach_inside_limits

ACCELERATIONS = np.array([4.0, 3.0, 6.0])
SPEEDS = np.array([2.0, 1.5, 3.0])
TIMED_ARM = ARM.replace("configurations:", "acceleration_limits: {q1: 4.0, q2: 3.0, q3: 6.0}\n"
                                           "configurations:")


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    folder = tmp_path_factory.mktemp("timed_arm")
    model = generated_robot(folder, TIMED_ARM, "elbow_3r")
    return model, folder


def test_reach_splits_a_ray_at_the_reach_inside_the_limits(arm):
    """Out along a ray past what the elbow's limits allow (the reach computed by a grid): every
    target within it, less 2 mm, is reached, by a posture inside the limits that meets the
    closure; none beyond it is."""
    model, _ = arm
    targets = outward_line(model, 2.38)
    found = reach.check_targets(model, targets)
    radii = np.linalg.norm(targets, axis=1)
    limit = reach_inside_limits()
    assert np.all(found.reached[radii < limit - 0.002])
    assert not np.any(found.reached[radii > limit + 1e-9])
    for target, q, hit in zip(targets, found.q, found.reached):
        assert np.all((q >= LOW) & (q <= HIGH))
        if hit:
            assert np.linalg.norm(model.closure(target, q)) <= 1e-10
    assert found.out_of_reach == [k for k in range(len(targets)) if not found.reached[k]]
    assert reach.ranges([1, 2, 3, 7, 9, 10]) == [[1, 3], [7, 7], [9, 10]]


def _timed_step_bounds(t, q):
    """The joint speeds and accelerations a timing implies between its postures: over each
    step the mean speed dq / dt, which no instantaneous speed below it can exceed; between two
    steps the change of mean speed over the sum of their durations, which no acceleration
    below it can exceed."""
    dt = np.diff(t)
    speed = np.diff(q, axis=0) / dt[:, None]
    acceleration = np.abs(np.diff(speed, axis=0)) / (dt[1:] + dt[:-1])[:, None]
    return np.abs(speed), acceleration


def test_timed_path_keeps_speeds_and_accelerations_and_is_short(arm):
    """On a solved circle: times increase, the speeds and accelerations between postures stay
    within the limits (an independent bound, from the postures and times alone), the timing
    is at least the one at top speed with no acceleration bound, and some limit is met
    (a time-optimal timing rests on one)."""
    from aej import timing

    model, _ = arm
    tip = model.task_position(model.configurations["home"])
    task = aej.Task(model, path={"kind": "circle", "center": list(map(float, tip - [0.05, 0])),
                                 "radius": 0.05, "laps": 1, "points": 41},
                    initial={"q1": 0.3}, solver={"method": "pinv"})
    result = aej.solve(task)
    assert result.complete
    timed = timing.timed_path(model, result.joints)
    assert timed.t[0] == 0 and np.all(np.diff(timed.t) > 0)
    speed, acceleration = _timed_step_bounds(timed.t, result.joints)
    assert np.all(speed <= SPEEDS * (1 + 1e-9))
    assert np.all(acceleration <= ACCELERATIONS * (1 + 1e-9))
    at_top_speed = np.sum(np.max(np.abs(np.diff(result.joints, axis=0)) / SPEEDS, axis=1))
    assert timed.duration >= at_top_speed
    assert max(timed.speed_ratio, timed.acceleration_ratio) == pytest.approx(1.0, abs=1e-6)


def test_aej_run_reach_and_timed_write_their_files(arm, tmp_path, capsys):
    """--reach prints the points out of reach and writes reach.json; --timed writes timed.csv
    (point, t_s, the joints) with the solved joints and the summary's 'timed'."""
    model, folder = arm
    targets = outward_line(model, 2.38)
    task = tmp_path / "ray.yaml"
    rows = "\n".join(f"    - [{x:.12g}, {y:.12g}]" for x, y in targets)
    task.write_text(f"robot: {folder / 'elbow_3r.yaml'}\npath:\n  kind: points\n"
                    f"  points:\n{rows}\ninitial: {{q1: 0.3}}\nsolver: {{method: pinv}}\n")
    out = tmp_path / "out"
    code = run_cli.main([str(task), "--generated", str(folder / "gen"), "--out", str(out),
                         "--reach", "--timed", "--no-plots"])
    captured = capsys.readouterr()
    printed = captured.out
    assert code == 1, captured.err       # the run stops where the ray leaves the reach
    record = json.loads((out / "reach.json").read_text())
    expected = reach.check_targets(model, targets, model.configurations["home"])
    assert record["points"] == expected.out_of_reach and record["out_of_reach"] > 0
    assert f"{record['out_of_reach']} of {len(targets)} targets are out of reach" in printed
    import polars as pl

    timed = pl.read_csv(out / "pinv" / "timed.csv")
    assert timed.columns == ["point", "t_s", *model.joints]
    trajectory = pl.read_csv(out / "pinv" / "trajectory.csv")
    for joint in model.joints:
        assert np.array_equal(timed[joint].to_numpy(), trajectory[joint].to_numpy())
    summary = json.loads((out / "pinv" / "summary.json").read_text())
    assert summary["timed"]["points"] == len(timed) == summary["solved_points"]
    assert np.all(np.diff(timed["t_s"].to_numpy()) > 0)


def test_timed_without_speed_limits_is_refused_before_any_work(tmp_path, capsys):
    code = run_cli.main(["tasks/paper_test1.yaml", "--timed", "--out", str(tmp_path / "o"),
                         "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "gives no velocity_limits" in err
    assert not (tmp_path / "o" / "adaptive").exists()
    with pytest.raises(SpecError, match="velocity_limits"):
        from aej import timing
        timing.check_robot(aej.load_robot("planar_4p"))


def test_a_timing_that_cannot_be_had_is_said_and_the_run_still_written(arm, tmp_path, capsys,
                                                                       monkeypatch):
    """TOPP-RA failing on a run: a one-line warning, the summary's timed.failure, no
    timed.csv, and every other file of the run written."""
    from aej import timing

    def fails(model, q):
        raise timing.TimingError("TOPP-RA found no timing within the limits along the path")

    monkeypatch.setattr(timing, "timed_path", fails)
    model, folder = arm
    tip = model.task_position(model.configurations["home"])
    task = tmp_path / "circle.yaml"
    task.write_text(f"robot: {folder / 'elbow_3r.yaml'}\npath: {{kind: circle, center: "
                    f"[{tip[0] - 0.05:.12g}, {tip[1]:.12g}], radius: 0.05, laps: 1, points: 21}}\n"
                    f"initial: {{q1: 0.3}}\nsolver: {{method: pinv}}\n")
    out = tmp_path / "out"
    assert run_cli.main([str(task), "--generated", str(folder / "gen"), "--out", str(out),
                         "--timed", "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "no timed.csv: TOPP-RA found no timing" in err
    summary = json.loads((out / "pinv" / "summary.json").read_text())
    assert summary["timed"] == {"failure": "TOPP-RA found no timing within the limits along "
                                           "the path"}
    assert not (out / "pinv" / "timed.csv").exists()
    assert (out / "pinv" / "trajectory.csv").is_file()
