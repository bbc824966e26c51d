"""``optimal``'s program: its point function, its variables and constraints, IPOPT's
settings for it, and one solve.

``build_program`` lays the program out over its variable columns (``Layout``: the task points
each column stands for, the steps between columns) and writes its objective, constraints,
bounds and start; ``solve_program`` hands it to IPOPT with the Lagrangian's Hessian from the
program's structure and returns its ``Outcome``. What the method does with an outcome (keep
it, polish it, compare it with the warm start, solve again) is ``aej.methods.optimal``'s.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from ..model import Model
    from .optimal_options import OptimalOptions

from .. import signals
from ..limits import any_outside
from ..kernels.symbolic import (constraint_rows, log_order_index_sx, rows_matrix,
                                scaled_conditioning_matrix_sx, smooth_kci_sx)
from .adaptive_options import AdaptiveOptions, steering
from .base import cached_function

SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Stalled_Feasible")
CONVERGED = SOLVED[:2]     # solved, not stalled
STEP_FACTOR = 4.0          # the default step bound: room for self-motion over the least motion
STALL_WINDOW = 20          # iterations ...
STALL_CHANGE = 1e-8        # ... over which the objective improves by less than this (relative)
FEASIBLE = 1e-8            # while every constraint holds to this
MEASURE_FLOOR = 1e-6       # the smooth measure's floor (smooth_kci_sx): smooth where S is singular;
                           # not the acceptance floor of a step, aej.kernels.point.PSI_FLOOR
# IPOPT's own warm-start initialization: the start taken as it is, nothing pushed off its
# bounds, a small barrier (a cold start re-centres it: bound_push 1e-2, mu_init 0.1)
WARM_INITIALIZATION = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                       "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6}


class Stall(ca.Callback):
    """Ends IPOPT once the objective has stopped improving at a feasible point.

    The optimum lies on a plateau of CI near 1 on which many joint paths are
    equally good; there IPOPT's dual infeasibility can stay large for hundreds
    of iterations while the objective changes in its seventh digit. The GCI is
    what is wanted, and it is known once the objective has improved by less
    than ``STALL_CHANGE`` (relative) over ``STALL_WINDOW`` iterations with the
    constraints met to ``FEASIBLE``; the postures are polished afterwards.
    """

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = np.asarray(lbg), np.asarray(ubg)
        self.history = []
        self.stalled = False
        self.interrupted = False
        self.construct("stall", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        # An interrupt raised here, in the one Python code IPOPT calls, would be taken by
        # CasADi for a request to stop and return a solution: IPOPT is stopped, and the
        # program raises it once IPOPT has returned.
        try:
            return self._eval(arg)
        except KeyboardInterrupt:
            self.interrupted = True
            return [1]

    def _eval(self, arg):
        names = ca.nlpsol_out()
        value = float(arg[names.index("f")])
        g = np.ravel(np.array(arg[names.index("g")]))
        self.history.append(value)
        violation = max(float(np.max(self.lbg - g, initial=0.0)),
                        float(np.max(g - self.ubg, initial=0.0)))
        # Only a point better than the start counts: a flat stretch on the way (a degenerate
        # region where every CI is 0, say) is not the plateau of the optimum.
        if len(self.history) > STALL_WINDOW and violation <= FEASIBLE and \
                value < self.history[0]:
            gain = self.history[-STALL_WINDOW - 1] - value
            if gain <= STALL_CHANGE * max(1.0, abs(value)):
                self.stalled = True
                return [1]
        return [0]


def point_function(model: Model, task: bool = False,
                   task_weight: float | None = None) -> ca.Function:
    """(q, f, x) -> (F(x, q), the smooth CI measure of the conditioning matrix): one point of
    the program. With ``task`` (where ``adaptive``'s steering climbs the robot's own task
    Jacobian too: constant constraint rows, ``steering``), the measure is the task
    Jacobian's kappa_32 (``log_order_index_sx``, within 6^(1/32) of the common measure, the
    index adaptive's self-motion climbs), with 0.01 log of S's measure as a barrier that
    keeps S off its singularities. With a ``task_weight`` w, whatever the steering, the
    measure is (1 - w) mu(S) + w kappa_32(J_t): both measures at once, for the front
    between them."""
    q, f, x = ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x", model.m)
    _, J_q = model.functions["jacobians"](x, q)
    S = scaled_conditioning_matrix_sx(model, J_q, rows_matrix(constraint_rows(model, q), f))
    measure = smooth_kci_sx(S, MEASURE_FLOOR)
    if task_weight is not None or task:
        task_index = ca.exp(log_order_index_sx(model.task_jacobian_sx(x, q)))
        measure = ((1 - task_weight) * measure + task_weight * task_index
                   if task_weight is not None else task_index + 0.01 * ca.log(measure))
    return ca.Function("point", [q, f, x], [model.functions["closure"](x, q), measure])


def kept_point(model: Model, task_weight: float | None = None) -> ca.Function:
    """``point_function`` of ``model``, built once per weight (``cached_function``)."""
    return cached_function(model, ("optimal", "point", task_weight),
                         lambda: point_function(model, steering(model, AdaptiveOptions()).task,
                                                task_weight))


def kept_point_hessian(model: Model, task_weight: float | None = None) -> ca.Function:
    """``point_hessian`` of ``model``'s point, built once per weight (``cached_function``)."""
    return cached_function(model, ("optimal", "point_hessian", task_weight),
                         lambda: point_hessian(model, kept_point(model, task_weight)))


