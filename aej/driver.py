"""Following a path: one method, point by point, keeping whatever was solved.

``follow`` returns a ``PathResult`` whether the run ends well or not: a point
that cannot be reached, a non-finite value or an interrupt stops the run, and
the result holds the points solved before it and a ``failure`` record (point
index, target, reason, residual, coefficients, iterations).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from .conditioning import ci_of, conditioning_index
from .errors import PointFailure
from .limits import LimitGuard, any_outside

if TYPE_CHECKING:
    from collections.abc import Callable

    from .methods.base import Method, PointResult
    from .model import Model
    from .paths import TaskPath

# What a point may fail with: aej's own numerical failures and linear algebra on
# singular matrices. Anything else is a bug and is raised as one.
NUMERICAL_FAILURES = (PointFailure, np.linalg.LinAlgError)


MAX_MEMORY_BYTES = 8 << 30


def memory_estimate(model: Model, points: int) -> int:
    """Bytes a run of ``points`` holds at its peak: the targets, the per-point results and
    the summary's working copies (about 8 (3 n + 2 p + 2 m + 8) bytes a point)."""
    return 8 * points * (3 * model.n + 2 * model.p + 2 * model.m + 8)


class PathResult:
    """The points of a path solved so far, in arrays filled as the run goes."""

    def __init__(self, method: str, targets: np.ndarray, n: int, p: int,
                 q0: np.ndarray | None = None):
        self.method = method
        self.targets = targets
        count = len(targets)
        self._q = np.empty((count, n))
        # The coefficients are kept as one row while every point has the same (fixed
        # coefficients, or a method without them), as a row per point from the first that
        # differs: a 10^7-point fixed run does not hold 10^7 copies of one row.
        self._p = p
        self._f = None
        self._f_first = None
        self._f_bytes = None
        self._ci = np.empty(count)
        self._iterations = np.empty(count, dtype=np.int32)   # at most 100,000 a point
        self._residual = np.empty(count)
        self.solved = 0
        self.failure = None
        self.elapsed_s = 0.0
        self.q0 = q0
        self.guard = None       # the driver's LimitGuard where the limits are bounds

    @property
    def limits(self) -> dict:
        """How the joint limits were held (the summary's ``limits``)."""
        return self.guard.report() if self.guard is not None else {"mode": "report"}

    def append(self, q: np.ndarray, f: np.ndarray, ci: float, iterations: int,
               residual: float) -> None:
        k = self.solved
        self._q[k], self._ci[k] = q, ci
        self._iterations[k], self._residual[k] = iterations, residual
        if self._f is not None:
            self._f[k] = f
        else:
            row = np.array(f, dtype=float).reshape(self._p)
            if self._f_first is None:
                self._f_first, self._f_bytes = row, row.tobytes()
            elif row.tobytes() != self._f_bytes:
                self._f = np.empty((len(self._q), self._p))
                self._f[:k] = self._f_first
                self._f[k] = row
        self.solved = k + 1

    q = property(lambda self: self._q[:self.solved])

    @property
    def f(self) -> np.ndarray:
        """(solved, p) coefficients of the points solved (read-only where all are equal)."""
        if self._f is not None:
            return self._f[:self.solved]
        if self._f_first is None:
            return np.empty((0, self._p))
        return np.broadcast_to(self._f_first, (self.solved, self._p))

    ci = property(lambda self: self._ci[:self.solved])
    iterations = property(lambda self: self._iterations[:self.solved])
    residual = property(lambda self: self._residual[:self.solved])

    @property
    def complete(self) -> bool:
        return self.failure is None and self.solved == len(self.targets)


STOPPED = "stopped: it can no longer reach the score asked for"


def follow(model: Model, method: Method, targets: np.ndarray, q0: np.ndarray,
           progress: Callable[[int], None] | None = None, path: TaskPath | None = None,
           stop: Callable[[PathResult], bool] | None = None,
           explain: bool = True) -> PathResult:
    """Solve ``targets`` (N, m) in order from posture ``q0`` with ``method``.

    ``path`` (an ``aej.paths.TaskPath`` of these targets) tells the method what the
    path's definition says about them, such as its period. ``stop``, where given, is asked
    after each call of the method with the result so far: where it says True the run ends
    there, its failure's reason ``STOPPED``. ``explain`` (where the limits are bounds): a
    stop's reason says whether its target can be reached inside the limits at all (a seeded
    search, some milliseconds; off for the start search's many trial runs).
    """
    targets = np.asarray(targets, dtype=float)
    result = PathResult(method.name, targets, model.n, model.p, np.array(q0, dtype=float))
    result.uses_coefficients = getattr(method, "uses_coefficients", True)
    q = np.array(q0, dtype=float)
    f = model.fixed_coefficients()
    start = time.perf_counter()
    singular = start_singularity(model, q, targets[0])
    if singular:
        result.failure = _failure(model, 0, targets[0], singular, q, None, f, 0)
        result.elapsed_s = time.perf_counter() - start
        return result
    x = model.task_position(q, targets[0])
    guard = result.guard = (LimitGuard(model, method, q, explain)
                            if method.settings.limits == "bounds" else None)
    try:
        method.begin(targets, q, path)
    except NUMERICAL_FAILURES as failure:
        result.failure = _failure(model, 0, targets[0], getattr(failure, "reason", str(failure)),
                                  q, x, f, 0)
        result.elapsed_s = time.perf_counter() - start
        return result
    k = 0
    # Non-finite values are detected and reported below, not warned about.
    with np.errstate(all="ignore"):
        try:
            while k < len(targets):
                first = k
                k, q, x, f = _one_call(model, method, result, guard, targets, k, q, x, f)
                if result.failure:
                    break
                if progress is not None:
                    progress(k - first)
                if stop is not None and k < len(targets) and stop(result):
                    result.failure = {"point": k, "reason": STOPPED,
                                      "target": targets[k].tolist()}
                    break
        except KeyboardInterrupt:
            k = result.solved
            result.failure = {"point": k, "reason": "interrupted",
                              "target": targets[k].tolist() if k < len(targets) else None}
    if result.failure is None and result.solved == len(targets):
        reason = method.finish()
        if reason:
            result.failure = {"point": result.solved, "reason": reason, "target": None}
    result.elapsed_s = time.perf_counter() - start
    return result


