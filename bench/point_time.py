"""Where an adaptive point's time goes, against pinv's, and how far it is from the limit.

    python bench/point_time.py [--repeats 7] [--page docs/results/point-time.md]

On a private kernel cache with every kernel built at -Og first (a user's second run), each
case runs adaptive and pinv back to back --repeats times (the order alternating), and prints
the median time per point of each as ``aej.solve``'s summary reports it, and the ratio of
each pair's (median, min-max). Then, for one adaptive run per case: the kernel calls a point
makes and the seconds spent inside them (the compiled code; the rest is Python between the
calls), the instructions of each kernel (CasADi's count after sharing common
subexpressions), the steered point's pieces, and this machine's rate on straight-line
scalar code (a compiled function of independent multiply-add chains). The limit of one
point: the flops of the forward kinematics and the Jacobians, the Jacobian's derivative in
q, one solve and a conditioning gradient from singular-value derivatives
(sigma' = u^T J' v), at that rate.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from aej.kernels import buffer  # noqa: E402
from aej.kernels import point as points  # noqa: E402
from aej.kernels import steering as steering_kernels  # noqa: E402
from aej.kernels.settings import Iterations  # noqa: E402
from aej.kernels.cache import shared_form  # noqa: E402
from aej.kernels.compile import compile_function  # noqa: E402
from aej.kernels.symbolic import constraint_rows, objective_function, task_position_sx  # noqa: E402
from aej.methods import make_method, method_class  # noqa: E402
from aej.methods.adaptive_options import global_candidates  # noqa: E402
from aej.methods.adaptive_steered import limit_term, steering  # noqa: E402
from page import page  # noqa: E402

CASES = ("paper_test1", "panda_position_circle", "panda_pose_circle")


def _task(name):
    return aej.load_task(ROOT / "tasks" / f"{name}.yaml").with_settings(compile_wait=True)


def timings(repeats):
    """{case: {method: [us a point]}}, adaptive and pinv back to back, order alternating."""
    times = {name: {"adaptive": [], "pinv": []} for name in CASES}
    for name in CASES:                              # every kernel built at -Og first
        for method in ("adaptive", "pinv"):
            aej.solve(_task(name), method)
    for k in range(repeats):
        for name in CASES:
            order = ("adaptive", "pinv") if k % 2 == 0 else ("pinv", "adaptive")
            for method in order:
                summary = aej.solve(_task(name), method).summary
                times[name][method].append(summary["time_per_point_s"] * 1e6)
    return times


def kernel_share(name):
    """(calls a point, us a point inside the kernels, us a point in all) of one adaptive
    run, its kernel calls timed."""
    spent = {"calls": 0, "s": 0.0}
    original = buffer.Kernel.__call__

    def timed(self, *args):
        started = time.perf_counter()
        try:
            return original(self, *args)
        finally:
            spent["s"] += time.perf_counter() - started
            spent["calls"] += 1

    buffer.Kernel.__call__ = timed
    try:
        result = aej.solve(_task(name), "adaptive")
    finally:
        buffer.Kernel.__call__ = original
    points_count = len(result.targets)
    return (spent["calls"] / points_count, spent["s"] / points_count * 1e6,
            result.summary["time_per_point_s"] * 1e6)


def instructions(function):
    return shared_form(function).n_instructions()


def steered_pieces(task):
    """Instructions of the steered point's pieces: the coefficients' choice, the self-motion's
    level (the steering gradient and the curvature along the self-motion), and the RMC
    iterations."""
    model = task.model()
    o = make_method("adaptive", model, task.settings).options
    measure, task_term, speed = steering(model, o)
    gradient = steering_kernels.steering_measure(model, measure, limit_term(o), task_term)
    value = steering_kernels.steering_value(model, measure, limit_term(o), task_term)
    n, m, p = model.n, model.m, model.p
    q, f = ca.SX.sym("q", n), ca.SX.sym("f", p)
    target, x_guess, level = ca.SX.sym("target", m), ca.SX.sym("x_guess", m), ca.SX.sym(
        "level", model.r)
    x = task_position_sx(model, q, x_guess)
    J_x, J_q = model.functions["jacobians"](x, q)
    rows = constraint_rows(model, q)
    newton = p <= o.newton_limit
    chosen = points._chosen_coefficients(model, objective_function(model, newton), J_q, rows,
                                         global_candidates(model, o), [f], o.coefficient_steps,
                                         newton)
    steered = steering_kernels.steered_level(model, q, f, x_guess, target, x, J_x, J_q, rows,
                                    value, gradient, speed)
    rmc = points._rmc_to_level(model, q, x_guess, f, level, target, Iterations(1e-10, o.unroll))
    return {
        "coefficients' choice": instructions(ca.Function("choice", [q, f, x_guess], [chosen])),
        "steering gradient": instructions(gradient),
        "self-motion level (gradient, curvature)": instructions(
            ca.Function("level", [q, f, x_guess, target], [steered])),
        f"RMC, {o.unroll} iterations": instructions(
            ca.Function("rmc", [q, f, x_guess, level, target], list(rmc))),
    }


def machine_rate(chains=16, length=20000):
    """Flops a second of compiled straight-line scalar code: ``chains`` independent
    multiply-add chains of ``length`` steps (2 flops a step), at -Og."""
    x = ca.SX.sym("x", chains)
    y = x
    for _ in range(length):
        y = y * 0.999999 + 1e-7
    function, compiled = compile_function(ca.Function("rate", [x], [y]))
    kernel = buffer.Kernel(function)
    start = np.full(chains, 0.5)
    kernel(start)
    best = float("inf")
    for _ in range(20):
        started = time.perf_counter()
        kernel(start)
        best = min(best, time.perf_counter() - started)
    return 2 * chains * length / best, compiled


def limit_flops(model):
    """The flops of one adaptive point's essentials: forward kinematics and both Jacobians
    (the generated function's own instructions), the Jacobian's derivative in q (likewise),
    one LU solve of the n x n extended Jacobian (2/3 n^3 + 2 n^2), and a conditioning
    gradient from singular-value derivatives: an SVD with both factors (21 n^3, Golub and
    Van Loan) and u^T (dJ/dq_k) v for the extreme pair at each of the n joints (4 n^2 each)."""
    n, m = model.n, model.m
    q, x = ca.SX.sym("q", n), ca.SX.sym("x", m)
    J_x, J_q = model.functions["jacobians"](x, q)
    kinematics = instructions(ca.Function("kinematics", [x, q], [J_x, J_q]))
    derivative = instructions(ca.Function("derivative", [x, q],
                                          [ca.jacobian(ca.vec(J_q), q)]))
    solve = 2 * n ** 3 / 3 + 2 * n ** 2
    gradient = 21 * n ** 3 + n * 4 * n ** 2
    return {"forward kinematics and Jacobians": kinematics, "Jacobian's derivative": derivative,
            "one solve": solve, "conditioning gradient (SVD)": gradient}


def main(repeats):
    with tempfile.TemporaryDirectory() as cache:
        os.environ["AEJ_CACHE_DIR"] = cache
        times = timings(repeats)
        print(f"Time per point, adaptive against pinv, every kernel at -Og ({repeats} runs "
              f"each, back to back, the order alternating):\n")
        print("| task | adaptive us/point (median) | pinv us/point (median) | "
              "ratio (median) | ratio (min-max) |")
        print("|---|---|---|---|---|")
        for name in CASES:
            a, p = times[name]["adaptive"], times[name]["pinv"]
            ratios = [x / y for x, y in zip(a, p)]
            print(f"| {name} | {statistics.median(a):.1f} | {statistics.median(p):.1f} | "
                  f"{statistics.median(ratios):.2f} | {min(ratios):.2f}-{max(ratios):.2f} |")
        rate, compiled = machine_rate()
        print(f"\nThis machine's rate on compiled straight-line scalar code: "
              f"{rate / 1e9:.2f} Gflop/s (16 independent multiply-add chains"
              f"{'' if compiled else ', interpreted: no compiler'}).\n")
        print(f"An adaptive point's time, its kernel calls timed ({repeats} runs, medians; "
              f"the timing adds about a microsecond a call): in the kernels (the compiled "
              f"code), and in all, as the summary reports it (Python between the calls "
              f"included); the limit and each one's distance from it.\n")
        print("| task | kernel calls a point | in the kernels us/point | in all us/point | "
              "the limit us/point | in all / limit | kernels / limit |")
        print("|---|---|---|---|---|---|---|")
        details = {}
        for name in CASES:
            task = _task(name)
            shares = [kernel_share(name) for _ in range(repeats)]
            calls = statistics.median(c for c, _, _ in shares)
            inside = statistics.median(i for _, i, _ in shares)
            total = statistics.median(t for _, _, t in shares)
            flops = limit_flops(task.model())
            limit = sum(flops.values()) / rate * 1e6
            details[name] = flops
            print(f"| {name} | {calls:.2f} | {inside:.1f} | {total:.1f} | "
                  f"{limit:.2f} | {total / limit:.1f} | {inside / limit:.1f} |")
        print("\nThe limit's flops:\n")
        print("| task | " + " | ".join(next(iter(details.values()))) + " | total |")
        print("|---|" + "---|" * (len(next(iter(details.values()))) + 1))
        for name, flops in details.items():
            print(f"| {name} | " + " | ".join(f"{v:,.0f}" for v in flops.values())
                  + f" | {sum(flops.values()):,.0f} |")
        print("\nInstructions of adaptive's kernels (after sharing common subexpressions):\n")
        print("| task | kernel | instructions |")
        print("|---|---|---|")
        shares = {}
        for name in CASES:
            task = _task(name)
            model = task.model()
            steered = None
            for function in method_class("adaptive").kernel_functions(model, task.settings):
                print(f"| {name} | {function.name()} | {instructions(function):,} |")
                if function.name().endswith("_steered_point"):
                    steered = instructions(function)
            pieces = steered_pieces(task)
            for piece, count in pieces.items():
                print(f"| {name} | steered point: {piece} | {count:,} |")
            shares[name] = {piece: count / steered for piece, count in pieces.items()
                            if piece != "steering gradient"}
        print("\nThe steered point's pieces as shares of its instructions (the pieces share "
              "some subexpressions, so the shares need not sum to 1):\n")
        for name, pieces in shares.items():
            print(f"- {name}: " + "; ".join(f"{piece} {share:.0%}"
                                            for piece, share in pieces.items()))
        print("\nThe rate is that of code written as CasADi writes it (every value through "
              "its work array) at -Og, on one core; the limit counts flops at that rate, so "
              "it is the floor for this code's form, not the processor's peak.")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--page", default=None, help="also write the tables as this docs page")
    args = parser.parse_args()
    with page(args.page, "Where an adaptive point's time goes"):
        main(args.repeats)
