"""``adaptive``'s options, declared once, and what they resolve to on a robot: the
coefficient candidates of the box and the self-motion's steering (its measure, whether the
robot's own task Jacobian is climbed, its speed), "auto" and nulls decided from the
constraint rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from ..model import Model

from ..grid import coefficient_grid, sampled_box
from ..kernels.steering import STEER_MEASURES
from ..options import option
from .batched import BatchOptions


@dataclass
class AdaptiveOptions(BatchOptions):
    """``solver.adaptive`` in a task file."""

    coefficient_steps: int = option(2, "Newton steps on f (steered: on the previous f and "
                                       "again on the better start; search: before each of "
                                       "the first RMC iterations)", minimum=0, maximum=16)
    improve_iterations: int = option(3, "search: how many of a point's first RMC iterations "
                                        "improve f",
                                     minimum=0, maximum=64)
    final_steps: int = option(2, "Newton steps on f at the posture reached", minimum=0,
                              maximum=16)
    newton_limit: int = option(6, "above this many coefficients, gradient steps (O(p)) instead "
                                  "of Newton steps", minimum=0, maximum=64)
    global_below: float = option(0.5, "search: global pass and lookahead when the CI falls "
                                      "below this fraction of the best CI reached so far",
                                 minimum=0.0, maximum=1.0)
    cooldown: int = option(16, "search: points between two such passes", minimum=0, maximum=10**6)
    lookahead: int = option(64, "search: points followed from each candidate of a pass "
                                 "(0: none)",
                            minimum=0, maximum=4096)
    lookahead_candidates: int = option(4, "search: global candidates the lookahead compares",
                                       minimum=1, maximum=64)
    lookahead_every: int = option(0, "search: also run a pass every this many points (0: never)",
                                  minimum=0, maximum=10**6)
    near_best: float = option(0.02, "search: global candidates within this CI of the best "
                                     "compete",
                              minimum=0.0, maximum=1.0)
    switch_margin: float = option(0.02, "search: a pass leaves the current f only for this "
                                        "much more mean CI", minimum=0.0, maximum=1.0)
    proximal: float = option(1e-3, "search: weight of -|(f - f_previous)/span|^2 in the "
                                   "objective",
                             minimum=0.0, maximum=1.0)
    max_global_candidates: int = option(4096, "the box's candidates: a grid larger than this is "
                                              "replaced by a seeded sample of the box",
                                        minimum=1, maximum=1_000_000)
    max_substeps: int = option(16, "the last fallback splits a step into up to this many",
                               minimum=1, maximum=1024)
    lock: bool = option(True, "on a path with a period, lock the coefficients and constraint "
                              "levels to it (steered: once the run repeats itself, or closed "
                              "onto the period it has run where it is not back a lap after a "
                              "period; search: the second period, blended onto) "
                              "(aej.methods.lock)")
    steer: bool = option(True, "coefficients and self-motion as functions of the posture "
                               "(aej.kernels.point.steered_point); false: the warm-started "
                               "search with global passes and lookahead")
    steer_measure: str = option("auto", "steered, where joints are eliminated: the "
                                        "self-motion climbs log psi(S) + log psi(J_eq) "
                                        "(extended) or log psi(S) + log psi(H_a), the "
                                        "eliminated block (eliminated); auto: eliminated where "
                                        "the constraint rows are constant (linear "
                                        "constraints: H_a cannot degenerate, J_eq changes "
                                        "only through J_q), task otherwise; task: the "
                                        "robot's own task Jacobian alone (the coefficients, "
                                        "chosen at every point, keep S conditioned)",
                                choices=("auto",) + STEER_MEASURES)
    steer_speed: float | None = option(None, "steered: the self-motion moves the joints at "
                                             "most this many times as far as the target step "
                                             "does; default (null): 10 where the constraint "
                                             "rows are constant, as aej-gen --from-urdf writes "
                                             "them (H_a cannot degenerate and the near-limit "
                                             "barrier guards the limits), 2 otherwise",
                                       kind="number", exclusive_minimum=0.0, maximum=1000.0)
    steer_limit_margin: float = option(0.1, "steered, without steer_limits: the self-motion "
                                            "turns away from a joint limit within this "
                                            "fraction of the joint's range of it (a barrier "
                                            "that is 0 farther away; 0: off)", minimum=0.0,
                                       maximum=0.45)
    steer_limits: bool = option(False, "steered: the self-motion also climbs the log of each "
                                       "limited joint's distance to its limits, "
                                       "(q - low)(high - q) / (half range)^2, and so keeps "
                                       "off them (false: limits only cap its length)")
    steer_task_weight: float = option(1.0, "steered: the weight of the task term (log "
                                           "kappa_32 of the robot's own task Jacobian) "
                                           "against the others in the measure the "
                                           "self-motion climbs, where it is climbed",
                                      minimum=0.0, maximum=100.0)
    steer_task: bool | None = option(None, "steered: the self-motion also climbs log psi of "
                                           "the robot's own task Jacobian J_x^-1 J_q (the "
                                           "distance from the robot's singularities); "
                                           "default (null): where the constraint rows are "
                                           "constant, as aej-gen --from-urdf writes them",
                                     kind="boolean")


def global_candidates(model: Model, options: AdaptiveOptions) -> np.ndarray:
    """The coefficient candidates of the box: its grid, or a seeded sample where the grid
    would have more than ``max_global_candidates`` points (with the fixed coefficients)."""
    size = np.prod([int(np.floor((c.high - c.low) / c.step + 1e-9)) + 1
                    for c in model.coefficients], dtype=float)
    if size <= options.max_global_candidates:
        return coefficient_grid(model.coefficients)
    return sampled_box(model.coefficients)


class Steering(NamedTuple):
    """What the steered self-motion climbs and how fast (``steering``)."""

    measure: str          # one of STEER_MEASURES
    task: bool            # the robot's own task Jacobian climbed too
    speed: float          # the self-motion at most this many times the target step's motion
    task_weight: float    # the task term's weight in the measure


LINEAR_STEER_SPEED = 10.0    # steer_speed's default where the constraint rows are constant
# ... and where they depend on the posture: the least of 1, 2, 3 at which both of the paper's
# tests run whole from Fig. 4's posture moved by up to 1e-9 over 20 seeded starts (the
# figures: docs/concepts/steering.md).
POSTURE_STEER_SPEED = 2.0


def steering(model: Model, options: AdaptiveOptions) -> Steering:
    """The self-motion's ``Steering``, the options' "auto" and nulls resolved from the
    constraint rows. Constant rows (linear constraints, as ``codegen.design`` writes them)
    cannot make H_a degenerate and change J_eq only through J_q, so the self-motion climbs
    S, H_a and the robot's task Jacobian, with an order of magnitude of room (speed 10) to
    follow the best posture as the target moves, the near-limit barrier keeping it off the
    limits. Where the rows depend on the posture, the coefficients chosen at every point
    keep S conditioned and the self-motion climbs the robot's own task Jacobian alone, at
    speed 2: climbing S and J_eq as well drove the paper's robot to postures where its own
    task Jacobian lost rank (a task GCI of 0.02 for S's 0.995), and the optimum of both
    measures at once lies near high values of both (docs/results/front.md)."""
    linear = constant_rows(model)
    measure = options.steer_measure
    if measure == "auto":
        measure = "eliminated" if linear else "task"
    task = linear if options.steer_task is None else options.steer_task
    speed = options.steer_speed
    if speed is None:
        speed = LINEAR_STEER_SPEED if linear else POSTURE_STEER_SPEED
    return Steering(measure, bool(task), float(speed), float(options.steer_task_weight))


def constant_rows(model: Model) -> bool:
    """Whether the constraint rows A_0..A_p do not depend on the posture."""
    q = ca.SX.sym("q", model.n)
    rows = model.functions["constraint_rows"](q)
    rows = list(rows) if isinstance(rows, (list, tuple)) else [rows]
    return all(ca.SX(row).is_constant() for row in rows)


def steers(options: AdaptiveOptions, hold: str) -> bool:
    """Whether ``adaptive`` steers: the steered step holds its levels at position level."""
    return options.steer and hold == "position"
