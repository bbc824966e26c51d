"""Fixed coefficients: the classic extended Jacobian, and the paper's best fixed choice.

- ``fixed``: every coefficient at its ``fixed`` value, compiled; a point the
  chunk kernel does not finish goes to plain RMC.
- ``fixed-search``: the paper's footnote 4: every grid candidate (each
  coefficient's step, or ``solver.grid_step``) followed over the whole task
  with its coefficients fixed; the score is the sum of the CI over the points
  divided by their number (unsolved points count 0), the first best in grid
  order wins, and the task is then followed with it. The candidates run as
  independent jobs through Dask (``aej.parallel``).
- ``fixed-plain``: fixed coefficients through the plain numpy RMC, the
  reference ``fixed`` is tested against (not offered in task files).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dataclasses import dataclass

import numpy as np

from .. import parallel
from ..driver import follow
from ..grid import coefficient_grid, first_maximum
from ..kernels.buffer import Kernel
from ..kernels.bundle import PointKernels
from ..kernels.point import extended_jacobian_point, held_point
from ..kernels.settings import Iterations
from .base import ChoosingMethod, cached_function
from .batched import BatchedMethod, BatchOptions
from .registry import register

if TYPE_CHECKING:
    import casadi as ca

    from ..model import Model
    from ..paths import TaskPath
    from .base import PointResult, SolverSettings


def fixed_point(model: Model, tolerance: float, hold: str,
                unroll: int = BatchOptions().unroll) -> ca.Function:
    """The per-point kernel function ``fixed`` runs (``aej.export`` writes it as C)."""
    return extended_jacobian_point(model, Iterations(tolerance, unroll), hold=hold)


@dataclass
class FixedOptions(BatchOptions):
    """``solver.fixed``: how the compiled kernels of ``fixed`` are cut."""


@register("fixed")
class Fixed(BatchedMethod, ChoosingMethod):
    """Fixed coefficients, compiled; points the kernel does not finish go to plain RMC."""

    Options = FixedOptions
    options_key = "fixed"

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        o = settings.options_for(Fixed)
        hold = cls.hold_for(settings)
        return [cached_function(model, ("fixed", settings.tolerance, hold, o.unroll),
                              lambda: fixed_point(model, settings.tolerance, hold, o.unroll))]

    def __init__(self, model: Model, settings: SolverSettings,
                 coefficients: np.ndarray | None = None):
        super().__init__(model, settings)
        o = self.options = settings.options_for(Fixed)
        point, = self.kernel_functions(model, settings)
        self.kernels = PointKernels(point, o.chunk, settings.compile, wait=settings.compile_wait)
        # Interpreted: it runs only for points that need more than one call.
        self.resume = Kernel(held_point(model, Iterations(settings.tolerance, o.unroll),
                                        self.hold))
        self.f = (model.fixed_coefficients() if coefficients is None
                  else np.asarray(coefficients, dtype=float))

    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        out, good = self.solve_chunk(q, self.f, x, k)
        kept = self._kept(out, good, k, self.f)
        if kept is not None:
            return kept
        return [self.solve_point(q, x, self.targets[k], self.f)]

    def choose(self, q: np.ndarray, x: np.ndarray, J_q: np.ndarray, rows: np.ndarray,
               f_previous: np.ndarray) -> np.ndarray:
        return self.f


@register("fixed-plain", listed=False)
class FixedPlain(ChoosingMethod):
    """Fixed coefficients through the plain numpy RMC (the reference for ``fixed``)."""

    def choose(self, q: np.ndarray, x: np.ndarray, J_q: np.ndarray, rows: np.ndarray,
               f_previous: np.ndarray) -> np.ndarray:
        return self.model.fixed_coefficients()


_searching = {}     # this worker's search: its "key" (robot, generated, settings), "method"


def score_fixed(robot: str, generated: str | None, targets: np.ndarray, q0: np.ndarray,
                coefficients: np.ndarray, settings: SolverSettings) -> tuple[float, int]:
    """Follow the whole task with fixed ``coefficients``: (sum of CI / points, solved).

    A worker builds one ``Fixed`` per robot and settings and gives each candidate its
    coefficients (the kernels take them as an input): building the kernels costs several
    times a short task's points."""
    model = parallel.worker_model(robot, generated)
    if _searching.get("key") != (robot, generated, settings):
        _searching.update(key=(robot, generated, settings), method=Fixed(model, settings))
    method = _searching["method"]
    method.f = np.array(coefficients, dtype=float)
    result = follow(model, method, targets, q0)
    return float(np.sum(result.ci)) / len(targets), result.solved


@register("fixed-search")
class FixedSearch(Fixed):
    """The paper's choice of fixed coefficients (footnote 4): the grid point with the best GCI."""

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: TaskPath | None = None) -> None:
        super().begin(targets, q0, path)
        candidates = coefficient_grid(self.model.coefficients, self.settings.grid_step)
        generated = str(self.model.path.parent) if self.model.path else None
        outcomes = parallel.run_all(score_fixed, candidates, self.model.name, generated,
                                    np.asarray(targets), np.asarray(q0), settings=self.settings)
        scores = np.array([score for score, _ in outcomes])
        best = first_maximum(scores)
        self.f = candidates[best].copy()
        self.search_report = {"candidates": len(candidates), "best_score": float(scores[best]),
                              "coefficients": {c.name: float(v) for c, v in
                                               zip(self.model.coefficients, self.f)}}

    def report(self) -> dict:
        return {"fixed_search": getattr(self, "search_report", None)}
