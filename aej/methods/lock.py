"""Coefficients and constraint levels locked to the period of a closed path.

On a closed path an extended Jacobian repeats its joints only if the
constraint surface it holds, h_f(q) = c, comes back with the path: the
coefficients and the levels must become functions of the path's phase, not
of its history. With the path's period P (targets i and i + P are equal, see
``aej.paths``), ``PeriodLock`` makes them so by repetition: from the point it
locks at, f_k = f_(k-P) and the levels are h_f(q_(k-P)), the same equations at
the same target, and Newton starts each point from the posture it had one
period earlier (its root), so it stays on that root even where the earlier
period took a large step. Every posture from the lock on repeats, to rounding,
the posture one period earlier. How the run is joined to its record:

- ``join`` (a run whose self-motion settles by itself, ``adaptive`` steered):
  the record is the last P points, always. The lock takes hold at the first
  point k >= P at which the run has come back to itself: the posture at k - 1
  is within ``join_within`` (the largest joint step of the path's first lap) of
  the posture one period earlier. The join then moves the joints by at most one
  more such step. A run that has not come back to itself by point D is closed
  instead: D = L + P (L the lap, rounded down), or N - 2 L (N the points, but not
  before P) where the path is too short for its last lap to repeat the one before
  it otherwise. Over the next L points it comes onto the period it has just run,
  [D - P, D), the lower rows of each RMC step
  aiming at (1 - w) (h_f(q_(k-1)) + s w_sm) + w h_f(q_(k-P)) (the steered
  self-motion's levels, moving to the record's) with w rising along a raised
  cosine, and the coefficients chosen at each posture of the way as the steered
  point chooses them, with those of the record as one more warm start
  (``aej.kernels.point.blend_point``). At w = 1 the posture is the record's, so
  every posture from point D + L - 1 - P on is repeated a period later (2 L - 1
  at D = L + P). (Moving the coefficients instead, as below, or taking the
  record's at postures not yet the record's, took the paper's circle down to a
  CI of 0.1 in the closing lap.)
- blend (a run that does not settle by itself, ``adaptive`` with its global
  passes): the first ``after`` periods are the run's transient and the next,
  points [T, T + P), its record. Over the next B points (one lap, or P where
  that is shorter) the joints join the path they followed one period earlier:
  the coefficients move from the last free ones to those used one period
  earlier, f_k = (1 - w) f_(T+P-1) + w f_(k-P), and the lower rows of each RMC
  step aim at the levels of that earlier posture, (1 - w) h_f(q_(k-1)) +
  w h_f(q_(k-P)) - h_f(q), with w rising from 0 to 1 along a raised cosine, so
  the drift of the recorded period is spread over B points instead of taken in
  one step. The periodic orbit is the recorded period, joined at its end to its
  beginning by the blend.

A locked or blended point that cannot be reached is solved by the free method,
and the lock starts again from the next point (at most ``MAX_RESTARTS`` times,
then the lock is given up and the method runs free).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import math

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Iterable

    from ..model import Model
    from ..paths import TaskPath

MAX_RESTARTS = 4


class Aim(NamedTuple):
    """Where a closing's points go (``PeriodLock.aim``), a row a point."""

    f: np.ndarray           # the record's coefficients at each point's target
    q_record: np.ndarray    # the record's postures there
    w: np.ndarray           # how far onto the record, 0 to 1


class Schedule(NamedTuple):
    """The locked points' equations (``PeriodLock.schedule``), a row a point."""

    f: np.ndarray           # the coefficients
    levels: np.ndarray      # the constraint levels the lower rows aim at, h_f(q_(k-P))
    w: np.ndarray           # how far from the free run's levels onto those, 0 to 1
    roots: np.ndarray       # the postures q_(k-P) Newton starts from once locked


