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

from typing import TYPE_CHECKING

import numpy as np

from ..conditioning import conditioning_index_of_gram
from ..errors import PointFailure
from ..kernels.buffer import Kernel
from ..kernels.bundle import PointKernels
from ..kernels.point import PSI_FLOOR, baseline_point
from ..kernels.settings import BaselineRule, Iterations
from .base import PointResult, cached_function
from .batched import BatchedMethod, BatchOptions
from .registry import register

if TYPE_CHECKING:
    from ..model import Model
    from .base import SolverSettings


class Baseline(BatchedMethod):
    """A classic solver: no constraint rows, no coefficients."""

    uses_coefficients = False
    default_hold = None
    holds_level = False
    rule = ""

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        s = settings
        # Every setting the point function depends on.
        rmc = Iterations(s.tolerance, BatchOptions().unroll)
        rule = BaselineRule(cls.rule, s.damping, s.adaptive_damping, s.nullspace_gain or 0.0,
                        s.nullspace_objective)
        return [cached_function(model, ("baseline", rmc, rule),
                                lambda: baseline_point(model, rmc, rule))]

    def __init__(self, model: Model, settings: SolverSettings):
        super().__init__(model, settings)
        options = BatchOptions()
        point, = self.kernel_functions(model, settings)
        self.kernels = PointKernels(point, options.chunk, settings.compile,
                                    wait=settings.compile_wait)
        if self.rule == "nullspace":
            # The secondary step belongs to a point's first iteration: a point that needs
            # more than one call goes on with the pseudoinverse steps alone (interpreted:
            # it runs only for such points).
            self.resume = Kernel(baseline_point(
                model, Iterations(settings.tolerance, options.unroll),
                BaselineRule("pinv", settings.damping, False, 0.0, settings.nullspace_objective)))

    @property
    def ci_matrix(self) -> str:
        return "J_q J_q^T + lambda^2 I" if self.rule == "dls" else "J_q"

    def _ci(self, G, lam2):
        """The CI of the matrix this method inverts, from G = J_q J_q^T and lambda^2: of J_q
        (pinv, nullspace) or of G + lambda^2 I (dls)."""
        if self.rule == "dls":
            eig = np.linalg.eigvalsh(G)
            return float((eig[0] + lam2) / (eig[-1] + lam2))
        return float(conditioning_index_of_gram(G))

    def ci_at(self, q: np.ndarray, x: np.ndarray, f: np.ndarray) -> float:
        _, J_q, _ = self.model.linearize(x, q)
        G = J_q @ J_q.T
        lam2 = 0.0
        if self.rule == "dls":
            # lambda^2 as the point kernel's damping_squared gives it (aej.kernels.point)
            lam2 = self.settings.damping ** 2
            if self.settings.adaptive_damping:
                m = len(G)
                ratio = float(np.linalg.det(G) / (np.trace(G) / m) ** (m - 1)) / lam2
                lam2 = lam2 * (1 - ratio) if ratio < 1 else 0.0
        return self._ci(G, lam2)

    def _cis(self, G, lam2):
        """``_ci`` of each of a chunk's matrices G (count, m, m) at once, with the same
        arithmetic (one matrix at a time where one is not finite)."""
        if not np.isfinite(G).all():
            return [self._ci(g, float(damping)) for g, damping in zip(G, lam2)]
        if self.rule == "dls":
            eig = np.linalg.eigvalsh(G)
            return ((eig[:, 0] + lam2) / (eig[:, -1] + lam2)).tolist()
        return conditioning_index_of_gram(G).tolist()

    def _chunk_results(self, out, count):
        m = self.model.m
        ci = self._cis(out.G[:, :count].T.reshape(count, m, m), out.lambda2[0, :count])
        return [PointResult(out.q_next[:, j].copy(), out.x_next[:, j].copy(),
                            out.f_next[:, j].copy(), ci[j], int(out.iterations[0, j]),
                            float(out.residual[0, j]))
                for j in range(count)]

    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        out, good = self.solve_chunk(q, f_previous, x, k)
        kept = self._kept(out, good, k, f_previous)
        if kept is not None:
            return kept
        psi = out.psi_min[0, 0]
        reason = ("J_q loses rank on the way" if not psi > PSI_FLOOR else
                  f"no convergence in {self.settings.max_iterations} iterations"
                  if np.isfinite(out.residual[0, 0]) else "a non-finite value was produced")
        q_reached = out.q_next[:, 0]
        raise PointFailure(f"{self.name}: {reason}",
                           q_reached if np.isfinite(q_reached).all() else q,
                           int(out.iterations[0, 0]))


@register("pinv")
class Pinv(Baseline):
    rule = "pinv"


@register("dls")
class Dls(Baseline):
    rule = "dls"


@register("nullspace")
class Nullspace(Baseline):
    rule = "nullspace"
