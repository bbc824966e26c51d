"""Per-point solver functions: one target, several resolved-motion iterations, one call.

Every point function maps (q, f, x_guess, target) to named outputs, the first
three of which (``q_next``, ``f_next``, ``x_next``) match the first three
inputs, so that ``mapaccum`` chains it over a run of points:

- ``ci`` (k <= 2, exact) or ``psi`` (k > 2), ``S`` (the conditioning matrix,
  flattened), for the extended-Jacobian functions;
- ``iterations`` (RMC steps taken), ``converged`` (max|dq| <= tolerance at the
  last step taken), ``psi_min`` (smallest psi of the matrices inverted on the
  way), ``residual`` (|F(target, q)|), for all;
- ``f_held`` and ``level`` (the coefficients RMC held and the constraint level
  its lower rows aim at), for the extended-Jacobian functions: what
  ``held_point`` goes on with where a point needs more than one call.

A point is accepted (``accepted``) when it converged, psi never fell to
``PSI_FLOOR`` and the residual is at most ``RESIDUAL_BOUND``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from ..model import Model

from .settings import FIXED, BaselineRule, Coefficients, Iterations, SelfMotion
from .steering import steered_level, steering_measure, steering_value
from .symbolic import (coefficient_box, conditioning_matrix_sx, conditioning_size,
                       constraint_rows, improve, log_psi_of_f, log_psi_sx, objective_function,
                       psi_context, rows_matrix, symbols, task_position_sx)

PSI_FLOOR = 1e-8
PSI_FULL_SCALE = 1e-4   # the full J_eq may be this much worse than S before a step is refused
RESIDUAL_BOUND = 1e-10
MAX_SECONDARY_STEP = 0.05
# What an extended-Jacobian point's start fixes, for ``held_point`` to go on with.
HELD_OUTPUTS = ["f_held", "level"]
# Instructions of unrolled candidate code (_PsiOfCandidates) above which the candidates run
# in a loop instead: about the size up to which the C compiler's time grows in step with the
# code, and faster beyond it (the figures: docs/concepts/adaptive.md).
UNROLL_BUDGET = 20_000


def _guarded_step(model, J_x, J_q, H, task_error, lower):
    """(psi, dq) of one RMC step J_eq dq = [J_x task_error; lower], J_eq = [J_q; H]: psi of
    the conditioning matrix, and where joints are eliminated also of J_eq itself (the Schur
    complement cannot see the eliminated block H_a degenerate; for the paper's robot,
    d1 -> 0), so that a step through a singular matrix is seen."""
    _, psi, _ = log_psi_sx(conditioning_matrix_sx(model, J_q, H))
    if model.eliminate:
        _, psi_full, _ = log_psi_sx(ca.vertcat(J_q, H))
        psi = ca.fmin(psi, psi_full / PSI_FULL_SCALE)
    dq = ca.solve(ca.vertcat(J_q, H), ca.vertcat(ca.mtimes(J_x, task_error), lower))
    return psi, dq


def reports_exact_ci(model: Model) -> bool:
    """Whether ``model``'s extended-Jacobian point functions report the exact CI of S
    (output ``ci``: S is at most 2 x 2) or psi (output ``psi``, a smooth ranking proxy)."""
    return conditioning_size(model) <= 2


def _iterate(model, q, x, rmc, step, carried=None):
    """The RMC loop every point function runs: up to ``rmc.unroll`` iterations from q, each
    ``step(iteration, q, x, J_x, J_q, active, carried) -> (psi, dq, carried)`` at the
    iterate (x its task position); a step is taken while the point is active, and the point
    stops once max|dq| <= ``rmc.tolerance``. ``carried`` is what a step passes to the next
    (the coefficients it improved, say). Returns (q, x at q, iterations, still active,
    smallest psi on the way, carried)."""
    fn = model.functions
    active, iterations, psi_min = ca.SX(1), ca.SX(0), ca.SX(1)
    for iteration in range(rmc.unroll):
        x = task_position_sx(model, q, x)
        J_x, J_q = fn["jacobians"](x, q)
        psi, dq, carried = step(iteration, q, x, J_x, J_q, active, carried)
        psi_min = ca.if_else(active, ca.fmin(psi_min, psi), psi_min)
        q = q + active * dq
        iterations = iterations + active
        active = active * (ca.mmax(ca.fabs(dq)) > rmc.tolerance)
    return q, task_position_sx(model, q, x), iterations, active, psi_min, carried


def _reached(model, q, f, J_q, rows, target, iterations, active, psi_min):
    """The outputs every extended-Jacobian point function ends with, and their names: the
    CI (k <= 2) or psi of the conditioning matrix at the posture reached, the iterations,
    whether it converged, the smallest psi on the way, |F(target, q)| and S flattened."""
    S = conditioning_matrix_sx(model, J_q, rows_matrix(rows, f))
    _, psi, ci = log_psi_sx(S)
    exact = reports_exact_ci(model)
    return ([ci if exact else psi, iterations, 1 - active, psi_min,
             ca.norm_2(model.functions["closure"](target, q)), ca.reshape(S, S.numel(), 1)],
            ["ci" if exact else "psi", "iterations", "converged", "psi_min", "residual", "S"])


def extended_jacobian_point(model: Model, rmc: Iterations, coefficients: Coefficients = FIXED,
                            hold: str = "velocity") -> ca.Function:
    """RMC on J_eq dq = [J_x (target - x); lower] with the coefficients improved on the way.

    Before each of the first ``coefficients.improve_iterations`` iterations,
    ``coefficients.steps`` projected ascent steps on log psi at the current iterate (none:
    fixed coefficients); after the last, ``final_steps`` more at the posture reached.
    ``hold`` (see ``aej.rmc``): lower = 0 (velocity) or h_f(q_start) - h_f(q)
    (position, with the current f), q_start being the input posture.
    """
    n, m, r, p = model.n, model.m, model.r, model.p
    fn = model.functions
    c = coefficients
    q0, f0 = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)
    low, high = coefficient_box(model)
    newton = c.uses_newton(p)
    objective = objective_function(model, newton, c.proximal) if c.steps else None
    zeros = ca.DM.zeros(r)
    improving = rmc.unroll if c.improve_iterations is None else c.improve_iterations

    def step(iteration, q, x, J_x, J_q, active, carried):
        f = carried[0]
        rows = constraint_rows(model, q)
        if c.steps and iteration < improving:
            f = ca.if_else(active, improve(objective, f, psi_context(model, J_q, rows), low,
                                           high, c.steps, newton, f0), f)
        level = fn["constraints"](q0, f)
        lower = level - fn["constraints"](q, f) if hold == "position" else zeros
        psi, dq = _guarded_step(model, J_x, J_q, rows_matrix(rows, f), target - x, lower)
        return psi, dq, (f, level)

    q, x, iterations, active, psi_min, (f, level) = _iterate(model, q0, x_guess, rmc, step,
                                                            (f0, None))
    _, J_q = fn["jacobians"](x, q)
    rows = constraint_rows(model, q)
    held = f
    if c.steps and c.final_steps:
        # Polish f at the posture reached: the coefficients the point reports and the
        # next point starts from.
        f = improve(objective, f, psi_context(model, J_q, rows), low, high, c.final_steps,
                    newton, f0)
    name = f"{model.name}_{'adaptive' if c.steps else 'fixed'}_{hold}_point"
    values, names = _reached(model, q, f, J_q, rows, target, iterations, active, psi_min)
    return ca.Function(name, [q0, f0, x_guess, target], [q, f, x] + values + [held, level],
                       ["q", "f", "x_guess", "target"],
                       ["q_next", "f_next", "x_next"] + names + HELD_OUTPUTS)


def held_point(model: Model, rmc: Iterations, hold: str = "position",
               polish: Coefficients = FIXED, name: str | None = None) -> ca.Function:
    """A point gone on from an iterate, with what its start fixed held.

    (q, f, x_guess, c, anchor, target) -> the outputs of ``extended_jacobian_point``:
    up to ``rmc.unroll`` RMC iterations from the iterate q with the coefficients f held,
    the lower rows ``c - h_f(q)`` (``hold`` position; 0 for velocity), then
    ``polish.final_steps`` projected Newton steps on f at the posture reached (with the
    proximal term about ``anchor``, the f the point started from), as the point's own
    kernel polishes. A point function's ``f_held`` and ``level`` outputs (the coefficients
    of its last RMC step and the level its lower rows aim at, h_f(q_start) or the steered
    level) are this function's ``f`` and ``c``: a point that needs more iterations than one
    call holds goes on to the same answer, whichever way its iterations are cut.
    """
    n, m, r, p = model.n, model.m, model.r, model.p
    fn = model.functions
    q0, f = ca.SX.sym("q", n), ca.SX.sym("f", p)
    level, anchor = ca.SX.sym("level", r), ca.SX.sym("anchor", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)
    q, x, iterations, active, psi_min = _rmc_to_level(
        model, q0, x_guess, f, level if hold == "position" else None, target, rmc)
    _, J_q = fn["jacobians"](x, q)
    rows = constraint_rows(model, q)
    f_out = f
    if polish.final_steps:
        low, high = coefficient_box(model)
        newton = polish.uses_newton(p)
        objective = objective_function(model, newton, polish.proximal)
        f_out = improve(objective, f, psi_context(model, J_q, rows), low, high,
                        polish.final_steps, newton, anchor)
    values, names = _reached(model, q, f_out, J_q, rows, target, iterations, active, psi_min)
    return ca.Function(name or f"{model.name}_held_{hold}_point",
                       [q0, f, x_guess, level, anchor, target], [q, f_out, x] + values + [f, level],
                       ["q", "f", "x_guess", "c", "anchor", "target"],
                       ["q_next", "f_next", "x_next"] + names + HELD_OUTPUTS)


def _rmc_to_level(model, q, x, f, level, target, rmc):
    """Up to ``rmc.unroll`` guarded RMC steps from q towards F(target, q) = 0,
    h_f(q) = level (f held; ``level`` None: the lower rows 0, the velocity hold): (q, x at
    q, iterations, still active, smallest psi on the way)."""
    fn = model.functions

    def step(iteration, q, x, J_x, J_q, active, carried):
        lower = (ca.DM.zeros(model.r) if level is None
                 else level - fn["constraints"](q, f))
        psi, dq = _guarded_step(model, J_x, J_q, rows_matrix(constraint_rows(model, q), f),
                                target - x, lower)
        return psi, dq, carried

    return _iterate(model, q, x, rmc, step)[:5]


TIE = 1e-9     # the mean of tied candidates counts as theirs within this of log psi


def _box_best(objective, context, candidates, psi, best):
    """The box's best coefficients: the mean of the candidates tied at the best psi (a
    coefficient with no effect at this posture goes to the middle of its range), unless that
    mean is worse than they are, as where psi is symmetric in a coefficient's sign and the
    mean of +c and -c is a singular 0; then the first of them in grid order."""
    count = candidates.shape[1]
    top = psi >= best
    mean = ca.mtimes(candidates, top.T) / ca.sum2(top)
    order = ca.DM(np.arange(count, dtype=float)).T
    first = ca.mmin(ca.if_else(top, order, count))
    first_best = ca.mtimes(candidates, (order == first).T)
    as_good = objective(mean, *context, mean)[0] >= ca.log(best + 1e-300) - TIE
    return ca.if_else(as_good, mean, first_best)


def _chosen_coefficients(model, objective, J_q0, rows0, candidates, warm, coefficient_steps,
                         newton):
    """The coefficients at a posture (its J_q and constraint rows): the best of
    ``candidates`` (``_box_best`` among ties) against each of ``warm`` improved by
    ``coefficient_steps`` projected Newton steps, the best by psi improved again."""
    low, high = coefficient_box(model)
    candidates = ca.DM(np.asarray(candidates, dtype=float).T)          # p x count
    context0 = psi_context(model, J_q0, rows0)
    psi_all = _PsiOfCandidates(model, candidates, context0)
    psi = psi_all.of_context(psi_all.free)
    best = ca.mmax(psi)
    f = _box_best(objective, context0, candidates, psi, best)
    score = ca.log(best + 1e-300)
    for start in warm:
        f_warm = improve(objective, start, context0, low, high, coefficient_steps, newton)
        psi_warm = objective(f_warm, *context0, f_warm)[0]
        f = ca.if_else(score > psi_warm, f, f_warm)
        score = ca.fmax(score, psi_warm)
    return improve(objective, f, context0, low, high, coefficient_steps, newton)


def _steering(model, motion):
    """The steering measure's value and gradient functions for ``motion``."""
    what = (motion.measure, motion.limits, motion.task, motion.task_weight)
    return steering_value(model, *what), steering_measure(model, *what)


