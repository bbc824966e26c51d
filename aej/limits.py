"""Joint limits as bounds: where a posture leaves them, the nearest solution inside them, and
whether a target can be reached inside them at all.

The rule the driver applies to every method (``aej.driver.follow``, ``solver.limits:
bounds``): a point whose posture a method returns outside the limits is solved again inside
them, from the method's own posture brought onto the limits it passed and from the posture
the robot is at (of the two solutions, the one nearer the robot's posture is kept: the
smaller largest joint move), by Newton's least-norm steps on the closure
F(target, q) = 0 in which a joint that a step would carry past a limit is held at it while
the others take the step (``aej.rmc.newton_on_closure``). Each posture found is, to first
order, the solution of the closure within the limits nearest its start: the redundancy
absorbs what the held joints cannot do. Where neither start reaches the target,
the run stops before the point, naming the joint and the limit it rests on, and
``reachable`` says whether any posture inside the limits reaches the target.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .rmc import newton_on_closure

if TYPE_CHECKING:
    from collections.abc import Iterable

    from .model import Model

MODES = ("bounds", "report")      # solver.limits: held as bounds, or only reported
OUTSIDE = "outside the joint limits"   # how the reason of a stop at the limits begins
OUT_OF_REACH = "the target is out of reach inside the limits"   # what its reach clause says
# ... and where a seeded start reaches the target, though not from the robot's posture
REACHED_ELSEWHERE = "it can be reached inside the limits from another posture"
NEWTON_STEPS = 40                 # bounded Newton steps a recovery may take
REACH_STARTS = 16                 # seeded postures inside the limits tried by ``reachable``
REACH_SEED = 0


class Outside(NamedTuple):
    """The joint of a posture farthest outside its limits."""

    joint: int
    value: float
    bound: float
    side: str             # "lower" or "upper"

    def describe(self, model: Model) -> str:
        """'j4 = 0.31, above its upper limit 0.3' for messages."""
        word = "above" if self.side == "upper" else "below"
        return (f"{model.joints[self.joint]} = {self.value:.6g}, {word} its {self.side} limit "
                f"{self.bound:g}")


def outside(model: Model, q: ArrayLike) -> Outside | None:
    """The joint of ``q`` farthest outside its limits (by any amount), or None."""
    q = np.asarray(q, dtype=float)
    below = model.lower_limits - q
    above = q - model.upper_limits
    worst_below, worst_above = int(np.argmax(below)), int(np.argmax(above))
    if below[worst_below] <= 0 and above[worst_above] <= 0:
        return None
    if below[worst_below] >= above[worst_above]:
        return Outside(worst_below, float(q[worst_below]),
                       float(model.lower_limits[worst_below]), "lower")
    return Outside(worst_above, float(q[worst_above]), float(model.upper_limits[worst_above]),
                   "upper")


def any_outside(model: Model, q: ArrayLike) -> np.ndarray:
    """(N,) whether each posture of ``q`` (N, n) leaves a limit (the driver's check of the
    points of one call at once)."""
    q = np.asarray(q, dtype=float).reshape(-1, model.n)
    return np.any((q < model.lower_limits) | (q > model.upper_limits), axis=-1)


class Bounded(NamedTuple):
    """Where the bounded Newton on the closure ended."""

    q: np.ndarray
    residual: float           # |F(target, q)|
    steps: int
    held: tuple               # the joints resting on a limit at the end

    @property
    def reached(self) -> bool:
        return self.residual <= closure_tolerance(self.q)


def closure_tolerance(q: ArrayLike) -> float:
    """|F| at which a posture meets the closure (rounding, for joints of the posture's size)."""
    return 1e-11 * (1.0 + float(np.max(np.abs(q))))


def bounded_closure(model: Model, target: ArrayLike, q: ArrayLike,
                    steps: int = NEWTON_STEPS) -> Bounded:
    """``aej.rmc.newton_on_closure`` on every joint, within the limits, from ``q`` brought
    onto them; it stops at a hundredth of ``closure_tolerance``. The posture returned is
    inside the limits."""
    q = np.clip(np.array(q, dtype=float), model.lower_limits, model.upper_limits)
    target = np.asarray(target, dtype=float)
    with np.errstate(all="ignore"):
        q, residual, _, taken = newton_on_closure(model, target, q, range(model.n),
                                                  1e-2 * closure_tolerance(q), steps,
                                                  within_limits=True)
        if any_outside(model, q):     # a halved step's rounding, a bit past a limit
            q = np.clip(q, model.lower_limits, model.upper_limits)
            residual = float(np.linalg.norm(model.closure(target, q)))
    held = tuple(int(i) for i in np.flatnonzero((q <= model.lower_limits)
                                                | (q >= model.upper_limits)))
    return Bounded(q, residual if np.isfinite(residual) else float("inf"), taken, held)


def nearest_within_limits(model: Model, target: ArrayLike, tries: Iterable[np.ndarray],
                          q_from: ArrayLike) -> Bounded:
    """Of the postures ``bounded_closure`` reaches from the starts ``tries`` (at least one),
    the one whose largest joint move from ``q_from`` is least; else the last attempt."""
    best = last = None
    for q in tries:
        last = bounded_closure(model, target, q)
        if last.reached:
            move = float(np.max(np.abs(last.q - q_from)))
            if best is None or move < best[0]:
                best = (move, last)
    return best[1] if best is not None else last


def sample_postures(model: Model, count: int, seed: int) -> np.ndarray:
    """(count, n) postures drawn uniformly inside the limits, an unlimited joint from
    [-pi, pi]."""
    low, high = model.lower_limits.copy(), model.upper_limits.copy()
    free = ~(np.isfinite(low) & np.isfinite(high))
    low[free], high[free] = -np.pi, np.pi
    return np.random.default_rng(seed).uniform(low, high, size=(count, model.n))


def reach_starts(model: Model, starts: int = REACH_STARTS, seed: int = REACH_SEED) -> list:
    """The postures ``reachable`` starts from: the home posture, then ``starts`` seeded
    ``sample_postures``."""
    tries = [model.configurations["home"]] if "home" in model.configurations else []
    return tries + list(sample_postures(model, starts, seed))


def closest_within_limits(model: Model, target: ArrayLike,
                          tries: Iterable[np.ndarray]) -> Bounded:
    """The bounded Newton from each of ``tries`` in turn until one reaches ``target``: that
    one, else the attempt that came closest (the least |F|)."""
    best = None
    for q in tries:
        found = bounded_closure(model, target, q)
        if found.reached:
            return found
        if best is None or found.residual < best.residual:
            best = found
    return best


def reachable(model: Model, target: ArrayLike, starts: int = REACH_STARTS,
              seed: int = REACH_SEED) -> bool:
    """Whether some posture inside the limits meets F(target, q) = 0: the bounded Newton
    from each of ``reach_starts`` until one reaches it."""
    return closest_within_limits(model, target, reach_starts(model, starts, seed)).reached


def held_description(model: Model, bounded: Bounded) -> str:
    """'j2 at its upper limit 1.2, j5 at its lower limit -2' for the joints a recovery held."""
    parts = []
    for i in bounded.held:
        side = "upper" if bounded.q[i] >= model.upper_limits[i] else "lower"
        bound = model.upper_limits[i] if side == "upper" else model.lower_limits[i]
        parts.append(f"{model.joints[i]} at its {side} limit {bound:g}")
    return ", ".join(parts)


class LimitGuard:
    """The driver's check of every posture a method returns (``solver.limits: bounds``): a
    point outside the limits is solved again inside them (the module's rule), or the run
    stops before it with the reason."""

    def __init__(self, model: Model, method: object, q0: ArrayLike | None = None,
                 explain: bool = True) -> None:
        self.model = model
        self.explain = explain          # a stop's reason says whether the target is in reach
        self.method = method
        self.start_outside = model.outside_limits(q0) if q0 is not None else []
        self.points_held = 0
        self.first_held = None

    def within(self, point: object, q_previous: np.ndarray, target: np.ndarray,
               k: int) -> tuple:
        """(the point inside the limits, None) or (None, why it cannot be had), for a point
        whose posture is outside them."""
        model = self.model
        where = outside(model, point.q)
        found = nearest_within_limits(model, target, (point.q, q_previous), q_previous)
        if found.reached:
            x = model.task_position(found.q, point.x)
            self.points_held += 1
            if self.first_held is None:
                self.first_held = k
            return type(point)(found.q, x, point.f, float(self.method.ci_at(found.q, x, point.f)),
                               point.iterations + found.steps, found.residual), None
        reason = (f"{OUTSIDE}: the method's posture has {where.describe(model)}, "
                  f"and no posture within the limits near it or near the previous one meets "
                  f"the target")
        if found.held:
            reason += (f" (from the previous posture the bounded Newton stops at |F| = "
                       f"{found.residual:.3g} with {held_description(model, found)})")
        reason += self.reach_clause(target)
        if self.start_outside:
            reason += (f"; the start posture is outside the joint limits of "
                       f"{', '.join(self.start_outside)}")
        return None, reason

    def reach_clause(self, target: np.ndarray) -> str:
        """'; the target is out of reach inside the limits (...)', or that it is not, for the
        reason of a stop at ``target`` ('' where not asked to explain)."""
        if not self.explain:
            return ""
        if reachable(self.model, target):
            return (f"; {REACHED_ELSEWHERE} (a seeded "
                    "start found one), not from where the robot is")
        return (f"; {OUT_OF_REACH} ({REACH_STARTS} seeded "
                f"starts inside them found none)")

    def report(self) -> dict:
        return {"mode": "bounds", "points_held": self.points_held,
                "first_point_held": self.first_held}
