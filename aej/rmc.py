"""Resolved-motion steps toward one target (Eq. 4 discretized, Section 2).

With the coefficients f held, repeat
    J_eq(q) dq = [J_x(x(q), q) (target - x(q)); lower],   q <- q + dq
until max|dq| <= tolerance, where the lower rows hold the secondary tasks
h_f(q) = e:
- ``velocity`` (the paper's Eq. 4): lower = 0, so dh = 0 to first order only
  and h creeps by O(|dq|^2) a step;
- ``position``: lower = c - h_f(q) with c = h_f(q_start), the value at the
  posture the point starts from, so h_f is held exactly: with fixed
  coefficients the posture is then a function of the target, and a closed
  path gives closed joint paths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .conditioning import extended_jacobian
from .errors import PointFailure

if TYPE_CHECKING:
    from collections.abc import Iterable

    from .model import Model


@dataclass
class Reached:
    q: np.ndarray
    f: np.ndarray          # the coefficients of the last step
    iterations: int


def step_within_limits(model: Model, J_q: np.ndarray, F: np.ndarray, q: ArrayLike,
                       moving: Iterable[int]) -> tuple[np.ndarray, bool]:
    """(q after the step, whether a joint was held): the least-norm step of the ``moving``
    joints with J_q dq = F (F(x, q + dq) ~ F - J_q dq, J_q = -dF/dq), where a joint inside
    its limits that the step would carry past one is held at it and the others take the
    step again without it."""
    low, high = model.lower_limits, model.upper_limits
    q, moving, held = np.array(q, dtype=float), list(moving), False
    step, *_ = np.linalg.lstsq(J_q[:, moving], F, rcond=None)
    inside = (q >= low) & (q <= high)
    while moving:
        past = [i for i, d in zip(moving, step) if inside[i] and not low[i] <= q[i] + d <= high[i]]
        if not past:
            break
        held = True
        q[past] = np.clip(q[past] + step[[moving.index(i) for i in past]], low[past], high[past])
        moving = [i for i in moving if i not in past]
        step, *_ = np.linalg.lstsq(J_q[:, moving], F, rcond=None)
    if moving:
        q[moving] += step
    return q, held


def newton_on_closure(model: Model, target: np.ndarray, q: np.ndarray, free: list[int],
                      tolerance: float,
                      max_iterations: int, within_limits: bool = False) -> tuple:
    """(q, |F|, whether a joint was held at a limit, steps taken): Newton's least-norm steps
    on the ``free`` joints for F(target, q) = 0 (``step_within_limits`` within the limits),
    each shortened by halving until |F| decreases (Armijo), so that a step from near a
    singularity does not throw the posture onto a far root. Where no halving decreases |F|
    (a target out of reach, Newton at the closest posture, or |F| at rounding level), Newton
    stops there: taken whole, such steps carried an out-of-reach start thousands of radians
    away. |F| is that of the last posture tested against ``tolerance``."""
    residual, held, steps = np.inf, False, 0
    F = model.closure(target, q)
    for _ in range(max_iterations):
        residual = float(np.linalg.norm(F))
        if not np.isfinite(residual) or residual <= tolerance or not free:
            break
        _, J_q, _ = model.linearize(target, q)
        if within_limits:
            stepped, was_held = step_within_limits(model, J_q, F, q, free)
            held = held or was_held
        else:
            # F(x, q + dq) ~ F - J_q dq  (J_q = -dF/dq): least-norm step on the free joints.
            step, *_ = np.linalg.lstsq(J_q[:, free], F, rcond=None)
            stepped = q.copy()
            stepped[free] += step
        decreased = decreasing_step(model, target, q, stepped, residual)
        if decreased is None:
            break
        q, F = decreased
        steps += 1
    return q, residual, held, steps


def decreasing_step(model: Model, target: np.ndarray, q: np.ndarray, stepped: np.ndarray,
                    residual: float, halvings: int = 30) -> tuple | None:
    """(q + a (stepped - q), F there), a = 1, 1/2, 1/4, ...: the first with |F| <= (1 - 1e-4 a)
    |F(q)|, else None. The whole step is ``stepped`` itself, so that a joint it holds at a
    limit is at the limit to the bit."""
    step = stepped - q
    scale = 1.0
    with np.errstate(all="ignore"):
        for _ in range(halvings):
            trial = stepped if scale == 1.0 else q + scale * step
            F = model.closure(target, trial)
            if np.linalg.norm(F) <= (1.0 - 1e-4 * scale) * residual:
                return trial, F
            scale /= 2
    return None


def resolve(model: Model, q: ArrayLike, target: ArrayLike, f: ArrayLike, tolerance: float,
            max_iterations: int, x_guess: np.ndarray | None = None,
            choose: Callable | None = None, hold: str = "velocity") -> Reached:
    """Newton/RMC iterations from posture ``q`` to ``target`` with coefficients ``f``.

    With ``choose(J_q, rows) -> f`` the coefficients are chosen again at every
    iteration (``adaptive-grid-rmc``) instead of held.
    """
    q = np.array(q, dtype=float)
    start = q.copy()
    target = np.asarray(target, dtype=float)
    zeros = np.zeros(model.r)
    x = x_guess
    for iteration in range(1, max_iterations + 1):
        try:
            x = model.task_position(q, x)
        except PointFailure as failure:
            raise PointFailure(f"{failure.reason}: the step left the mechanism's workspace",
                               q, iteration) from None
        if not np.all(np.isfinite(x)):
            raise PointFailure("the task position x(q) is not real at the iterate: the step "
                               "left the mechanism's workspace", q, iteration)
        J_x, J_q, rows = model.linearize(x, q)
        if choose is not None:
            f = choose(J_q, rows)
        J_eq = extended_jacobian(J_q, model.constraint_jacobian(rows, f))
        lower = (model.constraints(start, f) - model.constraints(q, f) if hold == "position"
                 else zeros)
        rhs = np.concatenate([J_x @ (target - x), lower])
        try:
            dq = np.linalg.solve(J_eq, rhs)
        except np.linalg.LinAlgError:
            raise PointFailure("the extended Jacobian is singular", q, iteration) from None
        if not np.all(np.isfinite(dq)):
            raise PointFailure("the joint step is not finite", q, iteration)
        q = q + dq
        if np.max(np.abs(dq)) <= tolerance:
            return Reached(q, np.asarray(f, dtype=float), iteration)
    raise PointFailure(f"no convergence in {max_iterations} iterations "
                       f"(last max|dq| = {np.max(np.abs(dq)):.3g})", q, max_iterations)
