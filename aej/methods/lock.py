"""Coefficients and constraint levels locked to the period of a closed path.

On a closed path an extended Jacobian repeats its joints only if the
constraint surface it holds, h_f(q) = c, comes back with the path: the
coefficients and the levels must become functions of the path's phase, not
of its history. With the path's period P (targets i and i + P are equal, see
``aej.paths``), ``PeriodLock`` makes them so by repetition:

- the first ``after`` periods are the method's own transient, and the next,
  points [T, T + P), its own (free) run, kept as the record;
- over the next B points (one lap, or P where that is shorter) the joints join
  the path they followed one period earlier: the coefficients move from the
  last free ones to those used one period earlier, f_k = (1 - w) f_(T+P-1) +
  w f_(k-P), and the lower rows of each RMC step aim at the levels of that
  earlier posture, (1 - w) h_f(q_(k-1)) + w h_f(q_(k-P)) - h_f(q), with w rising
  from 0 to 1 along a raised cosine, so the drift of the recorded period is
  spread over B points instead of taken in one step;
- from P + B on, f_k = f_(k-P) and the levels are h_f(q_(k-P)): the same
  equations at the same target, and Newton starts from the posture they had one
  period earlier (their root), so it stays on that root even where the first
  period took a large step. Every posture from point B on is repeated one period
  later (to rounding), and the joint path stays continuous: the periodic orbit
  is the first period's run, joined at its end to its beginning by the blend.

A blend point that cannot be reached is solved by the free method, and the blend
starts again from the next point (at most ``MAX_RESTARTS`` times, then the lock
is given up and the method runs free).
"""

from __future__ import annotations

import math

import numpy as np

MAX_RESTARTS = 4


class PeriodLock:
    def __init__(self, path, model, points, after=1):
        self.model = model
        self.period = path.period
        lap = path.lap if path.lap is not None else path.period
        self.blend = max(1, int(math.ceil(min(lap, path.period or 0))))
        self.record_start = after * (self.period or 0)
        self.blend_start = self.record_start + (self.period or 0)
        self.usable = self.period is not None and points > self.blend_start
        self.f, self.q = {}, {}
        self.restarts = 0
        self.abandoned_at = None

    def restart(self, k):
        """Point ``k`` of the blend was not reached: blend again from the next point."""
        if self.restarts >= MAX_RESTARTS:
            self.abandoned_at = k
        self.restarts += 1
        self.blend_start = k + 1

    def observe(self, k, f, q):
        """Keep point ``k``'s coefficients and posture (the schedule repeats them).

        Only the last period is kept (the points from k + 1 on are scheduled from the
        points from k + 1 - P on), and the coefficients the blend starts from."""
        if k >= self.record_start:
            self.f[k], self.q[k] = np.asarray(f, dtype=float), np.asarray(q, dtype=float)
            old = k - self.period
            if old >= self.record_start:
                del self.q[old]
                if old != self.blend_start - 1:
                    del self.f[old]

    def scheduled(self, k):
        return self.usable and self.abandoned_at is None and k >= self.blend_start

    def weight(self, k):
        s = min(1.0, (k - self.blend_start + 1) / self.blend)
        return 0.5 * (1.0 - math.cos(math.pi * s))

    def schedule(self, indices):
        """Coefficients, target levels h_f(q_(k-P)) and weights w for ``indices``.

        ``indices`` may run at most one period ahead of the points kept."""
        P = self.period
        last = self.f[self.blend_start - 1]
        f, levels, weights = [], [], []
        for k in indices:
            w = self.weight(k)
            coefficients = (1.0 - w) * last + w * self.f[k - P] if w < 1.0 else self.f[k - P]
            f.append(coefficients)
            levels.append(self.model.constraints(self.q[k - P], coefficients))
            weights.append(w)
        return np.array(f), np.array(levels), np.array(weights)

    def recorded_posture(self, k):
        """The posture one period before point ``k``."""
        return self.q[k - self.period]

    def report(self):
        return {"period": self.period, "record": [self.record_start,
                                                  self.record_start + self.period],
                "blend_points": self.blend,
                "locked_from_point": (None if not self.usable or self.abandoned_at is not None
                                      else self.blend_start + self.blend),
                "blend_restarts": min(self.restarts, MAX_RESTARTS),
                "abandoned_at": self.abandoned_at}
