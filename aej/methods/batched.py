"""Methods that solve runs of points in one compiled call (``aej.kernels.bundle``).

A chunk kernel follows up to ``chunk`` points from the current posture; the
cleanly solved prefix is kept. A point the kernel stopped short of (its
``unroll`` iterations used up, nothing wrong on the way) is iterated on from
its iterate, with what its start fixed held (``_resume``), until it converges or
``max_iterations`` is spent.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import functools
from collections.abc import Callable

from dataclasses import dataclass

import numpy as np

from ..conditioning import conditioning_index
from ..kernels.bundle import ChunkSpan, accepted, accepted_prefix, healthy
from ..kernels.point import PSI_FLOOR, reports_exact_ci
from ..options import option
from .base import Method, PointResult

if TYPE_CHECKING:
    from ..kernels.buffer import Outputs
    from ..kernels.bundle import PointKernels
    from ..paths import TaskPath


@dataclass
class BatchOptions:
    """How the compiled kernels are cut: iterations per call and points per chunk."""

    unroll: int = option(6, "RMC iterations inside one kernel call", minimum=1, maximum=64)
    chunk: int = option(64, "points per kernel call at most (after a call cut short, 4, then "
                                "doubled at every clean call)", minimum=1, maximum=4096)


def go_on(call: Callable[[np.ndarray, np.ndarray], Outputs], out: Outputs, j: int,
          budget: int) -> Outputs | None:
    """The one continuation of a point: point ``j`` of ``out``, stopped short of
    convergence with nothing wrong on the way (``healthy``), iterated on by ``call(q, x)``
    (one kernel call from the iterate q, x its task position, with what the point's start
    fixed held) within ``budget`` RMC iterations in all. Returns the accepted call's
    outputs with its iterations the total, or None: the point was not healthy, a call met
    a singular matrix or a non-finite posture, or the budget ran out."""
    if not healthy(out, j):
        return None
    q, x = out.q_next[:, j], out.x_next[:, j]
    total = int(out.iterations[0, j])
    while total < budget:
        step = call(q, x)
        taken = int(step.iterations[0, 0])
        total += taken
        if step.psi_min[0, 0] <= PSI_FLOOR or not np.isfinite(step.q_next).all():
            return None
        if accepted(step) and total <= budget:
            step.iterations[0, 0] = total
            return step
        if taken == 0:          # a call that takes no step would never end the loop
            return None
        q, x = step.q_next[:, 0], step.x_next[:, 0]
    return None


class BatchedMethod(Method):
    """A method whose ``kernels`` (a ``PointKernels``) solve runs of points."""

    kernels = None
    resume = None       # a Kernel going on with a point from its iterate (``_resume``)
    holds_level = True  # its kernels report what a point's start fixed (HELD_OUTPUTS)
    _spans = None

    @functools.cached_property
    def exact_ci(self) -> bool:
        """Whether the point kernels report the exact CI (``ci``) or psi
        (``aej.kernels.point.reports_exact_ci``)."""
        return reports_exact_ci(self.model)

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: TaskPath | None = None) -> None:
        super().begin(targets, q0, path)
        self._spans = None       # every run starts with whole chunks

    def chunk_span(self, kernels: PointKernels | None = None) -> ChunkSpan:
        """The ``ChunkSpan`` of ``kernels`` (default ``self.kernels``) in this run."""
        kernels = kernels or self.kernels
        if self._spans is None:
            self._spans = {}
        if kernels not in self._spans:
            self._spans[kernels] = ChunkSpan(kernels)
        return self._spans[kernels]

    def solve_chunk(self, q: np.ndarray, f: np.ndarray, x: np.ndarray,
                    k: int) -> tuple[Outputs, int]:
        """The chained kernel from point ``k``: (results, how many leading points were
        accepted)."""
        span = self.chunk_span()
        count = span.count(len(self.targets) - k)
        out = self.kernels.run(span.kernel(count), q, f, x, self.targets[k:k + count])
        good = accepted_prefix(out, count, self.settings.max_iterations)
        span.done(good, count)
        return out, good

    def _kept(self, out, good, k, anchor):
        """The chunk's ``good`` leading points, or point ``k`` (which started from the
        coefficients ``anchor``) iterated on to convergence where the kernel stopped short
        of it; None when neither."""
        if good:
            return self._chunk_results(out, good)
        more = self._continue(out, 0, self.targets[k], anchor)
        return self._chunk_results(more, 1) if more is not None else None

    def _resume(self, out, j, anchor):
        """The kernel that goes on with point ``j`` of ``out`` from its iterate, and the
        inputs its start fixed: (kernel, f, the inputs between x_guess and target). An
        extended-Jacobian point holds the coefficients and the level it aimed at
        (``held_point``), so that its answer does not depend on how its iterations are cut
        into calls; another point goes on with its own kernel, or ``self.resume``."""
        if self.holds_level:
            return self.resume, out.f_held[:, j], (out.level[:, j], anchor)
        return self.resume or self.kernels.single, out.f_next[:, j], ()

    def _continue(self, out, j, target, anchor, budget=None):
        """Point ``j`` of a chained result gone on from where the kernel stopped
        (``go_on``) within ``budget`` iterations in all (default ``max_iterations``), with
        what the point's start fixed held (``_resume``)."""
        budget = self.settings.max_iterations if budget is None else budget
        kernel, f, held = self._resume(out, j, anchor)
        return go_on(lambda q, x: kernel.named(q, f, x, *held, target), out, j, budget)

    def _chunk_results(self, out, count):
        if self.exact_ci:
            ci = out.ci[0, :count]
        else:
            # The exact CI of the conditioning matrices the kernel returns, in one batch.
            k = int(round(np.sqrt(out.S.shape[0])))
            S = out.S[:, :count].T.reshape(count, k, k).transpose(0, 2, 1)
            ci = conditioning_index(S)
        # One transposed copy per chunk; each point's arrays are rows (views) of it.
        q, x, f = (np.ascontiguousarray(a[:, :count].T) for a in (out.q_next, out.x_next,
                                                                   out.f_next))
        iterations, residual = out.iterations[0, :count].tolist(), out.residual[0, :count].tolist()
        return [PointResult(q[j], x[j], f[j], float(ci[j]), int(iterations[j]), residual[j])
                for j in range(count)]
