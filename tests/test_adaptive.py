"""The adaptive method: its maximizer, its fallbacks, compiled code, paper tests."""

import dataclasses

import numpy as np
import pytest

from aej.adaptive import Adaptive, AdaptiveOptions, Kernels, maximizer_function
from aej.conditioning import ci_of
from aej.driver import follow
from aej.integrate import PointFailure, resolve
from aej.methods import SolverSettings, make_method
from aej.search import coefficient_grid
from aej.tasks import initial_posture, load_task, targets_of

SETTINGS = SolverSettings(tolerance=1e-10, max_iterations=100)


def _paper(model, root, name):
    task = load_task(root / "tasks" / f"{name}.yaml")
    targets = targets_of(task, model)
    return task, targets, initial_posture(task, model, targets[0])


def test_continuous_maximizer_reaches_the_fine_grid_maximum(model):
    rng = np.random.default_rng(2024)
    maximize = maximizer_function(model, 30)
    coarse = coefficient_grid(model.coefficients)          # step 0.5
    fine = coefficient_grid(model.coefficients, 0.05)      # 161 x 161
    checked = 0
    while checked < 12:
        q = np.array([rng.uniform(-1.5, 1.5), rng.uniform(0.3, 2.0),
                      rng.uniform(-1.5, 1.5), rng.uniform(0.3, 2.0)])
        with np.errstate(invalid="ignore"):
            x = model.task_position(q)
        if not np.all(np.isfinite(x)) or abs(q[0] - q[2]) < 0.2 or x[1] < 0.1:
            continue
        _, J_q, rows = model.linearize(x, q)
        start = coarse[int(np.argmax(ci_of(model, J_q, rows, coarse)))]
        f = np.ravel(np.array(maximize(start, J_q, *rows)))
        assert np.all(f >= -4) and np.all(f <= 4)
        best_fine = float(np.max(ci_of(model, J_q, rows, fine)))
        assert float(ci_of(model, J_q, rows, f)) >= best_fine - 1e-6, (q, f)
        checked += 1


def test_fallback_recovers_a_point_the_first_choice_cannot_reach(model, root):
    """Test 2, point 322: the paper's grid choice f = (4, 0) freezes d3 below y."""
    task, targets, q0 = _paper(model, root, "paper_test2")
    grid = follow(model, make_method("adaptive-grid", model, task.settings), targets[:322], q0)
    assert grid.complete
    q, x, k = grid.q[-1], model.task_position(grid.q[-1]), 322
    stuck = np.array([4.0, 0.0])
    with pytest.raises(PointFailure):
        resolve(model, q, targets[k], stuck, 1e-10, 100, x)
    # Without coefficient steps the kernel keeps f as given: the first choice fails.
    options = dataclasses.replace(AdaptiveOptions(), coefficient_steps=0)
    method = Adaptive(model, task.settings, options)
    method.begin(targets)
    point = method.solve_points(q, x, k, stuck)[0]
    assert np.linalg.norm(model.closure(targets[k], point.q)) <= 1e-9
    assert method.fallbacks["global_pass"] == 1
    assert not np.allclose(point.f, stuck)


def test_compiled_and_interpreted_kernels_agree(model, root):
    _, targets, q0 = _paper(model, root, "paper_test1")
    options = AdaptiveOptions()
    compiled = Kernels(model, 1e-10, options, 2, 289)
    interpreted = Kernels(model, 1e-10, dataclasses.replace(options, compile=False), 2, 289)
    assert compiled.compiled and not interpreted.compiled
    f = np.array([0.5, -1.0])
    x = model.task_position(q0)
    a = compiled.run(compiled.chunk, q0, f, x, targets[:64])
    b = interpreted.run(interpreted.chunk, q0, f, x, targets[:64])
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-9, atol=1e-12)
    fast = follow(model, make_method("adaptive", model, SETTINGS), targets[:300], q0)
    slow_settings = dataclasses.replace(SETTINGS, compile=False)
    slow = follow(model, make_method("adaptive", model, slow_settings), targets[:300], q0)
    np.testing.assert_allclose(np.array(fast.q), np.array(slow.q), atol=1e-8)
    assert np.mean(fast.ci) == pytest.approx(np.mean(slow.ci), abs=1e-9)


def test_compiled_fixed_matches_plain_rmc(model, root):
    _, targets, q0 = _paper(model, root, "paper_test2")
    fast = follow(model, make_method("fixed", model, SETTINGS), targets[:500], q0)
    from aej.methods import FixedPlain

    plain = follow(model, FixedPlain(model, SETTINGS), targets[:500], q0)
    assert fast.complete and plain.complete
    np.testing.assert_allclose(np.array(fast.q), np.array(plain.q), atol=1e-9)
    np.testing.assert_allclose(fast.ci, plain.ci, atol=1e-9)
    assert fast.iterations == plain.iterations


@pytest.mark.parametrize("name", ["paper_test1", "paper_test2"])
def test_adaptive_solves_the_paper_tests_better_than_fixed(model, root, name):
    task, targets, q0 = _paper(model, root, name)
    adaptive = follow(model, make_method("adaptive", model, task.settings), targets, q0)
    fixed = follow(model, make_method("fixed", model, task.settings), targets, q0)
    assert adaptive.complete, adaptive.failure
    assert max(adaptive.residual) <= 1e-9
    for target, q in zip(targets, adaptive.q):
        assert np.linalg.norm(model.task_position(q) - target) <= 1e-9
    # fixed may stop early; its GCI counts its unsolved points as CI 0 here
    assert np.mean(adaptive.ci) > np.sum(fixed.ci) / len(targets)
    assert np.mean(adaptive.ci) > 0.9


def test_adaptive_is_at_least_the_paper_grid_search(model, root):
    task, targets, q0 = _paper(model, root, "paper_test1")
    adaptive = follow(model, make_method("adaptive", model, task.settings), targets, q0)
    grid = follow(model, make_method("adaptive-grid", model, task.settings), targets, q0)
    assert grid.complete and adaptive.complete
    assert np.mean(adaptive.ci) >= np.mean(grid.ci)


def test_start_search_finds_a_better_start(model, root):
    from aej.start import search_start

    task = load_task(root / "tasks" / "paper_test2_auto.yaml")
    task.initial_search["grid"] = 3
    task.initial_search["refinements"] = 1
    targets = targets_of(task, model)[:400]
    method = make_method("adaptive", model, task.settings)
    q_auto, report = search_start(task, model, targets, method)
    assert report["candidates_tried"] >= 9
    assert 0.5 <= report["auto_joints"]["d1"] <= 2.0 and -1.0 <= report["auto_joints"]["d4"] <= 0.5
    assert np.linalg.norm(model.closure(targets[0], q_auto)) < 1e-10
    _, _, q_fig4 = _paper(model, root, "paper_test2")
    searched = follow(model, method, targets, q_auto)
    fig4 = follow(model, make_method("adaptive", model, task.settings), targets, q_fig4)
    assert report["best_score"] == pytest.approx(np.sum(searched.ci) / len(targets), abs=1e-9)
    assert np.mean(searched.ci) >= np.mean(fig4.ci)