def steered_point(model: Model, rmc: Iterations, coefficients: Coefficients,
                  motion: SelfMotion) -> ca.Function:
    """One point of ``adaptive``'s steered run: coefficients and self-motion as functions of
    the posture, then RMC at position level.

    At the input posture q: the coefficients are the better (by psi) of the best of
    ``coefficients.candidates`` (count x p, a grid or a seeded sample of the box;
    ``_box_best`` among ties) and the previous f improved by ``coefficients.steps``
    projected Newton steps, improved again. The self-motion then climbs the steering
    measure (``motion``, see ``steering_measure``): its gradient g is projected onto the self-motion
    through the constraint rows, w = (J_eq^-T g)[m:], v = J_eq^-1 [0; w] (J_q v = 0), and
    the levels move by s w, with s the maximizer of the measure's quadratic model along v,
    capped so that the self-motion is at most ``motion.speed`` times the joint motion the
    target step asks for (no target motion, no self-motion) and covers at most half the
    distance to each joint limit ahead (``aej.kernels.steering.within_limits``). RMC then
    solves [F; h_f(q) - h_f(q_in) - s w] = 0 with these f. ``coefficients.final_steps``
    polish f at the posture reached (the f the point reports and the next starts from).
    """
    n, m, p = model.n, model.m, model.p
    fn = model.functions
    c = coefficients
    q0, f0 = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)
    low, high = coefficient_box(model)
    newton = c.uses_newton(p)
    objective = objective_function(model, newton)
    measure, gradient = _steering(model, motion)

    x0 = task_position_sx(model, q0, x_guess)
    J_x0, J_q0 = fn["jacobians"](x0, q0)
    rows0 = constraint_rows(model, q0)
    f = _chosen_coefficients(model, objective, J_q0, rows0, c.candidates, [f0], c.steps,
                             newton)
    level = steered_level(model, q0, f, x_guess, target, x0, J_x0, J_q0, rows0, measure,
                          gradient, motion.speed)
    q, x, iterations, active, psi_min = _rmc_to_level(model, q0, x_guess, f, level, target,
                                                      rmc)
    _, J_q = fn["jacobians"](x, q)
    rows = constraint_rows(model, q)
    held = f
    if c.final_steps:
        f = improve(objective, f, psi_context(model, J_q, rows), low, high, c.final_steps,
                    newton)
    values, names = _reached(model, q, f, J_q, rows, target, iterations, active, psi_min)
    return ca.Function(f"{model.name}_steered_point", [q0, f0, x_guess, target],
                       [q, f, x] + values + [held, level], ["q", "f", "x_guess", "target"],
                       ["q_next", "f_next", "x_next"] + names + HELD_OUTPUTS)


