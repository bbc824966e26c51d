"""``adaptive``, steered (the default): every point a function of the posture it starts from.

One call of a compiled CasADi kernel (``aej.kernels.point.steered_point``) takes the
coefficients that maximize the CI there (the best candidate of the box against the previous
ones improved, then projected Newton steps), moves the self-motion up the conditioning
measure by at most the joint motion the target step asks for, and solves the point at
position level. The run is then a dynamical system of the posture alone: nearby starts are
drawn to the same joint path, and on a closed path to the same periodic orbit, where the
period lock (``aej.methods.lock``, join) holds it exactly; a run not seen back by the end of
its first lap after a period is closed onto the period it has just run
(``aej.kernels.point.blend_point``). Fallbacks, in order: the step split into 2, 4, ...
sub-steps, then plain RMC with the previous and with the fixed coefficients.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dataclasses

import numpy as np

if TYPE_CHECKING:
    import casadi as ca

    from ..model import Model
    from .adaptive_options import AdaptiveOptions, Steering
    from .base import SolverSettings

from ..kernels.bundle import accepted_prefix
from ..kernels.point import blend_point, steered_point
from ..kernels.settings import Coefficients, Iterations, SelfMotion
from ..limits import OUT_OF_REACH, OUTSIDE, REACHED_ELSEWHERE
from .adaptive_common import AdaptiveCommon
from .adaptive_options import global_candidates, steering


class SteeredAdaptive(AdaptiveCommon):
    """``adaptive`` with ``steer: true`` at position level."""

    joins = True

    def _setup(self, options):
        super()._setup(options)
        self.steering = steering(self.model, options)

    @classmethod
    def _point_function(cls, model: Model, settings: SolverSettings,
                        options: AdaptiveOptions) -> ca.Function:
        return steered_kernel_point(model, settings.tolerance, options)

    @classmethod
    def _held_steps(cls, options: AdaptiveOptions) -> tuple[int, float]:
        return options.final_steps, 0.0

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: object | None = None) -> None:
        super().begin(targets, q0, path)
        if q0 is not None:
            # The first point has no coefficients of its own: it starts from the box's best
            # at the start posture, chosen here, before the run.
            self.run.fallbacks["global_pass"] += 1
            self.run.first_f = self.global_pass(q0, self.model.task_position(q0, self.targets[0]),
                                            self.model.fixed_coefficients())[0]

    def _starts(self, q, x, k, f_previous):
        # The kernel ranks the box itself at every point; the first point starts from the
        # box's best at the start posture too.
        starts = [np.array(f_previous, dtype=float)]
        if k == 0 and self.run.first_f is not None:
            starts = [self.run.first_f] + starts
        return starts

    def widened(self, failure: dict) -> SteeredAdaptive | None:
        return widened_at_limits(self, failure) or slowed_when_stranded(self, failure)

    def _fallback_order(self):
        # The fallbacks that keep the method's own kernel come first (its point is a function
        # of the posture); plain RMC with other coefficients last.
        return (self._split, self._plain)

    @classmethod
    def _closing_point(cls, model: Model, settings: SolverSettings,
                       options: AdaptiveOptions) -> ca.Function:
        """The closing's point (``blend_point``)."""
        o = options
        return blend_point(model, Iterations(settings.tolerance, o.unroll),
                           Coefficients(o.coefficient_steps, o.newton_limit,
                                        candidates=global_candidates(model, o)),
                           self_motion(steering(model, o), o))

    def _closing(self, q, x, k, f_previous):
        """Points from ``k`` on a steered run's closing onto its record (``aej.methods.lock``)."""
        span = self.chunk_span(self.closing_kernels)
        # A chain of exactly ``count`` points (``ChunkSpan.count``: the longest that fits).
        count = span.count(min(len(self.targets) - k, self.run.lock.closing_left(k)))
        f, q_record, w = self.run.lock.aim(range(k, k + count))
        out = self.closing_kernels.spans[count].named(q, f_previous, x, f.T, q_record.T, w[None, :],
                                             self.targets[k:k + count].T)
        good = accepted_prefix(out, count, self.settings.max_iterations)
        span.done(good, count)
        if good:
            return self._chunk_results(out, good)
        # The first point stopped short: go on to the same levels with the same coefficients
        # (levels_point at w = 1).
        return self._to_level(out, out.f_next[:, 0], out.level[:, 0], k)



LIMIT_MARGIN_STEP = 0.1     # how much wider the near-limit barrier grows for a new run
LIMIT_MARGIN_MAX = 0.45     # steer_limit_margin's largest value


def widened_at_limits(method: SteeredAdaptive, failure: dict) -> SteeredAdaptive | None:
    """``SteeredAdaptive.widened``: where a run stopped at the joint limits (the driver's
    guard found no posture inside them near the robot's) at a target that some posture
    inside them reaches, the same method with its near-limit barrier a tenth of the range
    wider, while it may widen."""
    o = method.options
    reason = str((failure or {}).get("reason", ""))
    if (not reason.startswith(OUTSIDE) or OUT_OF_REACH in reason
            or o.steer_limits or not 0 < o.steer_limit_margin < LIMIT_MARGIN_MAX):
        return None
    margin = min(round(o.steer_limit_margin + LIMIT_MARGIN_STEP, 10), LIMIT_MARGIN_MAX)
    wider = type(method)(method.model, method.settings,
                         dataclasses.replace(o, steer_limit_margin=margin))
    wider.variant = f"a near-limit barrier of {margin:g} of the range"
    return wider


def self_motion(steering: Steering, options: AdaptiveOptions) -> SelfMotion:
    """What the kernels' self-motion climbs: the resolved ``steering`` and the limits'
    term (``limit_term``)."""
    return SelfMotion(steering.measure, steering.speed, limit_term(options), steering.task,
                      steering.task_weight)


SLOWER = 0.75               # a stranded run's next self-motion speed, of its own
SLOWEST = 0.5               # no slower than this


def slowed_when_stranded(method: SteeredAdaptive, failure: dict) -> SteeredAdaptive | None:
    """``SteeredAdaptive.widened``, after ``widened_at_limits``: where a run stopped at a
    target that a posture inside the limits reaches, though not from the robot's (the
    self-motion has carried it where the path leaves its reach), the same method with the
    self-motion three quarters as fast, while it is faster than ``SLOWEST``: a slower
    self-motion trades some of the conditioning it climbs for the room to come back."""
    reason = str((failure or {}).get("reason", ""))
    speed = method.steering.speed
    if reason.startswith(OUTSIDE) or REACHED_ELSEWHERE not in reason or speed <= SLOWEST:
        return None
    slower = max(round(speed * SLOWER, 10), SLOWEST)
    again = type(method)(method.model, method.settings,
                         dataclasses.replace(method.options, steer_speed=slower))
    again.variant = f"the self-motion at speed {slower:g}"
    return again


def limit_term(options: AdaptiveOptions) -> bool | float:
    """The limits' term of the steering measure (``steering_measure``'s ``limits``): True for
    the full barrier (``steer_limits``), else the near-limit margin, False where it is 0."""
    return options.steer_limits or options.steer_limit_margin or False


def steered_kernel_point(model: Model, tolerance: float,
                         options: AdaptiveOptions) -> ca.Function:
    """The steered per-point kernel function (``aej.export`` writes it as C)."""
    o = options
    return steered_point(model, Iterations(tolerance, o.unroll),
                         Coefficients(o.coefficient_steps, o.newton_limit, o.final_steps,
                                      candidates=global_candidates(model, o)),
                         self_motion(steering(model, o), o))
