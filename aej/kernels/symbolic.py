"""CasADi SX pieces that the point kernels are composed from.

- ``conditioning_matrix_sx``: the matrix whose CI a method maximizes, J_eq
  (Eq. 3) or, where the robot names joints to eliminate, the Schur complement
  S = J_q[:, b] - J_q[:, a] H_a^-1 H_b (the paper's Eq. 31 up to a factor).
- ``log_psi_sx``: psi = k det(S^T S)^(1/k) / tr(S^T S), the ratio of the
  geometric to the arithmetic mean of the squared singular values. It is
  smooth, 1 exactly where CI = 1 and 0 exactly where CI = 0; for k = 2 it
  equals 2 CI / (1 + CI^2), so its maximizer is exactly the CI's.
- ``objective_function`` and ``improve``: projected ascent steps on log psi
  over the coefficient box.
- ``task_position_sx``: x(q), from the forward map or by Newton on F(x, q) = 0.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def conditioning_matrix_sx(model, J_q, H):
    if not model.eliminate:
        return ca.vertcat(J_q, H)
    a, b = list(model.eliminate), list(model.keep)
    return J_q[:, b] - ca.mtimes(J_q[:, a], ca.solve(H[:, a], H[:, b]))


def log_psi_sx(S):
    """(log psi(S), psi(S), the exact CI where k <= 2, else psi)."""
    k = S.shape[0]
    trace = ca.sumsqr(S)
    if k == 1:
        return ca.SX(0.0), ca.SX(1.0), ca.SX(1.0)
    if k <= 3:
        log_det_sq = ca.log(ca.det(S) ** 2 + 1e-300)
    else:
        _, R = ca.qr(S)
        log_det_sq = ca.sum1(ca.log(ca.diag(R) ** 2 + 1e-300))
    log_psi = np.log(k) + log_det_sq / k - ca.log(trace + 1e-300)
    psi = ca.exp(log_psi)
    if k == 2:
        det = ca.det(S)
        sigma_max_sq = (trace + ca.sqrt(ca.fmax(trace ** 2 - 4 * det ** 2, 0))) / 2
        ci = ca.fabs(det) / (sigma_max_sq + 1e-300)
    else:
        ci = psi
    return log_psi, psi, ci


def rows_matrix(rows, f):
    """dh/dq = A_0 + sum_j f_j A_j."""
    H = rows[0]
    for j in range(f.shape[0]):
        H = H + f[j] * rows[j + 1]
    return H


def constraint_rows(model, q):
    """A_0(q) .. A_p(q) as a list."""
    rows = model.functions["constraint_rows"](q)
    return list(rows) if isinstance(rows, (list, tuple)) else [rows]


def symbols(model):
    """Fresh symbols f (p), J_q (m x n) and A_0..A_p (r x n each)."""
    f = ca.SX.sym("f", model.p)
    J_q = ca.SX.sym("J_q", model.m, model.n)
    rows = [ca.SX.sym(f"A_{k}", model.r, model.n) for k in range(model.p + 1)]
    return f, J_q, rows


def coefficient_box(model):
    return (ca.DM([c.low for c in model.coefficients]),
            ca.DM([c.high for c in model.coefficients]))


def objective_function(model, newton, proximal=0.0):
    """(f, J_q, A_0..A_p, f_anchor) -> log psi - proximal |(f - f_anchor)/span|^2, gradient[, Hessian]."""
    f, J_q, rows = symbols(model)
    anchor = ca.SX.sym("f_anchor", model.p)
    log_psi, _, _ = log_psi_sx(conditioning_matrix_sx(model, J_q, rows_matrix(rows, f)))
    if proximal:
        span = ca.DM([c.high - c.low for c in model.coefficients])
        log_psi = log_psi - proximal * ca.sumsqr((f - anchor) / span)
    rows = rows + [anchor]
    if newton:
        hessian, gradient = ca.hessian(log_psi, f)
        outputs = [log_psi, gradient, hessian]
    else:
        outputs = [log_psi, ca.gradient(log_psi, f)]
    return ca.Function(f"{model.name}_log_psi", [f, J_q] + rows, outputs)


def improve(objective, f, J_q, rows, low, high, steps, newton, anchor=None):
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
    rows = list(rows) + [f if anchor is None else anchor]
    for _ in range(steps):
        if newton:
            value, gradient, hessian = objective(f, J_q, *rows)
        else:
            value, gradient = objective(f, J_q, *rows)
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
            candidate_value = objective(candidate, J_q, *rows)[0]
            better = candidate_value > best_value
            best_f = ca.if_else(better, candidate, best_f)
            best_value = ca.if_else(better, candidate_value, best_value)
        f = best_f
    return f


def task_position_sx(model, q, x):
    """x(q) as CasADi expressions: the forward map, else 4 Newton steps on F(x, q) = 0 from x."""
    fn = model.functions
    if model.has_forward:
        return fn["forward"](q)
    for _ in range(4):
        J_x, _ = fn["jacobians"](x, q)
        x = x - ca.solve(J_x, fn["closure"](x, q))
    return x
