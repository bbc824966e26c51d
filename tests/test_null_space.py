"""log psi as a function of f: the direct and the null-space forms against numpy's SVD."""

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import aej
from aej.kernels.point import psi_function
from aej.kernels.symbolic import (context_symbols, log_psi_of_f, null_space_form, null_space_sx,
                                  psi_context, symbols)

SHIPPED = ["planar_4p", "planar_3r", "planar_8r", "panda_pose", "panda_position"]


def shape(n, m, p, eliminate=()):
    keep = tuple(j for j in range(n) if j not in eliminate)
    return SimpleNamespace(name=f"shape_{n}_{m}_{p}", n=n, m=m, r=n - m, p=p,
                           eliminate=tuple(eliminate), keep=keep)


SHAPES = [shape(6, 4, 3, (0, 1)), shape(7, 5, 2), shape(9, 6, 4, (2, 5, 8)), shape(5, 4, 2, (4,))]


def numpy_psi(model, J_q, rows, f):
    H = rows[0] + np.tensordot(f, rows[1:], axes=1)
    if model.eliminate:
        a, b = list(model.eliminate), list(model.keep)
        matrix = J_q[:, b] - J_q[:, a] @ np.linalg.solve(H[:, a], H[:, b])
    else:
        matrix = np.vstack([J_q, H])
    s = np.linalg.svd(matrix, compute_uv=False)
    k = len(s)
    return k * np.prod(s ** 2) ** (1 / k) / np.sum(s ** 2)


def psi_of(model, form):
    f = ca.SX.sym("f", model.p)
    _, J_q, rows = symbols(model)
    log_psi = log_psi_of_f(model, f, psi_context(model, J_q, rows, form), form)
    return ca.Function("psi", [f, J_q] + rows, [ca.exp(log_psi)])


@pytest.mark.parametrize("model", [*SHIPPED, *SHAPES],
                         ids=lambda m: m if isinstance(m, str) else m.name)
def test_both_forms_give_numpys_psi(model):
    model = aej.load_robot(model) if isinstance(model, str) else model
    rng = np.random.default_rng(7)
    forms = {form: psi_of(model, form) for form in ("direct", "null_space")}
    for _ in range(20):
        J_q = rng.normal(size=(model.m, model.n))
        rows = rng.normal(size=(model.p + 1, model.r, model.n))
        f = rng.uniform(-4, 4, model.p)
        expected = numpy_psi(model, J_q, rows, f)
        for form, psi in forms.items():
            got = float(psi(f, J_q, *rows))
            assert got == pytest.approx(expected, rel=1e-9, abs=1e-14), form


def test_the_null_space_basis_is_orthonormal_and_annihilated():
    rng = np.random.default_rng(3)
    M_sym = ca.SX.sym("M", 4, 7)
    U, log_det_r = null_space_sx(M_sym)
    function = ca.Function("basis", [M_sym], [U, log_det_r])
    for _ in range(5):
        M = rng.normal(size=(4, 7))
        U_value, log_det_value = (np.array(v) for v in function(M))
        assert np.allclose(M @ U_value, 0, atol=1e-12)
        assert np.allclose(U_value.T @ U_value, np.eye(3), atol=1e-12)
        assert log_det_value.item() == pytest.approx(np.log(np.linalg.det(M @ M.T)), rel=1e-10)


def test_the_form_is_the_null_space_one_only_where_it_is_cheaper():
    chosen = {name: null_space_form(aej.load_robot(name)) for name in SHIPPED}
    assert chosen == {"planar_4p": False, "planar_3r": False, "planar_8r": False,
                      "panda_pose": True, "panda_position": False}
    assert null_space_form(shape(6, 4, 3, (0, 1))) and null_space_form(shape(8, 2, 6))
    assert not null_space_form(shape(8, 2, 6, range(6)))


def test_candidates_are_ranked_alike_in_both_forms():
    model = aej.load_robot("panda_pose")
    rng = np.random.default_rng(11)
    candidates = rng.uniform(-4, 4, (model.p, 50))
    J_q = rng.normal(size=(model.m, model.n))
    rows = rng.normal(size=(model.p + 1, model.r, model.n))
    direct = psi_function(model, candidates, "direct")(J_q, *rows).full().ravel()
    null_space = psi_function(model, candidates, "null_space")(J_q, *rows).full().ravel()
    assert np.allclose(direct, null_space, rtol=1e-9)
    assert len(context_symbols(model)) == 2 * (model.p + 1) + 2
