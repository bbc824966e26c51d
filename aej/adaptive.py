"""The ``adaptive`` method: continuous, warm-started coefficient search, compiled.

Per point, one call of a compiled CasADi kernel does the whole work: up to
``unroll`` resolved-motion iterations, and before each one a few projected
Newton steps on the coefficients f at the current iterate, warm-started from
the previous point's f. The CI is therefore maximized at the posture finally
reached, which is the posture whose CI the point reports.

The objective is psi = k det(S^T S)^(1/k) / tr(S^T S), the ratio of the
geometric to the arithmetic mean of the squared singular values of the k x k
conditioning matrix S (the Schur complement, or J_eq). psi is smooth, 1 exactly
where CI = 1 and 0 exactly where CI = 0. For k = 2 it equals 2 CI / (1 + CI^2),
a strictly increasing function of the CI, so its maximizer is exactly the CI's;
for k > 2 the maximizers can differ, and the CI reported is always the exact
sigma_min / sigma_max. Newton steps fall back to scaled gradient steps where
the Hessian is not negative definite, and each step is the best of three
lengths, projected onto the coefficient box.

The kernel runs over chunks of points in one call (CasADi ``mapaccum``); the
cleanly solved prefix of a chunk is kept. At the first point (and wherever the
CI falls below ``global_below``, at most once per ``cooldown`` points) a global
pass ranks coefficient candidates over the box, nearest the previous ones
first among the near-best, and a lookahead follows the next ``lookahead``
points from each of the best few: the one with the highest mean CI there is
taken. Greedy CI maximization at each point is myopic (coefficients that buy
the best CI now can lead to postures where later points are ill-conditioned);
the lookahead aims at the GCI of the task instead.

When a point is not reached (no convergence, a non-finite value, or psi
collapsing on the way), fallbacks in order: the other global candidates, plain
RMC with the previous and with the fixed coefficients, then the step split
into 2, 4, ... sub-steps. Only when all of these fail does the point fail.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .compiled import compile_function
from .conditioning import ci_of, conditioning_index, conditioning_matrix
from .integrate import PointFailure, resolve
from .kernel import Kernel
from .methods import ExtendedJacobianMethod, PointResult
from .search import coefficient_grid

PSI_FLOOR = 1e-8
PSI_FULL_SCALE = 1e-4   # the full J_eq may be this much worse than S before a step is refused
RESIDUAL_BOUND = 1e-10


@dataclass
class AdaptiveOptions:
    unroll: int = 6                 # RMC iterations inside one kernel call
    coefficient_steps: int = 2      # Newton steps on f before each of the first RMC iterations
    improve_iterations: int = 3     # ... of this many; then ``final_steps`` at the posture reached
    final_steps: int = 2
    newton_limit: int = 6           # above this many coefficients: gradient steps (O(p))
    global_below: float = 0.5       # global pass + lookahead when the CI falls below this
                                    # fraction of the best CI reached so far on the path
    cooldown: int = 16              # points between two such passes
    lookahead: int = 64             # points followed from each candidate
    lookahead_candidates: int = 4   # global candidates tried by the lookahead
    lookahead_every: int = 0        # also run the pass every this many points (0: never)
    near_best: float = 0.02         # global candidates within this CI of the best compete
    switch_margin: float = 0.02     # a pass leaves the current f only for this much mean CI more
    proximal: float = 1e-3          # weight of -|(f - f_previous)/span|^2 in the path objective
    max_global_candidates: int = 4096
    chunk: int = 64                 # points per kernel call
    max_substeps: int = 16
    compile: bool = True


# -- symbolic pieces ---------------------------------------------------------------

def conditioning_matrix_sx(model, J_q, H):
    if not model.eliminate:
        return ca.vertcat(J_q, H)
    a, b = list(model.eliminate), list(model.keep)
    return J_q[:, b] - ca.mtimes(J_q[:, a], ca.solve(H[:, a], H[:, b]))


def log_psi_sx(S):
    """log psi(S) and the exact CI where k <= 2 (else psi)."""
    k = S.shape[0]
    trace = ca.sumsqr(S)
    if k == 1:
        return ca.SX(0.0), ca.SX(1.0), ca.SX(1.0)
    if k <= 3:
        log_det_sq = ca.log(ca.det(S) ** 2 + 1e-300)
    else:
        _, R = ca.qr(S)
        log_det_sq = ca.sum1(ca.log(ca.diag(R) ** 2 + 1e-300))
    log_psi = np.log(k) + log_det_sq / k - ca.log(trace + 1e-300)
    psi = ca.exp(log_psi)
    if k == 2:
        det = ca.det(S)
        sigma_max_sq = (trace + ca.sqrt(ca.fmax(trace ** 2 - 4 * det ** 2, 0))) / 2
        ci = ca.fabs(det) / (sigma_max_sq + 1e-300)
    else:
        ci = psi
    return log_psi, psi, ci


def _rows_matrix(rows, f):
    H = rows[0]
    for j in range(f.shape[0]):
        H = H + f[j] * rows[j + 1]
    return H


def _objective_function(model, newton, proximal=0.0):
    """(f, J_q, A_0..A_p, f_anchor) -> log psi - proximal |(f - f_anchor)/span|^2, gradient[, Hessian]."""
    f = ca.SX.sym("f", model.p)
    anchor = ca.SX.sym("f_anchor", model.p)
    J_q = ca.SX.sym("J_q", model.m, model.n)
    rows = [ca.SX.sym(f"A_{k}", model.r, model.n) for k in range(model.p + 1)]
    log_psi, _, _ = log_psi_sx(conditioning_matrix_sx(model, J_q, _rows_matrix(rows, f)))
    if proximal:
        span = ca.DM([c.high - c.low for c in model.coefficients])
        log_psi = log_psi - proximal * ca.sumsqr((f - anchor) / span)
    rows = rows + [anchor]
    if newton:
        hessian, gradient = ca.hessian(log_psi, f)
        outputs = [log_psi, gradient, hessian]
    else:
        outputs = [log_psi, ca.gradient(log_psi, f)]
    return ca.Function(f"{model.name}_log_psi", [f, J_q] + rows, outputs)


def _improve(objective, f, J_q, rows, low, high, steps, newton, anchor=None):
    """``steps`` projected ascent steps on log psi, each the best of five candidates.

    Coefficients at a bound whose gradient points out of the box are held
    (Bertsekas' projected Newton): the Newton system is solved on the free
    ones only. Candidates: the Newton step at lengths 1, 1/2, 1/8 (where the
    reduced Hessian makes it an ascent direction), and the gradient step on
    the free coefficients scaled to a tenth and a fortieth of the box; each is
    projected onto the box and the best is kept if it improves. With
    ``newton`` false only the gradient candidates are tried, so that the cost
    is linear in the number of coefficients.
    """
    p = f.shape[0]
    span = ca.DM(high - low)
    eps = 1e-12 * span
    rows = list(rows) + [f if anchor is None else anchor]
    for _ in range(steps):
        if newton:
            value, gradient, hessian = objective(f, J_q, *rows)
        else:
            value, gradient = objective(f, J_q, *rows)
        held = ca.logic_or(ca.logic_and(f <= low + eps, gradient < 0),
                           ca.logic_and(f >= high - eps, gradient > 0))
        free = 1 - held
        gradient_free = free * gradient
        candidates = []
        if newton:
            reduced = ca.diag(free) @ hessian @ ca.diag(free) - ca.diag(held)
            step = ca.solve(-reduced + 1e-12 * ca.DM.eye(p), gradient_free)
            climbs = ca.logic_and(ca.dot(gradient_free, step) > 0,
                                  ca.dot(step, ca.mtimes(hessian, step)) < 0)
            step = ca.if_else(climbs, step, ca.DM.zeros(p))
            candidates += [length * step for length in (1.0, 0.5, 0.125)]
        direction = span * gradient_free / (ca.norm_inf(gradient_free) + 1e-300)
        candidates += [0.1 * direction, 0.025 * direction]
        best_f, best_value = f, value
        for move in candidates:
            candidate = ca.fmin(ca.fmax(f + move, low), high)
            candidate_value = objective(candidate, J_q, *rows)[0]
            better = candidate_value > best_value
            best_f = ca.if_else(better, candidate, best_f)
            best_value = ca.if_else(better, candidate_value, best_value)
        f = best_f
    return f


def task_position_sx(model, q, x):
    """x(q) as CasADi expressions: the forward map, else 4 Newton steps on F(x, q) = 0 from x."""
    fn = model.functions
    if model.has_forward:
        return fn["forward"](q)
    for _ in range(4):
        J_x, _ = fn["jacobians"](x, q)
        x = x - ca.solve(J_x, fn["closure"](x, q))
    return x


def point_function(model, tolerance, unroll, coefficient_steps, newton_limit=6,
                   improve_iterations=None, final_steps=0, proximal=0.0):
    """The per-point kernel: (q, f, x_guess, target) -> q, f, x, ci, iterations, ...

    Outputs: ``q``, ``f``, ``x`` (task position reached), ``ci`` (exact for
    k <= 2, else psi), ``iterations`` (RMC steps taken), ``converged``
    (max|dq| <= tolerance at the last step taken), ``psi_min`` (smallest psi of
    the matrices inverted on the way), ``residual`` (|F(target, q)|). The first
    three outputs match the first three inputs, so that ``mapaccum`` chains it.
    """
    n, m, r, p = model.n, model.m, model.r, model.p
    fn = model.functions
    q0, f0 = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess = ca.SX.sym("target", m), ca.SX.sym("x_guess", m)
    low = ca.DM([c.low for c in model.coefficients])
    high = ca.DM([c.high for c in model.coefficients])
    newton = model.p <= newton_limit
    objective = _objective_function(model, newton, proximal) if coefficient_steps else None

    def position(q, x):
        return task_position_sx(model, q, x)

    def constraint_rows(q):
        rows = fn["constraint_rows"](q)
        return list(rows) if isinstance(rows, (list, tuple)) else [rows]

    q, f, x = q0, f0, x_guess
    active, iterations, psi_min = ca.SX(1), ca.SX(0), ca.SX(1)
    zeros = ca.DM.zeros(r)
    improve_iterations = unroll if improve_iterations is None else improve_iterations
    for iteration in range(unroll):
        x = position(q, x)
        J_x, J_q = fn["jacobians"](x, q)
        rows = constraint_rows(q)
        if coefficient_steps and iteration < improve_iterations:
            f = ca.if_else(active, _improve(objective, f, J_q, rows, low, high,
                                            coefficient_steps, newton, f0), f)
        H = _rows_matrix(rows, f)
        _, psi, _ = log_psi_sx(conditioning_matrix_sx(model, J_q, H))
        if model.eliminate:
            # The Schur complement cannot see the eliminated block H_a degenerate (for the
            # paper's robot, d1 -> 0): watch the matrix actually inverted as well.
            _, psi_full, _ = log_psi_sx(ca.vertcat(J_q, H))
            psi = ca.fmin(psi, psi_full / PSI_FULL_SCALE)
        psi_min = ca.if_else(active, ca.fmin(psi_min, psi), psi_min)
        dq = ca.solve(ca.vertcat(J_q, H), ca.vertcat(ca.mtimes(J_x, target - x), zeros))
        q = q + active * dq
        iterations = iterations + active
        active = active * (ca.mmax(ca.fabs(dq)) > tolerance)
    x = position(q, x)
    _, J_q = fn["jacobians"](x, q)
    rows = constraint_rows(q)
    if coefficient_steps and final_steps:
        # Polish f at the posture reached: the coefficients the point reports and the
        # next point starts from.
        f = _improve(objective, f, J_q, rows, low, high, final_steps, newton, f0)
    S = conditioning_matrix_sx(model, J_q, _rows_matrix(rows, f))
    _, _, ci = log_psi_sx(S)
    residual = ca.norm_2(fn["closure"](target, q))
    name = f"{model.name}_{'adaptive' if coefficient_steps else 'fixed'}_point"
    return ca.Function(name, [q0, f0, x_guess, target],
                       [q, f, x, ci, iterations, 1 - active, psi_min, residual,
                        ca.reshape(S, S.numel(), 1)],
                       ["q", "f", "x_guess", "target"],
                       ["q_next", "f_next", "x_next", "ci", "iterations", "converged", "psi_min",
                        "residual", "S"])


def psi_function(model, count):
    """(candidates (p x count), J_q, A_0..A_p) -> psi of each candidate (1 x count)."""
    f = ca.SX.sym("f", model.p)
    J_q = ca.SX.sym("J_q", model.m, model.n)
    rows = [ca.SX.sym(f"A_{k}", model.r, model.n) for k in range(model.p + 1)]
    _, psi, _ = log_psi_sx(conditioning_matrix_sx(model, J_q, _rows_matrix(rows, f)))
    single = ca.Function(f"{model.name}_psi", [f, J_q] + rows, [psi])
    return single.map(f"{model.name}_psi_{count}", "serial", count,
                      list(range(1, model.p + 3)), [])


def exact_ci_from_psi(psi):
    """For k = 2: psi = 2 CI / (1 + CI^2), so CI = psi / (1 + sqrt(1 - psi^2))."""
    psi = np.clip(psi, 0.0, 1.0)
    return psi / (1.0 + np.sqrt(1.0 - psi * psi))


class Kernels:
    """The compiled kernels of one method: single point, chunk, lookahead, global pass."""

    @classmethod
    def from_function(cls, point, options):
        """Single and chunk kernels of an already composed per-point function."""
        self = cls.__new__(cls)
        self.chunk_size = options.chunk
        self.point, c1 = compile_function(point, options.compile)
        chunk, c2 = compile_function(point.mapaccum(f"{point.name()}_chunk", options.chunk, 3),
                                     options.compile)
        self.chunk, self.single = Kernel(chunk), Kernel(self.point)
        self.look = self.psi = None
        self.compiled = c1 and c2
        self.exact_ci = False
        return self

    def __init__(self, model, tolerance, options, coefficient_steps, global_count=0):
        point = point_function(model, tolerance, options.unroll, coefficient_steps,
                               options.newton_limit, options.improve_iterations,
                               options.final_steps, options.proximal)
        self.chunk_size = options.chunk
        compiled = []
        self.point, c = compile_function(point, options.compile)
        compiled.append(c)
        chunk, c = compile_function(point.mapaccum(f"{point.name()}_chunk", options.chunk, 3),
                                    options.compile)
        compiled.append(c)
        self.chunk = Kernel(chunk)
        self.single = Kernel(self.point)
        self.look = self.look_all = None
        if coefficient_steps and options.lookahead:
            look, c = compile_function(point.mapaccum(f"{point.name()}_look", options.lookahead, 3),
                                       options.compile)
            compiled.append(c)
            self.look = Kernel(look)
            # Every candidate of a lookahead in one call, on two threads: the same results.
            self.look_count = options.lookahead_candidates + 1
            self.look_all = Kernel(look.map(self.look_count, "thread", 2))
        self.psi = None
        if global_count:
            psi, c = compile_function(psi_function(model, global_count), options.compile)
            compiled.append(c)
            self.psi = Kernel(psi)
        self.compiled = all(compiled)
        self.exact_ci = (model.m if model.eliminate else model.n) <= 2

    def run(self, kernel, q, f, x, targets):
        """Chained kernel over ``targets`` (count x m, padded with the last one)."""
        count = kernel.function.size_in(3)[1]
        block = np.empty((targets.shape[1], count))
        block[:, : len(targets)] = targets.T
        block[:, len(targets):] = targets[-1][:, None]
        out = kernel(q, f, x, block)
        return [np.array(o, copy=True).reshape(kernel.function.size_out(i), order="F")
                for i, o in enumerate(out)]


def accepted_prefix(out, limit):
    """How many leading points of a chained kernel result were solved cleanly."""
    converged, psi_min, residual = out[5][0, :limit], out[6][0, :limit], out[7][0, :limit]
    ok = (converged > 0.5) & (psi_min > PSI_FLOOR) & (residual <= RESIDUAL_BOUND)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else limit


def healthy(out, j):
    """Point ``j`` stopped short of convergence but nothing went wrong on the way."""
    return (out[5][0, j] < 0.5 and out[6][0, j] > PSI_FLOOR
            and bool(np.isfinite(out[0][:, j]).all()) and np.isfinite(out[7][0, j]))


class BatchedMethod(ExtendedJacobianMethod):
    """A method that solves runs of points in one compiled call."""

    def begin(self, targets, q0=None):
        self.targets = np.asarray(targets, dtype=float)

    def _kept(self, out, good, k):
        """The chunk's ``good`` leading points, or point ``k`` iterated on to convergence
        where the kernel stopped short of it; None when neither."""
        if good:
            return self._chunk_results(out, good)
        if healthy(out, 0):
            more = self._continue(out, 0, self.targets[k])
            if more is not None:
                return self._chunk_results(more, 1)
        return None

    def _continue(self, out, j, target):
        """Go on iterating point ``j`` of a chained result from where the kernel stopped."""
        q, f, x = out[0][:, j], out[1][:, j], out[2][:, j]
        total = int(out[4][0, j])
        while total < self.settings.max_iterations:
            more = self.kernels.single(q, f, x, target)
            step = [np.array(o, copy=True).reshape(-1, 1) for o in more]
            total += int(step[4][0, 0])
            if step[6][0, 0] <= PSI_FLOOR or not np.isfinite(step[0]).all():
                return None
            if step[5][0, 0] > 0.5 and step[7][0, 0] <= RESIDUAL_BOUND and \
                    total <= self.settings.max_iterations:
                step[4][0, 0] = total
                return step
            if step[4][0, 0] == 0:
                return None
            q, f, x = step[0][:, 0], step[1][:, 0], step[2][:, 0]
        return None

    def _chunk_results(self, out, count):
        ci = out[3][0, :count]
        if not self.kernels.exact_ci:
            # The exact CI of the conditioning matrices the kernel returns, in one batch.
            k = int(round(np.sqrt(out[8].shape[0])))
            S = out[8][:, :count].T.reshape(count, k, k).transpose(0, 2, 1)
            ci = conditioning_index(S)
        # One transposed copy per chunk; each point's arrays are rows (views) of it.
        q, x, f = (np.ascontiguousarray(out[i][:, :count].T) for i in (0, 2, 1))
        iterations, residual = out[4][0, :count].tolist(), out[7][0, :count].tolist()
        return [PointResult(q[j], x[j], f[j], float(ci[j]), int(iterations[j]), residual[j])
                for j in range(count)]


class Fixed(BatchedMethod):
    """Fixed coefficients, compiled; points the kernel does not finish go to plain RMC."""

    name = "fixed"

    def __init__(self, model, settings, options=None, coefficients=None):
        super().__init__(model, settings)
        self.options = options or AdaptiveOptions(compile=settings.compile)
        self.kernels = Kernels(model, settings.tolerance, self.options, 0)
        self.f = (model.fixed_coefficients() if coefficients is None
                  else np.asarray(coefficients, dtype=float))

    def solve_points(self, q, x, k, f_previous):
        count = min(self.kernels.chunk_size, len(self.targets) - k)
        out = self.kernels.run(self.kernels.chunk, q, self.f, x, self.targets[k:k + count])
        kept = self._kept(out, accepted_prefix(out, count), k)
        if kept is not None:
            return kept
        return [super().solve_point(q, x, self.targets[k], self.f)]

    def choose(self, q, x, J_q, rows, f_previous):
        return self.f


class FixedSearch(Fixed):
    """The paper's choice of fixed coefficients (footnote 4): the grid point with the best GCI.

    Every grid candidate (each coefficient's step, or ``solver.grid_step``) is
    followed over the whole task with its coefficients fixed; the score is the
    sum of the CI over the points divided by their number (unsolved points count
    0), the first best in grid order wins, and the task is then followed with
    it. The runs are independent and go through Dask (``aej.parallel``).
    """

    name = "fixed-search"

    def begin(self, targets, q0=None):
        from . import parallel
        from .search import coefficient_grid, first_maximum

        super().begin(targets, q0)
        candidates = coefficient_grid(self.model.coefficients, self.settings.grid_step)
        client = parallel.client()
        settings = parallel.settings_dict(self.settings)
        generated = str(self.model.path.parent) if self.model.path else None
        robot = self.model.name
        [targets_future] = client.scatter([np.asarray(targets)], broadcast=True)
        futures = [client.submit(parallel.score_fixed, robot, generated, targets_future,
                                 np.asarray(q0), f, settings, pure=False) for f in candidates]
        scores = np.array([score for score, _ in client.gather(futures)])
        best = first_maximum(scores)
        self.f = candidates[best].copy()
        self.search_report = {"candidates": len(candidates), "best_score": float(scores[best]),
                              "coefficients": {c.name: float(v) for c, v in
                                               zip(self.model.coefficients, self.f)}}

    def report(self):
        return {"fixed_search": getattr(self, "search_report", None)}


class Adaptive(BatchedMethod):
    """Continuous CI maximization along the path, with global passes and fallbacks."""

    name = "adaptive"

    def __init__(self, model, settings, options=None):
        super().__init__(model, settings)
        self.options = options or AdaptiveOptions(compile=settings.compile,
                                                  **(settings.adaptive or {}))
        self.candidates = self._global_candidates()
        self.exact_psi = (model.m if model.eliminate else model.n) == 2
        self.kernels = Kernels(model, settings.tolerance, self.options, self.options.coefficient_steps,
                               len(self.candidates))
        self.fallbacks = {"global_pass": 0, "candidates": 0, "plain_rmc": 0, "substeps": 0}
        self.worst_event_s = 0.0
        self.quiet_until = 0
        self.pass_due = False
        self.next_periodic = 0
        self.best_ci = 0.0

    def _global_candidates(self):
        model, o = self.model, self.options
        size = np.prod([int(np.floor((c.high - c.low) / c.step + 1e-9)) + 1
                        for c in model.coefficients], dtype=float)
        if size <= o.max_global_candidates:
            return coefficient_grid(model.coefficients)
        # Too many coefficients for a grid: a fixed, seeded sample of the box.
        rng = np.random.default_rng(0)
        count = 64 + 16 * model.p
        low = np.array([c.low for c in model.coefficients])
        high = np.array([c.high for c in model.coefficients])
        return np.vstack([low + (high - low) * rng.random((count, model.p)),
                          model.fixed_coefficients()])

    def _candidate_ci(self, q, x):
        """CI of every global candidate (k = 2: exact from psi), else psi as a ranking proxy."""
        _, J_q, rows = self.model.linearize(x, q)
        psi = np.ravel(self.kernels.psi(self.candidates.T, J_q, *rows)[0])
        return exact_ci_from_psi(psi) if self.exact_psi else psi

    def global_pass(self, q, x, f_previous, count=1):
        """Start coefficients: the near-best candidates, nearest the previous f first."""
        model = self.model
        ci = self._candidate_ci(q, x)
        best = float(np.max(ci))
        near = np.flatnonzero(ci >= best - self.options.near_best)
        span = np.array([c.high - c.low for c in model.coefficients])
        distance = np.linalg.norm((self.candidates[near] - f_previous) / span, axis=1)
        ranked = list(near[np.argsort(distance, kind="stable")][:count])
        if len(ranked) < count:
            chosen = set(ranked)
            ranked += [k for k in np.argsort(-ci, kind="stable")[: 2 * count]
                       if k not in chosen][: count - len(ranked)]
        return [self.candidates[k].copy() for k in ranked]

    def _lookahead(self, q, x, k, starts):
        """The start whose chained run over the next points has the highest mean CI."""
        if self.kernels.look is None or len(starts) == 1:
            return starts[0]
        horizon = min(self.options.lookahead, len(self.targets) - k)
        kernels = self.kernels
        length = self.options.lookahead
        block = np.empty((self.model.m, length))
        block[:, :horizon] = self.targets[k:k + horizon].T
        block[:, horizon:] = self.targets[k + horizon - 1][:, None]
        count = kernels.look_count
        padded = (list(starts) + [starts[-1]] * count)[:count]
        out = kernels.look_all(np.tile(q, (count, 1)).T, np.array(padded).T,
                               np.tile(x, (count, 1)).T, np.tile(block, (1, count)))
        scores = []
        for c in range(len(starts)):
            columns = slice(c * length, c * length + horizon)
            ok = ((out[5][0, columns] > 0.5) & (out[6][0, columns] > PSI_FLOOR)
                  & (out[7][0, columns] <= RESIDUAL_BOUND))
            bad = np.flatnonzero(~ok)
            good = int(bad[0]) if bad.size else horizon
            scores.append(float(np.sum(out[3][0, columns][:good])) / horizon)
        # The last start is the current f: keep it unless another is clearly better.
        scores[-1] += self.options.switch_margin
        return starts[int(np.argmax(scores))]

    def _single(self, q, x, target, f_start):
        out = [np.array(o, copy=True).reshape(-1, 1)
               for o in self.kernels.single(q, f_start, x, target)]
        if out[5][0, 0] > 0.5 and out[6][0, 0] > PSI_FLOOR and out[7][0, 0] <= RESIDUAL_BOUND:
            return out
        if healthy(out, 0):
            return self._continue(out, 0, target)
        return None

    def solve_points(self, q, x, k, f_previous):
        o = self.options
        count = min(o.chunk, len(self.targets) - k)
        if o.lookahead_every and k >= self.next_periodic:
            self.pass_due = True
            self.next_periodic = k + o.lookahead_every
        if k > 0 and not self.pass_due:
            if o.lookahead_every:
                count = min(count, self.next_periodic - k)
            out = self.kernels.run(self.kernels.chunk, q, f_previous, x, self.targets[k:k + count])
            good = accepted_prefix(out, count)
            ci = out[3][0, :good]
            if not self.kernels.exact_ci:
                ci = np.array([r.ci for r in self._chunk_results(out, good)])
            # "low" is relative to the best CI this path has reached: robots whose CI is
            # small by nature (mixed units, say) are not searched again at every point.
            self.best_ci = max(self.best_ci, float(np.max(ci, initial=0.0)))
            low = np.flatnonzero(ci < o.global_below * self.best_ci)
            low = low[low + k >= self.quiet_until]
            if low.size:
                good = int(low[0]) + 1  # keep the low point; the pass comes at the next one
                self.pass_due = True
            kept = self._kept(out, good, k)
            if kept is not None:
                return kept
        self.pass_due = False
        return [self._event(q, x, k, f_previous)]

    def _event(self, q, x, k, f_previous):
        """Global pass + lookahead, then the fallbacks, for the point ``k``."""
        import time

        start = time.perf_counter()
        target = self.targets[k]
        self.fallbacks["global_pass"] += 1
        starts = self.global_pass(q, x, f_previous, self.options.lookahead_candidates)
        starts.append(np.array(f_previous, dtype=float))
        first = self._lookahead(q, x, k, starts)
        out = self._single(q, x, target, first)
        if out is None:
            out = self._fallbacks(q, x, target, f_previous, starts)
        if out is None:
            raise PointFailure(
                f"not reached with the continuous search from {len(starts)} global candidates, "
                f"plain RMC with the previous and the fixed coefficients, or up to "
                f"{self.options.max_substeps} sub-steps", q, 0)
        self.quiet_until = k + 1 + self.options.cooldown
        result = self._chunk_results(out, 1)[0]
        self.worst_event_s = max(self.worst_event_s, time.perf_counter() - start)
        return result

    def _fallbacks(self, q, x, target, f_previous, starts):
        for f_start in starts:
            self.fallbacks["candidates"] += 1
            out = self._single(q, x, target, f_start)
            if out is not None:
                return out
        for f_fixed in (f_previous, self.model.fixed_coefficients()):
            self.fallbacks["plain_rmc"] += 1
            try:
                reached = resolve(self.model, q, target, f_fixed, self.settings.tolerance,
                                  self.settings.max_iterations, x)
            except PointFailure:
                continue
            x_new = self.model.task_position(reached.q, x)
            residual = float(np.linalg.norm(self.model.closure(target, reached.q)))
            _, J_q, rows = self.model.linearize(x_new, reached.q)
            ci = float(ci_of(self.model, J_q, rows, f_fixed))
            S = conditioning_matrix(J_q, self.model.constraint_jacobian(rows, f_fixed),
                                    self.model.eliminate, self.model.keep)
            return [np.reshape(v, (-1, 1)) for v in (reached.q, np.array(f_fixed, dtype=float),
                                                    x_new, ci, reached.iterations, 1.0, 1.0,
                                                    residual, S.T.ravel())]
        pieces = 2
        while pieces <= self.options.max_substeps:
            self.fallbacks["substeps"] += 1
            out = self._substeps(q, x, target, f_previous, pieces)
            if out is not None:
                return out
            pieces *= 2
        return None

    def _substeps(self, q, x, target, f_previous, pieces):
        start_x, f, total, out = np.array(x, dtype=float), f_previous, 0, None
        for k in range(1, pieces + 1):
            waypoint = start_x + (np.asarray(target) - start_x) * k / pieces
            out = None
            for f_start in [f] + self.global_pass(q, x, f, 3):
                out = self._single(q, x, waypoint, f_start)
                if out is not None:
                    break
            if out is None:
                return None
            q, f, x = out[0][:, 0], out[1][:, 0], out[2][:, 0]
            total += int(out[4][0, 0])
        out[4][0, 0] = total
        return out

    def report(self):
        return {"fallbacks": dict(self.fallbacks), "compiled": self.kernels.compiled,
                "worst_event_s": self.worst_event_s}


def maximizer_function(model, steps):
    """(f_start, J_q, A_0..A_p) -> f after ``steps`` projected ascent steps on log psi."""
    newton = model.p <= AdaptiveOptions.newton_limit
    objective = _objective_function(model, newton, 0.0)
    f = ca.SX.sym("f", model.p)
    J_q = ca.SX.sym("J_q", model.m, model.n)
    rows = [ca.SX.sym(f"A_{k}", model.r, model.n) for k in range(model.p + 1)]
    low = ca.DM([c.low for c in model.coefficients])
    high = ca.DM([c.high for c in model.coefficients])
    best = _improve(objective, f, J_q, rows, low, high, steps, newton)
    return ca.Function(f"{model.name}_maximize_{steps}", [f, J_q] + rows, [best])
