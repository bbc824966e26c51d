"""A point function with its compiled single-point, chunk and lookahead kernels.

``PointKernels`` compiles a per-point function (``aej.kernels.point``) once as
itself, as a ``mapaccum`` chain over ``chunk`` points, and optionally as a
chain over ``lookahead`` points mapped over several starts on two threads.
``run`` evaluates a chain on a block of targets and returns its results by
name; ``accepted_prefix``, ``accepted`` and ``healthy`` are the one test of
whether a point was solved.
"""

from __future__ import annotations

import numpy as np

from .buffer import Kernel
from .compile import compile_function
from .point import PSI_FLOOR, RESIDUAL_BOUND


class PointKernels:
    def __init__(self, point, chunk, compile=True, lookahead=0, lookahead_count=0, accumulate=3):
        self.chunk_size = chunk
        self.point, compiled_point = compile_function(point, compile)
        chunked, compiled_chunk = compile_function(
            point.mapaccum(f"{point.name()}_chunk", chunk, accumulate), compile)
        self.single = Kernel(self.point)
        self.chunk = Kernel(chunked)
        flags = [compiled_point, compiled_chunk]
        self.look_all, self.look_count = None, 0
        if lookahead:
            look, compiled_look = compile_function(
                point.mapaccum(f"{point.name()}_look", lookahead, accumulate), compile)
            flags.append(compiled_look)
            # Every candidate of a lookahead in one call, on two threads: the same results.
            self.look_count = lookahead_count
            self.look_all = Kernel(look.map(lookahead_count, "thread", 2))
        self.compiled = all(flags)
        self.output_names = self.single.output_names

    def run(self, kernel, q, f, x, targets):
        """A chained kernel over ``targets`` (count x m, padded with the last one), by name."""
        count = kernel.function.size_in(3)[1]
        block = np.empty((targets.shape[1], count))
        block[:, : len(targets)] = targets.T
        block[:, len(targets):] = targets[-1][:, None]
        return kernel.named(q, f, x, block)

    def one(self, q, f, x, target):
        """The single-point kernel at one target, by name (arrays of one column)."""
        return self.single.named(q, f, x, target)


def accepted_mask(out, columns):
    """Which points of ``columns`` were solved cleanly."""
    return ((out.converged[0, columns] > 0.5) & (out.psi_min[0, columns] > PSI_FLOOR)
            & (out.residual[0, columns] <= RESIDUAL_BOUND))


def accepted_prefix(out, limit):
    """How many leading points of a chained result were solved cleanly."""
    bad = np.flatnonzero(~accepted_mask(out, slice(0, limit)))
    return int(bad[0]) if bad.size else limit


def accepted(out, j=0):
    """Point ``j`` of a result was solved cleanly."""
    return bool(accepted_mask(out, slice(j, j + 1))[0])


def healthy(out, j=0):
    """Point ``j`` stopped short of convergence but nothing went wrong on the way."""
    return (out.converged[0, j] < 0.5 and out.psi_min[0, j] > PSI_FLOOR
            and bool(np.isfinite(out.q_next[:, j]).all()) and np.isfinite(out.residual[0, j]))
