"""The adaptive method: its maximizer, its fallbacks, compiled code, paper tests."""

import dataclasses

import numpy as np
import pytest
from conftest import ROOT, generated_robot, paper_task

import aej
from aej.conditioning import ci_of
from aej.driver import follow
from aej.errors import PointFailure
from aej.grid import coefficient_grid
from aej.kernels.bundle import ChunkSpan, PointKernels
from aej.kernels.point import extended_jacobian_point, maximizer_function
from aej.kernels.settings import Coefficients, Iterations
from aej.methods import SolverSettings, make_method
from aej.methods.adaptive import Adaptive, AdaptiveOptions
from aej.rmc import resolve
from aej.paths import circle
from aej.start import search_start

SETTINGS = SolverSettings(tolerance=1e-10, max_iterations=100)


def _paper(model, name):
    task = paper_task(name)
    targets = task.path(model).targets
    return task, targets, aej.start_posture(task).q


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


def test_fallback_recovers_a_point_the_first_choice_cannot_reach(model):
    """Test 2, point 322: the paper's grid choice f = (4, 0) freezes d3 below y."""
    task, targets, q0 = _paper(model, "paper_test2")
    grid = follow(model, make_method("adaptive-grid", model, task.settings), targets[:322], q0)
    assert grid.complete
    q, x, k = grid.q[-1], model.task_position(grid.q[-1]), 322
    stuck = np.array([4.0, 0.0])
    with pytest.raises(PointFailure):
        resolve(model, q, targets[k], stuck, 1e-10, 100, x)
    # Without coefficient steps the kernel keeps f as given: the first choice fails.
    options = dataclasses.replace(AdaptiveOptions(), coefficient_steps=0, steer=False)
    method = Adaptive.create(model, task.settings, options)
    method.begin(targets)
    point = method.solve_points(q, x, k, stuck)[0]
    assert np.linalg.norm(model.closure(targets[k], point.q)) <= 1e-9
    assert method.run.fallbacks["global_pass"] == 1
    assert not np.allclose(point.f, stuck)


