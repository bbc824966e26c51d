"""The solution methods, by name, all driven point by point by ``aej.driver``.

- ``fixed``: the classic extended Jacobian, every coefficient at its ``fixed`` value.
- ``adaptive-grid``: the paper's algorithm (Section 3.2, Fig. 2) exactly: at each
  point, the CI on the full coefficient grid at the current posture, the first
  maximum taken, then resolved-motion steps with those coefficients.
- ``adaptive-grid-rmc``: the same grid search repeated at every RMC iteration.
- ``adaptive``: continuous, compiled coefficient search (``aej.adaptive``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conditioning import ci_of
from .errors import SpecError
from .integrate import resolve
from .search import GridSearch


@dataclass
class SolverSettings:
    """Settings shared by every method (task file ``solver`` section)."""

    tolerance: float = 1e-10
    max_iterations: int = 100
    compile: bool = True            # build native kernels (else interpreted CasADi)
    grid_step: float | None = None  # grid methods: one step for every coefficient
    damping: float = 0.01           # dls: lambda (or, adaptive, its largest value)
    adaptive_damping: bool = False  # dls: damping only as sigma_min falls below ``damping``
    nullspace_gain: float | None = 0.1      # nullspace: step along the projected gradient
    nullspace_objective: str = "manipulability"  # or "ci"
    adaptive: dict | None = None    # options of the adaptive method (AdaptiveOptions)


@dataclass
class PointResult:
    q: np.ndarray
    x: np.ndarray
    f: np.ndarray
    ci: float
    iterations: int
    residual: float | None = None   # |F(target, q)| where the method computed it


class ExtendedJacobianMethod:
    """Choose coefficients at the current posture, then resolve to the target."""

    name = ""
    uses_coefficients = True

    def __init__(self, model, settings):
        self.model = model
        self.settings = settings

    def choose(self, q, x, J_q, rows, f_previous):
        raise NotImplementedError

    def begin(self, targets, q0=None):
        """Called once with every target of the path and the start before the first point."""
        self.targets = np.asarray(targets, dtype=float)

    def solve_points(self, q, x, k, f_previous):
        """Solve point ``k`` (and possibly more after it); a list of results."""
        return [self.solve_point(q, x, self.targets[k], f_previous)]

    def report(self):
        """Method-specific figures for the summary."""
        return {}

    def solve_point(self, q, x, target, f_previous):
        model = self.model
        _, J_q, rows = model.linearize(x, q)
        f = self.choose(q, x, J_q, rows, f_previous)
        reached = resolve(model, q, target, f, self.settings.tolerance,
                          self.settings.max_iterations, x)
        x_new = model.task_position(reached.q, x)
        _, J_q, rows = model.linearize(x_new, reached.q)
        ci = float(ci_of(model, J_q, rows, f))
        return PointResult(reached.q, x_new, f, ci, reached.iterations)


class FixedPlain(ExtendedJacobianMethod):
    """Fixed coefficients through the plain numpy RMC (the reference for ``fixed``)."""

    name = "fixed-plain"

    def choose(self, q, x, J_q, rows, f_previous):
        return self.model.fixed_coefficients()


class AdaptiveGrid(ExtendedJacobianMethod):
    name = "adaptive-grid"

    def __init__(self, model, settings):
        super().__init__(model, settings)
        self.search = GridSearch(model, settings.grid_step)

    def choose(self, q, x, J_q, rows, f_previous):
        f, _ = self.search.best(J_q, rows)
        return f


class AdaptiveGridRmc(AdaptiveGrid):
    """The grid search repeated at every RMC iteration, not only once per point."""

    name = "adaptive-grid-rmc"

    def solve_point(self, q, x, target, f_previous):
        model = self.model
        reached = resolve(model, q, target, None, self.settings.tolerance,
                          self.settings.max_iterations, x,
                          choose=lambda J_q, rows: self.search.best(J_q, rows)[0])
        x_new = model.task_position(reached.q, x)
        _, J_q, rows = model.linearize(x_new, reached.q)
        return PointResult(reached.q, x_new, reached.f, float(ci_of(model, J_q, rows, reached.f)),
                           reached.iterations)


METHOD_NAMES = ("fixed", "fixed-search", "adaptive-grid", "adaptive-grid-rmc", "adaptive", "pinv",
                "dls", "nullspace")
METHODS = dict.fromkeys(METHOD_NAMES)


def method_class(name):
    from .adaptive import Adaptive, Fixed, FixedSearch
    from .baselines import Dls, Nullspace, Pinv

    return {"fixed": Fixed, "fixed-search": FixedSearch, "adaptive-grid": AdaptiveGrid, "adaptive-grid-rmc": AdaptiveGridRmc,
            "adaptive": Adaptive, "fixed-plain": FixedPlain, "pinv": Pinv, "dls": Dls,
            "nullspace": Nullspace}[name]


def make_method(name, model, settings):
    if name not in METHODS:
        raise SpecError(f"unknown method '{name}'; methods: {', '.join(METHODS)}")
    return method_class(name)(model, settings)