class PeriodLock:
    def __init__(self, path: TaskPath, model: Model, points: int, after: int = 1,
                 join: bool = False):
        self.model = model
        self.period = path.period
        self.join = join
        lap = path.lap if path.lap is not None else path.period
        self.lap = max(1, int(math.ceil(min(lap, path.period or 0))))
        # A steered run's closing: L points, from L + P on, so that it ends within two laps.
        self.closing_points = max(1, int(math.floor(min(lap, path.period or 0))))
        self.record_start = 0 if join else after * (self.period or 0)
        self.usable = self.period is not None and points > self.record_start + self.period
        self.join_within = 0.0          # the first lap's largest joint step (join)
        self.f, self.q = {}, {}
        self.restarts = 0
        self.abandoned_at = None
        if join:
            # A lap after a period to come back by itself, but closed early enough that the
            # path's last lap repeats the one before it where the path is long enough.
            period = self.period or 0
            self._seek(max(period, min(self.closing_points + period, points - 2 * self.closing_points)))
        else:
            self._blend_from(self.record_start + (self.period or 0))

    def _seek(self, deadline):
        """Look for the run's return to itself until ``deadline``, then close it."""
        self.blend_start, self.blend, self.blending = None, 1, False
        self.deadline = deadline

    def _blend_from(self, k):
        """Blend (steered: close) over a lap from point ``k`` onto the period before it."""
        self.blend_start, self.blending = k, True
        self.blend = self.closing_points if self.join else self.lap
        self.deadline = None

    def restart(self, k: int) -> None:
        """Point ``k`` of the lock was not reached: lock again from the next point."""
        if self.restarts >= MAX_RESTARTS:
            self.abandoned_at = k
        self.restarts += 1
        if self.join:
            self._seek(k + 1 + self.closing_points)     # look for the return again, for a lap
        else:
            self._blend_from(k + 1)

    def observe(self, k: int, f: np.ndarray, q: np.ndarray) -> None:
        """Keep point ``k``'s coefficients and posture (the schedule repeats them).

        Only the last two periods are kept (the points from k + 1 on are scheduled from
        the points from k + 1 - P on), and the coefficients a blend starts from. Observing
        a point again replaces its record."""
        q = np.asarray(q, dtype=float)
        if self.join and k >= 1 and k <= self.lap and k - 1 in self.q:
            self.join_within = max(self.join_within, float(np.max(np.abs(q - self.q[k - 1]))))
        if k >= self.record_start:
            self.f[k], self.q[k] = np.asarray(f, dtype=float), q
            old = k - self.period
            if self.blend_start is None and old >= self.record_start and old in self.q:
                if float(np.max(np.abs(q - self.q[old]))) <= self.join_within:
                    self.blend_start = k + 1    # back to itself: locked from the next point
                elif k + 1 >= self.deadline:
                    self._blend_from(k + 1)     # not back by the deadline: blended
            # Two periods are kept: a point observed again (the driver moved it inside the
            # joint limits and solves the later points again) finds its record.
            older = old - self.period
            if older >= self.record_start:
                self.q.pop(older, None)
                if not self.blending or older != self.blend_start - 1:
                    self.f.pop(older, None)

    def scheduled(self, k: int) -> bool:
        return (self.usable and self.abandoned_at is None and self.blend_start is not None
                and k >= self.blend_start)

    def free_until(self, k: int) -> int | None:
        """How far the free run may go from ``k`` before the lock is due (None: no bound)."""
        if self.blend_start is not None and k < self.blend_start:
            return self.blend_start
        if self.blend_start is None and self.deadline is not None and k < self.deadline:
            return self.deadline
        return None

    def weight(self, k: int) -> float:
        s = min(1.0, (k - self.blend_start + 1) / self.blend)
        return 0.5 * (1.0 - math.cos(math.pi * s))

    def closing_at(self, k: int) -> bool:
        """Point ``k`` is on a steered run's closing (``aim`` says where it goes)."""
        return self.join and self.blending and self.weight(k) < 1.0

    def closing_left(self, k: int) -> int:
        """How many points of the closing are left from point ``k`` on (w < 1)."""
        return self.blend_start + self.blend - 1 - k

    def aim(self, indices: Iterable[int]) -> Aim:
        """The closing's points ``indices``: the coefficients and postures one period
        earlier at their targets (the record), and their weights w."""
        P = self.period
        return Aim(np.array([self.f[k - P] for k in indices]),
                   np.array([self.q[k - P] for k in indices]),
                   np.array([self.weight(k) for k in indices]))

    def schedule(self, indices: Iterable[int]) -> Schedule:
        """Coefficients, target levels h_f(q_(k-P)), weights w and the postures q_(k-P)
        (the roots Newton starts from once locked) for ``indices``.

        ``indices`` may run at most one period ahead of the points kept."""
        P = self.period
        last = self.f[self.blend_start - 1] if self.blending else None
        f, levels, weights, roots = [], [], [], []
        for k in indices:
            w = self.weight(k)
            coefficients = (1.0 - w) * last + w * self.f[k - P] if w < 1.0 else self.f[k - P]
            f.append(coefficients)
            levels.append(self.model.constraints(self.q[k - P], coefficients))
            weights.append(w)
            roots.append(self.q[k - P])
        return Schedule(np.array(f), np.array(levels), np.array(weights), np.array(roots))

    def report(self) -> dict:
        locked = (None if not self.usable or self.abandoned_at is not None
                  or self.blend_start is None
                  else self.blend_start + (self.blend if self.blending else 0))
        if self.blending:
            start = self.blend_start - self.period
        else:
            start = locked - self.period if locked is not None else self.record_start
        record = [start, start + (self.period or 0)]
        how = ("closed" if self.join else "blended") if self.blending else "returned"
        return {"period": self.period, "onto_record": how,
                "record": record, "blend_points": self.blend if self.blending else 0,
                "join_within": self.join_within if self.join else None,
                "locked_from_point": locked,
                "blend_restarts": min(self.restarts, MAX_RESTARTS),
                "abandoned_at": self.abandoned_at}