def test_compiled_and_interpreted_kernels_agree(model, compiled):
    """The compiled library and the interpreted kernel evaluate the same shared form of the
    point function: the same numbers, to the last bit."""
    _, targets, q0 = _paper(model, "paper_test1")
    point = extended_jacobian_point(model, Iterations(1e-10, 6), Coefficients(2, 6, 2, 1e-3, 3))
    native = PointKernels(point, 64, compile=True, wait=True)
    interpreted = PointKernels(point, 64, compile=False)
    assert native.compiled and not interpreted.compiled
    f = np.array([0.5, -1.0])
    x = model.task_position(q0)
    a = native.run(native.chunk, q0, f, x, targets[:64])
    b = interpreted.run(interpreted.chunk, q0, f, x, targets[:64])
    assert list(a) == list(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    waited = dataclasses.replace(SETTINGS, compile_wait=True)
    fast = follow(model, make_method("adaptive", model, waited), targets[:300], q0)
    slow_settings = dataclasses.replace(SETTINGS, compile=False)
    slow = follow(model, make_method("adaptive", model, slow_settings), targets[:300], q0)
    np.testing.assert_array_equal(np.array(fast.q), np.array(slow.q))
    np.testing.assert_array_equal(fast.ci, slow.ci)


def test_a_run_takes_its_compiled_kernels_as_they_are_built(model, compiled, tmp_path,
                                                            monkeypatch):
    """On an empty cache the points run interpreted while the kernels build, and each kernel
    moves to its library at the first call after its build: the run's joints are those of a
    run interpreted throughout, bit for bit, and its kernels end compiled."""
    from aej.kernels import compile as kernel_compile

    monkeypatch.setenv("AEJ_CACHE_DIR", str(tmp_path / "cache"))
    _, targets, q0 = _paper(model, "paper_test1")
    point = extended_jacobian_point(model, Iterations(1e-10, 6), Coefficients(2, 6, 2, 1e-3, 3))
    kernels = PointKernels(point, 16, compile=True)
    assert not kernels.compiled and kernel_compile.pending()     # building, not waited for
    f, x = np.array([0.5, -1.0]), model.task_position(q0)
    before = kernels.run(kernels.chunk, q0, f, x, targets[:16])
    kernel_compile.wait_all(kernel_compile.pending())
    after = kernels.run(kernels.chunk, q0, f, x, targets[:16])
    assert kernels.compiled and not kernel_compile.pending()
    for name in before:
        np.testing.assert_array_equal(before[name], after[name])
    method = make_method("adaptive", model, SETTINGS)
    building = kernel_compile.pending()
    assert building and not method.compiled
    solved = []

    def progress(count):               # the builds finish a third of the way along
        solved.append(count)
        if sum(solved) >= 400:
            kernel_compile.wait_all(building)

    run = follow(model, method, targets[:1200], q0, progress)
    assert method.compiled and run.complete
    interpreted = follow(model, make_method("adaptive", model,
                                            dataclasses.replace(SETTINGS, compile=False)),
                         targets[:1200], q0)
    np.testing.assert_array_equal(np.array(run.q), np.array(interpreted.q))
    np.testing.assert_array_equal(run.ci, interpreted.ci)
    rerun = make_method("adaptive", model, SETTINGS)
    assert rerun.compiled and not kernel_compile.pending()      # the cache holds them now


def test_compiled_fixed_matches_plain_rmc(model):
    _, targets, q0 = _paper(model, "paper_test2")
    fast = follow(model, make_method("fixed", model, SETTINGS), targets[:500], q0)
    plain = follow(model, make_method("fixed-plain", model, SETTINGS), targets[:500], q0)
    assert fast.complete and plain.complete
    np.testing.assert_allclose(np.array(fast.q), np.array(plain.q), atol=1e-9)
    np.testing.assert_allclose(fast.ci, plain.ci, atol=1e-9)
    np.testing.assert_array_equal(fast.iterations, plain.iterations)


@pytest.mark.parametrize("name", ["paper_test1", "paper_test2"])
def test_adaptive_solves_the_paper_tests_better_than_fixed(model, name):
    task = paper_task(name)
    adaptive = aej.solve(task, "adaptive")
    fixed = aej.solve(task, "fixed")
    assert adaptive.complete, adaptive.failure
    assert adaptive.residuals.max() <= 1e-9
    for target, q in zip(adaptive.targets, adaptive.joints):
        assert np.linalg.norm(model.task_position(q) - target) <= 1e-9
    # fixed may stop early; its GCI counts its unsolved points as CI 0 here
    assert adaptive.gci > np.sum(fixed.ci) / len(fixed.targets)


def test_adaptive_is_at_least_the_paper_grid_search():
    task = paper_task("paper_test1")
    adaptive = aej.solve(task, "adaptive")
    grid = aej.solve(task, "adaptive-grid")
    assert grid.complete and adaptive.complete
    assert adaptive.gci >= grid.gci


def test_start_search_finds_a_better_start(model):
    task = paper_task("paper_test2_auto")
    task.initial_search["grid"] = 3
    task.initial_search["refinements"] = 1
    targets = task.path(model).targets[:400]
    method = make_method("adaptive", model, task.settings)
    q_auto, report = search_start(task, model, targets, method)
    assert report["candidates_tried"] >= 9
    assert 0.5 <= report["auto_joints"]["d1"] <= 2.0 and -1.0 <= report["auto_joints"]["d4"] <= 0.5
    assert np.linalg.norm(model.closure(targets[0], q_auto)) < 1e-10
    _, _, q_fig4 = _paper(model, "paper_test2")
    searched = follow(model, method, targets, q_auto)
    fig4 = follow(model, make_method("adaptive", model, task.settings), targets, q_fig4)
    assert report["best_score"] == pytest.approx(np.sum(searched.ci) / len(targets), abs=1e-9)
    assert np.mean(searched.ci) >= np.mean(fig4.ci)


def test_chunk_span_shrinks_after_a_cut_and_doubles_back():
    class Chains:
        chunk_size = 64
        spans = {4: "k4", 8: "k8", 16: "k16", 32: "k32", 64: "k64"}

    span = ChunkSpan(Chains())
    asked = []
    for kept_all in (True, False, False, True, True, True, True, True, True):
        count = span.count(1000)
        asked.append(count)
        span.done(count if kept_all else 0, count)
    assert asked == [64, 64, 4, 4, 8, 16, 32, 64, 64]
    assert span.count(3) == 3


def test_results_do_not_depend_on_the_chunk(model):
    # The task's own steering (the package default, the extended measure at speed 1, loses
    # the rectangle at points 1287-1446 from 2 to 3 of 10 starts moved by 1e-9 rad).
    task, targets, q0 = _paper(model, "paper_test1")
    runs = []
    for chunk in (64, 5):
        options = dataclasses.replace(task.settings.options_for(Adaptive), chunk=chunk,
                                      unroll=3)
        runs.append(follow(model, Adaptive.create(model, task.settings, options), targets, q0))
    a, b = runs
    assert a.complete and b.complete
    assert max(a.iterations) > 3                            # some calls were cut short
    assert np.array_equal(a.q, b.q) and np.array_equal(a.f, b.f)


def test_the_self_motion_covers_at_most_half_the_way_to_a_limit():
    from types import SimpleNamespace

    import casadi as ca

    from aej.kernels.steering import within_limits as _within_limits
    robot = SimpleNamespace(joints=["a", "b", "c"], limits={"a": [-1.0, 1.0], "b": [0.0, 2.0]})
    q, v, s = ca.SX.sym("q", 3), ca.SX.sym("v", 3), ca.SX.sym("s")
    capped = ca.Function("capped", [q, v, s], [_within_limits(robot, q, v, s)])
    # a moves towards 1 from 0.9: half of 0.1 at speed 2 is s = 0.025.
    assert float(capped([0.9, 1.0, 0.0], [2.0, 0.0, 5.0], 1.0)) == pytest.approx(0.025)
    # b moves down from 0.5 at speed 1: s = 0.25; c has no limit.
    assert float(capped([0.0, 0.5, 9.0], [0.0, -1.0, 100.0], 1.0)) == pytest.approx(0.25)
    # Far from every limit the length is kept; past a limit, no self-motion outwards.
    assert float(capped([0.0, 1.0, 0.0], [0.1, 0.1, 1.0], 0.5)) == pytest.approx(0.5)
    assert float(capped([1.2, 1.0, 0.0], [1.0, 0.0, 0.0], 0.5)) == 0.0
    assert float(capped([1.2, 1.0, 0.0], [-1.0, 0.0, 0.0], 0.5)) == pytest.approx(0.5)


def test_joint_limits_cap_a_chains_self_motion():
    chain = aej.load_robot("planar_4r")
    home = chain.configurations["home"]
    targets = circle(chain.task_position(home) - np.array([0.3, 0.0]), 0.3, 1, 500, (0, 1))
    task = aej.Task(chain, targets=targets, initial=dict(zip(chain.joints[:2], home[:2])))
    result = aej.solve(task, "adaptive")
    assert result.complete
    # Uncapped, the steered self-motion wound this chain's joints up to 157 rad (GCI 0.198).
    # Capped it reaches 0.697; the joints still leave their limits, carried by the target
    # steps' own motion along the constraint surfaces.
    assert result.gci > 0.5


def test_candidates_in_a_loop_rank_as_unrolled_and_keep_the_code_small(monkeypatch):
    import casadi as ca

    import aej.kernels.point as point
    from aej.kernels.symbolic import constraint_rows, psi_context

    model = aej.load_robot("planar_4p")
    q, x = ca.SX.sym("q", model.n), ca.SX.sym("x", model.m)
    _, J_q = model.functions["jacobians"](x, q)
    pieces = psi_context(model, J_q, constraint_rows(model, q))
    rng = np.random.default_rng(3)
    posture, position = np.array([1.1, 0.9, -0.4, 1.3]), np.array([0.4, 0.7])

    def evaluated(count, budget):
        monkeypatch.setattr(point, "UNROLL_BUDGET", budget)
        psi = point._PsiOfCandidates(model, candidates[:, :count], pieces)
        values = ca.Function("v", [q, x], [psi.of_context(psi.free)])(posture, position)
        return values.full().ravel(), ca.Function("s", [q, x], [psi.of_context(psi.free)])

    candidates = rng.uniform(-4, 4, (model.p, 400))
    unrolled, small = evaluated(400, 10**9)
    looped, loop = evaluated(400, 0)
    assert np.allclose(unrolled, looped, rtol=1e-13, atol=0)      # the same but for rounding
    _, J_q_value, rows = model.linearize(position, posture)
    ci = ci_of(model, J_q_value, rows, candidates.T)                # numpy's SVD
    assert np.allclose(looped, 2 * ci / (1 + ci ** 2), rtol=1e-9, atol=1e-12)
    # Unrolled, each candidate adds its code; in a loop only its output.
    growth = small.n_instructions() - evaluated(40, 10**9)[1].n_instructions()
    assert growth >= 10 * (400 - 40)
    assert loop.n_instructions() - evaluated(40, 0)[1].n_instructions() == 400 - 40


def test_results_do_not_depend_on_whether_the_candidates_are_unrolled(model, monkeypatch):
    import aej.kernels.point as point

    from aej.methods.base import forget_cached_functions

    task, targets, q0 = _paper(model, "paper_test2")
    targets = targets[:400]
    runs, sizes = [], []
    for budget in (point.UNROLL_BUDGET, 0):
        monkeypatch.setattr(point, "UNROLL_BUDGET", budget)
        forget_cached_functions()         # the kernels built anew under this budget
        method = Adaptive.create(model, task.settings)
        sizes.append(method.kernel_functions(model, task.settings)[0].n_instructions())
        runs.append(follow(model, method, targets, q0))
    forget_cached_functions()
    a, b = runs
    assert sizes[1] < sizes[0]          # the candidates did run in a loop
    assert a.complete and b.complete
    assert np.array_equal(a.q, b.q) and np.array_equal(a.f, b.f)


def test_tied_box_candidates_whose_mean_is_worse_give_the_first_of_them():
    """The box's best is the mean of the tied candidates where that mean is as good (a
    coefficient with no effect goes to the middle of its range), else the first of them:
    with psi symmetric in a coefficient's sign, the mean of +c and -c is 0."""
    import casadi as ca

    from aej.kernels.point import _box_best

    f, anchor = ca.SX.sym("f", 2), ca.SX.sym("anchor", 2)
    score = -(f[0] ** 2 - 1) ** 2          # best at f0 = +-1, whatever f1 is; 0 is worse
    objective = ca.Function("objective", [f, anchor], [score])
    candidates = ca.DM([[-1.0, 1.0, -1.0, 1.0], [0.0, 0.0, 2.0, 2.0]])
    values = ca.exp(ca.vertcat(*[objective(candidates[:, j], candidates[:, j])
                                 for j in range(4)])).T
    chosen = ca.Function("box", [], [_box_best(objective, [], candidates, values,
                                                ca.mmax(values))])()
    np.testing.assert_array_equal(np.ravel(np.array(chosen["o0"])), [-1.0, 0.0])
    flat = -(f[0] - 1) ** 2                # best at f0 = 1 for every f1: the mean of f1
    objective = ca.Function("objective", [f, anchor], [flat])
    values = ca.exp(ca.vertcat(*[objective(candidates[:, j], candidates[:, j])
                                 for j in range(4)])).T
    chosen = ca.Function("box", [], [_box_best(objective, [], candidates, values,
                                                ca.mmax(values))])()
    np.testing.assert_array_equal(np.ravel(np.array(chosen["o0"])), [1.0, 1.0])


def test_a_constraint_whose_coefficient_enters_with_either_sign_alike(tmp_path):
    """A planar chain whose last joint slides out of the plane (it moves only through the
    constraint j1 + c1 j3): psi is the same at +c1 and -c1, the tied box candidates averaged
    to c1 = 0, where the extended Jacobian is singular, and every steered point failed over
    to plain RMC (GCI 0.120, against adaptive-grid's 0.436)."""
    chain = generated_robot(tmp_path, """
name: slider
joints: [j0, j1, j2, j3]
task: [x, y]
chain:
  convention: standard
  links:
    - {a: 0.648, alpha: 0, d: 0, joint: j0}
    - {a: 0.771, alpha: 0, d: 0, joint: j1}
    - {a: 0.354, alpha: 0, d: 0, joint: j2}
    - {a: 0.639, alpha: 0, d: 0, theta: -0.789, joint: j3, type: prismatic}
  position: [x, y]
constraints: [j0 + c0*j2**2/2, j1 + c1*j3]
coefficients:
  c0: {range: [-2, 2], step: 0.5, fixed: 1}
  c1: {range: [-2, 2], step: 0.5, fixed: 1}
conditioning:
  eliminate: [j0, j1]
configurations:
  home: {j0: 0.603, j1: 0.323, j2: 0.355, j3: 0.479}
""")
    raster = {"kind": "raster", "x": [1.6614820161262749, 1.42033781053638],
              "y": [1.6247873451079977, 1.3836431395181028], "rows": 5, "points_per_row": 8}
    result = aej.solve(aej.Task(chain, path=raster, initial={"j0": 0.603, "j1": 0.323}),
                       "adaptive")
    assert result.complete
    assert result.summary["fallbacks"]["plain_rmc"] == 0
    assert result.gci > 0.8
    assert np.all(np.abs(result.coefficients[:, 1]) > 0.1)


def _postures_near(model, configuration, spread, seed, count=5):
    """(q, f, x): postures within ``spread`` of a named configuration, coefficients in
    [-2, 2], and each posture's task position."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = model.configurations[configuration] + rng.uniform(-spread, spread, model.n)
        yield q, rng.uniform(-2, 2, model.p), model.task_position(q)


def _central_differences(function, q, h=1e-6):
    """The gradient of ``function`` at ``q`` by central differences."""
    return [(function(q + h * e) - function(q - h * e)) / (2 * h) for e in np.eye(len(q))]


def _log_psi(matrix):
    """log psi = log(k det(A^T A)^(1/k) / tr(A^T A)), from numpy (k: A's columns)."""
    gram = matrix.T @ matrix
    return np.log(len(gram) * np.linalg.det(gram) ** (1 / len(gram)) / np.trace(gram))


@pytest.mark.parametrize("kind", ["extended", "eliminated"])
def test_the_steering_measures_gradient_is_that_of_its_definition(model, kind):
    """extended: log psi(S) + log psi(J_eq); eliminated: log psi(S) + log psi(H_a), against
    central differences of those matrices taken from the model in numpy."""
    from aej.conditioning import schur_complement
    from aej.kernels.steering import steering_measure

    gradient = steering_measure(model, kind)
    a, b = list(model.eliminate), list(model.keep)
    for q, f, x_guess in _postures_near(model, "feasible", 0.1, seed=7):

        def measure(q):
            x = model.task_position(q, x_guess)
            _, J_q, rows = model.linearize(x, q)
            H = rows[0] + np.tensordot(f, rows[1:], axes=1)
            second = np.vstack([J_q, H]) if kind == "extended" else H[:, a]
            return _log_psi(schur_complement(J_q, H, a, b)) + _log_psi(second)

        expected = _central_differences(measure, q)
        np.testing.assert_allclose(gradient(q, f, x_guess).full().ravel(), expected, rtol=1e-5,
                                   atol=1e-7)


def test_the_steering_curvature_is_the_second_derivative_along_the_self_motion(model):
    """The second difference of the measure along v (what sizes the self-motion) against the
    second derivative of the measure along v by central differences of its gradient: within
    1e-5 of it, relative to the Hessian's scale along v; the same rule with a step of 0.1
    is not."""
    import casadi as ca

    from aej.kernels import steering

    kind = ("eliminated", 0.1, True)
    gradient = steering.steering_measure(model, *kind)
    measure = steering.steering_value(model, *kind)
    rng = np.random.default_rng(11)
    coarse_misses = 0
    for q, f, x_guess in _postures_near(model, "feasible", 0.1, seed=5):
        v = rng.normal(size=model.n)
        g = gradient(q, f, x_guess)

        def curvature():
            return float(steering.curvature_along(measure, ca.DM(q), ca.DM(f), ca.DM(x_guess),
                                                  ca.DM(v)))

        h = 1e-5 / np.abs(v).max()
        exact = float(ca.dot(gradient(q + h * v, f, x_guess) - gradient(q - h * v, f, x_guess),
                             ca.DM(v))) / (2 * h)
        scale = np.abs(exact) + np.linalg.norm(g.full()) * np.linalg.norm(v)
        assert abs(curvature() - exact) <= 1e-5 * scale
        step = steering.CURVATURE_STEP
        try:
            steering.CURVATURE_STEP = 0.1
            coarse_misses += abs(curvature() - exact) > 1e-5 * scale
        finally:
            steering.CURVATURE_STEP = step
    assert coarse_misses


def test_the_steering_measure_and_speed_choose_the_run(model):
    """On two laps of the paper's circle from Fig. 4's posture: the steering that climbs S
    and J_eq at the target's pace (the default before the front was measured) holds an orbit
    of S's GCI 0.794, task GCI 0.533; the eliminated block's psi in place of J_eq's, with the
    self-motion allowed ten times the target step's joint motion, reaches S's 0.977 with the
    joints out to 4.6, at the price of the robot's own task Jacobian (task GCI 0.133, below
    pinv's 0.406); the default, the robot's task Jacobian climbed at twice the pace, has
    both: S's 0.962, task GCI 0.945, task CI never below 0.49."""
    base = aej.Task(model, path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                 "laps": 2, "points": 667}, initial={"d1": 1.065, "d4": 0.0})
    earlier = AdaptiveOptions(steer_measure="extended", steer_speed=1.0)
    chosen = AdaptiveOptions(steer_measure="eliminated", steer_speed=10.0)
    default = aej.solve(base, "adaptive")
    before = aej.solve(base.with_settings(method_options={"adaptive": earlier}), "adaptive")
    steered = aej.solve(base.with_settings(method_options={"adaptive": chosen}), "adaptive")
    pinv = aej.solve(base, "pinv")
    assert default.complete and before.complete and steered.complete
    assert steered.gci > before.gci + 0.1
    assert np.abs(steered.joints).max() > np.abs(before.joints).max()
    assert steered.summary["task_gci"] < pinv.summary["task_gci"]
    assert default.gci > before.gci + 0.1 and default.gci > 0.95
    assert default.summary["task_gci"] > max(pinv.summary["task_gci"],
                                             before.summary["task_gci"]) + 0.3
    assert default.summary["task_ci_min"] >= 0.05


def test_without_eliminated_joints_the_steering_measures_are_one(tmp_path):
    """Where S is J_eq itself, both measures are log psi(J_eq): the same run."""
    chain = generated_robot(tmp_path, """
name: chain3
joints: [j0, j1, j2]
task: [x, y]
chain:
  convention: standard
  links:
    - {a: 0.7, alpha: 0, d: 0, joint: j0}
    - {a: 0.6, alpha: 0, d: 0, joint: j1}
    - {a: 0.5, alpha: 0, d: 0, joint: j2}
  position: [x, y]
constraints: [j0 + c0*j2]
coefficients:
  c0: {range: [-2, 2], step: 0.5, fixed: 1}
configurations:
  home: {j0: 0.3, j1: 0.9, j2: 0.7}
""")
    home = chain.configurations["home"]
    targets = circle(chain.task_position(home) - np.array([0.2, 0.0]), 0.2, 1, 120, (0, 1))
    task = aej.Task(chain, targets=targets, initial={"j0": 0.3})
    runs = [aej.solve(task.with_settings(method_options={
        "adaptive": AdaptiveOptions(steer_measure=kind)}), "adaptive")
        for kind in ("extended", "eliminated")]
    assert runs[0].complete
    np.testing.assert_array_equal(runs[0].joints, runs[1].joints)


@pytest.fixture(scope="module")
def bounded_paper_robot(tmp_path_factory):
    """The paper's robot given Fig. 4's stroke as limits: d3, d6 in [0, 2]."""
    text = (ROOT / "robots" / "planar_4p.yaml").read_text().replace(
        "name: planar_4p", "name: planar_4p_bounded")
    return generated_robot(tmp_path_factory.mktemp("bounded"),
                           text + "limits:\n  d3: [0, 2]\n  d6: [0, 2]\n", "planar_4p_bounded")


def test_the_limit_term_of_the_steering_measure_is_that_of_its_definition(bounded_paper_robot):
    """steer_limits adds log((q - low)(high - q) / half^2) per limited joint to the measure."""
    from aej.kernels.steering import steering_measure

    model = bounded_paper_robot
    plain = steering_measure(model, "eliminated")
    limited = steering_measure(model, "eliminated", limits=True)
    for q, f, x in _postures_near(model, "home", 0.3, seed=5):

        def term(q):
            return sum(np.log((q[j] - 0) * (2 - q[j]) / 1.0) for j in (1, 3))

        expected = _central_differences(term, q)
        difference = limited(q, f, x).full().ravel() - plain(q, f, x).full().ravel()
        np.testing.assert_allclose(difference, expected, rtol=1e-6, atol=1e-8)


def test_steering_by_the_limits_keeps_a_run_within_them(bounded_paper_robot):
    """Two laps of the paper's circle from Fig. 4's posture, eliminated block at speed 10:
    limits that only cap the self-motion's length (steer_limit_margin 0) leave the legs past 2
    at hundreds of points (the CI of S rises as they lengthen) where the limits are only
    reported; with the limits in the measure no point leaves them, the run settles within a
    lap, and the GCI stays above 0.95; the default near-limit barrier (a tenth of each range)
    keeps every point within them too, at the GCI of the capped run (0.9808 both). Held as
    bounds (the default), the capped run's points are moved inside them and it completes."""
    base = aej.Task(bounded_paper_robot, path={"kind": "circle", "center": [0.5325, 0.8],
                                               "radius": 0.5, "laps": 2, "points": 667},
                    initial={"d1": 1.065, "d4": 0.0})

    def run(limits, margin, held="report"):
        return aej.solve(base.with_settings(limits=held, method_options={
            "adaptive": AdaptiveOptions(steer_measure="eliminated", steer_speed=10.0,
                                        steer_limits=limits, steer_limit_margin=margin)}),
            "adaptive")

    runs = [run(limits, margin) for limits, margin in ((False, 0.0), (True, 0.0), (False, 0.1))]
    assert all(run.complete for run in runs)
    capped, steered, near = runs
    bounded = run(False, 0.0, "bounds")
    assert bounded.complete and bounded.summary["limit_violations"]["points"] == 0
    assert bounded.summary["limits"]["points_held"] > 0
    assert near.summary["limit_violations"]["points"] == 0
    assert near.gci > capped.gci - 0.001
    assert capped.summary["limit_violations"]["points"] > 100
    assert steered.summary["limit_violations"]["points"] == 0
    assert np.all((steered.joints[:, [1, 3]] > 0) & (steered.joints[:, [1, 3]] < 2))
    assert steered.summary["cyclicity"]["transient_points"] < 333
    assert steered.gci > 0.95


def test_the_start_search_ends_hopeless_runs_and_chooses_as_the_whole_runs_do(model):
    """A candidate's run ends once it cannot beat the best start so far; the start chosen is
    the one the whole runs choose (every candidate of the same grid followed to the end,
    the first best in grid order), with the same score."""
    import itertools

    from aej.driver import STOPPED
    from aej.tasks import initial_posture
    task = paper_task("paper_test1_auto")
    task.initial_search.update(grid=5, refinements=0)
    targets = task.path(model).targets[:300]
    method = make_method("adaptive", model, task.settings)
    q_auto, report = search_start(task, model, targets, method)
    bounds = task.initial_search["bounds"]
    axes = [np.linspace(*bounds[name], 5) for name in ("d1", "d4")]
    scores = {}
    for d1, d4 in itertools.product(*axes):
        try:
            q0 = initial_posture(task, model, targets[0], assigned={"d1": d1, "d4": d4})
        except aej.SpecError:       # no posture there: the search ranks it last
            continue
        run = follow(model, method, targets, q0)
        assert not (run.failure and run.failure["reason"] == STOPPED)
        scores[(d1, d4)] = float(np.sum(run.ci)) / len(targets)
    best = max(scores, key=scores.get)
    assert (report["auto_joints"]["d1"], report["auto_joints"]["d4"]) == best
    assert report["best_score"] == scores[best]
    assert report["candidates_tried"] == 25 and report["candidates_stopped"] >= 5
