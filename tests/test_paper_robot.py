"""Facts about the paper's robot (Section 4), checked on the generated model."""

import numpy as np
import pytest

from aej.conditioning import (conditioning_index, conditioning_matrix, extended_jacobian,
                              schur_complement)
from aej.grid import GridSearch

FOOTNOTE = np.array([-0.74, 2.0, 1.0, 2.0])  # d1, d3, d4, d6 (footnote 1)


def _paper_eq23(x, q):
    """N and M of Eq. (23), written out from the paper."""
    d1, d3, d4, d6 = q
    X, y = x
    ka = (-2 * y**2 + d3**2 + d6**2 - (d1 - d4) ** 2) * (d1 - d4)
    kb = -(d3**2) + d6**2 + (d1 - d4) ** 2
    kc = d3**2 - d6**2 + (d1 - d4) ** 2
    N = np.array([[d1 - d4, 0], [0, 2 * (d1 - d4) ** 2 * y]])
    M = np.array([[-(X - d1), -d3, X - d4, d6], [ka, kb * d3, -ka, kc * d6]])
    return N, M


def _paper_eq31(x, q, f4, f6):
    """The reduced matrix of Eq. (31), with entry (1,2) = +d1 d6 (1 + f6)."""
    d1, d3, d4, d6 = q
    X, y = x
    ka = (-2 * y**2 + d3**2 + d6**2 - (d1 - d4) ** 2) * (d1 - d4)
    kb = -(d3**2) + d6**2 + (d1 - d4) ** 2
    kc = d3**2 - d6**2 + (d1 - d4) ** 2
    return np.array([
        [-d1 * d4 * (1 + f4) + X * (d1 + d4 * f4), d1 * d6 * (1 + f6)],
        [-ka * (d1 + f4 * d4), d1 * d6 * (kc - kb * f6)],
    ])


def test_forward_map_and_eq23(model):
    x = model.task_position(FOOTNOTE)
    np.testing.assert_allclose(x, [0.13, 1.80086], atol=1e-5)
    J_x, J_q, _ = model.linearize(x, FOOTNOTE)
    N, M = _paper_eq23(x, FOOTNOTE)
    np.testing.assert_allclose(J_x, N, rtol=1e-12)
    np.testing.assert_allclose(J_q, M, rtol=1e-12)


def test_det_J_eq_vanishes_on_the_line_f6_equals_1_3514_f4(model):
    x = model.task_position(FOOTNOTE)
    _, J_q, rows = model.linearize(x, FOOTNOTE)

    def det(f4, f6):
        return np.linalg.det(extended_jacobian(J_q, model.constraint_jacobian(rows, [f4, f6])))

    # det J_eq is linear in (f4, f6): recover it from three points.
    c0 = det(0, 0)
    a, b = det(1, 0) - c0, det(0, 1) - c0
    assert abs(c0) < 1e-9
    np.testing.assert_allclose([a, b], [21.0721, -15.5934], atol=5e-4)
    np.testing.assert_allclose(-a / b, 1.3514, atol=1e-4)
    for f4 in (-2.0, 0.7, 2.5):
        f6 = -a / b * f4
        assert abs(det(f4, f6)) < 1e-10
        for eliminate in ((), model.eliminate):
            H = model.constraint_jacobian(rows, [f4, f6])
            keep = tuple(i for i in range(4) if i not in eliminate)
            ci = conditioning_index(conditioning_matrix(J_q, H, eliminate, keep))
            assert ci < 1e-9


def test_schur_complement_ci_equals_eq31_ci(model):
    rng = np.random.default_rng(3)
    x = model.task_position(FOOTNOTE)
    _, J_q, rows = model.linearize(x, FOOTNOTE)
    for f4, f6 in rng.uniform(-4, 4, (25, 2)):
        H = model.constraint_jacobian(rows, [f4, f6])
        S = schur_complement(J_q, H, model.eliminate, model.keep)
        # Eq. (31)'s matrix is d1 times the Schur complement.
        np.testing.assert_allclose(FOOTNOTE[0] * S, _paper_eq31(x, FOOTNOTE, f4, f6), rtol=1e-11,
                                   atol=1e-11)
        assert conditioning_index(S) == pytest.approx(
            conditioning_index(_paper_eq31(x, FOOTNOTE, f4, f6)), rel=1e-10)


def test_best_ci_over_the_box_at_the_footnote_posture(model):
    """Full J_eq reaches only ~0.106; the reduced matrix ~0.989 (paper-robot notes)."""
    x = model.task_position(FOOTNOTE)
    _, J_q, rows = model.linearize(x, FOOTNOTE)
    grid = np.array([(a, b) for a in np.linspace(-4, 4, 161) for b in np.linspace(-4, 4, 161)])
    H = rows[0] + np.tensordot(grid, rows[1:], axes=1)
    full = conditioning_index(extended_jacobian(J_q, H)).max()
    reduced = conditioning_index(schur_complement(J_q, H, model.eliminate, model.keep)).max()
    assert full == pytest.approx(0.106, abs=0.005)
    assert reduced == pytest.approx(0.989, abs=0.005)


def test_grid_search_takes_the_first_maximum(model):
    x = model.task_position(FOOTNOTE)
    _, J_q, rows = model.linearize(x, FOOTNOTE)
    search = GridSearch(model)
    assert search.candidates.shape == (17 * 17, 2)
    assert search.candidates[0].tolist() == [-4, -4] and search.candidates[1].tolist() == [-4, -3.5]
    f, ci = search.best(J_q, rows)
    H = rows[0] + np.tensordot(search.candidates, rows[1:], axes=1)
    all_ci = conditioning_index(schur_complement(J_q, H, model.eliminate, model.keep))
    assert ci == pytest.approx(all_ci.max(), abs=1e-12)
    first = np.flatnonzero(all_ci >= all_ci.max() - 1e-12)[0]
    assert f.tolist() == search.candidates[first].tolist()


def test_type_three_singularity_makes_J_x_singular(model):
    q = model.configurations["singular"]  # d1 - d4 = 0
    J_x, _, _ = model.linearize(np.array([0.5, 0.5]), q)
    assert abs(np.linalg.det(J_x)) < 1e-14
