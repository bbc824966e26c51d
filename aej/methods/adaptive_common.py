"""What the two algorithms of ``adaptive`` share: the compiled chunks, the period lock's
schedule, the fallbacks and the report (their options: ``aej.methods.adaptive_options``).

The steered method (``aej.methods.adaptive_steered``) and the search of ``steer: false``
(``aej.methods.adaptive_search``) differ in their per-point kernel, in how a point solved
alone chooses its coefficient starts, in the order of the fallbacks and in how the lock
takes hold; each gives those as the hooks below. ``aej.methods.adaptive`` registers the
method and makes one or the other from the options.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

from dataclasses import dataclass, field

import time

import casadi as ca
import numpy as np

from ..errors import PointFailure
from ..grid import NEAR_SINGULAR_CI, best_ci_at
from ..kernels.buffer import Kernel
from ..kernels.bundle import (PointKernels, accepted, accepted_mask, accepted_prefix, kernel)
from ..kernels.compile import prebuild
from ..kernels.point import exact_ci_from_psi, held_point, levels_point, psi_function
from ..kernels.settings import Coefficients, Iterations
from ..kernels.symbolic import conditioning_size
from .adaptive_options import AdaptiveOptions, global_candidates
from .base import cached_function
from .batched import BatchedMethod, go_on
from .lock import PeriodLock

if TYPE_CHECKING:
    from ..model import Model
    from ..paths import TaskPath
    from .base import PointResult, SolverSettings


def _no_fallbacks() -> dict[str, int]:
    return {"global_pass": 0, "candidates": 0, "plain_rmc": 0, "substeps": 0}


@dataclass
class AdaptiveRun:
    """What one run of ``adaptive`` carries from point to point (``begin`` starts a new
    one; the constructor's arguments and the kernels stay)."""

    lock: PeriodLock | None = None      # the period lock, on a closed path
    first_f: np.ndarray | None = None   # the box's best at the start posture (steered)
    fallbacks: dict[str, int] = field(default_factory=_no_fallbacks)   # times each was tried
    worst_event_s: float = 0.0          # the longest point solved alone
    quiet_until: int = 0                # search: no global pass before this point
    pass_due: bool = False              # search: a global pass at the next point
    next_periodic: int = 0              # the next point of a periodic pass
    best_ci: float = 0.0                # search: the best CI reached so far
    jumped: str | None = None           # why the last refused solution was refused


class KernelFunctions(NamedTuple):
    """``adaptive``'s CasADi functions (``AdaptiveCommon.functions``)."""

    point: ca.Function                  # the per-point kernel the chunks chain
    psi: ca.Function                    # psi of every candidate of the box at a posture
    levels: ca.Function | None          # the locked schedule's point (a position hold)
    closing: ca.Function | None         # the closing's point (steered, a position hold)


class AdaptiveCommon(BatchedMethod):
    """The coefficients maximized at every point, compiled; what both algorithms share."""

    name = "adaptive"
    Options = AdaptiveOptions
    options_key = "adaptive"

    def __init__(self, model: Model, settings: SolverSettings,
                 options: AdaptiveOptions | None = None):
        super().__init__(model, settings)
        o = self.options = options or settings.options_for(type(self))
        self._setup(o)
        # Every kernel's function first, built side by side where the cache lacks them (on
        # two cores the longest two at once), while the points run interpreted (or before the
        # first point, with compile_wait).
        point, psi, levels, closing = self.functions(model, settings, o)
        locks = levels is not None
        wait = settings.compile_wait
        prebuild([fn for fn in (point, psi, levels, closing) if fn is not None], settings.compile,
                 wait)
        self.kernels = PointKernels(point, o.chunk, settings.compile, self._lookahead_length(),
                                    o.lookahead_candidates + 1, wait=wait)
        # A point that needs more than one call goes on with its coefficients and level held
        # (interpreted: it runs only for such points).
        self.resume = Kernel(self.held_function(model, settings, o))
        self.psi, psi_state = kernel(psi, settings.compile, wait)
        self._states = [self.kernels.state, psi_state]
        self.levels = self.closing_kernels = None
        if locks:
            # Built with the other kernels: a run on a closed path may lock (aej.methods.lock).
            self.levels = PointKernels(levels, o.chunk, settings.compile, accumulate=2, wait=wait)
            self._states.append(self.levels.state)
            if closing is not None:
                # The closing's kernels, built with the others (not when a run first closes).
                self.closing_kernels = PointKernels(closing, o.chunk, settings.compile, wait=wait)
                self._states.append(self.closing_kernels.state)
        self._reset()

    @property
    def compiled(self) -> bool:
        """Whether every kernel runs compiled (by the end of a run whose kernels were built
        while its first points ran)."""
        return all(state.compiled for state in self._states)

    def _setup(self, options):
        """What the kernels' functions depend on, set before they are built."""
        self.candidates = global_candidates(self.model, options)
        self.exact_psi = conditioning_size(self.model) == 2

    @classmethod
    def functions(cls, model: Model, settings: SolverSettings,
                  options: AdaptiveOptions | None = None) -> KernelFunctions:
        """The kernels' CasADi functions for ``model``, ``settings`` and ``options``
        (default: the settings'), built once per model and settings (``cached_function``)."""
        o = options or settings.options_for(cls)
        hold = cls.hold_for(settings)
        key = (cls.__name__, repr(o), hold, settings.tolerance)
        locks = o.lock and hold == "position"
        point = cached_function(model, key + ("point",),
                                lambda: cls._point_function(model, settings, o))
        psi = cached_function(model, key + ("psi",),
                              lambda: psi_function(model, global_candidates(model, o).T))
        levels = closing = None
        if locks:
            rmc = Iterations(settings.tolerance, o.unroll)
            levels = cached_function(model, key + ("levels",), lambda: levels_point(model, rmc))
            closing = cached_function(model, key + ("closing",),
                                      lambda: cls._closing_point(model, settings, o))
        return KernelFunctions(point, psi, levels, closing)

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        return [fn for fn in cls.functions(model, settings) if fn is not None]

    def _reset(self):
        """A new run's state: a run never depends on the runs before it."""
        self.run = AdaptiveRun()

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: TaskPath | None = None) -> None:
        super().begin(targets, q0, path)
        self._reset()
        if self.levels is not None and path is not None and path.period:
            lock = PeriodLock(path, self.model, len(self.targets), join=self.joins)
            if lock.usable:
                self.run.lock = lock

    # -- what the steered method and the search each give (adaptive_steered, adaptive_search)
    joins = False           # the lock joins a run onto its record (steered) or blends it

    @classmethod
    def _point_function(cls, model: Model, settings: SolverSettings,
                        options: AdaptiveOptions) -> ca.Function:
        """The per-point kernel function of the chunks."""
        raise NotImplementedError

    def _lookahead_length(self):
        """Points the lookahead kernel follows from each candidate (0: none)."""
        return 0

    @classmethod
    def _held_steps(cls, options: AdaptiveOptions) -> tuple[int, float]:
        """(final Newton steps on f, proximal weight) of the held continuation."""
        raise NotImplementedError

    @classmethod
    def held_function(cls, model: Model, settings: SolverSettings, options: AdaptiveOptions,
                      name: str | None = None) -> ca.Function:
        """The function that goes on with a point its kernel left short, from its iterate,
        with the coefficients and the level its start fixed held (``held_point``, with this
        algorithm's final steps and proximal weight)."""
        final_steps, proximal = cls._held_steps(options)
        return held_point(model, Iterations(settings.tolerance, options.unroll),
                          cls.hold_for(settings),
                          Coefficients(newton_limit=options.newton_limit,
                                       final_steps=final_steps, proximal=proximal), name=name)

    @classmethod
    def _closing_point(cls, model: Model, settings: SolverSettings,
                       options: AdaptiveOptions) -> ca.Function | None:
        """The closing's point function, or None where the method has no closing."""
        return None

    def _closing(self, q, x, k, f_previous):
        return []

    def _kept_count(self, out, good, k):
        """How many of a chunk's ``good`` points to keep."""
        return good

    def _starts(self, q, x, k, f_previous):
        """The coefficient starts of a point solved alone (the first is tried first)."""
        return [np.array(f_previous, dtype=float)]

    def _fallback_order(self):
        raise NotImplementedError

    def _substep_starts(self, q, x, f):
        """Coefficient starts of a sub-step beyond the previous sub-step's."""
        return []

    def _candidate_ci(self, q, x):
        """CI of every global candidate (k = 2: exact from psi), else psi as a ranking proxy."""
        _, J_q, rows = self.model.linearize(x, q)
        psi = np.ravel(self.psi(J_q, *rows)[0])
        return exact_ci_from_psi(psi) if self.exact_psi else psi

    def global_pass(self, q: np.ndarray, x: np.ndarray, f_previous: np.ndarray,
                    count: int = 1) -> list[np.ndarray]:
        """Start coefficients: the near-best candidates, nearest the previous f first."""
        model = self.model
        ci = self._candidate_ci(q, x)
        best = float(np.max(ci))
        near = np.flatnonzero(ci >= best - self.options.near_best)
        span = np.array([c.high - c.low for c in model.coefficients])
        distance = np.linalg.norm((self.candidates[near] - f_previous) / span, axis=1)
        ranked = list(near[np.argsort(distance, kind="stable")][:count])
        if len(ranked) < count:
            chosen = set(ranked)
            ranked += [k for k in np.argsort(-ci, kind="stable")[: 2 * count]
                       if k not in chosen][: count - len(ranked)]
        return [self.candidates[k].copy() for k in ranked]

    def _lookahead(self, q, x, k, starts):
        """The start whose chained run over the next points has the highest mean CI."""
        if self.kernels.look_all is None or len(starts) == 1:
            return starts[0]
        horizon = min(self.options.lookahead, len(self.targets) - k)
        kernels = self.kernels
        length = self.options.lookahead
        block = np.empty((self.model.m, length))
        block[:, :horizon] = self.targets[k:k + horizon].T
        block[:, horizon:] = self.targets[k + horizon - 1][:, None]
        count = kernels.look_count
        padded = (list(starts) + [starts[-1]] * count)[:count]
        out = kernels.look_all.named(np.tile(q, (count, 1)).T, np.array(padded).T,
                                     np.tile(x, (count, 1)).T, np.tile(block, (1, count)))
        quality = out.ci if self.exact_ci else out.psi
        scores = []
        for c in range(len(starts)):
            columns = slice(c * length, c * length + horizon)
            bad = np.flatnonzero(~accepted_mask(out, columns, self.settings.max_iterations))
            good = int(bad[0]) if bad.size else horizon
            scores.append(float(np.sum(quality[0, columns][:good])) / horizon)
        # The last start is the current f: keep it unless another is clearly better.
        scores[-1] += self.options.switch_margin
        return starts[int(np.argmax(scores))]

    def _single(self, q, x, target, f_start, budget=None):
        """The point solved by the single-point kernel within ``budget`` iterations (default
        ``max_iterations``), or None."""
        budget = self.settings.max_iterations if budget is None else budget
        out = self.kernels.one(q, f_start, x, target)
        if accepted(out, max_iterations=budget):
            return out
        return self._continue(out, 0, target, f_start, budget)

    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        points = None
        if self.run.lock is not None and self.run.lock.scheduled(k):
            if self.run.lock.closing_at(k):
                points = self._closing(q, x, k, f_previous)
            else:
                points = self._scheduled(q, x, k)
            if not points:
                self.run.lock.restart(k)         # point k is solved free; the blend starts again
                points = self._free(q, x, k, f_previous)[:1]
        if not points:
            points = self._free(q, x, k, f_previous)
        if self.run.lock is not None:
            for j, point in enumerate(points):
                self.run.lock.observe(k + j, point.f, point.q)
                if self.run.lock.scheduled(k + j + 1) and not self.run.lock.scheduled(k):
                    return points[:j + 1]    # the lock takes hold at the next point
        return points

    def moved(self, k: int, point: PointResult) -> None:
        if self.run.lock is not None:
            self.run.lock.observe(k, point.f, point.q)

    def _scheduled(self, q, x, k):
        """Points from ``k`` on the locked schedule of coefficients and levels."""
        span = self.chunk_span(self.levels)
        # At most what one period earlier holds.
        # A chain of exactly ``count`` points (``ChunkSpan.count``: the longest that fits).
        count = span.count(min(len(self.targets) - k, self.run.lock.period))
        # Once locked, Newton starts at each target's root: the posture one period earlier.
        f, c, w, roots = self.run.lock.schedule(range(k, k + count))
        out = self.levels.spans[count].named(q, x, f.T, c.T, w[None, :], roots.T,
                                             self.targets[k:k + count].T)
        good = accepted_prefix(out, count, self.settings.max_iterations)
        span.done(good, count)
        if good:
            return self._chunk_results(out, good)
        # The first point stopped short: go on iterating it to the level it aimed at from
        # where it started, (1 - w) h_f(q) + w c, held.
        level = (1 - w[0]) * self.model.constraints(q, f[0]) + w[0] * c[0]
        return self._to_level(out, f[0], level, k)

    def _to_level(self, out, f, level, k):
        """Point ``k``, stopped short in ``out``, gone on from its iterate (``go_on``) with
        the levels kernel at w = 1 (coefficients f and the constraint ``level`` the point
        aimed at, held; the iterate is also the root Newton starts from) within
        ``max_iterations``; [] where it is not reached."""
        target = self.targets[k]
        more = go_on(lambda q, x: self.levels.single.named(q, x, f, level, 1.0, q, target),
                     out, 0, self.settings.max_iterations)
        return self._chunk_results(more, 1) if more is not None else []

    def _free(self, q, x, k, f_previous):
        o = self.options
        if o.lookahead_every and k >= self.run.next_periodic:
            self.run.pass_due = True
            self.run.next_periodic = k + o.lookahead_every
        if k > 0 and not self.run.pass_due:
            count = len(self.targets) - k
            if o.lookahead_every:
                count = min(count, self.run.next_periodic - k)
            due = self.run.lock.free_until(k) if self.run.lock is not None else None
            if due is not None:
                count = min(count, due - k)
            span = self.chunk_span()
            count = span.count(count)
            out = self.kernels.run(span.kernel(count), q, f_previous, x,
                                   self.targets[k:k + count])
            good = accepted_prefix(out, count, self.settings.max_iterations)
            span.done(good, count)
            good = self._kept_count(out, good, k)
            kept = self._kept(out, good, k, f_previous)
            if kept is not None:
                jump = self._first_jump(q, kept)
                if jump is None:
                    return kept
                if jump:
                    return kept[:jump]
                return [self._event(q, x, k, f_previous)]   # the first point jumped
        self.run.pass_due = False
        return [self._event(q, x, k, f_previous)]

    def _event(self, q, x, k, f_previous):
        """Global pass + lookahead, then the fallbacks, for the point ``k``."""
        start = time.perf_counter()
        target = self.targets[k]
        self.run.jumped = None
        starts = self._starts(q, x, k, f_previous)
        first = self._lookahead(q, x, k, starts)
        out = self._single(q, x, target, first)
        result = self._chunk_results(out, 1)[0] if out is not None else None
        if result is not None and self._first_jump(q, [result]) is not None:
            result = None
        if result is None:
            result = self._fallbacks(q, x, target, f_previous, starts)
        if result is None:
            raise PointFailure(
                f"not reached with the adaptive kernel from {len(starts)} coefficient "
                f"start(s), plain RMC with the previous and the fixed coefficients, or up to "
                f"{self.options.max_substeps} sub-steps{self._singular_here(q, x)}"
                f"{'; ' + self.run.jumped if self.run.jumped else ''}", q, 0)
        self.run.quiet_until = k + 1 + self.options.cooldown
        self.run.worst_event_s = max(self.run.worst_event_s, time.perf_counter() - start)
        return result

    def _singular_here(self, q, x):
        """Why no coefficient can help at the posture a point starts from, or ''."""
        try:
            best = best_ci_at(self.model, q, x, self.candidates)
        except (ArithmeticError, ValueError, RuntimeError):   # LinAlgError is a ValueError
            return ""
        return ("; the extended Jacobian is singular or nearly so at the posture the point "
                f"starts from, for every candidate of the coefficient box (best CI {best:.2g}, "
                f"below {NEAR_SINGULAR_CI:g})" if best < NEAR_SINGULAR_CI else "")

    def _fallbacks(self, q, x, target, f_previous, starts):
        for fallback in self._fallback_order():
            result = fallback(q, x, target, f_previous, starts)
            if result is not None and self._first_jump(q, [result]) is None:
                return result
        return None

    def _first_jump(self, q, points):
        """Index of the first point whose step moves a joint by more than its whole range
        between its limits (no step between postures within the limits can: Newton has
        landed on a root outside them, as from a near-singular posture), else None."""
        span = self.model.upper_limits - self.model.lower_limits
        limited = np.isfinite(span)
        if not limited.any():
            return None
        postures = np.vstack([np.asarray(q, dtype=float)] + [point.q for point in points])
        steps = np.abs(np.diff(postures, axis=0))
        over = np.flatnonzero((steps[:, limited] > span[limited]).any(axis=1))
        if not over.size:
            return None
        j = int(over[0])
        step = steps[j]
        worst = int(np.argmax(np.where(limited, step - span, -np.inf)))
        self.run.jumped = (f"a solution moved {self.model.joints[worst]} by {step[worst]:.3g} "
                           f"in one point, more than its whole range ({span[worst]:.3g}); "
                           f"refused")
        return j

    def _from_candidates(self, q, x, target, f_previous, starts):
        for f_start in starts:
            self.run.fallbacks["candidates"] += 1
            out = self._single(q, x, target, f_start)
            if out is not None:
                return self._chunk_results(out, 1)[0]
        return None

    def _plain(self, q, x, target, f_previous, starts):
        for f_fixed in (f_previous, self.model.fixed_coefficients()):
            self.run.fallbacks["plain_rmc"] += 1
            try:
                return self.resolve_point(q, x, target, f_fixed)
            except PointFailure:
                continue
        return None

    def _split(self, q, x, target, f_previous, starts):
        pieces = 2
        while pieces <= self.options.max_substeps:
            self.run.fallbacks["substeps"] += 1
            out = self._substeps(q, x, target, f_previous, pieces)
            if out is not None:
                return self._chunk_results(out, 1)[0]
            pieces *= 2
        return None

    def _substeps(self, q, x, target, f_previous, pieces):
        """The point in ``pieces`` sub-steps, within ``max_iterations`` in all."""
        start_x, f, total, out = np.array(x, dtype=float), f_previous, 0, None
        for k in range(1, pieces + 1):
            waypoint = start_x + (np.asarray(target) - start_x) * k / pieces
            out = None
            for f_start in [f] + self._substep_starts(q, x, f):
                out = self._single(q, x, waypoint, f_start,
                                   self.settings.max_iterations - total)
                if out is not None:
                    break
            if out is None:
                return None
            q, f, x = out.q_next[:, 0], out.f_next[:, 0], out.x_next[:, 0]
            total += int(out.iterations[0, 0])
        out.iterations[0, 0] = total
        return out

    def report(self) -> dict:
        return {"fallbacks": dict(self.run.fallbacks), "compiled": self.compiled,
                "steering": (None if self.steering is None else self.steering._asdict()),
                "worst_event_s": self.run.worst_event_s,
                "lock": self.run.lock.report() if self.run.lock is not None else None}