def blend_point(model: Model, rmc: Iterations, coefficients: Coefficients,
                motion: SelfMotion) -> ca.Function:
    """A point of a steered run's closing onto the period it recorded (``aej.methods.lock``).

    (q, f, x_guess, f_record, q_record, w, target) -> the outputs of ``steered_point`` and
    ``level``; q, f and x_guess chain under ``mapaccum(.., 3)``. The coefficients are chosen
    at q as ``steered_point`` chooses them, with the record's coefficients at this target
    (``f_record``) as a second warm start. The lower rows aim at
    (1 - w) (h_f(q) + s w_sm) + w h_f(q_record): the steered self-motion's levels
    (``steered_level``) moving to those of q_record, the posture one period earlier at this
    target. At w = 1 q_record is a root of F(target, q) = 0, h_f(q) = h_f(q_record) whatever
    f is, so the run comes onto its record with the coefficients its postures on the way
    condition best, instead of the coefficients moved from the last free ones to the
    record's, or the record's at a posture that is not yet the record's (which took the
    paper's circle down to a CI of 0.1). ``f_next`` is the f RMC held and ``level`` the
    level aimed at, to go on from an iterate with ``levels_point`` (w = 1)."""
    n, m, p = model.n, model.m, model.p
    fn = model.functions
    q0, f0, f_record = ca.SX.sym("q", n), ca.SX.sym("f", p), ca.SX.sym("f_record", p)
    q_record, w = ca.SX.sym("q_record", n), ca.SX.sym("w")
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)
    newton = coefficients.uses_newton(p)
    objective = objective_function(model, newton)
    measure, gradient = _steering(model, motion)

    x0 = task_position_sx(model, q0, x_guess)
    J_x0, J_q0 = fn["jacobians"](x0, q0)
    rows0 = constraint_rows(model, q0)
    f = _chosen_coefficients(model, objective, J_q0, rows0, coefficients.candidates,
                             [f0, f_record], coefficients.steps, newton)
    steered = steered_level(model, q0, f, x_guess, target, x0, J_x0, J_q0, rows0, measure,
                            gradient, motion.speed)
    level = (1 - w) * steered + w * fn["constraints"](q_record, f)
    q, x, iterations, active, psi_min = _rmc_to_level(model, q0, x_guess, f, level, target,
                                                      rmc)
    _, J_q = fn["jacobians"](x, q)
    values, names = _reached(model, q, f, J_q, constraint_rows(model, q), target, iterations,
                             active, psi_min)
    return ca.Function(f"{model.name}_blend_point",
                       [q0, f0, x_guess, f_record, q_record, w, target],
                       [q, f, x] + values + [level],
                       ["q", "f", "x_guess", "f_record", "q_record", "w", "target"],
                       ["q_next", "f_next", "x_next"] + names + ["level"])


