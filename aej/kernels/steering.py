"""The self-motion's steering: the measure it climbs, and how far it goes at a point.

``steering_measure`` is the gradient of the measure (log psi of the conditioning matrix and,
where joints are eliminated, of a second matrix; optionally the robot's own task Jacobian's
index and the joint limits' barrier); ``steered_level`` turns it into the constraint levels
a steered point's RMC aims at: the gradient projected onto the self-motion, its length the
maximizer of the measure's quadratic model along it (the curvature from a second
difference of the measure), capped by the task step and by the joint limits ahead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from ..model import Model

from .symbolic import (conditioning_matrix_sx, constraint_rows, log_order_index_sx,
                       log_order_index_with_slope, log_psi_sx, rows_matrix, task_position_sx)


STEER_MEASURES = ("extended", "eliminated", "task")


def steering_measure(model: Model, kind: str = "extended", limits: bool | float = False,
                     task: bool = False, task_weight: float = 1.0) -> ca.Function:
    """(q, f, x_guess) -> the gradient in q of the measure the self-motion climbs
    (``measure_sx``); the task term's through its closed-form derivative in the task
    Jacobian (``log_order_index_with_slope``) and the Jacobian's own reverse sweep."""
    q, f, x_guess = _symbols(model)
    rest, J_t = _measure_parts(model, q, f, x_guess, kind, limits, task)
    gradient = ca.gradient(rest, q)
    if J_t is not None:
        slope = _weighed(log_order_index_with_slope(J_t)[1], task_weight)
        gradient = gradient + ca.jtimes(ca.vec(J_t), q, ca.vec(slope), True)
    return ca.Function(f"{model.name}_steer_gradient", [q, f, x_guess], [gradient])


def steering_value(model: Model, kind: str = "extended", limits: bool | float = False,
                   task: bool = False, task_weight: float = 1.0) -> ca.Function:
    """(q, f, x_guess) -> the measure the self-motion climbs (``measure_sx``)."""
    q, f, x_guess = _symbols(model)
    return ca.Function(f"{model.name}_steer_measure", [q, f, x_guess],
                       [measure_sx(model, q, f, x_guess, kind, limits, task, task_weight)])


def _weighed(term, weight):
    """``weight`` times the task term (itself where the weight is 1: the same graph)."""
    return term if weight == 1.0 else float(weight) * term


