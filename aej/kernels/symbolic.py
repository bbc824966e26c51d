"""CasADi SX pieces that the point kernels are composed from.

- ``conditioning_matrix_sx``: the matrix whose CI a method maximizes, J_eq
  (Eq. 3) or, where the robot names joints to eliminate, the Schur complement
  S = J_q[:, b] - J_q[:, a] H_a^-1 H_b (the paper's Eq. 31 up to a factor).
- ``log_psi_sx``: psi = k det(S^T S)^(1/k) / tr(S^T S), the ratio of the
  geometric to the arithmetic mean of the squared singular values. It is
  smooth, 1 exactly where CI = 1 and 0 exactly where CI = 0; for k = 2 it
  equals 2 CI / (1 + CI^2), so its maximizer is exactly the CI's.
- ``smooth_kci_sx``: for k > 2 the Frobenius-norm conditioning index
  k / (|S|_F |S^-1|_F), within [CI, k CI] (psi is within [CI^2, k CI^(2/k)]);
  psi for k <= 2, where the two are equal. ``optimal`` maximizes its mean.
- ``psi_context`` and ``log_psi_of_f``: log psi as a function of the
  coefficients at one posture, from pieces computed once a posture. Where the
  conditioning matrix is larger than 3 x 3 and r is smaller, its determinant is
  taken through the null space of J_q (the null-space form): with J_q^T = Q R
  and U an orthonormal basis of J_q's null space, det J_eq^2 = det R^2 det(H U)^2
  and det S^2 = det J_eq^2 / det H_a^2, so each coefficient vector costs an r x r
  determinant instead of a k x k factorization.
- ``objective_function`` and ``improve``: projected ascent steps on log psi
  over the coefficient box.
- ``task_position_sx``: x(q), from the forward map or by Newton on F(x, q) = 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from ..model import Model


def conditioning_matrix_sx(model: Model, J_q: ca.SX, H: ca.SX) -> ca.SX:
    if not model.eliminate:
        return ca.vertcat(J_q, H)
    a, b = list(model.eliminate), list(model.keep)
    return J_q[:, b] - ca.mtimes(J_q[:, a], ca.solve(H[:, a], H[:, b]))


ADJUGATE_MAX = 3


def adjugate_sx(A: ca.SX) -> ca.SX:
    """adj(A), so that A adj(A) = det(A) I: cofactors, for up to ADJUGATE_MAX rows."""
    r = A.shape[0]
    if r == 1:
        return ca.SX.eye(1)
    out = ca.SX(r, r)
    for i in range(r):
        for j in range(r):
            rows = [k for k in range(r) if k != j]
            columns = [k for k in range(r) if k != i]
            out[i, j] = (-1) ** (i + j) * ca.det(A[rows, columns])
    return out


def scaled_conditioning_matrix_sx(model: Model, J_q: ca.SX, H: ca.SX) -> ca.SX:
    """A matrix with the CI (and psi) of ``conditioning_matrix_sx`` and no division:
    det(H_a) S = det(H_a) J_b - J_a adj(H_a) H_b. Both are scale-free measures, and this one
    stays finite where H_a loses rank (S itself does not: it divides by H_a), its measures
    the limit of S's there. The full J_eq, and r above ADJUGATE_MAX, as they are."""
    if not model.eliminate or model.r > ADJUGATE_MAX:
        return conditioning_matrix_sx(model, J_q, H)
    a, b = list(model.eliminate), list(model.keep)
    H_a = H[:, a]
    return ca.det(H_a) * J_q[:, b] - ca.mtimes([J_q[:, a], adjugate_sx(H_a), H[:, b]])


def log_det_sq_sx(A: ca.SX) -> ca.SX:
    """log det(A)^2 of a square matrix: explicit up to 3 x 3, else through its QR."""
    if A.shape[0] <= 3:
        return ca.log(ca.det(A) ** 2 + 1e-300)
    _, R = ca.qr(A)
    return ca.sum1(ca.log(ca.diag(R) ** 2 + 1e-300))


def smooth_psi_sx(S: ca.SX, floor: float) -> ca.SX:
    """(psi^k + floor^k)^(1/k), psi = k det(S^T S)^(1/k) / tr(S^T S), without logarithms up
    to 3 x 3: smooth where S is singular (psi 0), where log psi and its derivatives are not
    (log det^2 of a singular S is -inf, and the Hessian of exp(log psi) gives inf * 0), and
    within floor^k / (k psi^(k-1)) of psi elsewhere."""
    k = S.shape[0]
    if k == 1:
        return ca.SX(1.0)
    trace = ca.sumsqr(S) + 1e-300
    if k > 3:
        return (log_psi_sx(S)[1] ** k + floor ** k) ** (1.0 / k)
    return (k ** k * ca.det(S) ** 2 / trace ** k + floor ** k) ** (1.0 / k)


