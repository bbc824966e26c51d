"""Cyclicity at equal targets, position-level constraints, and the adaptive lock."""

import numpy as np
import pytest

import aej
from aej.errors import SpecError
from aej.metrics import cyclicity
from aej.methods.adaptive import AdaptiveOptions
from aej.paths import circle_period

# A circle of 4 laps in 401 points: 100 points a lap, targets repeating every 100 points.
SMALL = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 4, "points": 401}
FIG4 = {"d1": 1.065, "d4": 0.0}


def test_the_period_of_a_circle_comes_from_its_definition():
    assert circle_period(12, 4000) == (1333, None)      # the paper's: 333.25 points a lap
    assert circle_period(4, 401) == (100, None)
    assert circle_period(2.5, 101) == (40, None)         # 2.5 laps in 100 steps
    period, reason = circle_period(0.2, 30)
    assert period is None and "beyond" in reason


def test_the_metric_compares_equal_targets_only():
    base = np.arange(10.0)[:, None]
    q = np.vstack([base, base + 1e-3, base, base[:5]])
    figures, _ = cyclicity(q, 10)
    assert figures["max_joint_difference_per_period"] == pytest.approx([1e-3, 1e-3, 0.0])
    assert figures["settled_from_point"] == 30 and figures["transient_points"] == 20
    assert figures["transient_periods"] == 2
    steady, _ = cyclicity(np.tile(base, (3, 1)), 10)
    assert steady["transient_points"] == 0 and steady["last_period"] == 0.0
    drifting, _ = cyclicity(np.arange(30.0)[:, None], 10)
    assert drifting["settled_from_point"] is None and drifting["transient_periods"] is None
    assert cyclicity(q, None, "open") == (None, "open")


def test_position_closure_makes_fixed_cyclic_and_velocity_does_not(model):
    runs = {}
    for closure in ("position", "velocity"):
        task = aej.Task(model, path=SMALL, initial=FIG4, solver={"hold": closure})
        runs[closure] = aej.solve(task, "fixed")
        assert runs[closure].complete and runs[closure].summary["hold"] == closure
    exact = runs["position"].summary["cyclicity"]
    assert max(exact["max_joint_difference_per_period"]) < 1e-12
    assert exact["transient_points"] == 0
    creep = runs["velocity"].summary["cyclicity"]
    assert min(creep["max_joint_difference_per_period"]) > 1e-6
    assert creep["settled_from_point"] is None


def test_position_closure_holds_the_constraint_functions(model):
    task = aej.Task(model, path=SMALL, initial=FIG4, solver={"hold": "position"})
    result = aej.solve(task, "fixed")
    f = model.fixed_coefficients()
    levels = np.array([model.constraints(q, f) for q in result.joints])
    start = model.constraints(result.start, f)
    assert np.max(np.abs(levels - start)) <= 1e-10
    velocity = aej.solve(aej.Task(model, path=SMALL, initial=FIG4,
                                  solver={"hold": "velocity"}), "fixed")
    drift = np.array([model.constraints(q, f) for q in velocity.joints]) - start
    assert np.max(np.abs(drift)) > 1e-6     # Eq. (4) holds h only to first order


def test_the_paper_grid_methods_keep_eq_4_unless_told(model):
    task = aej.Task(model, targets=aej.Task(model, path=SMALL).path(model).targets[:5],
                    initial=FIG4)
    assert aej.solve(task, "adaptive-grid").summary["hold"] == "velocity"
    assert aej.solve(task, "fixed").summary["hold"] == "position"
    told = aej.Task(model, targets=task.path(model).targets, initial=FIG4,
                    solver={"closure": "position"})   # hold's earlier name, accepted
    assert aej.solve(told, "adaptive-grid").summary["hold"] == "position"
    assert aej.solve(told, "pinv").summary["hold"] is None


def _settles(result, period, lap):
    assert result.complete, result.failure
    assert result.residuals.max() <= 1e-9
    lock = result.summary["lock"]
    assert lock["abandoned_at"] is None
    figures = result.summary["cyclicity"]
    assert figures["last_period"] <= 1e-9
    # every posture from the lock on is repeated one period later
    locked = lock["locked_from_point"]
    assert lock["record"] == [locked - period, locked] or lock["onto_record"] in ("blended", "closed")
    assert figures["settled_from_point"] <= locked
    differences = np.abs(result.joints[locked:] - result.joints[locked - period:-period])
    assert differences.max() <= 1e-9
    steps = np.abs(np.diff(result.joints, axis=0)).max(axis=1)
    assert steps.max() <= 2 * steps[:lap].max()   # the join adds no jump
    return lock, figures


def test_adaptive_settles_on_a_closed_path_within_two_laps(model):
    result = aej.solve(aej.Task(model, path=SMALL, initial=FIG4), "adaptive")
    lock, figures = _settles(result, 100, 100)
    assert lock["onto_record"] == "returned" and figures["transient_points"] <= 200


def test_the_searching_adaptive_settles_by_its_blend(model):
    task = aej.Task(model, path=SMALL, initial=FIG4).with_settings(
        method_options={"adaptive": AdaptiveOptions(steer=False)})
    result = aej.solve(task, "adaptive")
    lock, _ = _settles(result, 100, 100)
    assert lock["onto_record"] == "blended"
    # the record is the period just before the blend (after a restart, the last blend's)
    start = lock["locked_from_point"] - lock["blend_points"]
    assert lock["record"] == [start - 100, start]