def levels_point(model: Model, rmc: Iterations) -> ca.Function:
    """RMC to a target with coefficients and constraint levels given with the point.

    (q, x_guess, f, c, w, q_root, target) -> ``q_next``, ``x_next``, ``f_next`` (= f)
    and the outputs of ``extended_jacobian_point``, with the lower rows
    (1 - w) h_f(q) + w c - h_f(q_i) (q_i the iterate): w = 0 is the position hold
    at the input posture q, w = 1 the surface h_f(q) = c, on which Newton starts from
    ``q_root`` (a known root: the posture that defined c) instead of q. q and x chain
    under ``mapaccum(.., 2)``; f, c, w and q_root come per point (a schedule, see
    ``aej.methods.lock``).
    """
    n, m, r, p = model.n, model.m, model.r, model.p
    fn = model.functions
    q0, x_guess = ca.SX.sym("q", n), ca.SX.sym("x_guess", m)
    f, c, target = ca.SX.sym("f", p), ca.SX.sym("c", r), ca.SX.sym("target", m)
    w, q_root = ca.SX.sym("w"), ca.SX.sym("q_root", n)
    level = (1 - w) * fn["constraints"](q0, f) + w * c
    q, x, iterations, active, psi_min = _rmc_to_level(
        model, ca.if_else(w >= 1, q_root, q0), x_guess, f, level, target, rmc)
    _, J_q = fn["jacobians"](x, q)
    values, names = _reached(model, q, f, J_q, constraint_rows(model, q), target, iterations,
                             active, psi_min)
    return ca.Function(f"{model.name}_levels_point", [q0, x_guess, f, c, w, q_root, target],
                       [q, x, f] + values, ["q", "x_guess", "f", "c", "w", "q_root", "target"],
                       ["q_next", "x_next", "f_next"] + names)


