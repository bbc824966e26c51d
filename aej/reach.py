"""Which targets of a path can be reached inside the joint limits at all (``aej-run --reach``).

A target is in reach where some posture inside the limits meets F(target, q) = 0. Each
target is tried by the bounded Newton on the closure (``aej.limits.bounded_closure``): first
from the posture that reached the target before it (the path is followed as a continuation,
so that a path in reach costs a few Newton steps a target), then, where that fails, from the
robot's ``home`` and ``REACH_STARTS`` seeded postures drawn inside the limits, the same for
every target. A target none of them reaches is reported out of reach, with the least |F|
found: a multi-start search is evidence, not proof, and a target reported in reach is
reached by a posture the check has in hand.

The check knows nothing of the method or of the steps between targets: a path whose every
target is in reach may still be impossible to follow continuously inside the limits (the
postures that reach two neighbours lie in different branches).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .limits import REACH_STARTS, bounded_closure, closest_within_limits, reach_starts

if TYPE_CHECKING:
    from .model import Model


@dataclass
class Reach:
    """Per target: whether a posture inside the limits reaches it, the least |F| found, and
    that posture."""

    reached: np.ndarray       # (N,) bool
    residual: np.ndarray      # (N,) |F| at the closest posture found
    q: np.ndarray             # (N, n) the closest posture found, inside the limits

    @property
    def out_of_reach(self) -> list[int]:
        """The points (0-based) no posture inside the limits was found to reach."""
        return [int(k) for k in np.flatnonzero(~self.reached)]

    def record(self) -> dict:
        """What ``reach.json`` holds."""
        missed = self.out_of_reach
        return {"targets": int(len(self.reached)), "out_of_reach": len(missed),
                "points": missed, "runs": ranges(missed),
                "least_residual": {str(k): float(self.residual[k]) for k in missed},
                "starts": f"the previous target's posture, home and {REACH_STARTS} seeded "
                          f"postures inside the limits"}

    def describe(self) -> str:
        """One line for the command's output."""
        total = len(self.reached)
        missed = self.out_of_reach
        if not missed:
            return f"every one of the {total} targets can be reached inside the joint limits"
        worst = float(np.max(self.residual[missed]))
        return (f"{len(missed)} of {total} targets are out of reach inside the joint limits "
                f"(points {_ranges_text(ranges(missed))}; the closest posture found misses "
                f"by |F| up to {worst:.3g}); {REACH_STARTS} seeded starts inside the limits "
                f"and the previous target's posture tried for each")


def check_targets(model: Model, targets: ArrayLike, q_start: ArrayLike | None = None) -> Reach:
    """``Reach`` of every target of ``targets`` (N, m): the module's rule, the continuation
    starting from ``q_start`` (default: the robot's home, else the middle of the limits)."""
    targets = np.asarray(targets, dtype=float)
    starts = reach_starts(model)
    previous = np.asarray(q_start if q_start is not None else starts[0], dtype=float)
    reached = np.zeros(len(targets), dtype=bool)
    residual = np.full(len(targets), np.inf)
    postures = np.empty((len(targets), model.n))
    for k, target in enumerate(targets):
        found = bounded_closure(model, target, previous)
        if not found.reached:
            tried = closest_within_limits(model, target, starts)
            found = tried if tried.residual < found.residual else found
        reached[k], residual[k], postures[k] = found.reached, found.residual, found.q
        if found.reached:
            previous = found.q
    return Reach(reached, residual, postures)


def ranges(points: list[int]) -> list[list[int]]:
    """[[first, last], ...] of the runs of consecutive ``points``."""
    runs = []
    for k in points:
        if runs and k == runs[-1][1] + 1:
            runs[-1][1] = k
        else:
            runs.append([k, k])
    return runs


def _ranges_text(runs, shown=6) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:shown]]
    if len(runs) > shown:
        parts.append(f"and {len(runs) - shown} more runs")
    return ", ".join(parts)
