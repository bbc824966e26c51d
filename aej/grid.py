"""Coefficient grids, and choosing the coefficients f on one at a posture.

``GridSearch`` is the paper's first step (Section 3.2, Fig. 2): the CI on the
full grid of every coefficient's range (ends included, at its step), taking the
first maximum in ascending order of the coefficients as listed (the first one
varies slowest). All candidates combine numerically from one evaluation of the
constraint rows A_0..A_p, since dh/dq is affine in f.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .conditioning import ci_of
from .errors import SpecError

if TYPE_CHECKING:
    from .model import Model
    from .robot import Coefficient

TIE_TOLERANCE = 1e-12


MAX_AXIS = 1_000_000


def grid_count(low: float, high: float, step: float) -> int:
    """How many values ``grid_values`` gives, computed before anything is allocated."""
    count = (high - low) / step
    if not np.isfinite(count) or count > MAX_AXIS:
        raise SpecError(f"a grid step of {step:g} over [{low:g}, {high:g}] makes more than "
                        f"{MAX_AXIS:,} values; give a larger step")
    return int(np.floor(count + 1e-9)) + 2


def grid_values(low: float, high: float, step: float) -> np.ndarray:
    """low, low + step, ... up to high, with high itself always included."""
    grid_count(low, high, step)
    count = int(np.floor((high - low) / step + 1e-9))
    values = low + step * np.arange(count + 1)
    if high - values[-1] > 1e-9 * max(1.0, abs(high)):
        values = np.append(values, high)
    values[-1] = min(values[-1], high)
    return values


MAX_GRID = 2_000_000


def coefficient_grid(coefficients: Sequence[Coefficient],
                     step: float | None = None) -> np.ndarray:
    """All grid candidates, shape (N, p), in itertools.product order."""
    counts = [grid_count(c.low, c.high, step or c.step) for c in coefficients]
    size = float(np.prod(counts, dtype=float))
    if size > MAX_GRID:
        raise SpecError(f"the coefficient grid has about {size:.3g} candidates per point "
                        f"({' x '.join(str(k) for k in counts)}); at most {MAX_GRID:,} are "
                        f"searched: use the adaptive method or a larger solver.grid_step")
    axes = [grid_values(c.low, c.high, step or c.step) for c in coefficients]
    return np.array(list(itertools.product(*axes)), dtype=float)


class GridSearch:
    """Exhaustive CI maximization over a fixed coefficient grid."""

    def __init__(self, model: Model, step: float | None = None):
        self.model = model
        self.candidates = coefficient_grid(model.coefficients, step)

    def best(self, J_q: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, float]:
        """(f, CI) of the first grid maximum at the posture with these J_q and rows."""
        ci = ci_of(self.model, J_q, rows, self.candidates)
        k = first_maximum(ci)
        return self.candidates[k].copy(), float(ci[k])


def first_maximum(ci: np.ndarray, tie: float = TIE_TOLERANCE) -> int:
    """Index of the first value within ``tie`` of the maximum.

    Where a coefficient has no effect at a posture (its basis function's
    gradient vanishes), the CI is the same for all its values in exact
    arithmetic but differs in the last bits numerically; without a tolerance
    the choice among them would be decided by rounding.
    """
    return int(np.argmax(ci >= np.max(ci) - tie))


NEAR_SINGULAR_CI = 1e-6     # an RMC step there amplifies a residual a million-fold
MAX_CHECKED = 100_000       # candidates ranked for the check at most


def sampled_box(coefficients: Sequence[Coefficient], seed: int = 0) -> np.ndarray:
    """A seeded sample of the coefficient box, 64 + 16 p uniform draws and the fixed
    coefficients last: the box's candidates where its grid is too large to rank whole."""
    rng = np.random.default_rng(seed)
    low = np.array([c.low for c in coefficients])
    high = np.array([c.high for c in coefficients])
    count = 64 + 16 * len(coefficients)
    return np.vstack([low + (high - low) * rng.random((count, len(coefficients))),
                      [c.fixed for c in coefficients]])


def best_ci_at(model: Model, q: np.ndarray, x: np.ndarray,
               candidates: np.ndarray | None = None) -> float:
    """The highest CI at one posture over ``candidates`` (rows of coefficients; default the
    coefficient grid, or ``sampled_box`` where it has more than MAX_CHECKED candidates).
    Below NEAR_SINGULAR_CI no coefficient of the box helps there: the start warning and
    ``adaptive``'s account of a failed point both ask this."""
    if candidates is None:
        counts = [grid_count(c.low, c.high, c.step) for c in model.coefficients]
        candidates = (sampled_box(model.coefficients)
                      if float(np.prod(counts, dtype=float)) > MAX_CHECKED
                      else coefficient_grid(model.coefficients))
    with np.errstate(all="ignore"):
        _, J_q, rows = model.linearize(x, q)
        ci = ci_of(model, J_q, rows, candidates)
    return float(np.max(np.nan_to_num(ci, nan=0.0)))