def _one_call(model, method, result, guard, targets, k, q, x, f):
    """One call of ``method`` from point k, and the driver's check of each point it returns
    (``kept_point``): (k, q, x, f) after the points kept, ``result.failure`` set where the
    path stops."""
    try:
        points = method.solve_points(q, x, k, f)
    except PointFailure as failure:
        # Where the limits are bounds, the reason says whether the target can be reached
        # inside them at all.
        reason = failure.reason + (guard.reach_clause(targets[k]) if guard else "")
        result.failure = _failure(model, k, targets[k], reason, failure.q, x, f,
                                  failure.iterations)
        return k, q, x, f
    except np.linalg.LinAlgError as exc:
        result.failure = _failure(model, k, targets[k], f"linear algebra: {exc}", q, x, f, 0)
        return k, q, x, f
    outside = any_outside(model, [p.q for p in points]) if guard else ()
    for j, point in enumerate(points):
        try:
            point, residual, moved = kept_point(model, method, guard, point,
                                                guard is not None and outside[j], q, f,
                                                targets[k], k)
        except Rejected as rejected:
            result.failure = _failure(model, k, targets[k], rejected.reason, rejected.q, x,
                                      rejected.f, rejected.iterations)
            return k, q, x, f
        q, x, f = point.q, point.x, point.f
        result.append(q, f, point.ci, point.iterations, residual)
        k += 1
        if moved:
            # The method's later points started from its own posture: they are solved
            # again from the one inside the limits.
            break
    return k, q, x, f


class Rejected(PointFailure):
    """A point a method returned that the driver's checks refuse (``kept_point``), with the
    posture and coefficients its failure reports."""

    def __init__(self, reason: str, q: np.ndarray, f: np.ndarray, iterations: int):
        super().__init__(reason, q, iterations)
        self.f = f


def kept_point(model: Model, method: Method, guard: LimitGuard | None, point: PointResult,
               outside: bool, q: np.ndarray, f: np.ndarray, target: np.ndarray,
               k: int) -> tuple[PointResult, float, bool]:
    """(the point kept, its |F(target, q)|, whether it was moved inside the limits) of a
    point ``method`` returned from the posture ``q`` (coefficients ``f``) as point ``k``:
    |F| computed where the method gave none; a non-finite value refused; a point
    ``outside`` the limits (where ``guard`` holds them as bounds) solved again inside them
    (``LimitGuard.within``), the method told (``Method.moved``), or refused. Raises
    ``Rejected``. The driver's check of every point, and a Tracker's of every step."""
    residual = point.residual
    if residual is None:
        residual = float(np.linalg.norm(model.closure(target, point.q)))
    # A finite |F(target, q)| computed from q implies a finite q.
    if not (math.isfinite(residual) and math.isfinite(point.ci)):
        raise Rejected("a non-finite value was produced", point.q, point.f, point.iterations)
    if not outside:
        return point, residual, False
    moved, why = guard.within(point, q, target, k)
    if moved is None:
        raise Rejected(why, q, f, point.iterations)
    method.moved(k, moved)
    return moved, moved.residual, True


def start_singularity(model: Model, q: np.ndarray, target: np.ndarray,
                      limit: float = 1e-12) -> str | None:
    """Why the start posture is singular, or None: x(q) undefined, J_x or J_q losing rank."""
    with np.errstate(all="ignore"):
        try:
            x = model.task_position(q, target)
        except NUMERICAL_FAILURES as exc:
            return f"singular start: the task position cannot be computed ({exc})"
        if not np.all(np.isfinite(x)):
            return ("singular start: the task position x(q) is not defined at the start posture "
                    "(the joints do not determine it)")
        J_x, J_q, _ = model.linearize(x, q)
    for name, matrix, meaning in (("J_x", J_x, "the joints do not determine the task position"),
                                  ("J_q", J_q, "a singularity of the mechanism")):
        if not np.all(np.isfinite(matrix)):
            return f"singular start: {name} is not finite at the start posture"
        ci = float(conditioning_index(matrix))
        if ci < limit:
            return (f"singular start: {name} loses rank at the start posture "
                    f"(sigma_min/sigma_max = {ci:.2g}; {meaning})")
    return None


def _failure(model, k, target, reason, q, x, f, iterations):
    record = {"point": int(k), "target": [float(v) for v in target], "reason": reason,
              "coefficients": {c.name: float(v) for c, v in zip(model.coefficients, f)},
              "iterations": int(iterations)}
    if q is not None and np.all(np.isfinite(q)):
        with np.errstate(all="ignore"):
            residual = float(np.linalg.norm(model.closure(target, q)))
            record["residual"] = residual if np.isfinite(residual) else None
            record["joints"] = {j: float(v) for j, v in zip(model.joints, q)}
            try:
                x_here = model.task_position(q, target if x is None else x)
                _, J_q, rows = model.linearize(x_here, q)
                ci = float(ci_of(model, J_q, rows, f))
                record["ci"] = ci if np.isfinite(ci) else None
            except NUMERICAL_FAILURES:  # the CI is extra information only
                record["ci"] = None
    return record
