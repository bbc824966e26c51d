"""The ``optimal`` method: the whole task as one nonlinear program, solved by IPOPT.

Offline the whole path is known, so the joint path need not be found point by
point. Variables: the joints q_k and coefficients f_k of the points; constraints:
the closure F(x_k, q_k) = 0 at every point, the coefficient box, the robot's
joint limits, a bound on every joint step |q_(k+1) - q_k| <= max_step (by default
four times the joint motion the pseudoinverse needs at the start for the path's
largest target step: room for self-motion, never a jump; or the warm start's largest
step where that is larger, so that IPOPT starts from a feasible path), and the start posture
where the task gives one. Objective, minimized:

    - (1/N) sum_k mu(S_k)  +  a (1/S) sum |dq / max_step|^2  +  b (1/S) sum |df / span|^2

with mu the smooth CI measure ``aej.kernels.symbolic.smooth_kci_sx`` (for k = 2
psi = 2 CI / (1 + CI^2), an increasing function of the CI; for k > 2 the
Frobenius-norm index k / (|S|_F |S^-1|_F), within [CI, k CI]: so its mean is the
GCI's proxy), S the number of steps, and a = ``smoothness``, b =
``coefficient_smoothness``. mu is taken of det(H_a) S
(``scaled_conditioning_matrix_sx``: S's CI, no division, finite where H_a loses
rank), with a floor PSI_FLOOR that keeps it smooth where S is singular, since
IPOPT's iterates may pass such postures. The
smoothness terms are regularizers, not goals: each is a mean of squared steps
measured in their own natural unit (the step bound, the coefficient box), so a
path whose every joint and coefficient step is as large as allowed pays
a n + b p, 6e-3 of the largest possible mean mu on the paper's robot by
default, however many points the path has; they choose among paths of nearly
equal conditioning and can buy smoothness with at most that much of it.

On a path with a period P (``cyclic``, by default where the task holds two
periods or more) the program has one period's variables, with q and f periodic
(the last point's step wraps onto the first), laid along the task: the joints
repeat exactly. With a given start, a transient of one lap (``transient``)
from that start onto the periodic path is part of the program, and each
variable of the periodic path weighs as many task points as it stands for:
the periodic path is solved first, then the transient onto it with both ends
held, and where that has no solution IPOPT finds, the whole task at once.

The program starts from ``adaptive``'s solution of the same task (with
``grid_warm_start`` also, as a second program, from ``adaptive-grid``'s, the
optimum with the higher mean mu kept: IPOPT's optimum is a local one). The
postures IPOPT returns are polished by Gauss-Newton on F(x_k, q) = 0 (least-norm
steps: the nearest posture that meets it), so that every reported posture
satisfies the closure to rounding; the CI reported is the exact one there.
Where ``adaptive``'s steering climbs the robot's own task Jacobian (constant
constraint rows, as ``aej-gen --from-urdf`` writes them), mu is instead the task
Jacobian's kappa_32, plus 0.01 log mu(S) as a barrier: the optimum is
the ceiling of the common measure (``task_gci``), S kept off its singularities.
IPOPT is handed the Lagrangian's Hessian as the program's structure makes it: a block per
variable column, the point function's own second derivatives mapped over the columns, plus the
smoothness terms' constant part (``_lagrangian_hessian``); CasADi's Hessian of the whole
expanded program was the same matrix and took 4 of the paper's rectangle's 10 s to build.
``ipopt_tolerance`` holds for the program as written, a mean over the points
(``_tolerances``).
IPOPT's status, iterations and time go to the summary. A program IPOPT cannot
solve, or a path worse than the warm start by both its GCI and its mean mu, is
solved once more with IPOPT's other initialization (``_initialization``: the
warm-start one, the start taken as it is, for a program started from a solved path; the
cold one for the transient's straight line; the first attempt goes to the summary as
``first_initialization``); where that fails too, it is a failure that keeps the
warm start's points. IPOPT prints its own log
at the level in the environment variable ``AEJ_IPOPT_PRINT`` (default 0: none).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import signals
from ..conditioning import ci_of
from ..driver import follow
from ..errors import PointFailure, SpecError
from ..kernels.compile import charge, compile_function, prebuild
from ..limits import any_outside
from ..kernels.symbolic import (constraint_rows, log_order_index_sx, rows_matrix,
                                scaled_conditioning_matrix_sx, smooth_kci_sx)
from ..options import option
from ..rmc import step_within_limits
from .adaptive import Adaptive, AdaptiveOptions, steering
from .base import Method, PointResult, kept_function
from .adaptive_grid import AdaptiveGrid
from .registry import register

SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Stalled_Feasible")
CONVERGED = SOLVED[:2]     # solved, not stalled
STEP_FACTOR = 4.0          # the default step bound: room for self-motion over the least motion
STALL_WINDOW = 20          # iterations ...
STALL_CHANGE = 1e-8        # ... over which the objective improves by less than this (relative)
FEASIBLE = 1e-8            # while every constraint holds to this
PSI_FLOOR = 1e-6           # the measure's floor (smooth_kci_sx): smooth where S is singular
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

    def __init__(self, nx, ng, lbg, ubg):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = np.asarray(lbg), np.asarray(ubg)
        self.history = []
        self.stalled = False
        self.interrupted = False
        self.construct("stall", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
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


def _point_function(model, task=False):
    """(q, f, x) -> (F(x, q), the smooth CI measure of the conditioning matrix): one point of
    the program. With ``task`` (where ``adaptive``'s steering climbs the robot's own task
    Jacobian too: constant constraint rows, ``steering``), the measure is the task
    Jacobian's kappa_32 (``log_order_index_sx``, within 6^(1/32) of the common measure, the
    index adaptive's self-motion climbs), with 0.01 log of S's measure as a barrier that
    keeps S off its singularities."""
    q, f, x = ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x", model.m)
    _, J_q = model.functions["jacobians"](x, q)
    S = scaled_conditioning_matrix_sx(model, J_q, rows_matrix(constraint_rows(model, q), f))
    measure = smooth_kci_sx(S, PSI_FLOOR)
    if task:
        task_index = ca.exp(log_order_index_sx(model.task_jacobian_sx(x, q)))
        measure = task_index + 0.01 * ca.log(measure)
    return ca.Function("point", [q, f, x], [model.functions["closure"](x, q), measure])


def _kept_point(model):
    """``_point_function`` of ``model``, built once (``kept_function``)."""
    return kept_function(model, ("optimal", "point"),
                         lambda: _point_function(model, steering(model, AdaptiveOptions()).task))


def _kept_point_hessian(model):
    """``_point_hessian`` of ``model``'s point, built once (``kept_function``)."""
    return kept_function(model, ("optimal", "point_hessian"),
                         lambda: _point_hessian(model, _kept_point(model)))