def baseline_point(model: Model, rmc: Iterations, baseline: BaselineRule) -> ca.Function:
    """The classic solvers' iterations (see ``aej.methods.baselines``), outputs ``G``, ``lambda2``."""
    n, m, p = model.n, model.m, model.p
    rule, damping, gain = baseline.rule, baseline.damping, baseline.gain
    fn = model.functions
    q0, f0 = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)

    def damping_squared(G):
        if rule != "dls":
            return ca.SX(0)
        if not baseline.adaptive_damping:
            return ca.SX(damping ** 2)
        estimate = ca.det(G) / (ca.trace(G) / m) ** (m - 1)
        ratio = estimate / damping ** 2
        return ca.if_else(ratio < 1, damping ** 2 * (1 - ratio), 0)

    gradient = None
    if rule == "nullspace":
        q_sym = ca.SX.sym("q_w", n)
        x_w = task_position_sx(model, q_sym, x_guess)
        _, J_w = fn["jacobians"](x_w, q_sym)
        G_w = ca.mtimes(J_w, J_w.T)
        if baseline.objective == "manipulability":
            # log of the manipulability sqrt(det G): the same maximizer, a gradient
            # free of the Jacobian's scale
            w = 0.5 * ca.log(ca.fmax(ca.det(G_w), 0) + 1e-300)
        else:
            w = log_psi_sx(J_w.T)[1] if m <= n else log_psi_sx(J_w)[1]
        gradient = ca.Function("grad_w", [q_sym, x_guess], [ca.gradient(w, q_sym)])

    def step(iteration, q, x, J_x, J_q, active, carried):
        G = ca.mtimes(J_q, J_q.T)
        lam2 = damping_squared(G)
        M = G + lam2 * ca.DM.eye(m)
        _, psi, _ = log_psi_sx(M)
        dq = ca.mtimes(J_q.T, ca.solve(M, ca.mtimes(J_x, target - x)))
        if gradient is not None and iteration == 0:
            # once per point, as a discrete-time gradient projection; the next
            # iterations converge onto the target with the pseudoinverse
            g = gradient(q, x)
            projected = gain * (g - ca.mtimes(J_q.T, ca.solve(G, ca.mtimes(J_q, g))))
            size = ca.mmax(ca.fabs(projected))
            dq = dq + projected * ca.fmin(1, MAX_SECONDARY_STEP / (size + 1e-300))
        return psi, dq, carried

    q, x, iterations, active, psi_min, _ = _iterate(model, q0, x_guess, rmc, step)
    _, J_q = fn["jacobians"](x, q)
    G = ca.mtimes(J_q, J_q.T)
    lam2 = damping_squared(G)
    residual = ca.norm_2(fn["closure"](target, q))
    return ca.Function(f"{model.name}_{rule}_point", [q0, f0, x_guess, target],
                       [q, f0, x, iterations, 1 - active, psi_min, residual,
                        ca.reshape(G, m * m, 1), lam2],
                       ["q", "f", "x_guess", "target"],
                       ["q_next", "f_next", "x_next", "iterations", "converged", "psi_min",
                        "residual", "G", "lambda2"])


