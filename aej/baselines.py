"""The classic resolved-motion solvers, in the same driver and compiled the same way.

Each iteration solves J_q dq = J_x (target - x(q)) for the joint step, with
G = J_q J_q^T:
- ``pinv``: dq = J_q^+ e = J_q^T G^-1 e, the Moore-Penrose pseudoinverse;
- ``dls``: dq = J_q^T (G + lambda^2 I)^-1 e, damped least squares. With
  ``adaptive_damping`` the damping grows as sigma_min falls below ``damping``:
  lambda^2 = damping^2 (1 - (s/damping)^2) for s < damping, else 0, with the
  estimate s^2 = det G / (tr G / m)^(m-1) of sigma_min^2;
- ``nullspace``: pseudoinverse plus the gradient of a secondary objective w(q)
  projected into the null space, dq = J_q^+ e + gain (I - J_q^+ J_q) grad w in the
  first iteration of each point (then plain pseudoinverse steps), with w the log
  of the manipulability sqrt(det G) or the smooth CI measure psi of J_q; the
  secondary step is capped at MAX_SECONDARY_STEP per joint.
They stop, like the extended-Jacobian methods, when max|dq| <= tolerance. The CI
each reports is that of the matrix it inverts: J_q for pinv and nullspace,
G + lambda^2 I for dls.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .adaptive import (PSI_FLOOR, AdaptiveOptions, BatchedMethod, Kernels, accepted_prefix,
                       log_psi_sx, task_position_sx)
from .integrate import PointFailure
from .methods import PointResult

MAX_SECONDARY_STEP = 0.05


def baseline_function(model, rule, tolerance, unroll, damping, adaptive_damping, gain, objective):
    """Per-point kernel with the interface of the adaptive one, plus ``G`` and ``lambda2``."""
    n, m, p = model.n, model.m, model.p
    fn = model.functions
    q0, f0 = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)

    def position(q, x):
        return task_position_sx(model, q, x)

    def damping_squared(G):
        if rule != "dls":
            return ca.SX(0)
        if not adaptive_damping:
            return ca.SX(damping ** 2)
        estimate = ca.det(G) / (ca.trace(G) / m) ** (m - 1)
        ratio = estimate / damping ** 2
        return ca.if_else(ratio < 1, damping ** 2 * (1 - ratio), 0)

    gradient = None
    if rule == "nullspace":
        q_sym = ca.SX.sym("q_w", n)
        x_w = position(q_sym, x_guess)
        _, J_w = fn["jacobians"](x_w, q_sym)
        G_w = ca.mtimes(J_w, J_w.T)
        if objective == "manipulability":
            # log of the manipulability sqrt(det G): the same maximizer, a gradient
            # free of the Jacobian's scale
            w = 0.5 * ca.log(ca.fmax(ca.det(G_w), 0) + 1e-300)
        else:
            w = log_psi_sx(J_w.T)[1] if m <= n else log_psi_sx(J_w)[1]
        gradient = ca.Function("grad_w", [q_sym, x_guess], [ca.gradient(w, q_sym)])

    q, x = q0, x_guess
    active, iterations, psi_min = ca.SX(1), ca.SX(0), ca.SX(1)
    for iteration in range(unroll):
        x = position(q, x)
        J_x, J_q = fn["jacobians"](x, q)
        G = ca.mtimes(J_q, J_q.T)
        lam2 = damping_squared(G)
        M = G + lam2 * ca.DM.eye(m)
        _, psi, _ = log_psi_sx(M)
        psi_min = ca.if_else(active, ca.fmin(psi_min, psi), psi_min)
        dq = ca.mtimes(J_q.T, ca.solve(M, ca.mtimes(J_x, target - x)))
        if gradient is not None and iteration == 0:
            # once per point, as a discrete-time gradient projection; the next
            # iterations converge onto the target with the pseudoinverse
            g = gradient(q, x)
            projected = gain * (g - ca.mtimes(J_q.T, ca.solve(G, ca.mtimes(J_q, g))))
            size = ca.mmax(ca.fabs(projected))
            dq = dq + projected * ca.fmin(1, MAX_SECONDARY_STEP / (size + 1e-300))
        q = q + active * dq
        iterations = iterations + active
        active = active * (ca.mmax(ca.fabs(dq)) > tolerance)
    x = position(q, x)
    _, J_q = fn["jacobians"](x, q)
    G = ca.mtimes(J_q, J_q.T)
    lam2 = damping_squared(G)
    residual = ca.norm_2(fn["closure"](target, q))
    return ca.Function(f"{model.name}_{rule}_point", [q0, f0, x_guess, target],
                       [q, f0, x, ca.SX(0), iterations, 1 - active, psi_min, residual,
                        ca.reshape(G, m * m, 1), lam2],
                       ["q", "f", "x_guess", "target"],
                       ["q_next", "f_next", "x_next", "ci", "iterations", "converged", "psi_min",
                        "residual", "G", "lambda2"])


class Baseline(BatchedMethod):
    """A classic solver: no constraint rows, no coefficients."""

    uses_coefficients = False
    rule = ""

    def __init__(self, model, settings, options=None):
        super().__init__(model, settings)
        self.options = options or AdaptiveOptions(compile=settings.compile)
        function = baseline_function(model, self.rule, settings.tolerance, self.options.unroll,
                                     settings.damping, settings.adaptive_damping,
                                     settings.nullspace_gain or 0.0, settings.nullspace_objective)
        self.kernels = Kernels.from_function(function, self.options)

    def _chunk_results(self, out, count):
        m = self.model.m
        results = []
        for j in range(count):
            G = out[8][:, j].reshape(m, m)
            lam2 = float(out[9][0, j])
            eig = np.linalg.eigvalsh(G)
            if self.rule == "dls":
                ci = (eig[0] + lam2) / (eig[-1] + lam2)
            else:
                ci = float(np.sqrt(max(eig[0], 0.0) / eig[-1])) if eig[-1] > 0 else 0.0
            results.append(PointResult(out[0][:, j].copy(), out[2][:, j].copy(),
                                       out[1][:, j].copy(), float(ci), int(out[4][0, j]),
                                       float(out[7][0, j])))
        return results

    def solve_points(self, q, x, k, f_previous):
        count = min(self.kernels.chunk_size, len(self.targets) - k)
        out = self.kernels.run(self.kernels.chunk, q, f_previous, x, self.targets[k:k + count])
        kept = self._kept(out, accepted_prefix(out, count), k)
        if kept is not None:
            return kept
        psi = out[6][0, 0]
        reason = ("J_q loses rank on the way" if not psi > PSI_FLOOR else
                  f"no convergence in {self.settings.max_iterations} iterations"
                  if np.isfinite(out[7][0, 0]) else "a non-finite value was produced")
        raise PointFailure(f"{self.name}: {reason}", out[0][:, 0] if np.isfinite(out[0][:, 0]).all()
                           else q, int(out[4][0, 0]))


class Pinv(Baseline):
    name = rule = "pinv"


class Dls(Baseline):
    name = rule = "dls"


class Nullspace(Baseline):
    name = rule = "nullspace"