def _point_hessian(model, point):
    """(q, f, x, c, lam) -> the Hessian in (q, f) of c mu + lam^T F(x, q), ``point``'s measure
    and closure: one variable column's block of the program's Lagrangian Hessian."""
    q, f, x = ca.SX.sym("q", model.n), ca.SX.sym("f", model.p), ca.SX.sym("x", model.m)
    c, lam = ca.SX.sym("c"), ca.SX.sym("lam", model.m)
    closure, measure = point(q, f, x)
    block = ca.hessian(c * measure + ca.dot(lam, closure), ca.vertcat(q, f))[0]
    return ca.Function("point_hessian", [q, f, x, c, lam], [block])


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


def default_steering(settings):
    """adaptive's options of the task, steered by the package defaults' measure and speed,
    or None where the task steers by them already (the second warm start, see ``begin``)."""
    options, defaults = settings.options_for(Adaptive), AdaptiveOptions()
    if (options.steer_measure, options.steer_speed) == (defaults.steer_measure,
                                                         defaults.steer_speed):
        return None
    return dataclasses.replace(options, steer_measure=defaults.steer_measure,
                               steer_speed=defaults.steer_speed)


@register("optimal")
class Optimal(Method):
    """Every point of the task at once: the best-conditioned joint path IPOPT finds."""

    Options = OptimalOptions
    options_key = "optimal"

    @classmethod
    def check_task(cls, task, path):
        if task.settings.options_for(cls).cyclic and not path.period:
            document = getattr(task, "document", None)
            where = (document.where(("solver", "optimal", "cyclic")) if document is not None
                     else task.source)
            raise SpecError(f"{where}: solver.optimal.cyclic: true needs a path whose targets "
                            f"repeat ({path.period_reason}); set it false or leave it out")

    @classmethod
    def kernel_functions(cls, model, settings):
        # Its warm start's, and the point Hessian's, built side by side with them.
        return Adaptive.kernel_functions(model, settings) + [_kept_point_hessian(model)]

    def __init__(self, model, settings, options=None):
        super().__init__(model, settings)
        self.options = options or settings.options_for(type(self))
        self.warm = Adaptive(model, settings)
        self.point = _kept_point(model)
        # The point Hessian, compiled: IPOPT evaluates it at every iteration, and on a 7-joint
        # arm's position task interpreted it took 0.116 s over 400 columns, compiled 0.0045 s
        # (12 s of compiler, once). Its build starts now, beside the warm start's run; the
        # first program waits for it (``_lagrangian_hessian``).
        self._point_hessian = _kept_point_hessian(model)
        prebuild([self._point_hessian], settings.compile, wait=False,
                 optimized=settings.compile_wait)
        self.point_hessian = None
        self.solution = None
        self.failure_reason = None
        self.stats = {}
        self.retry = False

    def begin(self, targets, q0=None, path=None):
        super().begin(targets, q0, path)
        self.q0 = np.asarray(q0, dtype=float)
        warm = follow(self.model, self.warm, self.targets, self.q0, path=path)
        if not warm.complete:
            reason = (warm.failure or {}).get("reason", "incomplete")
            raise PointFailure(f"optimal: the warm start (adaptive) stopped at point "
                               f"{warm.solved}: {reason}", self.q0, 0)
        free = self.start_is_free
        self._optimize_from(warm)
        steering = default_steering(self.settings)
        if steering is not None and self.failure_reason:
            # Where IPOPT fails from the task's steering, the program is solved from adaptive
            # at the package defaults' steering too, and the better of the two is kept. Built
            # here: most programs never need it.
            first, again = self._solved_again_from(
                Adaptive(self.model, self.settings, steering), path, free)
            if not (again.complete and self._better_than(first)):
                self._restore(first)
            self.stats["task_steering_warm_start"] = {
                "status": first["stats"].get("status"), "gci_reached": first["stats"].get("gci"),
                "failure": first["failure_reason"]}
            self.stats["warm_start"] = ("adaptive, the package defaults' steering"
                                        if self.warm_run is again else "adaptive")
        if self.options.grid_warm_start:
            first, grid = self._solved_again_from(AdaptiveGrid(self.model, self.settings), path,
                                                  free)
            record = {"gci": float(np.mean(grid.ci)) if grid.solved else None,
                      "complete": bool(grid.complete)}
            if grid.complete:
                record.update(status=self.stats.get("status"), gci_reached=self.stats.get("gci"),
                              mean_measure=self.stats.get("mean_measure"),
                              failure=self.failure_reason)
                if not self._better_than(first):
                    self._restore(first)
            self.stats["grid_warm_start"] = record
            self.stats["warm_start"] = ("adaptive-grid" if self.warm_run is grid
                                        else self.stats.get("warm_start", "adaptive"))

    def _solved_again_from(self, method, path, free):
        """The program solved once more, from ``method``'s run where that run completes:
        (the outcome before it, to compare and restore; the run)."""
        first = self._outcome()
        run = follow(self.model, method, self.targets, self.q0, path=path)
        if run.complete:
            self.start_is_free = free
            self._optimize_from(run)
        return first, run

    _OUTCOME = ("warm_run", "solution", "stats", "failure_reason", "start_is_free")

    def _outcome(self):
        """What one program's solve leaves behind, to compare and restore."""
        return {name: getattr(self, name) for name in self._OUTCOME}

    def _restore(self, outcome):
        for name, value in outcome.items():
            setattr(self, name, value)

    def _better_than(self, other):
        """Whether the program just solved beat ``other`` (an ``_outcome``): solved where it
        failed, or a higher mean of the measure the program maximizes."""
        if self.failure_reason:
            return False
        if other["failure_reason"]:
            return True
        return self.stats.get("mean_measure", -1.0) > other["stats"].get("mean_measure", -1.0)

    def _optimize_from(self, run):
        """The program from ``run``'s joints and coefficients, and its retries."""
        self.warm_run, self.solution, self.failure_reason, self.stats = run, None, None, {}
        self._solve(np.array(run.q), np.array(run.f))
        if self.failure_reason and self.start_is_free:
            # A free start lets IPOPT's iterates wander onto singular postures (a NaN in the
            # conditioning matrix); the searched start is then held, as a given one would be.
            first = {"status": self.stats.get("status"), "reason": self.failure_reason}
            self.start_is_free, self.failure_reason = False, None
            self._solve(np.array(run.q), np.array(run.f))
            self.stats["free_start"] = first
        if self.failure_reason:
            # Neither initialization of IPOPT is better everywhere (``_initialization``): from
            # its cold one a 5-joint chain's program ended below its warm start, from its
            # warm-start one a six-lap circle's whole-task program did. A failure is solved
            # again with each program's other initialization.
            first = {"status": self.stats.get("status"), "reason": self.failure_reason}
            self.failure_reason, self.retry = None, True
            try:
                self._solve(np.array(run.q), np.array(run.f))
            finally:
                self.retry = False
            self.stats["first_initialization"] = first

    # -- the program ----------------------------------------------------------
    def _layout(self):
        """Variable columns and the task points they stand for."""
        N, o, path = len(self.targets), self.options, self.path
        period = path.period if path is not None else None
        cyclic = o.cyclic if o.cyclic is not None else bool(period and N >= 2 * period)
        if cyclic and not period:
            raise PointFailure("optimal: cyclic needs a path with a period "
                               f"({path.period_reason if path else 'no path'})", self.q0, 0)
        if not cyclic:
            return False, np.arange(N), 0
        lap = path.lap or period
        transient = 0 if self.start_is_free else (
            o.transient if o.transient is not None else int(math.ceil(lap)))
        transient = min(transient, N)
        column = np.empty(N, dtype=int)
        column[:transient] = np.arange(transient)
        column[transient:] = transient + np.arange(transient, N) % period
        return True, column, transient

    def _solve(self, q_warm, f_warm):
        cyclic, column, transient = self._layout()
        path = self.path
        if cyclic and path.lap and path.period > 1.5 * path.lap:
            # A period of several laps (the paper's circle: targets repeat every four laps):
            # the best one-lap periodic path, laid along the period by phase, starts the
            # program of the whole period.
            q_laid, f_laid = self._lap_warm_start(q_warm, f_warm)
            if q_laid is not None:
                q_warm, f_warm = q_laid, f_laid
        if cyclic and transient:
            return self._staged(q_warm, f_warm, transient, column)
        self._program(q_warm, f_warm, cyclic, column, transient)

    def _staged(self, q_warm, f_warm, transient, column):
        """The periodic path (one period, periodic q and f, free start), then the transient
        from the given start to where it joins it, both ends held; laid along the task."""
        N, period = len(self.targets), self.path.period
        start = time.perf_counter()
        orbit_column = np.arange(N) % period
        q_orbit, f_orbit = self._program(q_warm, f_warm, True, orbit_column, 0, record=False,
                                         fixed_start=False)
        orbit = {"status": self._last_status, "iterations": self._last_iterations,
                 "solve_s": time.perf_counter() - start}
        if q_orbit is None:
            return self._program(q_warm, f_warm, True, column, transient)
        q_laid, f_laid = q_orbit[orbit_column], f_orbit[orbit_column]
        end = q_laid[transient]
        share = np.linspace(0.0, 1.0, transient + 1)[:, None]
        q_line = (1 - share) * self.q0 + share * end     # a straight start for the transient
        middle = time.perf_counter()
        q_part, f_part = self._program(q_line, f_laid[:transient + 1], False,
                                       np.arange(transient + 1), 0, record=False,
                                       fixed_end=(transient, end), solved_start=False)
        self.stats = {"status": self._last_status if q_part is None else orbit["status"],
                      "iterations": orbit["iterations"] + self._last_iterations,
                      "solve_s": time.perf_counter() - start, "periodic_path": orbit,
                      "transient_path": {"status": self._last_status,
                                         "iterations": self._last_iterations,
                                         "solve_s": time.perf_counter() - middle},
                      "lap_warm_start": getattr(self, "_lap_stats", None), "cyclic": True,
                      "variables": int((period + transient + 1) * (self.model.n + self.model.p)),
                      "points_optimized": period + transient + 1, "transient": transient,
                      "period": period, "max_step": self._last_max_step,
                      "warm_start_gci": float(np.mean(self.warm_run.ci))}
        if q_part is None:
            # No transient onto that periodic path within the step bound: the whole task
            # as one program instead, from the warm start.
            staged = {key: self.stats[key] for key in ("periodic_path", "transient_path")}
            self._program(q_warm, f_warm, True, column, transient)
            self.stats["staged"] = staged
            return
        q_laid[:transient + 1], f_laid[:transient + 1] = q_part, f_part
        self.solution = self._polished(q_laid, f_laid, np.arange(N), np.arange(N))
        self._compare_with_warm_start()

    def _compare_with_warm_start(self):
        """A failure where IPOPT's path is worse than its warm start by both measures: the
        GCI (below the warm start's by more than IPOPT's tolerance) and the mean measure the
        program maximizes (below by more than the smoothness terms could ever pay for,
        a n + b p: every joint and coefficient step at its bound). Near CI = 1, where many
        paths are equally good, the two can rank paths differently."""
        if self.failure_reason is None:
            o, model = self.options, self.model
            gci, warm_gci = (float(np.mean([point.ci for point in self.solution])),
                             self.stats["warm_start_gci"])
            mu = self._mean_measure(np.array([point.q for point in self.solution]),
                                    np.array([point.f for point in self.solution]))
            warm_mu = self._mean_measure(np.array(self.warm_run.q), np.array(self.warm_run.f))
            self.stats.update(gci=gci, mean_measure=mu, warm_start_mean_measure=warm_mu)
            margin = o.smoothness * model.n + o.coefficient_smoothness * model.p
            if gci < warm_gci - o.ipopt_tolerance and mu < warm_mu - margin - o.ipopt_tolerance:
                self.failure_reason = (f"IPOPT ended at a path worse than its warm start (GCI "
                                       f"{gci:.6f} against {warm_gci:.6f}, mean measure "
                                       f"{mu:.6f} against {warm_mu:.6f})")
                self.solution = self._warm_points()

    def _mean_measure(self, q, f):
        _, mu = self.point.map(len(q))(q.T, f.T, self.targets.T)
        return float(np.mean(np.array(mu)))

    def _lap_warm_start(self, q_warm, f_warm):
        path, count = self.path, int(round(self.path.lap))
        lap_column = np.arange(len(self.targets)) % count
        start = time.perf_counter()
        q_lap, f_lap = self._program(q_warm, f_warm, True, lap_column, 0, record=False,
                                     fixed_start=False)
        self._lap_stats = {"points": count, "status": self._last_status,
                           "iterations": self._last_iterations,
                           "solve_s": time.perf_counter() - start}
        if q_lap is None:
            return None, None
        phase = path.phase(np.arange(len(self.targets)))
        lap_phase = path.phase(np.arange(count))
        def along(values):
            return np.stack([np.interp(phase, lap_phase, values[:, j], period=1.0)
                             for j in range(values.shape[1])], axis=1)
        q, f = along(q_lap), along(f_lap)
        q[0] = q_warm[0]
        return q, f

    def _program(self, q_warm, f_warm, cyclic, column, transient, record=True, fixed_start=None,
                 fixed_end=None, solved_start=True):
        model, o = self.model, self.options
        n, p = model.n, model.p
        V = int(column.max()) + 1
        # The target, warm start and weight of each variable column: the latest task point
        # standing for it (a locked warm start is periodic there).
        latest = np.zeros(V, dtype=int)
        latest[column] = np.arange(len(column))
        weight = np.bincount(column, minlength=V).astype(float)
        pairs = {(column[k], column[k + 1]) for k in range(len(column) - 1)}
        if cyclic:
            period = V - transient
            pairs |= {(transient + j, transient + (j + 1) % period) for j in range(period)}
        pairs.discard((0, 0))
        pairs = sorted(pairs)
        a = np.array([i for i, _ in pairs])
        b = np.array([j for _, j in pairs])
        q_start = q_warm[latest]
        max_step = o.max_step
        if max_step is None:
            # The default bound admits the program's start: a warm start whose steps broke
            # it began IPOPT outside its feasible set, and from a seeded start on the
            # rectangle (adaptive's step 0.27 rad where the bound was 0.20) IPOPT left the
            # warm start's GCI of 0.999 for 0.25 and took 1000 iterations to climb back.
            max_step = max(self._path_step(), float(np.abs(q_start[b] - q_start[a]).max())
                           if len(pairs) else 0.0)

        X = ca.MX.sym("X", n + p, V)
        Q, F = X[:n, :], X[n:, :]
        closure, quality = self.point.map(V)(Q, F, ca.DM(self.targets[latest].T))
        span = ca.DM([c.span for c in model.coefficients])
        dq = (Q[:, b] - Q[:, a]) / max_step
        df = (F[:, b] - F[:, a]) / ca.repmat(span, 1, len(pairs))
        steps = max(len(pairs), 1)          # a path of one point has no steps
        smooth = (o.smoothness * ca.sumsqr(dq) / steps
                  + o.coefficient_smoothness * ca.sumsqr(df) / steps)
        objective = -ca.dot(ca.DM(weight), quality.T) / weight.sum() + smooth
        g = ca.vertcat(ca.vec(closure), ca.vec(Q[:, b] - Q[:, a]))
        lbg = np.r_[np.zeros(model.m * V), np.full(n * len(pairs), -max_step)]
        ubg = np.r_[np.zeros(model.m * V), np.full(n * len(pairs), max_step)]
        low, high = model.lower_limits, model.upper_limits
        f_low = np.array([c.low for c in model.coefficients])
        f_high = np.array([c.high for c in model.coefficients])
        lbx = np.tile(np.r_[low, f_low][:, None], (1, V))
        ubx = np.tile(np.r_[high, f_high][:, None], (1, V))
        fixed = (not self.start_is_free) if fixed_start is None else fixed_start
        if fixed:
            lbx[:n, column[0]] = ubx[:n, column[0]] = self.q0
        if fixed_end is not None:
            lbx[:n, fixed_end[0]] = ubx[:n, fixed_end[0]] = fixed_end[1]
        guess = np.vstack([q_start.T, np.clip(f_warm[latest].T, f_low[:, None],
                                              f_high[:, None])])
        guess = np.clip(guess, lbx, ubx)
        stall = Stall(X.numel(), g.numel(), lbg, ubg)
        solver = ca.nlpsol("optimal", "ipopt", {"x": ca.vec(X), "f": objective, "g": g},
                           {"ipopt.print_level": int(os.environ.get("AEJ_IPOPT_PRINT", "0")),
                            "print_time": False, "ipopt.sb": "yes",
                            "ipopt.mu_strategy": "adaptive", "iteration_callback": stall,
                            # The objective is a mean over the V variable columns, so its
                            # gradient in one variable is O(1/V) where each bound's barrier
                            # term is O(mu): unscaled, the barrier centres every coefficient in
                            # its box before the objective is seen (on the paper's rectangle
                            # the first steps left a warm start of GCI 0.995 for 0.17, and
                            # 1000 iterations did not come back). Scaled by V, both count alike.
                            "ipopt.obj_scaling_factor": float(V),
                            "ipopt.acceptable_iter": 0,
                            **self._initialization(solved_start),
                            "hess_lag": self._lagrangian_hessian(X, smooth, g.numel(), weight,
                                                                 latest),
                            "ipopt.max_iter": o.max_iterations, **self._tolerances(V)})
        start = time.perf_counter()
        with signals.watched() as interrupted:
            out = solver(x0=guess.ravel(order="F"), lbx=lbx.ravel(order="F"),
                         ubx=ubx.ravel(order="F"), lbg=lbg, ubg=ubg)
        elapsed = time.perf_counter() - start
        if interrupted() or stall.interrupted:
            # Ctrl-C or SIGTERM while IPOPT ran: CasADi's interface catches the interrupt
            # and ends IPOPT as with an error (which a retry would solve again); the run
            # stops here, as anywhere else.
            raise KeyboardInterrupt
        stats = solver.stats()
        charge(self._point_hessian, stats.get("t_wall_nlp_hess_l", 0.0), self.settings.compile)
        if stats["return_status"] == "User_Requested_Stop" and stall.stalled:
            stats["return_status"] = "Stalled_Feasible"
        solution = np.array(out["x"]).reshape((n + p, V), order="F")
        self._last_status, self._last_iterations = stats["return_status"], int(stats["iter_count"])
        self._last_max_step = max_step
        if not record:
            return (solution[:n].T, solution[n:].T) if stats["return_status"] in SOLVED else (
                None, None)
        self.stats = {"status": stats["return_status"], "iterations": int(stats["iter_count"]),
                      "solve_s": elapsed, "cyclic": cyclic, "variables": int(X.numel()),
                      "points_optimized": V, "transient": transient if cyclic else None,
                      "period": (V - transient) if cyclic else None, "max_step": max_step,
                      "warm_start_gci": float(np.mean(self.warm_run.ci))}
        if stats["return_status"] not in SOLVED:
            held_outside = self._outside_limits()
            self.failure_reason = (f"IPOPT: {stats['return_status']}" + held_outside
                                   + ("" if held_outside else
                                      self._diagnosis(q_start, a, b, max_step, latest)))
            self.solution = self._warm_points()
            return
        self.solution = self._polished(solution[:n].T, solution[n:].T, latest, column)
        self._compare_with_warm_start()

    def _initialization(self, solved_start):
        """IPOPT's initialization of a program: its warm-start one (the start taken as it is,
        ``WARM_INITIALIZATION``) where the program starts from a solved path, a feasible one
        near the optimum; its cold one (the start re-centred in its bounds, barrier 0.1)
        where it starts from a straight line that meets the closure only at its ends (the
        transient's); a retry takes the other. Measured over 20 seeded starts on each of the
        paper's tests: with the cold one everywhere, 2 of 40 first attempts failed and were
        solved again (37 and 121 s in all) and a circle's transient from the cold
        initialization took up to 844 iterations; so chosen, none failed."""
        return WARM_INITIALIZATION if solved_start != self.retry else {}

    def _tolerances(self, V):
        """``ipopt_tolerance`` on the program as written. Its objective is a mean over the V
        variable columns, which IPOPT sees scaled by V (``obj_scaling_factor``), and IPOPT's
        ``tol`` bounds the scaled problem's optimality error: unchanged, it asked the mean's
        gradient for V times the tolerance, and on the paper's rectangle IPOPT went on for
        80 iterations after the optimum was met to it (GCI's sixth digit). So ``tol`` is the
        tolerance times V, and the unscaled dual infeasibility, constraint violation and
        complementarity are each held to the tolerance itself."""
        t = self.options.ipopt_tolerance
        return {"ipopt.tol": t * V, "ipopt.dual_inf_tol": t, "ipopt.constr_viol_tol": t,
                "ipopt.compl_inf_tol": t}

    def _lagrangian_hessian(self, X, smooth, constraints, weight, latest):
        """The Hessian of the program's Lagrangian from its structure: a block per variable
        column (the point's measure and closure, from the point's own second derivatives,
        mapped over the columns) plus the smoothness terms' constant one (the step
        constraints are linear). IPOPT's upper triangle."""
        n, m = self.model.n, self.model.m
        V = X.shape[1]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", constraints)
        symbols = ca.SX.sym("X", X.shape)
        quadratic = ca.Function("smooth", [X], [smooth]).expand()
        H_smooth = ca.evalf(ca.hessian(quadratic(symbols), ca.vec(symbols))[0])
        Q, F = X[:n, :], X[n:, :]
        targets = ca.DM(self.targets[latest].T)
        scale = -lam_f * ca.DM(weight).T / weight.sum()
        if self.point_hessian is None:
            # At -O0 first, as the other kernels: IPOPT's time in the Hessian pays for the
            # -Og build (``aej.kernels.compile.charge``).
            self.point_hessian = compile_function(self._point_hessian, self.settings.compile,
                                                  optimized=self.settings.compile_wait)[0]
        blocks = self.point_hessian.map(V)(Q, F, targets, scale,
                                           ca.reshape(lam_g[:m * V], m, V))
        sp = ca.diagcat(*[self.point_hessian.sparsity_out(0)] * V)
        H = ca.sparsity_cast(blocks, sp) + lam_f * H_smooth
        return ca.Function("hess_lag", [ca.vec(X), ca.MX.sym("p", 0), lam_f, lam_g],
                           [ca.triu(H)], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])

    def _outside_limits(self):
        """Why a program may have no solution: a held start outside the joint limits."""
        if self.start_is_free:
            return ""
        outside = self.model.outside_limits(self.q0)
        return (f" (the start posture is outside the joint limits of {', '.join(outside)}, "
                f"which the program holds at every point)") if outside else ""

    def _diagnosis(self, q_start, a, b, max_step, latest):
        """Which bound a failed program's warm start (a solution of every closure) breaks:
        where it meets the joint limits and the joint-step bound, the program is feasible and
        IPOPT did not converge; else the bound it breaks is named."""
        steps = np.abs(q_start[b] - q_start[a]) if len(a) else np.zeros((0, self.model.n))
        outside = np.flatnonzero(any_outside(self.model, q_start))
        if len(outside):
            return (f"; the warm start (adaptive, solver.limits: {self.settings.limits}) is "
                    f"outside the joint limits at {len(outside)} point(s) (the first at point "
                    f"{int(latest[outside[0]])}), which the program holds: the limits may make "
                    f"the path infeasible (aej-run --reach says which targets are out of reach "
                    f"inside them)")
        if steps.size and steps.max() > max_step:
            pair, joint = np.unravel_index(int(np.argmax(steps)), steps.shape)
            return (f"; the warm start meets every target inside the joint limits but moves "
                    f"{self.model.joints[joint]} by {steps.max():.4g} in one step (point "
                    f"{int(latest[b[pair]])}), past the joint-step bound max_step = "
                    f"{max_step:.4g}: the step bound is to blame (raise solver.optimal.max_step)")
        return (f"; the program is feasible (its warm start meets every target inside the "
                f"joint limits, with joint steps up to {steps.max() if steps.size else 0:.4g} "
                f"<= max_step = {max_step:.4g}): IPOPT did not converge from it, and the warm "
                f"start's postures are kept")

    def _polished(self, q, f, latest, column):
        """Each variable's posture moved onto its closure exactly; laid along the task."""
        model = self.model
        f = np.clip(f, [c.low for c in model.coefficients], [c.high for c in model.coefficients])
        points = []
        for v in range(len(q)):
            target = self.targets[latest[v]]
            polished, iterations = self._onto_closure(q[v], target)
            if polished is None:
                self.failure_reason = (f"the posture IPOPT gives for point {latest[v]} does not "
                                       f"converge onto the closure")
                return self._warm_points()
            x = model.task_position(polished, target)
            _, J_q, rows = model.linearize(x, polished)
            ci = float(ci_of(model, J_q, rows, f[v]))
            points.append(PointResult(polished, x, f[v].copy(), ci, iterations))
        return [points[v] for v in column]

    def _path_step(self):
        """The default joint-step bound, from the path: ``STEP_FACTOR`` times the joint
        motion the pseudoinverse needs at the start for the path's largest target step,
        max_k |x_(k+1) - x_k| * sigma_max(J_q^+ J_x)."""
        model = self.model
        target_step = (float(np.max(np.linalg.norm(np.diff(self.targets, axis=0), axis=1)))
                       if len(self.targets) > 1 else 1.0)
        x = model.task_position(self.q0, self.targets[0])
        J_x, J_q, _ = model.linearize(x, self.q0)
        gain = float(np.linalg.norm(np.linalg.pinv(J_q) @ J_x, 2))
        return max(STEP_FACTOR * target_step * gain, 1e-9)

    def _onto_closure(self, q, target, steps=20):
        """Gauss-Newton on F(target, q) = 0 alone (least-norm steps J_q^+ F): the nearest
        posture that meets the closure to rounding, from one that meets it to IPOPT's
        tolerance. Within the joint limits: IPOPT may end a few 1e-9 past a limit its
        solution rests on, so the posture is first brought back onto the limit, and a joint
        a step would carry past its limit is held there while the others take the step."""
        model = self.model
        q = np.clip(np.array(q, dtype=float), model.lower_limits, model.upper_limits)
        for iteration in range(1, steps + 1):
            F = model.closure(target, q)
            if np.linalg.norm(F) <= 1e-13 * (1.0 + np.max(np.abs(q))):
                return q, iteration - 1
            _, J_q, _ = model.linearize(target, q)
            q, _ = step_within_limits(model, J_q, F, q, range(model.n))
            if not np.all(np.isfinite(q)):
                return None, iteration
        return (q, steps) if np.linalg.norm(model.closure(target, q)) <= 1e-10 else (None, steps)

    def _warm_points(self):
        run = self.warm_run
        return [PointResult(q, self.model.task_position(q, t), f, ci, it, r)
                for q, t, f, ci, it, r in zip(run.q, self.targets, run.f, run.ci,
                                               run.iterations, run.residual)]

    def solve_points(self, q, x, k, f_previous):
        return self.solution[k:]

    def finish(self):
        return self.failure_reason

    def report(self):
        return {"optimal": self.stats}