def smooth_kci_sx(S: ca.SX, floor: float) -> ca.SX:
    """A smooth CI measure for a program to maximize: psi (``smooth_psi_sx``) for k <= 2, and
    for larger k the Frobenius-norm conditioning index KCI = k / (|S|_F |S^-1|_F), as
    sqrt(KCI^2 + floor^2). Where psi ranges over [CI^2, k CI^(2/k)], KCI stays within
    [CI, k CI], so its mean follows the GCI more closely; for k = 2 the two are equal. KCI^2 is
    k^2 det(S)^2 / (|S|_F^2 |adj S|_F^2) up to 3 x 3 (finite where S is singular), else
    k^2 / (|S|_F^2 |S^-1|_F^2) through a solve."""
    k = S.shape[0]
    if k <= 2:
        return smooth_psi_sx(S, floor)
    trace = ca.sumsqr(S) + 1e-300
    if k <= ADJUGATE_MAX:
        kci_sq = k ** 2 * ca.det(S) ** 2 / (trace * ca.sumsqr(adjugate_sx(S)) + 1e-300)
    else:
        kci_sq = k ** 2 / (trace * ca.sumsqr(ca.solve(S, ca.SX.eye(k))))
    return ca.sqrt(kci_sq + floor ** 2)


TASK_INDEX_ORDER = 32     # the order k of the task Jacobian's index: within 6^(1/32) = 1.06 of CI


def _symmetric_product(A, B):
    """A B where the product is symmetric (J J^T, or the square of a symmetric matrix): the
    entries on and above the diagonal, each below it the one above (m (m + 1) / 2 dot
    products of m^2)."""
    m = A.shape[0]
    out = ca.SX(m, m)
    for i in range(m):
        for j in range(i, m):
            out[i, j] = out[j, i] = ca.dot(A[i, :].T, B[:, j])
    return out


def _normalized_power(A, squarings):
    """(A^k / tr(A^k), log tr(A^k)), k = 2^squarings, of a symmetric positive definite A,
    squared with its trace taken out at every step (the entries stay within [0, 1]: no
    overflow where A is far from the identity)."""
    scale = ca.trace(A) + 1e-300
    log_scale = ca.log(scale)
    B = A / scale
    for _ in range(squarings):
        B = _symmetric_product(B, B)
        trace = ca.trace(B) + 1e-300
        log_scale = 2 * log_scale + ca.log(trace)
        B = B / trace
    return B, log_scale


def _squarings(order):
    squarings = int(round(np.log2(order)))
    if 2 ** squarings != order:
        raise ValueError(f"order {order}: a power of 2")
    return squarings


def log_order_index_sx(J: ca.SX, order: int = TASK_INDEX_ORDER) -> ca.SX:
    """log kappa_k of a wide m x n matrix J of full row rank, G = J J^T:
    kappa_k = (m / sqrt(tr(G^k) tr(G^-k)))^(1/k), k = ``order`` (a power of 2). It is 1 where
    J's singular values are equal, within [CI, m^(1/k) CI] (CI = sigma_min / sigma_max), and
    smooth where the two smallest or largest singular values cross, where CI is not: k = 1 is
    the Frobenius-norm index, and as k grows kappa_k tends to CI itself."""
    return log_order_index_with_slope(J, order)[0]


def log_order_index_with_slope(J: ca.SX, order: int = TASK_INDEX_ORDER) -> tuple[ca.SX, ca.SX]:
    """(log kappa_k(J), its derivative in J), the derivative in closed form: with
    P = G^k / tr(G^k) and N = G^-k / tr(G^-k), d log tr(G^k) = k tr(P G^-1 dG) and
    d log tr(G^-k) = -k tr(N G^-1 dG), so d log kappa_k = -tr(M dG) / 2 with the symmetric
    M = (P - N) G^-1, and as dG = dJ J^T + J dJ^T, the derivative is -M J (m x n). A chain
    rule through J's own expression then gives the derivative in whatever J depends on, at
    the cost of J's reverse sweep alone, where differentiating the squarings costs twice
    their own instructions."""
    m = J.shape[0]
    squarings = _squarings(order)
    G = _symmetric_product(J, J.T)
    inverse = ca.solve(G, ca.SX.eye(m))
    P, log_trace = _normalized_power(G, squarings)
    N, log_trace_inverse = _normalized_power(inverse, squarings)
    value = (np.log(m) - 0.5 * (log_trace + log_trace_inverse)) / order
    return value, -ca.mtimes(ca.mtimes(P - N, inverse), J)


