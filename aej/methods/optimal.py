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
rank), with a floor MEASURE_FLOOR that keeps it smooth where S is singular, since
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

from typing import TYPE_CHECKING

import dataclasses
import math

import numpy as np

from ..conditioning import ci_of
from ..driver import follow
from ..errors import PointFailure, SpecError
from ..kernels.compile import charge, compile_function, prebuild
from ..limits import bounded_closure
from .adaptive import Adaptive, AdaptiveOptions
from .adaptive_grid import AdaptiveGrid
from .base import Method, PointResult
from .optimal_options import OptimalOptions
from .optimal_program import (CONVERGED, SOLVED, WARM_INITIALIZATION, Outcome,  # noqa: F401
                              build_program, failure_diagnosis, kept_point, kept_point_hessian,
                              largest_step, layout, path_step, solve_program)
from .registry import register

if TYPE_CHECKING:
    from ..model import Model
    from ..paths import TaskPath
    from .base import SolverSettings


def _said(outcome):
    """What the summary keeps of one solve of a staged program."""
    return {"status": outcome.status, "iterations": outcome.iterations,
            "solve_s": outcome.solve_s}


def default_steering(settings: SolverSettings) -> AdaptiveOptions | None:
    """adaptive's options of the task, steered by the package defaults' measure and speed,
    or None where the task steers by them already (the second warm start, see ``begin``)."""
    options, defaults = settings.options_for(Adaptive), AdaptiveOptions()
    if (options.steer_measure, options.steer_speed) == (defaults.steer_measure,
                                                         defaults.steer_speed):
        return None
    return dataclasses.replace(options, steer_measure=defaults.steer_measure,
                               steer_speed=defaults.steer_speed)


@dataclasses.dataclass(frozen=True)
class Solve:
    """What one solve of the whole-task program leaves the method with: the warm start's
    run, the solution (or None), its figures, why it failed (or None), and whether the
    start posture was free in it."""

    warm_run: object
    solution: object
    stats: dict
    failure_reason: str | None
    start_is_free: bool


