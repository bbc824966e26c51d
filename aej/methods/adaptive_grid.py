"""The paper's algorithm (Section 3.2, Fig. 2), exactly, and its per-iteration variant.

- ``adaptive-grid``: at each point, the CI on the whole coefficient grid at the
  current posture, the first maximum taken (``aej.grid.GridSearch``), then
  resolved-motion steps with those coefficients.
- ``adaptive-grid-rmc``: the same grid search repeated at every RMC iteration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..grid import GridSearch
from .base import ChoosingMethod
from .registry import register

if TYPE_CHECKING:
    import numpy as np

    from ..model import Model
    from .base import PointResult, SolverSettings


@register("adaptive-grid")
class AdaptiveGrid(ChoosingMethod):
    default_hold = "velocity"   # the paper's Eq. (4), exactly

    def __init__(self, model: Model, settings: SolverSettings):
        super().__init__(model, settings)
        self.search = GridSearch(model, settings.grid_step)

    def choose(self, q: np.ndarray, x: np.ndarray, J_q: np.ndarray, rows: np.ndarray,
               f_previous: np.ndarray) -> np.ndarray:
        f, _ = self.search.best(J_q, rows)
        return f


@register("adaptive-grid-rmc")
class AdaptiveGridRmc(AdaptiveGrid):
    """The grid search repeated at every RMC iteration, not only once per point."""

    def solve_point(self, q: np.ndarray, x: np.ndarray, target: np.ndarray,
                    f_previous: np.ndarray) -> PointResult:
        return self.resolve_point(q, x, target, None,
                                  choose=lambda J_q, rows: self.search.best(J_q, rows)[0])