class _PsiOfCandidates:
    """psi of each of the ``candidates`` (p x count) at one posture, from ``psi_context``'s
    ``pieces`` (expressions of the caller's inputs): ``of_context`` takes the pieces' entries
    that are not constants (``free``).

    The candidates are unrolled, one copy of the code per candidate with its coefficients
    folded in, while that code stays within ``UNROLL_BUDGET`` instructions. Beyond it they
    are evaluated in a loop over one candidate's code (a serial map inside a function the
    callers' SX graphs call, never inline), with the candidates as data: code of one
    candidate's size whatever their number (unrolled, the full grid of 3125 candidates of a
    5-joint chain made a C file that took the compiler minutes and gigabytes). Either way the
    pieces' constant entries (the zeros and ones of most constraint rows) stay constants."""

    def __init__(self, model, candidates, pieces, form=None):
        candidates = ca.DM(candidates)
        count = candidates.shape[1]
        symbols_, values, templates = [], [], []
        for k, piece in enumerate(pieces):
            template = ca.SX(piece)
            for i in range(piece.nnz()):
                if not piece.nz[i].is_constant():
                    symbol = ca.SX.sym(f"c{k}_{i}")
                    template.nz[i] = symbol
                    symbols_.append(symbol)
                    values.append(piece.nz[i])
            templates.append(template)
        free = ca.vertcat(*symbols_)
        self.free = ca.vertcat(*values)
        f = ca.SX.sym("f", model.p)
        single = ca.Function(f"{model.name}_psi", [f, free],
                             [ca.exp(log_psi_of_f(model, f, templates, form))])
        mapped = single.map(f"{model.name}_psi_map_{count}", "serial", count, [1], [])
        name = f"{model.name}_psi_of_{count}"
        if count * _code_per_candidate(single, free, candidates) <= UNROLL_BUDGET:
            self.of_context = ca.Function(name, [free], [mapped(candidates, free)])
        else:
            entries = ca.MX.sym("free", free.shape)
            self.of_context = ca.Function(name, [entries], [mapped(ca.MX(candidates), entries)],
                                          {"never_inline": True})


