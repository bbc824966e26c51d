"""``adaptive`` with ``steer: false`` (or at velocity level): the warm-started search.

Up to ``unroll`` resolved-motion iterations, and before each of the first ones a few
projected Newton steps on the coefficients f at the current iterate, warm-started from the
previous point's f (``aej.kernels.point.extended_jacobian_point``). At the first point (and
wherever the CI falls below ``global_below`` times the best reached so far, at most once per
``cooldown`` points) a global pass ranks coefficient candidates over the box, nearest the
previous ones first among the near-best, and a lookahead follows the next ``lookahead``
points from each of the best few: the one with the highest mean CI there is taken. Its GCI
can be higher than the steered method's, but it is chaotic in the start: where the run goes
is decided by the history of these choices. On a closed path its lock records the second
period and blends onto it (``aej.methods.lock``). Fallbacks, in order: the global
candidates, plain RMC with the previous and with the fixed coefficients, then the step split
into sub-steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..kernels.point import extended_jacobian_point
from ..kernels.settings import Coefficients, Iterations
from .adaptive_common import AdaptiveCommon

if TYPE_CHECKING:
    import casadi as ca

    from ..model import Model
    from .adaptive_options import AdaptiveOptions
    from .base import SolverSettings


class SearchAdaptive(AdaptiveCommon):
    """``adaptive`` with ``steer: false``, or at velocity level."""

    steering = None

    @classmethod
    def _point_function(cls, model: Model, settings: SolverSettings,
                        options: AdaptiveOptions) -> ca.Function:
        return search_kernel_point(model, settings.tolerance, options, cls.hold_for(settings))

    def _lookahead_length(self):
        return self.options.lookahead if self.options.coefficient_steps else 0

    @classmethod
    def _held_steps(cls, options: AdaptiveOptions) -> tuple[int, float]:
        return (options.final_steps if options.coefficient_steps else 0), options.proximal

    def _kept_count(self, out, good, k):
        return self._up_to_low(out, good, k)

    def _up_to_low(self, out, good, k):
        """The search: how many of a chunk's ``good`` points to keep when the CI falls low
        (up to the low point; the global pass comes at the next one)."""
        o = self.options
        ci = (out.ci[0, :good] if self.exact_ci
              else np.array([r.ci for r in self._chunk_results(out, good)]))
        # "low" is relative to the best CI this path has reached: robots whose CI is
        # small by nature (mixed units, say) are not searched again at every point.
        self.run.best_ci = max(self.run.best_ci, float(np.max(ci, initial=0.0)))
        low = np.flatnonzero(ci < o.global_below * self.run.best_ci)
        low = low[low + k >= self.run.quiet_until]
        if low.size:
            self.run.pass_due = True
            return int(low[0]) + 1
        return good


    def _starts(self, q, x, k, f_previous):
        # A global pass: the near-best candidates, then the previous coefficients.
        self.run.fallbacks["global_pass"] += 1
        return (self.global_pass(q, x, f_previous, self.options.lookahead_candidates)
                + [np.array(f_previous, dtype=float)])

    def _fallback_order(self):
        return (self._from_candidates, self._plain, self._split)

    def _substep_starts(self, q, x, f):
        return self.global_pass(q, x, f, 3)


def search_kernel_point(model: Model, tolerance: float, options: AdaptiveOptions,
                        hold: str) -> ca.Function:
    """The search's per-point kernel function (``aej.export`` writes it as C)."""
    o = options
    return extended_jacobian_point(
        model, Iterations(tolerance, o.unroll),
        Coefficients(o.coefficient_steps, o.newton_limit, o.final_steps, o.proximal,
                     o.improve_iterations), hold)
