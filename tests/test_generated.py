"""Generated CasADi functions against sympy and against finite differences."""

import numpy as np
import pytest
import sympy

from aej.model import load_model
from codegen.derive import derive
from codegen.spec import load_spec

ROBOTS = sorted((__import__("pathlib").Path(__file__).resolve().parents[1] / "robots").glob("*.yaml"))


def _random_posture(model, rng):
    """A posture near 'home' at which the task position is real."""
    home = model.configurations.get("home", np.ones(model.n))
    for _ in range(1000):
        q = home + rng.uniform(-0.2, 0.2, model.n)
        x = model.task_position(q, np.zeros(model.m)) if model.has_forward else rng.normal(size=model.m)
        if np.all(np.isfinite(x)):
            return q, x
    raise AssertionError("no valid posture found")


@pytest.fixture(scope="module", params=[p.stem for p in ROBOTS])
def pair(request):
    name = request.param
    return load_model(name), derive(load_spec(ROBOTS[[p.stem for p in ROBOTS].index(name)]))


def test_generated_functions_equal_sympy(pair):
    model, derived = pair
    rng = np.random.default_rng(12345)
    x_s, q_s, f_s = derived.x, derived.q, derived.f
    full = derived.expanded   # the defined intermediate symbols replaced by what they stand for
    lam = {
        "F": sympy.lambdify([x_s, q_s], full(derived.closure), "numpy"),
        "J_x": sympy.lambdify([x_s, q_s], full(derived.J_x), "numpy"),
        "J_q": sympy.lambdify([x_s, q_s], full(derived.J_q), "numpy"),
        "H": sympy.lambdify([q_s, f_s], derived.constraint_jacobian, "numpy"),
        "h": sympy.lambdify([q_s, f_s], derived.constraints, "numpy"),
    }
    fwd = (sympy.lambdify([q_s], full(derived.forward), "numpy") if derived.forward is not None
           else None)
    for _ in range(20):
        q, x = _random_posture(model, rng)
        f = rng.uniform(-4, 4, model.p)
        J_x, J_q, rows = model.linearize(x, q)
        # A pose task's closure rows are divided by the base-to-tip distance at home.
        D = model.row_scale
        if model.orientation:
            home = model.configurations["home"]
            position = np.ravel(fwd(home))[[i for i in range(model.m)
                                            if i not in model.orientation]]
            assert model.task_length == pytest.approx(np.linalg.norm(position), rel=1e-12)
        np.testing.assert_allclose(model.closure(x, q), D * np.ravel(lam["F"](x, q)), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J_x, D[:, None] * lam["J_x"](x, q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J_q, D[:, None] * lam["J_q"](x, q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(model.constraint_jacobian(rows, f), lam["H"](q, f),
                                   rtol=1e-12, atol=1e-12)
        H_direct = np.array(model.functions["constraint_jacobian"](q, f))
        np.testing.assert_allclose(H_direct, lam["H"](q, f), rtol=1e-12, atol=1e-12)
        h = np.ravel(np.array(model.functions["constraints"](q, f)))
        np.testing.assert_allclose(h, np.ravel(lam["h"](q, f)), rtol=1e-12, atol=1e-12)
        if fwd is not None:
            np.testing.assert_allclose(model.task_position(q), np.ravel(fwd(q)), rtol=1e-12, atol=1e-12)


def _central(fun, point, eps):
    point = np.asarray(point, dtype=float)
    cols = []
    for k in range(point.size):
        step = np.zeros_like(point)
        step[k] = eps
        cols.append((np.ravel(fun(point + step)) - np.ravel(fun(point - step))) / (2 * eps))
    return np.array(cols).T


def test_jacobians_match_finite_differences(pair):
    """J_x = dF/dx, J_q = -dF/dq, dh/dq = d/dq h(q; f), and F(x(q), q) = 0 (tol 1e-6 rel)."""
    model, _ = pair
    rng = np.random.default_rng(7)
    eps = 1e-6
    for _ in range(10):
        q, x = _random_posture(model, rng)
        f = rng.uniform(-4, 4, model.p)
        J_x, J_q, rows = model.linearize(x, q)
        scale = 1 + np.max(np.abs(J_q))
        np.testing.assert_allclose(_central(lambda v: model.closure(v, q), x, eps), J_x,
                                   atol=1e-6 * scale)
        np.testing.assert_allclose(-_central(lambda v: model.closure(x, v), q, eps), J_q,
                                   atol=1e-6 * scale)
        h = lambda v: np.array(model.functions["constraints"](v, f))  # noqa: E731
        np.testing.assert_allclose(_central(h, q, eps), model.constraint_jacobian(rows, f),
                                   atol=1e-6 * scale)
        if model.has_forward:
            assert np.linalg.norm(model.closure(model.task_position(q), q)) < 1e-9 * scale


def test_closure_holds_at_named_configurations(pair):
    model, _ = pair
    for name, q in model.configurations.items():
        if name == "singular" or not model.has_forward:
            continue
        x = model.task_position(q)
        assert np.all(np.isfinite(x)), name
        assert np.linalg.norm(model.closure(x, q)) < 1e-10, name


@pytest.mark.parametrize("count", [1, 37, 1030])
def test_the_task_ci_of_a_run_is_each_postures(count):
    """The task CI of a run (evaluated in blocks sized to the run) is, at every posture, the
    CI of J_x^-1 J_q from the model's own Jacobians (numpy's SVD here), a pose task's
    translational rows divided by its task length; across block boundaries too."""
    import aej

    model = aej.load_robot("panda_pose")
    rng = np.random.default_rng(count)
    home = np.array(model.configurations["home"])
    q = home + rng.uniform(-0.4, 0.4, (count, model.n))
    x = np.array([model.task_position(p) for p in q])
    expected = []
    for xi, qi in zip(x, q):
        J_x, J_q, _ = model.linearize(xi, qi)
        J = np.diag(model.row_scale) @ np.linalg.solve(J_x, J_q)
        s = np.linalg.svd(J, compute_uv=False)
        expected.append(s[-1] / s[0])
    np.testing.assert_allclose(model.task_ci(x, q), expected, rtol=1e-9, atol=0)