def point_hessian(model: Model, point: ca.Function) -> ca.Function:
    """(q, f, x, c, lam) -> the Hessian in (q, f) of c mu + lam^T F(x, q), ``point``'s measure
    and closure: one variable column's block of the program's Lagrangian Hessian."""
    q, f, x = ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x", model.m)
    c, lam = ca.SX.sym("c"), ca.SX.sym("lam", model.m)
    closure, measure = point(q, f, x)
    block = ca.hessian(c * measure + ca.dot(lam, closure), ca.vertcat(q, f))[0]
    return ca.Function("point_hessian", [q, f, x, c, lam], [block])


@dataclass
class Layout:
    """A program's variable columns: ``column[k]``, the column standing for task point k;
    ``latest[v]``, the latest task point column v stands for (its target and warm start);
    ``weight[v]``, how many task points it stands for; the steps (a[i], b[i]) between
    columns, the periodic path's wrap included."""

    column: np.ndarray
    latest: np.ndarray
    weight: np.ndarray
    a: np.ndarray
    b: np.ndarray
    cyclic: bool
    transient: int

    @property
    def columns(self) -> int:
        return len(self.latest)


def layout(column: np.ndarray, cyclic: bool, transient: int) -> Layout:
    V = int(column.max()) + 1
    latest = np.zeros(V, dtype=int)
    latest[column] = np.arange(len(column))
    weight = np.bincount(column, minlength=V).astype(float)
    pairs = {(column[k], column[k + 1]) for k in range(len(column) - 1)}
    if cyclic:
        period = V - transient
        pairs |= {(transient + j, transient + (j + 1) % period) for j in range(period)}
    pairs.discard((0, 0))
    pairs = sorted(pairs)
    return Layout(column, latest, weight, np.array([i for i, _ in pairs], dtype=int),
                  np.array([j for _, j in pairs], dtype=int), cyclic, transient)


def largest_step(q_start: np.ndarray, lay: Layout) -> float:
    """The largest joint step of postures laid on the columns."""
    return float(np.abs(q_start[lay.b] - q_start[lay.a]).max()) if len(lay.a) else 0.0


STEP_FACTOR = 4.0          # the default step bound: room for self-motion over the least motion


def path_step(model: Model, targets: np.ndarray, q0: np.ndarray) -> float:
    """The default joint-step bound, from the path: ``STEP_FACTOR`` times the joint
    motion the pseudoinverse needs at the start for the path's largest target step,
    max_k |x_(k+1) - x_k| * sigma_max(J_q^+ J_x)."""
    target_step = (float(np.max(np.linalg.norm(np.diff(targets, axis=0), axis=1)))
                   if len(targets) > 1 else 1.0)
    x = model.task_position(q0, targets[0])
    J_x, J_q, _ = model.linearize(x, q0)
    gain = float(np.linalg.norm(np.linalg.pinv(J_q) @ J_x, 2))
    return max(STEP_FACTOR * target_step * gain, 1e-9)


@dataclass
class Program:
    """The nonlinear program, as IPOPT is given it."""

    X: ca.MX                   # the variables, (n + p) x columns: joints over coefficients
    objective: ca.MX
    smooth: ca.MX              # the smoothness terms (their Hessian is constant)
    g: ca.MX                   # closures, then joint steps
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    guess: np.ndarray
    layout: Layout
    targets: np.ndarray        # each column's target
    q_start: np.ndarray        # each column's warm-start posture
    max_step: float