def log_psi_sx(S: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(log psi(S), psi(S), the exact CI where k <= 2, else psi)."""
    k = S.shape[0]
    trace = ca.sumsqr(S)
    if k == 1:
        return ca.SX(0.0), ca.SX(1.0), ca.SX(1.0)
    log_det_sq = log_det_sq_sx(S)
    log_psi = np.log(k) + log_det_sq / k - ca.log(trace + 1e-300)
    psi = ca.exp(log_psi)
    if k == 2:
        det = ca.det(S)
        sigma_max_sq = (trace + ca.sqrt(ca.fmax(trace ** 2 - 4 * det ** 2, 0))) / 2
        ci = ca.fabs(det) / (sigma_max_sq + 1e-300)
    else:
        ci = psi
    return log_psi, psi, ci


def rows_matrix(rows: list, f: ca.SX) -> ca.SX:
    """dh/dq = A_0 + sum_j f_j A_j."""
    H = rows[0]
    for j in range(f.shape[0]):
        H = H + f[j] * rows[j + 1]
    return H


def constraint_rows(model: Model, q: ca.SX) -> list:
    """A_0(q) .. A_p(q) as a list."""
    rows = model.functions["constraint_rows"](q)
    return list(rows) if isinstance(rows, (list, tuple)) else [rows]


def symbols(model: Model) -> tuple[ca.SX, ca.SX, list]:
    """Fresh symbols f (p), J_q (m x n) and A_0..A_p (r x n each)."""
    f = ca.SX.sym("f", model.p)
    J_q = ca.SX.sym("J_q", model.m, model.n)
    rows = [ca.SX.sym(f"A_{k}", model.r, model.n) for k in range(model.p + 1)]
    return f, J_q, rows


def coefficient_box(model: Model) -> tuple[ca.DM, ca.DM]:
    return (ca.DM([c.low for c in model.coefficients]),
            ca.DM([c.high for c in model.coefficients]))


def conditioning_size(model: Model) -> int:
    """k: the size of the matrix whose CI is reported (m for a Schur complement, else n)."""
    return model.m if model.eliminate else model.n


def null_space_form(model: Model) -> bool:
    """Whether log psi of f is taken in the null-space form (see the module's notes): where
    the conditioning matrix (k x k) needs a QR for its determinant and r < k."""
    k = conditioning_size(model)
    return k > 3 and model.r < k


def null_space_sx(M: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(U, log det R^2) for a full-row-rank M (m x n, m < n): U (n x n-m) an orthonormal
    basis of M's null space and R the triangle of M^T = Q R (Householder reflections)."""
    m, n = M.shape
    A = M.T
    reflections, log_det_sq = [], 0
    for k in range(m):
        x = A[k:, k]
        alpha = -ca.if_else(x[0] >= 0, 1, -1) * ca.norm_2(x)
        v = ca.vertcat(x[0] - alpha, x[1:])
        beta = 2 / (ca.sumsqr(v) + 1e-300)
        A[k:, k:] = A[k:, k:] - beta * ca.mtimes(v, ca.mtimes(v.T, A[k:, k:]))
        reflections.append((v, beta))
        log_det_sq = log_det_sq + ca.log(alpha ** 2 + 1e-300)
    U = ca.vertcat(ca.SX.zeros(m, n - m), ca.SX.eye(n - m))
    for k in reversed(range(m)):
        v, beta = reflections[k]
        U[k:, :] = U[k:, :] - beta * ca.mtimes(v, ca.mtimes(v.T, U[k:, :]))
    return U, log_det_sq


def psi_context(model: Model, J_q: ca.SX, rows: list, form: str | None = None) -> list:
    """The pieces of log psi that do not depend on f, at one posture: J_q and A_0..A_p, and in
    the null-space form also A_j U (r x r each) and log det R^2 (``null_space_sx`` of J_q).
    ``form``: None (the model's, ``null_space_form``), "direct" or "null_space"."""
    if not _uses_null_space(model, form):
        return [J_q] + list(rows)
    U, log_det_r = null_space_sx(J_q)
    return [J_q] + list(rows) + [ca.mtimes(A, U) for A in rows] + [log_det_r]


def context_symbols(model: Model, form: str | None = None) -> list:
    """Fresh symbols shaped as ``psi_context``'s pieces."""
    _, J_q, rows = symbols(model)
    if not _uses_null_space(model, form):
        return [J_q] + rows
    r = model.r
    return ([J_q] + rows + [ca.SX.sym(f"B_{k}", r, r) for k in range(model.p + 1)]
            + [ca.SX.sym("log_det_r")])


def log_psi_of_f(model: Model, f: ca.SX, context: list, form: str | None = None) -> ca.SX:
    """log psi of the conditioning matrix at coefficients f, from ``psi_context``'s pieces."""
    p = model.p
    J_q, rows = context[0], context[1:p + 2]
    H = rows_matrix(rows, f)
    if not _uses_null_space(model, form):
        return log_psi_sx(conditioning_matrix_sx(model, J_q, H))[0]
    log_det_eq = context[-1] + log_det_sq_sx(rows_matrix(context[p + 2:2 * p + 3], f))
    if not model.eliminate:
        k = model.n
        return np.log(k) + log_det_eq / k - ca.log(ca.sumsqr(J_q) + ca.sumsqr(H) + 1e-300)
    k = model.m
    a = list(model.eliminate)
    S = conditioning_matrix_sx(model, J_q, H)
    return (np.log(k) + (log_det_eq - log_det_sq_sx(H[:, a])) / k
            - ca.log(ca.sumsqr(S) + 1e-300))


def _uses_null_space(model, form):
    if form not in (None, "direct", "null_space"):
        raise ValueError(f"form: {form!r}; allowed: None, 'direct', 'null_space'")
    return null_space_form(model) if form is None else form == "null_space"


def objective_function(model: Model, newton: bool, proximal: float = 0.0,
                       form: str | None = None) -> ca.Function:
    """(f, context..., f_anchor) -> log psi - proximal |(f - f_anchor)/span|^2, gradient[,
    Hessian], the context being ``psi_context``'s pieces at one posture."""
    f = ca.SX.sym("f", model.p)
    context = context_symbols(model, form)
    anchor = ca.SX.sym("f_anchor", model.p)
    log_psi = log_psi_of_f(model, f, context, form)
    if proximal:
        span = ca.DM([c.high - c.low for c in model.coefficients])
        log_psi = log_psi - proximal * ca.sumsqr((f - anchor) / span)
    if newton:
        hessian, gradient = ca.hessian(log_psi, f)
        outputs = [log_psi, gradient, hessian]
    else:
        outputs = [log_psi, ca.gradient(log_psi, f)]
    return ca.Function(f"{model.name}_log_psi", [f] + context + [anchor], outputs)


def improve(objective: ca.Function, f: ca.SX, context: list, low: ca.DM, high: ca.DM,
            steps: int, newton: bool, anchor: ca.SX | None = None) -> ca.SX:
    """``steps`` projected ascent steps on log psi, each the best of five candidates.

    Coefficients at a bound whose gradient points out of the box are held
    (Bertsekas' projected Newton): the Newton system is solved on the free
    ones only. Candidates: the Newton step at lengths 1, 1/2, 1/8 (where the
    reduced Hessian makes it an ascent direction), and the gradient step on
    the free coefficients scaled to a tenth and a fortieth of the box; each is
    projected onto the box and the best is kept if it improves. With
    ``newton`` false only the gradient candidates are tried, so that the cost
    is linear in the number of coefficients.
    """
    p = f.shape[0]
    span = ca.DM(high - low)
    eps = 1e-12 * span
    inputs = list(context) + [f if anchor is None else anchor]
    for _ in range(steps):
        if newton:
            value, gradient, hessian = objective(f, *inputs)
        else:
            value, gradient = objective(f, *inputs)
        held = ca.logic_or(ca.logic_and(f <= low + eps, gradient < 0),
                           ca.logic_and(f >= high - eps, gradient > 0))
        free = 1 - held
        gradient_free = free * gradient
        candidates = []
        if newton:
            reduced = ca.diag(free) @ hessian @ ca.diag(free) - ca.diag(held)
            step = ca.solve(-reduced + 1e-12 * ca.DM.eye(p), gradient_free)
            climbs = ca.logic_and(ca.dot(gradient_free, step) > 0,
                                  ca.dot(step, ca.mtimes(hessian, step)) < 0)
            step = ca.if_else(climbs, step, ca.DM.zeros(p))
            candidates += [length * step for length in (1.0, 0.5, 0.125)]
        direction = span * gradient_free / (ca.norm_inf(gradient_free) + 1e-300)
        candidates += [0.1 * direction, 0.025 * direction]
        best_f, best_value = f, value
        for move in candidates:
            candidate = ca.fmin(ca.fmax(f + move, low), high)
            candidate_value = objective(candidate, *inputs)[0]
            better = candidate_value > best_value
            best_f = ca.if_else(better, candidate, best_f)
            best_value = ca.if_else(better, candidate_value, best_value)
        f = best_f
    return f


def task_position_sx(model: Model, q: ca.SX, x: ca.SX) -> ca.SX:
    """x(q) as CasADi expressions: the forward map, else 4 Newton steps on F(x, q) = 0 from x."""
    fn = model.functions
    if model.has_forward:
        return fn["forward"](q)
    for _ in range(4):
        J_x, _ = fn["jacobians"](x, q)
        x = x - ca.solve(J_x, fn["closure"](x, q))
    return x
