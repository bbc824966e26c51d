"""``optimal``'s options, declared once (``solver.optimal`` in a task file)."""

from __future__ import annotations

from dataclasses import dataclass

from ..options import option


@dataclass
class OptimalOptions:
    """``solver.optimal`` in a task file."""

    cyclic: bool | None = option(None, "solve one period with periodic joints and coefficients "
                                       "(default: where the path holds two periods or more; "
                                       "true needs a path whose targets repeat)",
                                 kind="boolean")
    max_step: float | None = option(None, "bound on every joint step (default: 4 times the "
                                          "joint motion the pseudoinverse needs at the start "
                                          "for the path's largest target step, or the warm "
                                          "start's largest step where that is larger)",
                                    kind="number", exclusive_minimum=0.0)
    smoothness: float = option(1e-3, "weight of the mean squared joint step, in units of "
                                     "max_step", minimum=0.0)
    coefficient_smoothness: float = option(1e-3, "weight of the mean squared coefficient step, "
                                                 "in units of each coefficient's box",
                                           minimum=0.0)
    transient: int | None = option(None, "points of the transient from a given start onto the "
                                         "periodic path (default: one lap)", kind="integer",
                                   minimum=0, maximum=10**6)
    max_iterations: int = option(1000, "IPOPT iterations", minimum=1, maximum=100_000)
    ipopt_tolerance: float = option(1e-6, "IPOPT's convergence tolerance (the postures are "
                                          "polished onto the closure afterwards)",
                                    exclusive_minimum=0.0)
    grid_warm_start: bool = option(False, "also solve the program from adaptive-grid's "
                                          "solution (where it completes) and keep the optimum "
                                          "with the higher mean measure: IPOPT's optimum is a "
                                          "local one; up to about three times the time")
    task_weight: float | None = option(None, "weight w of the robot's own task Jacobian in the "
                                             "program's measure: (1 - w) mu(S) + w kappa_32 of "
                                             "the task Jacobian, for the front between the two "
                                             "(default: the measure adaptive's steering "
                                             "climbs, see the docs)",
                                       kind="number", minimum=0.0, maximum=1.0)