def _symbols(model):
    return (ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x_guess", model.m))


def measure_sx(model: Model, q: ca.SX, f: ca.SX, x_guess: ca.SX, kind: str = "extended",
               limits: bool | float = False, task: bool = False,
               task_weight: float = 1.0) -> ca.SX:
    """The measure the self-motion climbs at q: log psi of the conditioning matrix S and,
    where joints are eliminated (S alone does not see the eliminated block H_a degenerate),
    of a second matrix, alike: ``extended``, J_eq, the matrix RMC solves,
    log(psi(S) psi(J_eq)); ``eliminated``, H_a, the other matrix J_eq's block elimination
    inverts, log(psi(S) psi(H_a)). Without eliminated joints S is J_eq and both are
    log psi(J_eq).

    With ``limits``, each joint with limits [low, high] adds log of its distance measure
    (q - low)(high - q) / ((high - low) / 2)^2: like psi, 1 at its best (mid-range) and 0
    where the joint must not go, so the measure is the log of a product of such factors
    (``limit_measure_sx``). With ``task`` (and for ``kind`` task, alone), it also climbs
    log kappa_k of the robot's task Jacobian J_t = J_x^-1 J_q (m x n; a pose task's
    translational rows divided by ``model.task_length``), k = ``TASK_INDEX_ORDER``
    (``log_order_index_sx``): the distance from the robot's singularities, the common
    measure's (the CI of J_t) through an index within 6^(1/32) of it that stays smooth where
    J_t's two smallest singular values cross (log psi rises there while the CI falls); 0
    where J_t's singular values are equal, -inf where it loses rank. ``task_weight``
    multiplies that term."""
    rest, J_t = _measure_parts(model, q, f, x_guess, kind, limits, task)
    if J_t is None:
        return rest
    return rest + _weighed(log_order_index_sx(J_t), task_weight)


def _measure_parts(model, q, f, x_guess, kind, limits, task):
    """``measure_sx`` as (its terms but the task term, the task Jacobian J_t whose index is
    the task term, or None)."""
    if kind not in STEER_MEASURES:
        raise ValueError(f"steering measure {kind!r}: one of {', '.join(STEER_MEASURES)}")
    x = task_position_sx(model, q, x_guess)
    _, J_q = model.functions["jacobians"](x, q)
    H = rows_matrix(constraint_rows(model, q), f)
    J_t = None
    if kind == "task":
        # The robot's own task Jacobian alone: the coefficients, chosen at every point,
        # keep the extended Jacobian conditioned; the self-motion climbs the robot's.
        measure = ca.SX(0.0)
        J_t = model.task_jacobian_sx(x, q)
    else:
        measure = log_psi_sx(conditioning_matrix_sx(model, J_q, H))[0]
        if model.eliminate:
            second = (ca.vertcat(J_q, H) if kind == "extended"
                      else H[:, list(model.eliminate)])
            measure = measure + log_psi_sx(second)[0]
        if task:
            J_t = model.task_jacobian_sx(x, q)
    if limits is True:
        measure = measure + limit_measure_sx(model, q)
    elif limits:        # a margin: only near a limit
        measure = measure + near_limit_measure_sx(model, q, float(limits))
    return measure, J_t


# The central second difference's step along the self-motion direction (scaled to a largest
# joint motion of 1): the fourth root of the machine epsilon times a joint's scale, where it
# loses the fewest digits to rounding (eps / t^2) and to the fourth derivative (t^2).
CURVATURE_STEP = float(np.finfo(float).eps) ** (1 / 4)


def curvature_along(measure: ca.Function, q: ca.SX, f: ca.SX, x_guess: ca.SX,
                    v: ca.SX) -> ca.SX:
    """v^T H v of the steering measure at q along v, from its values at q - t v, q and
    q + t v: (m(q + t v) + m(q - t v) - 2 m(q)) / t^2, t = ``CURVATURE_STEP`` / max |v|.
    Two values of the measure (the one at q
    shares the gradient's forward sweep) in place of the exact second derivative or a
    second gradient: on a 7-joint pose arm a tenth fewer instructions in the steered point
    than a forward difference of the gradient, and the curvature to about 1e-7 of the
    Hessian's scale along v."""
    t = CURVATURE_STEP / (ca.mmax(ca.fabs(v)) + 1e-300)
    return (measure(q + t * v, f, x_guess) + measure(q - t * v, f, x_guess)
            - 2 * measure(q, f, x_guess)) / t ** 2


def limit_measure_sx(model: Model, q: ca.SX) -> ca.SX:
    """The sum over the joints with limits [low, high] of log((q - low)(high - q) / half^2),
    half = (high - low) / 2: 0 at mid-range, -inf at a limit (floored past it)."""
    total = ca.SX(0.0)
    for log_g in _log_limit_distances(model, q):
        total = total + log_g
    return total


def _log_limit_distances(model, q):
    """log((q - low)(high - q) / half^2) of each joint with limits (half the range: 0 at
    mid-range, -inf at a limit, floored past it)."""
    for j, joint in enumerate(model.joints):
        if joint in model.limits:
            low, high = model.limits[joint]
            half = (high - low) / 2
            yield ca.log(ca.fmax((q[j] - low) * (high - q[j]), 1e-300) / half ** 2)


def near_limit_measure_sx(model: Model, q: ca.SX, margin: float) -> ca.SX:
    """A barrier only near the limits: for each joint with limits [low, high], with
    g = (q - low)(high - q) / half^2 (1 at mid-range, 0 at a limit) and g0 its value at
    ``margin`` of the range from a limit, -(log g0 - log g)^2 where g < g0, else 0 (once
    differentiable): the self-motion is free where the joints are far from their limits and
    turns away from a limit within ``margin`` of its range."""
    total = ca.SX(0.0)
    g0 = np.log(4 * margin * (1 - margin))
    for log_g in _log_limit_distances(model, q):
        total = total - ca.fmax(g0 - log_g, 0) ** 2
    return total


def within_limits(model: Model, q: ca.SX, v: ca.SX, s: ca.SX) -> ca.SX:
    """The self-motion length s, capped so that the self-motion s v covers at most half the
    distance from q to each joint limit ahead of it: a limit is approached, never crossed,
    by the self-motion (the target step alone may still take a joint past it)."""
    for j, joint in enumerate(model.joints):
        if joint in model.limits:
            low, high = model.limits[joint]
            ahead = ca.if_else(v[j] > 0, high - q[j], q[j] - low)
            s = ca.fmin(s, 0.5 * ca.fmax(ahead, 0) / (ca.fabs(v[j]) + 1e-300))
    return s


def steered_level(model: Model, q0: ca.SX, f: ca.SX, x_guess: ca.SX, target: ca.SX, x0: ca.SX,
                  J_x0: ca.SX, J_q0: ca.SX, rows0: list, measure: ca.Function,
                  gradient: ca.Function, speed: float) -> ca.SX:
    """The levels of ``steered_point``'s self-motion at q0: h_f(q0) + s w."""
    m, r = model.m, model.r
    # Self-motion up the steering measure, no faster than the task moves the joints.
    J_eq = ca.vertcat(J_q0, rows_matrix(rows0, f))
    g = gradient(q0, f, x_guess)
    w = ca.solve(J_eq.T, g)[m:]
    v = ca.solve(J_eq, ca.vertcat(ca.DM.zeros(m), w))
    task_step = ca.solve(J_eq, ca.vertcat(ca.mtimes(J_x0, target - x0), ca.DM.zeros(r)))
    reach = speed * (ca.mmax(ca.fabs(task_step)) / (ca.mmax(ca.fabs(v)) + 1e-300))
    bend = curvature_along(measure, q0, f, x_guess, v)
    s = ca.if_else(bend < 0, ca.fmin(reach, -ca.dot(g, v) / bend), reach)
    s = within_limits(model, q0, v, s)
    return model.functions["constraints"](q0, f) + s * w
