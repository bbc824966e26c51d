"""The conditioning index and the matrix it is taken of.

CI = sigma_min / sigma_max (Section 3.1), of either
  - the extended Jacobian J_eq = [J_q; dh/dq] (n x n, Eq. 3), or
  - where the robot names r joints ``a`` to eliminate, the Schur complement
    S = J_q[:, b] - J_q[:, a] (H[:, a])^-1 H[:, b]  (m x m), H = dh/dq,
    which is the paper's reduced matrix of Eq. (31) up to a scalar factor.
Every function here works on one matrix or on a batch (leading axes).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike


def extended_jacobian(J_q: np.ndarray, H: np.ndarray) -> np.ndarray:
    """J_eq = [J_q; H], stacked along the row axis (batched)."""
    J_q = np.broadcast_to(J_q, H.shape[:-2] + J_q.shape[-2:])
    return np.concatenate([J_q, H], axis=-2)


def schur_complement(J_q: np.ndarray, H: np.ndarray, eliminate: Sequence[int],
                     keep: Sequence[int]) -> np.ndarray:
    """S = J_q[:, b] - J_q[:, a] H_a^-1 H_b; raises LinAlgError where H_a is singular."""
    H_a = H[..., :, eliminate]
    H_b = H[..., :, keep]
    J_a = J_q[..., :, eliminate]
    J_b = J_q[..., :, keep]
    return J_b - J_a @ np.linalg.solve(H_a, H_b)


def conditioning_index(matrix: ArrayLike) -> np.ndarray:
    """sigma_min / sigma_max of each matrix (0 where it is singular or not finite)."""
    matrix = np.asarray(matrix)
    finite = np.all(np.isfinite(matrix), axis=(-2, -1))
    safe = np.where(finite[..., None, None], matrix, 0.0)
    sigma = np.linalg.svd(safe, compute_uv=False)
    with np.errstate(invalid="ignore", divide="ignore"):
        ci = sigma[..., -1] / sigma[..., 0]
    return np.where(finite & (sigma[..., 0] > 0), ci, 0.0)


def conditioning_index_of_gram(G: ArrayLike) -> np.ndarray:
    """sigma_min / sigma_max of each (m x n, m <= n) matrix J from its Gram matrix G = J J^T:
    the square root of the ratio of G's extreme eigenvalues (a few times faster than the SVD
    on many small matrices); 0 where G is not finite or J is zero."""
    G = np.asarray(G)
    finite = np.all(np.isfinite(G), axis=(-2, -1))
    w = np.linalg.eigvalsh(np.where(finite[..., None, None], G, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        ci = np.sqrt(np.maximum(w[..., 0], 0.0) / w[..., -1])
    return np.where(finite & (w[..., -1] > 0), ci, 0.0)


def conditioning_matrix(J_q: np.ndarray, H: np.ndarray, eliminate: Sequence[int] = (),
                        keep: Sequence[int] = ()) -> np.ndarray:
    """The matrix whose CI the method maximizes (batched over H's leading axes).

    Where H_a is singular the Schur complement does not exist; those entries
    come back as NaN matrices, whose CI is 0.
    """
    if not eliminate:
        return extended_jacobian(J_q, H)
    try:
        return schur_complement(J_q, H, eliminate, keep)
    except np.linalg.LinAlgError:
        pass
    H = np.asarray(H)
    batch = H.shape[:-2]
    out = np.full(batch + (J_q.shape[-2], len(keep)), np.nan)
    for index in np.ndindex(*batch):
        try:
            out[index] = schur_complement(J_q, H[index], eliminate, keep)
        except np.linalg.LinAlgError:
            pass
    return out


def ci_of(model: object, J_q: np.ndarray, rows: np.ndarray, f: ArrayLike) -> np.ndarray:
    """CI at one posture for coefficient vector(s) ``f`` (shape (p,) or (N, p))."""
    f = np.asarray(f, dtype=float)
    H = rows[0] + np.tensordot(f, rows[1:], axes=1)
    return conditioning_index(conditioning_matrix(J_q, H, model.eliminate, model.keep))


def global_conditioning_index(ci: ArrayLike) -> float:
    """GCI: the mean of the CI over the solved points of a task."""
    ci = np.asarray(ci, dtype=float)
    return float(np.mean(ci)) if ci.size else float("nan")
