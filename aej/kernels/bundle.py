"""A point function with its compiled single-point, chunk and lookahead kernels.

``PointKernels`` compiles a per-point function (``aej.kernels.point``) once,
chains the compiled function with ``mapaccum`` over ``chunk`` points and over
the shorter spans of ``SPANS`` (chaining needs no compilation of its own: CasADi
calls the compiled point in a loop, as fast as a compiled chain), and
optionally chains it over ``lookahead`` points, mapped over several starts on
two threads. ``run`` evaluates a chain on a block of targets and
returns its results by name; ``accepted_prefix``, ``accepted`` and ``healthy``
are the one test of whether a point was solved.

``ChunkSpan`` says how many points the next call chains: the whole chunk while
the points come out clean, and after a call cut short (a point stopped short of
its target, or failed) the shortest span, doubled at every clean call. Points
that need more than one call's iterations come in runs (a hard stretch of the
path): a long chain cut at its first point throws away the work of all the
points after it, again at each point of the run. Results do not depend on the
span (each point is the same function of the same inputs).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .buffer import Kernel, Outputs
from .compile import Upgrade, kernel_function
from .point import PSI_FLOOR, RESIDUAL_BOUND


SPANS = (4, 8, 16, 32)


class Rebinder:
    """Moves the kernels made from one function along its ``Upgrade`` (the library in
    flight once built, the optimized one once their calls have taken as long as its
    expected build): asked before
    each of their calls (``Kernel.upgrade``), it rebinds every one of them, each to its own
    form of the new library (``derive``: the point itself, a chain of it, ...), and is
    charged the calls' time; it is asked no more once the last level is reached. Interpreted and compiled
    kernels run the same operations (``shared_form``) at every level, so the results do not
    depend on when this happens."""

    def __init__(self, upgrade: Upgrade, made: list):
        self.upgrade, self.made = upgrade, made      # made: [(kernel, derive)]
        self.compiled = upgrade.level is not None
        for kernel, _ in made:
            kernel.upgrade = self

    def __call__(self) -> None:
        native = self.upgrade.advance()
        if native is not None:
            for kernel, derive in self.made:
                kernel.rebind(derive(native))
            self.compiled = True
        if self.upgrade.final:
            for kernel, _ in self.made:
                kernel.upgrade = None

    def charge(self, seconds: float) -> None:
        self.upgrade.charge(seconds)


class CompiledState:
    """Whether kernels made from one function run a compiled library: from the start
    (cached or waited for), or since their ``Rebinder`` moved them."""

    def __init__(self, now: bool, rebinder: Rebinder | None):
        self.now, self.rebinder = now, rebinder

    @property
    def compiled(self) -> bool:
        rebinder = self.rebinder
        if rebinder is not None and not rebinder.compiled:
            rebinder()                      # built since the last call: rebound now
        return self.now or (rebinder is not None and rebinder.compiled)


def kernel(function: ca.Function, compile: bool = True,
           wait: bool = False) -> tuple[Kernel, CompiledState]:
    """(Kernel of ``function``, its ``CompiledState``): the compiled library where the cache
    holds it (or, with ``wait``, once built), else interpreted while it builds, then
    compiled (``aej.kernels.compile.kernel_function``)."""
    current, compiled, upgrade = kernel_function(function, compile, wait)
    made = Kernel(current)
    rebinder = Rebinder(upgrade, [(made, lambda native: native)]) if upgrade else None
    return made, CompiledState(compiled, rebinder)


class PointKernels:
    def __init__(self, point: ca.Function, chunk: int, compile: bool = True, lookahead: int = 0,
                 lookahead_count: int = 0, accumulate: int = 3, wait: bool = False):
        self.chunk_size = chunk
        current, compiled, upgrade = kernel_function(point, compile, wait)
        name = point.name()
        made = []

        def chained(span):
            return lambda fn: fn.mapaccum(f"{name}_chain_{span}", span, accumulate)

        self.single = Kernel(current)
        made.append((self.single, lambda fn: fn))
        self.spans = {}
        for span in sorted({s for s in SPANS if s < chunk} | {chunk}):
            self.spans[span] = Kernel(chained(span)(current))
            made.append((self.spans[span], chained(span)))
        self.chunk = self.spans[chunk]
        # One point is the point itself (a call one target at a time, ``aej.Tracker``):
        # the same function at the same inputs as the first point of any chain.
        self.spans[1] = self.single
        self.look_all, self.look_count = None, 0
        if lookahead:
            # The point chained over the lookahead, every candidate in one call on two
            # threads: the same results, and no second compilation of the same code.
            def look(fn):
                return fn.mapaccum(f"{name}_look", lookahead, accumulate).map(
                    lookahead_count, "thread", 2)
            self.look_count = lookahead_count
            self.look_all = Kernel(look(current))
            made.append((self.look_all, look))
        rebinder = Rebinder(upgrade, made) if upgrade is not None else None
        self.state = CompiledState(compiled, rebinder)
        self.output_names = self.single.output_names

    @property
    def compiled(self) -> bool:
        """Whether the kernels run a compiled library (from the start, or since it was
        built while the first points ran interpreted)."""
        return self.state.compiled

    def chain_size(self, count: int) -> int:
        """The length of the shortest chained kernel of at least ``count`` points."""
        return min(s for s in self.spans if s >= count)

    def chain(self, count: int) -> Kernel:
        """The shortest chained kernel of at least ``count`` points."""
        return self.spans[self.chain_size(count)]

    def run(self, kernel: Kernel, q: np.ndarray, f: np.ndarray, x: np.ndarray,
            targets: np.ndarray) -> Outputs:
        """A chained kernel over ``targets`` (count x m, padded with the last one), by name."""
        count = kernel.function.size_in(3)[1]
        block = np.empty((targets.shape[1], count))
        block[:, : len(targets)] = targets.T
        block[:, len(targets):] = targets[-1][:, None]
        return kernel.named(q, f, x, block)

    def one(self, q: np.ndarray, f: np.ndarray, x: np.ndarray, target: np.ndarray) -> Outputs:
        """The single-point kernel at one target, by name (arrays of one column)."""
        return self.single.named(q, f, x, target)


class ChunkSpan:
    """How many points the next chained call takes (see the module's notes)."""

    def __init__(self, kernels: PointKernels):
        self.kernels = kernels
        self.span = kernels.chunk_size
        # after a cut, the shortest chain (the single point is for one point alone)
        self.shortest = min((s for s in kernels.spans if s > 1), default=1)

    def count(self, available: int) -> int:
        """How many points the next call takes of ``available``: the longest chain within
        the span and within what is available (no chain is padded past the points it is
        given; a call of 36 points runs 32, then 4, in place of 64 with 28 padded)."""
        wanted = min(self.span, available)
        return max((s for s in self.kernels.spans if s <= wanted), default=wanted)

    def kernel(self, count: int) -> Kernel:
        return self.kernels.chain(count)

    def done(self, kept: int, asked: int) -> None:
        """After a call that asked for ``asked`` points and kept ``kept`` of them."""
        if kept < asked:
            self.span = self.shortest
        else:
            self.span = min(2 * self.span, self.kernels.chunk_size)


def accepted_mask(out: Outputs, columns: slice | int,
                  max_iterations: int | None = None) -> np.ndarray:
    """Which points of ``columns`` were solved cleanly (within ``max_iterations`` where given:
    a kernel call runs up to its ``unroll`` iterations, which may be more); for one column
    (an int), whether it was."""
    clean = ((out.converged[0, columns] > 0.5) & (out.psi_min[0, columns] > PSI_FLOOR)
             & (out.residual[0, columns] <= RESIDUAL_BOUND))
    if max_iterations is not None:
        clean &= out.iterations[0, columns] <= max_iterations
    return clean


def accepted_prefix(out: Outputs, limit: int, max_iterations: int | None = None) -> int:
    """How many leading points of a chained result were solved cleanly."""
    if limit == 1:
        return int(accepted(out, 0, max_iterations))
    bad = np.flatnonzero(~accepted_mask(out, slice(0, limit), max_iterations))
    return int(bad[0]) if bad.size else limit


def accepted(out: Outputs, j: int = 0, max_iterations: int | None = None) -> bool:
    """Point ``j`` of a result was solved cleanly (``accepted_mask`` of that column)."""
    return bool(accepted_mask(out, j, max_iterations))


def healthy(out: Outputs, j: int = 0) -> bool:
    """Point ``j`` stopped short of convergence but nothing went wrong on the way."""
    return (out.converged[0, j] < 0.5 and out.psi_min[0, j] > PSI_FLOOR
            and bool(np.isfinite(out.q_next[:, j]).all()) and np.isfinite(out.residual[0, j]))