def build_program(model: Model, point: ca.Function, options: OptimalOptions,
                  targets: np.ndarray, lay: Layout, q_start: np.ndarray,
                  f_start: np.ndarray, max_step: float, held_start: np.ndarray | None = None,
                  held_end: tuple | None = None) -> Program:
    """The program over ``lay``'s columns (see ``aej.methods.optimal``): the mean measure
    weighted by the task points each column stands for, less the smoothness terms; the
    closure at every column, joint steps within ``max_step``, joints within their limits,
    coefficients within their box; the first column's joints held at ``held_start`` and
    column ``held_end[0]``'s at ``held_end[1]`` where given; started from ``q_start`` and
    ``f_start`` (clipped into the bounds)."""
    n, p, V = model.n, model.p, lay.columns
    a, b, weight = lay.a, lay.b, lay.weight
    X = ca.MX.sym("X", n + p, V)
    Q, F = X[:n, :], X[n:, :]
    column_targets = targets[lay.latest]
    closure, quality = point.map(V)(Q, F, ca.DM(column_targets.T))
    span = ca.DM([c.span for c in model.coefficients])
    dq = (Q[:, b] - Q[:, a]) / max_step
    df = (F[:, b] - F[:, a]) / ca.repmat(span, 1, len(a))
    steps = max(len(a), 1)          # a path of one point has no steps
    smooth = (options.smoothness * ca.sumsqr(dq) / steps
              + options.coefficient_smoothness * ca.sumsqr(df) / steps)
    objective = -ca.dot(ca.DM(weight), quality.T) / weight.sum() + smooth
    g = ca.vertcat(ca.vec(closure), ca.vec(Q[:, b] - Q[:, a]))
    lbg = np.r_[np.zeros(model.m * V), np.full(n * len(a), -max_step)]
    ubg = np.r_[np.zeros(model.m * V), np.full(n * len(a), max_step)]
    f_low = np.array([c.low for c in model.coefficients])
    f_high = np.array([c.high for c in model.coefficients])
    lbx = np.tile(np.r_[model.lower_limits, f_low][:, None], (1, V))
    ubx = np.tile(np.r_[model.upper_limits, f_high][:, None], (1, V))
    if held_start is not None:
        lbx[:n, lay.column[0]] = ubx[:n, lay.column[0]] = held_start
    if held_end is not None:
        lbx[:n, held_end[0]] = ubx[:n, held_end[0]] = held_end[1]
    guess = np.vstack([q_start.T, np.clip(f_start[lay.latest].T, f_low[:, None],
                                          f_high[:, None])])
    return Program(X, objective, smooth, g, lbg, ubg, lbx, ubx, np.clip(guess, lbx, ubx), lay,
                   column_targets, q_start, max_step)