def test_a_run_that_does_not_come_back_by_itself_is_closed_within_two_laps(model):
    # eliminated at speed 10 from Fig. 4's posture: the free run comes back to itself only
    # from point 247 (a period later than the lock can see within two laps). The closing
    # from point L + P = 200 onto [100, 200) must repeat every posture within two laps,
    # without a jump, and choose its coefficients at each posture: with the record's
    # coefficients at postures not yet the record's, this run's closing lap fell to a CI
    # of 0.57 (GCI 0.948).
    options = dict(steer_measure="eliminated", steer_speed=10.0)
    task = aej.Task(model, path=SMALL, initial=FIG4)
    closed = aej.solve(task.with_settings(
        method_options={"adaptive": AdaptiveOptions(**options)}), "adaptive")
    free = aej.solve(task.with_settings(
        method_options={"adaptive": AdaptiveOptions(lock=False, **options)}), "adaptive")
    lock, figures = _settles(closed, 100, 100)
    assert lock["onto_record"] == "closed" and lock["record"] == [100, 200]
    assert lock["blend_points"] == 100 and lock["locked_from_point"] == 300
    assert figures["transient_points"] <= 200
    assert closed.ci[200:300].min() >= 0.9
    assert closed.gci >= free.gci - 0.02
    # the free run has not come back to itself by then: its closing was needed
    assert np.abs(free.joints[199] - free.joints[99]).max() > lock["join_within"]


def test_a_points_path_may_declare_its_period(model, tmp_path):
    targets = aej.Task(model, path=SMALL).path(model).targets[:300]
    good = {"kind": "points", "points": targets.tolist(), "period": 100}
    path = aej.Task(model, path=good).path(model)
    assert path.period == 100 and path.lap == 100.0
    bad = dict(good, period=99)
    with pytest.raises(SpecError, match="path.period: targets 0 and 99 differ"):
        aej.Task(model, path=bad).path(model)
    with pytest.raises(SpecError, match="needs more than 300 points"):
        aej.Task(model, path=dict(good, period=300)).path(model)


def test_a_locked_point_starts_from_its_own_root(model):
    # Once locked (w = 1), Newton starts at the posture that defined the levels, whatever
    # posture is chained in: a posture far along the self-motion still gives that root.
    from aej.kernels.point import levels_point
    from aej.kernels.settings import Iterations
    task = aej.Task(model, path=SMALL, initial=FIG4)
    root = aej.start_posture(task).q
    target = task.path(model).targets[0]
    f = model.fixed_coefficients()
    levels = model.constraints(root, f)
    far = root + np.array([0.3, 0.0, -0.2, 0.0])
    kernel = levels_point(model, Iterations(1e-10, 6))
    out = kernel(q=far, x_guess=target, f=f, c=levels, w=1.0, q_root=root, target=target)
    assert np.abs(out["q_next"].full().ravel() - root).max() <= 1e-12
    # with w < 1 the chained posture is where Newton starts and whose levels it blends
    blended = kernel(q=far, x_guess=target, f=f, c=levels, w=0.0, q_root=root, target=target)
    assert np.abs(blended["q_next"].full().ravel() - root).max() > 1e-3


def test_a_method_run_twice_gives_the_same_joints_and_figures(model):
    # The start search follows the task many times with one method: no run may depend on,
    # or report, the runs before it (global-pass thresholds, cooldowns, counts, the lock).
    from aej.driver import follow
    from aej.methods.adaptive import Adaptive
    task = aej.Task(model, path=SMALL, initial=FIG4)
    path = task.path(model)
    q0 = aej.start_posture(task).q
    single = Adaptive.create(model, task.settings)
    fresh = follow(model, single, path.targets, q0, path=path)
    def untimed(report):
        return {k: v for k, v in report.items() if k != "worst_event_s"}

    expected = untimed(single.report())
    method = Adaptive.create(model, task.settings)
    good = aej.start_posture(task.with_initial({"d1": 2.0, "d4": 0.5})).q   # CI near 1
    follow(model, method, path.targets, good, path=path)
    again = follow(model, method, path.targets, q0, path=path)
    assert np.array_equal(np.array(fresh.q), np.array(again.q))
    assert untimed(method.report()) == expected


def test_adaptive_is_predictable_from_nearby_starts(model):
    # Steered, a point is a function of the posture it starts from: three starts within
    # 0.05 of Fig. 4's posture are drawn to the same orbit, locked within two laps, and their
    # GCIs agree to the bound of 0.03 (the search, steer: false, gave 0.29 to 0.63 from these
    # starts when this was written).
    starts = [FIG4, {"d1": 1.1, "d4": 0.04}, {"d1": 1.03, "d4": -0.045}]
    task = aej.Task(model, path=SMALL)
    runs = [aej.solve(task.with_initial(s), "adaptive") for s in starts]
    for run in runs:
        assert run.complete and run.summary["cyclicity"]["transient_points"] <= 200
    gci = [run.gci for run in runs]
    assert max(gci) - min(gci) <= 0.03
    # the orbits agree to within the joins' tolerance: one joint step of the first lap
    within = max(run.summary["lock"]["join_within"] for run in runs)
    last = [run.joints[-100:] for run in runs]
    assert max(np.abs(a - last[0]).max() for a in last) <= 2 * within


def test_hold_takes_its_earlier_name_closure_but_not_both(model):
    path = {"kind": "circle", "center": [1.0325, 0.8], "radius": 0.1, "laps": 1, "points": 5}
    old = aej.Task(model, path=path, initial=FIG4, solver={"closure": "velocity"})
    new = aej.Task(model, path=path, initial=FIG4, solver={"hold": "velocity"})
    assert old.settings.hold == new.settings.hold == "velocity"
    with pytest.raises(aej.SpecError, match="not both"):
        aej.Task(model, path=path, initial=FIG4, solver={"hold": "position", "closure": "position"})
    with pytest.raises(aej.SpecError, match="position"):
        aej.Task(model, path=path, initial=FIG4, solver={"closure": "exact"})