def _code_per_candidate(single, free, candidates):
    """Instructions one more unrolled candidate adds (the inputs are read once for all)."""
    def unrolled(count):
        return ca.Function("unrolled", [free], [ca.vertcat(*[
            single(candidates[:, j % candidates.shape[1]], free) for j in range(count)])])
    return unrolled(2).n_instructions() - unrolled(1).n_instructions()


def psi_function(model: Model, candidates: np.ndarray, form: str | None = None) -> ca.Function:
    """(J_q, A_0..A_p) -> psi of each of the ``candidates`` (p x count) (1 x count)."""
    _, J_q, rows = symbols(model)
    psi = _PsiOfCandidates(model, candidates, psi_context(model, J_q, rows, form), form)
    return ca.Function(f"{model.name}_psi_{candidates.shape[1]}", [J_q] + rows,
                       [psi.of_context(psi.free)])


def maximizer_function(model: Model, steps: int, newton_limit: int = 6) -> ca.Function:
    """(f_start, J_q, A_0..A_p) -> f after ``steps`` projected ascent steps on log psi."""
    newton = model.p <= newton_limit
    objective = objective_function(model, newton, 0.0)
    f, J_q, rows = symbols(model)
    low, high = coefficient_box(model)
    best = improve(objective, f, psi_context(model, J_q, rows), low, high, steps, newton)
    return ca.Function(f"{model.name}_maximize_{steps}", [f, J_q] + rows, [best])


def exact_ci_from_psi(psi: np.ndarray) -> np.ndarray:
    """For k = 2: psi = 2 CI / (1 + CI^2), so CI = psi / (1 + sqrt(1 - psi^2))."""
    psi = np.clip(psi, 0.0, 1.0)
    return psi / (1.0 + np.sqrt(1.0 - psi * psi))