def lagrangian_hessian(model: Model, program: Program, hessian: ca.Function) -> ca.Function:
    """The Hessian of the program's Lagrangian from its structure: a block per variable
    column (``hessian``, the point's measure and closure from the point's own second
    derivatives, mapped over the columns) plus the smoothness terms' constant one (the step
    constraints are linear). IPOPT's upper triangle."""
    n, m = model.n, model.m
    X, lay = program.X, program.layout
    V = X.shape[1]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", program.g.numel())
    symbols = ca.SX.sym("X", X.shape)
    quadratic = ca.Function("smooth", [X], [program.smooth]).expand()
    H_smooth = ca.evalf(ca.hessian(quadratic(symbols), ca.vec(symbols))[0])
    Q, F = X[:n, :], X[n:, :]
    scale = -lam_f * ca.DM(lay.weight).T / lay.weight.sum()
    blocks = hessian.map(V)(Q, F, ca.DM(program.targets.T), scale,
                            ca.reshape(lam_g[:m * V], m, V))
    sp = ca.diagcat(*[hessian.sparsity_out(0)] * V)
    H = ca.sparsity_cast(blocks, sp) + lam_f * H_smooth
    return ca.Function("hess_lag", [ca.vec(X), ca.MX.sym("p", 0), lam_f, lam_g],
                       [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def tolerances(tolerance: float, columns: int) -> dict:
    """``ipopt_tolerance`` on the program as written. Its objective is a mean over the
    columns, which IPOPT sees scaled by their number (``obj_scaling_factor``), and IPOPT's
    ``tol`` bounds the scaled problem's optimality error: unchanged, it would ask the mean's
    gradient for that many times the tolerance (on the paper's rectangle IPOPT went on long
    after the optimum was met to it). So ``tol`` is the tolerance times the columns, and the
    unscaled dual infeasibility, constraint violation and complementarity are each held to
    the tolerance itself."""
    return {"ipopt.tol": tolerance * columns, "ipopt.dual_inf_tol": tolerance,
            "ipopt.constr_viol_tol": tolerance, "ipopt.compl_inf_tol": tolerance}


class Outcome(NamedTuple):
    """One solve: IPOPT's status and iterations, its time and its time in the Hessian, the
    joints and coefficients per column (None where the status is not ``SOLVED``), and the
    program's joint-step bound."""

    status: str
    iterations: int
    solve_s: float
    hessian_s: float
    q: np.ndarray | None
    f: np.ndarray | None
    max_step: float

    @property
    def solved(self) -> bool:
        return self.status in SOLVED


def solve_program(model: Model, program: Program, options: OptimalOptions, initialization: dict,
                  hessian: ca.Function) -> Outcome:
    """``program`` solved by IPOPT, stopped early where its objective stalls at a feasible
    point (``Stall``); an interrupt while IPOPT runs is raised once it has returned."""
    n, V = model.n, program.layout.columns
    stall = Stall(program.X.numel(), program.g.numel(), program.lbg, program.ubg)
    solver = ca.nlpsol("optimal", "ipopt",
                       {"x": ca.vec(program.X), "f": program.objective, "g": program.g},
                       {"ipopt.print_level": int(os.environ.get("AEJ_IPOPT_PRINT", "0")),
                        "print_time": False, "ipopt.sb": "yes",
                        "ipopt.mu_strategy": "adaptive", "iteration_callback": stall,
                        # The objective is a mean over the columns, so its gradient in one
                        # variable is O(1/V) where each bound's barrier term is O(mu):
                        # unscaled, the barrier centres every coefficient in its box before
                        # the objective is seen. Scaled by V, both count alike.
                        "ipopt.obj_scaling_factor": float(V),
                        "ipopt.acceptable_iter": 0, **initialization,
                        "hess_lag": lagrangian_hessian(model, program, hessian),
                        "ipopt.max_iter": options.max_iterations,
                        **tolerances(options.ipopt_tolerance, V)})
    start = time.perf_counter()
    with signals.watched() as interrupted:
        out = solver(x0=program.guess.ravel(order="F"), lbx=program.lbx.ravel(order="F"),
                     ubx=program.ubx.ravel(order="F"), lbg=program.lbg, ubg=program.ubg)
    elapsed = time.perf_counter() - start
    if interrupted() or stall.interrupted:
        # Ctrl-C or SIGTERM while IPOPT ran: CasADi's interface catches the interrupt and
        # ends IPOPT as with an error (which a retry would solve again); the run stops here.
        raise KeyboardInterrupt
    stats = solver.stats()
    status = stats["return_status"]
    if status == "User_Requested_Stop" and stall.stalled:
        status = "Stalled_Feasible"
    solution = np.array(out["x"]).reshape((n + model.p, V), order="F")
    solved = status in SOLVED
    return Outcome(status, int(stats["iter_count"]), elapsed,
                   float(stats.get("t_wall_nlp_hess_l", 0.0)),
                   solution[:n].T if solved else None, solution[n:].T if solved else None,
                   program.max_step)


def failure_diagnosis(model: Model, program: Program, limits_setting: str) -> str:
    """Which bound a failed program's warm start (a solution of every closure) breaks:
    where it meets the joint limits and the joint-step bound, the program is feasible and
    IPOPT did not converge; else the bound it breaks is named."""
    q_start, max_step = program.q_start, program.max_step
    a, b, latest = program.layout.a, program.layout.b, program.layout.latest
    steps = np.abs(q_start[b] - q_start[a]) if len(a) else np.zeros((0, model.n))
    outside = np.flatnonzero(any_outside(model, q_start))
    if len(outside):
        return (f"; the warm start (adaptive, solver.limits: {limits_setting}) is "
                f"outside the joint limits at {len(outside)} point(s) (the first at point "
                f"{int(latest[outside[0]])}), which the program holds: the limits may make "
                f"the path infeasible (aej-run --reach says which targets are out of reach "
                f"inside them)")
    if steps.size and steps.max() > max_step:
        pair, joint = np.unravel_index(int(np.argmax(steps)), steps.shape)
        return (f"; the warm start meets every target inside the joint limits but moves "
                f"{model.joints[joint]} by {steps.max():.4g} in one step (point "
                f"{int(latest[b[pair]])}), past the joint-step bound max_step = "
                f"{max_step:.4g}: the step bound is to blame (raise solver.optimal.max_step)")
    return (f"; the program is feasible (its warm start meets every target inside the "
            f"joint limits, with joint steps up to {steps.max() if steps.size else 0:.4g} "
            f"<= max_step = {max_step:.4g}): IPOPT did not converge from it, and the warm "
            f"start's postures are kept")

