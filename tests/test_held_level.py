"""A point's answer does not depend on how its RMC iterations are cut into kernel calls.

At position level a point's lower rows aim at the level h_f(q_start) of the posture it starts
from (and, steered, at the level its self-motion chose there). A point that needs more
iterations than one call holds goes on from its iterate with that level and those
coefficients held, so that:

- along every ``fixed`` run at position level h_f(q_k) = h_f(q_0) at every point, however
  few iterations a call holds (``solver.fixed.unroll``);
- the paper's rectangle stops where RMC of the same definition, written here in numpy from
  the paper's equations alone, stops;
- ``adaptive`` reaches the same postures with one iteration a call as with twelve.
"""

import numpy as np
import pytest

import aej

PAPER_START = {"d1": 1.065, "d4": 0.0}
RECTANGLE = {"kind": "raster", "x": [-0.2675, 1.3325], "y": [1.4, 0.2], "rows": 40,
             "points_per_row": 40}
CIRCLE = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 1, "points": 120}
LINE_4R = {"kind": "line", "start": [1.2, 0.6], "end": [0.9, 1.1], "points": 60}


def paper_task(path, unroll, method="fixed", section=None):
    solver = {"method": method, section or method: {"unroll": unroll}}
    return aej.Task("planar_4p", path=path, initial=PAPER_START, solver=solver)


def levels(model, result):
    f = model.fixed_coefficients()
    return np.array([model.constraints(q, f) for q in result.joints])


@pytest.mark.parametrize("unroll", [1, 2, 6])
def test_fixed_holds_the_start_level_at_every_point(unroll):
    task = paper_task(CIRCLE, unroll)
    result = aej.solve(task)
    model = task.model()
    assert result.solved == len(result.targets)
    h0 = model.constraints(result.start, model.fixed_coefficients())
    assert np.max(np.abs(levels(model, result) - h0)) <= 1e-10
    # With one iteration a call nearly every point goes on from an iterate.
    if unroll == 1:
        assert np.all(result.iterations[1:] > 1)


def test_fixed_postures_do_not_depend_on_the_calls():
    one, six = (aej.solve(paper_task(CIRCLE, unroll)) for unroll in (1, 6))
    assert one.solved == six.solved == len(one.targets)
    assert np.max(np.abs(one.joints - six.joints)) <= 1e-9


def _paper_rmc(q, target, f, tolerance=1e-10, iterations=100):
    """Position-level RMC for the paper's robot from its equations (20)-(23) and (28)-(30)."""
    start = q.copy()

    def h(q):
        d1, d3, d4, d6 = q
        return np.array([(d1 ** 2 + f[0] * d4 ** 2) / 2, (d3 ** 2 + f[1] * d6 ** 2) / 2])

    for _ in range(iterations):
        d1, d3, d4, d6 = q
        x = (d1 ** 2 - d3 ** 2 - d4 ** 2 + d6 ** 2) / (2 * (d1 - d4))
        y = np.sqrt(d6 ** 2 - (x - d4) ** 2)
        u = d1 - d4
        ka = (-2 * y ** 2 + d3 ** 2 + d6 ** 2 - u ** 2) * u
        kb = -d3 ** 2 + d6 ** 2 + u ** 2
        kc = d3 ** 2 - d6 ** 2 + u ** 2
        N = np.diag([u, 2 * u ** 2 * y])
        M = np.array([[-(x - d1), -d3, x - d4, d6], [ka, kb * d3, -ka, kc * d6]])
        H = np.array([[d1, 0, f[0] * d4, 0], [0, d3, 0, f[1] * d6]])
        dq = np.linalg.solve(np.vstack([M, H]), np.r_[N @ (target - [x, y]), h(start) - h(q)])
        if not np.all(np.isfinite(dq)):
            return None
        q = q + dq
        if np.max(np.abs(dq)) <= tolerance:
            return q
    return None


def _reference_run(targets, q0, f):
    q, joints = q0, []
    for target in targets:
        q = _paper_rmc(q, target, f)
        if q is None:
            break
        joints.append(q)
    return np.array(joints)


@pytest.mark.parametrize("unroll", [1, 6])
def test_the_paper_rectangle_stops_where_numpy_rmc_of_the_same_definition_stops(unroll):
    task = paper_task(RECTANGLE, unroll)
    result = aej.solve(task)
    f = task.model().fixed_coefficients()
    reference = _reference_run(result.targets[:40], result.start, f)
    assert len(reference) < 40          # the start, d4 = 0, is a fold of h1: Newton fails
    assert result.solved == len(reference)
    if len(reference):
        assert np.max(np.abs(result.joints - reference)) <= 1e-8
    plain = aej.solve(task, method="fixed-plain")
    assert plain.solved == result.solved


def test_adaptive_postures_do_not_depend_on_the_calls():
    runs = [aej.solve(paper_task(CIRCLE, unroll, "adaptive")) for unroll in (1, 12)]
    assert all(r.solved == len(r.targets) for r in runs)
    one, twelve = runs
    assert np.max(np.abs(one.joints - twelve.joints)) <= 1e-8
    assert np.max(np.abs(one.coefficients - twelve.coefficients)) <= 1e-8