@register("optimal")
class Optimal(Method):
    """Every point of the task at once: the best-conditioned joint path IPOPT finds."""

    Options = OptimalOptions
    options_key = "optimal"

    @classmethod
    def check_task(cls, task: object, path: TaskPath) -> None:
        if task.settings.options_for(cls).cyclic and not path.period:
            document = getattr(task, "document", None)
            where = (document.where(("solver", "optimal", "cyclic")) if document is not None
                     else task.source)
            raise SpecError(f"{where}: solver.optimal.cyclic: true needs a path whose targets "
                            f"repeat ({path.period_reason}); set it false or leave it out")

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        # Its warm start's, and the point Hessian's, built side by side with them.
        weight = settings.options_for(cls).task_weight
        return Adaptive.kernel_functions(model, settings) + [kept_point_hessian(model, weight)]

    def __init__(self, model: Model, settings: SolverSettings,
                 options: OptimalOptions | None = None):
        super().__init__(model, settings)
        self.options = options or settings.options_for(type(self))
        self.warm = Adaptive.create(model, settings)
        self.point = kept_point(model, self.options.task_weight)
        # The point Hessian is compiled, as IPOPT evaluates it at every iteration
        # (docs/development/design-notes.md has the figures); its build starts now, beside
        # the warm start's run, and the first program waits for it.
        self._point_hessian = kept_point_hessian(model, self.options.task_weight)
        prebuild([self._point_hessian], settings.compile, wait=False,
                 optimized=settings.compile_wait)
        self.point_hessian = None
        self.solution = None
        self.failure_reason = None
        self.stats = {}
        self.retry = False

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: TaskPath | None = None) -> None:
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
                Adaptive.create(self.model, self.settings, steering), path, free)
            if not (again.complete and self._better_than(first)):
                self._restore(first)
            self.stats["task_steering_warm_start"] = {
                "status": first.stats.get("status"), "gci_reached": first.stats.get("gci"),
                "failure": first.failure_reason}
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

    def _outcome(self) -> Solve:
        """What the last program's solve left behind, to compare and restore."""
        return Solve(self.warm_run, self.solution, self.stats, self.failure_reason,
                     self.start_is_free)

    def _restore(self, outcome: Solve) -> None:
        """The method back at an earlier solve's outcome."""
        (self.warm_run, self.solution, self.stats, self.failure_reason,
         self.start_is_free) = (outcome.warm_run, outcome.solution, outcome.stats,
                                outcome.failure_reason, outcome.start_is_free)

    def _better_than(self, other: Solve) -> bool:
        """Whether the program just solved beat ``other`` (an ``_outcome``): solved where it
        failed, or a higher mean of the measure the program maximizes."""
        if self.failure_reason:
            return False
        if other.failure_reason:
            return True
        return self.stats.get("mean_measure", -1.0) > other.stats.get("mean_measure", -1.0)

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
            # Neither initialization of IPOPT is better everywhere (``_initialization``), so
            # a failure is solved again with each program's other initialization.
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
        orbit_column = np.arange(N) % period
        orbit = self._program(q_warm, f_warm, True, orbit_column, 0, record=False,
                              fixed_start=False)
        if not orbit.solved:
            return self._program(q_warm, f_warm, True, column, transient)
        q_laid, f_laid = orbit.q[orbit_column], orbit.f[orbit_column]
        end = q_laid[transient]
        share = np.linspace(0.0, 1.0, transient + 1)[:, None]
        q_line = (1 - share) * self.q0 + share * end     # a straight start for the transient
        part = self._program(q_line, f_laid[:transient + 1], False, np.arange(transient + 1),
                             0, record=False, fixed_end=(transient, end), solved_start=False)
        self.stats = {"status": part.status if not part.solved else orbit.status,
                      "iterations": orbit.iterations + part.iterations,
                      "solve_s": orbit.solve_s + part.solve_s,
                      "periodic_path": _said(orbit), "transient_path": _said(part),
                      "lap_warm_start": getattr(self, "_lap_stats", None), "cyclic": True,
                      "variables": int((period + transient + 1) * (self.model.n + self.model.p)),
                      "points_optimized": period + transient + 1, "transient": transient,
                      "period": period, "max_step": part.max_step,
                      "warm_start_gci": float(np.mean(self.warm_run.ci))}
        if not part.solved:
            # No transient onto that periodic path within the step bound: the whole task
            # as one program instead, from the warm start.
            staged = {key: self.stats[key] for key in ("periodic_path", "transient_path")}
            self._program(q_warm, f_warm, True, column, transient)
            self.stats["staged"] = staged
            return
        q_laid[:transient + 1], f_laid[:transient + 1] = part.q, part.f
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
        lap = self._program(q_warm, f_warm, True, lap_column, 0, record=False,
                            fixed_start=False)
        self._lap_stats = {"points": count, **_said(lap)}
        if not lap.solved:
            return None, None
        phase = path.phase(np.arange(len(self.targets)))
        lap_phase = path.phase(np.arange(count))

        def along(values):
            return np.stack([np.interp(phase, lap_phase, values[:, j], period=1.0)
                             for j in range(values.shape[1])], axis=1)
        q, f = along(lap.q), along(lap.f)
        q[0] = q_warm[0]
        return q, f

    def _program(self, q_warm, f_warm, cyclic, column, transient, record=True, fixed_start=None,
                 fixed_end=None, solved_start=True) -> Outcome:
        """One program over the columns ``column`` lays the task on: built, solved, and
        (with ``record``) its outcome kept as the method's solution, or its failure."""
        lay = layout(column, cyclic, transient)
        q_start = q_warm[lay.latest]
        max_step = self.options.max_step
        if max_step is None:
            # The default bound admits the program's start: a warm start whose steps broke
            # it began IPOPT outside its feasible set.
            max_step = max(path_step(self.model, self.targets, self.q0),
                           largest_step(q_start, lay))
        fixed = (not self.start_is_free) if fixed_start is None else fixed_start
        program = build_program(self.model, self.point, self.options, self.targets, lay,
                                q_start, f_warm, max_step, self.q0 if fixed else None,
                                fixed_end)
        if self.point_hessian is None:
            # At -O0 first, as the other kernels: IPOPT's time in the Hessian pays for the
            # -Og build (``aej.kernels.compile.charge``).
            self.point_hessian = compile_function(self._point_hessian, self.settings.compile,
                                                  optimized=self.settings.compile_wait)[0]
        outcome = solve_program(self.model, program, self.options,
                                self._initialization(solved_start), self.point_hessian)
        charge(self._point_hessian, outcome.hessian_s, self.settings.compile)
        if record:
            self._record(program, outcome)
        return outcome

    def _record(self, program, outcome):
        """``outcome`` kept: its figures in ``stats``, its postures polished onto the closure
        and compared with the warm start; a failure keeps the warm start's, with its reason."""
        lay = program.layout
        V = lay.columns
        self.stats = {"status": outcome.status, "iterations": outcome.iterations,
                      "solve_s": outcome.solve_s, "cyclic": lay.cyclic,
                      "variables": int(program.X.numel()), "points_optimized": V,
                      "transient": lay.transient if lay.cyclic else None,
                      "period": (V - lay.transient) if lay.cyclic else None,
                      "max_step": program.max_step,
                      "warm_start_gci": float(np.mean(self.warm_run.ci))}
        if not outcome.solved:
            why = self._outside_limits() or failure_diagnosis(self.model, program,
                                                              self.settings.limits)
            self.failure_reason = f"IPOPT: {outcome.status}" + why
            self.solution = self._warm_points()
            return
        self.solution = self._polished(outcome.q, outcome.f, lay.latest, lay.column)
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

    def _outside_limits(self):
        """Why a program may have no solution: a held start outside the joint limits."""
        if self.start_is_free:
            return ""
        outside = self.model.outside_limits(self.q0)
        return (f" (the start posture is outside the joint limits of {', '.join(outside)}, "
                f"which the program holds at every point)") if outside else ""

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

    def _onto_closure(self, q, target, steps=20):
        """The nearest posture within the joint limits that meets the closure to rounding,
        from one that meets it to IPOPT's tolerance (IPOPT may end a few 1e-9 past a limit
        its solution rests on): the limits' bounded Newton (``aej.limits.bounded_closure``);
        (None, steps) where it ends above 1e-10."""
        found = bounded_closure(self.model, target, q, steps)
        met = bool(np.all(np.isfinite(found.q))) and found.residual <= 1e-10
        return (found.q, found.steps) if met else (None, found.steps)

    def _warm_points(self):
        run = self.warm_run
        return [PointResult(q, self.model.task_position(q, t), f, ci, it, r)
                for q, t, f, ci, it, r in zip(run.q, self.targets, run.f, run.ci,
                                               run.iterations, run.residual)]

    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        return self.solution[k:]

    def finish(self) -> str | None:
        return self.failure_reason

    def report(self) -> dict:
        return {"optimal": self.stats}
