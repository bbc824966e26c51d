"""Benchmark: the paper's two tests and the scaling with the number of coefficients.

    python bench/paper.py                # everything (several minutes)
    python bench/paper.py --quick        # fewer repeats, no 0.05-step grids

Prints markdown tables: time per point (median of --repeats runs in this one
process, beside the paper's figures and the ratio), GCI, CI min, fallbacks and
the coefficients' total variation for fixed, adaptive-grid (step 0.5 and 0.05,
searched once per point and at every RMC iteration) and adaptive; the latency
of single adaptive points (one kernel call per point, as in a control loop);
and time per point against the number of coefficients on planar nR chains.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aej.methods.adaptive import Adaptive, AdaptiveOptions  # noqa: E402
from aej.driver import follow  # noqa: E402
from aej.methods import make_method  # noqa: E402
from aej.model import load_model  # noqa: E402
from aej.paths import circle  # noqa: E402
from aej.tasks import initial_posture, load_task  # noqa: E402

PAPER_US = {("paper_test1", "fixed"): 400.0, ("paper_test1", "adaptive"): 11250.0,
            ("paper_test2", "fixed"): 350.0, ("paper_test2", "adaptive"): 1000.0}


def timed(model, make, targets, q0, repeats):
    """(result of the last run, median seconds per point, method) over ``repeats`` runs."""
    times, result, method = [], None, None
    for _ in range(repeats):
        method = make()
        result = follow(model, method, targets, q0)
        times.append(result.elapsed_s / max(result.solved, 1))
    return result, float(np.median(times)), method


def total_variation(result):
    f = np.array(result.f)
    return float(np.abs(np.diff(f, axis=0)).sum()) if len(f) > 1 else 0.0


def row(task, label, result, per_point, method, paper_key=None):
    paper = PAPER_US.get((task, paper_key)) if paper_key else None
    fallbacks = method.report().get("fallbacks") if hasattr(method, "report") else None
    fb = ", ".join(f"{k} {v}" for k, v in fallbacks.items() if v) if fallbacks else "-"
    ci = np.array(result.ci)
    return (f"| {label} | {result.solved}/{len(result.targets)} | "
            f"{np.mean(ci):.5f} | {ci.min():.4f} | {fb or '0'} | {total_variation(result):.1f} | "
            f"{per_point * 1e6:.1f} | {paper:.0f} | {paper / (per_point * 1e6):.0f}x |"
            if paper else
            f"| {label} | {result.solved}/{len(result.targets)} | {np.mean(ci):.5f} | "
            f"{ci.min():.4f} | {fb or '0'} | {total_variation(result):.1f} | "
            f"{per_point * 1e6:.1f} | - | - |")


def paper_tables(repeats, quick):
    model = load_model("planar_4p")
    for name in ("paper_test1", "paper_test2"):
        task = load_task(ROOT / "tasks" / f"{name}.yaml")
        targets = task.path(model).targets
        q0 = initial_posture(task, model, targets[0])
        settings = task.settings
        print(f"\n### {name} ({len(targets)} points, from Fig. 4's posture)\n")
        print("| method | solved | GCI | CI min | fallbacks | coefficient TV | us/point (median) "
              "| paper us/point | paper / ours |")
        print("|---|---|---|---|---|---|---|---|---|")
        runs = [("fixed", "fixed", repeats, settings, "fixed"),
                ("adaptive-grid, step 0.5", "adaptive-grid", max(1, repeats // 3), settings,
                 "adaptive"),
                ("adaptive", "adaptive", repeats, settings, "adaptive")]
        if not quick:
            fine = dataclasses.replace(settings, grid_step=0.05)
            runs[2:2] = [("adaptive-grid, step 0.05", "adaptive-grid", 1, fine, None),
                         ("adaptive-grid-rmc, step 0.05", "adaptive-grid-rmc", 1, fine, None)]
        for label, method_name, count, s, paper_key in runs:
            make = lambda m=method_name, s=s: make_method(m, model, s)  # noqa: E731
            make()  # build (and compile) once outside the timing
            result, per_point, method = timed(model, make, targets, q0, count)
            print(row(name, label, result, per_point, method, paper_key))
        auto = load_task(ROOT / "tasks" / f"{name}_auto.yaml")
        from aej.start import search_start

        q_auto, report = search_start(auto, model, targets, make_method("adaptive", model, settings))
        make = lambda: make_method("adaptive", model, settings)  # noqa: E731
        result, per_point, method = timed(model, make, targets, q_auto, repeats)
        posture = ", ".join(f"{j}={v:.4g}" for j, v in zip(model.joints, q_auto))
        print(row(name, f"adaptive, searched start ({posture})", result, per_point, method,
                  "adaptive"))
        robustness(model, task, targets, name)
        latency(model, settings, targets, q0, name)
        latency(model, settings, targets, q0, name, lookahead=0)


def robustness(model, task, targets, name):
    """adaptive from five starts within 0.01 of Fig. 4's posture."""
    scores = []
    for d1, d4 in [(1.065, 0.0), (1.055, 0.0), (1.075, 0.0), (1.065, 0.01), (1.065, -0.01)]:
        task.initial = {"d1": d1, "d4": d4}
        q0 = initial_posture(task, model, targets[0])
        result = follow(model, make_method("adaptive", model, task.settings), targets, q0)
        scores.append((np.sum(result.ci) / len(targets), result.complete))
    gci = np.array([s for s, _ in scores])
    print(f"\n{name}, adaptive from 5 starts within 0.01 of Fig. 4's: GCI mean {gci.mean():.4f}, "
          f"min {gci.min():.4f}, max {gci.max():.4f}; every point solved in "
          f"{sum(c for _, c in scores)}/5 runs")


def latency(model, settings, targets, q0, name, lookahead=None):
    """Per-point latency of adaptive called one point at a time."""
    options = dataclasses.replace(AdaptiveOptions(), chunk=1)
    if lookahead is not None:
        options = dataclasses.replace(options, lookahead=lookahead)
    method = Adaptive(model, settings, options)
    method.begin(targets)
    times, ci = [], []
    q, f = q0.copy(), model.fixed_coefficients()
    x = model.task_position(q)
    for k in range(len(targets)):
        start = time.perf_counter()
        point = method.solve_points(q, x, k, f)[0]
        times.append(time.perf_counter() - start)
        q, x, f = point.q, point.x, point.f
        ci.append(point.ci)
    t = np.array(times) * 1e6
    label = f"lookahead {options.lookahead}"
    print(f"\n{name}, adaptive one point per call ({label}): median {np.median(t):.1f} us, "
          f"99th percentile {np.percentile(t, 99):.1f} us, worst {t.max():.1f} us "
          f"(point {int(np.argmax(t))}; {method.fallbacks['global_pass']} global passes; "
          f"GCI {np.mean(ci):.4f})")


def scaling(repeats, sizes, points):
    print(f"\n### Scaling: planar nR chains, circle of {points} points, p = n - 2 coefficients\n")
    print("| n | p | adaptive us/point | GCI | fixed us/point | adaptive-grid (step 0.5) "
          "us/point | grid candidates per point |")
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        model = load_model(f"planar_{n}r")
        home = model.configurations["home"]
        center = model.task_position(home) - np.array([0.3, 0.0])
        targets = circle(center, 0.3, 1, points, (0, 1))
        q0 = home.copy()
        task_settings = load_task(ROOT / "tasks" / "paper_test1.yaml").settings
        build = time.perf_counter()
        make = lambda: make_method("adaptive", model, task_settings)  # noqa: E731
        make()
        build = time.perf_counter() - build
        result, per_point, _ = timed(model, make, targets, q0, repeats)
        fixed_result, fixed_pp, _ = timed(
            model, lambda: make_method("fixed", model, task_settings), targets, q0, repeats)
        grid = 17 ** model.p
        if grid <= 300:
            grid_result, grid_pp, _ = timed(
                model, lambda: make_method("adaptive-grid", model, task_settings), targets, q0, 1)
            grid_cell = f"{grid_pp * 1e6:.0f}"
        else:
            grid_cell = "not run (17^p candidates)"
        solved = "" if result.complete else f" ({result.solved}/{points} solved)"
        fixed_solved = "" if fixed_result.complete else f" ({fixed_result.solved}/{points} solved)"
        print(f"| {n} | {model.p} | {per_point * 1e6:.1f}{solved} | {np.mean(result.ci):.4f} | "
              f"{fixed_pp * 1e6:.1f}{fixed_solved} | {grid_cell} | {grid:.3g} |", flush=True)
        print(f"  (n = {n}: kernels built in {build:.1f} s)", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--sizes", default="4,6,8,12,16,20")
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--no-scaling", action="store_true")
    args = p.parse_args()
    repeats = 3 if args.quick else args.repeats
    paper_tables(repeats, args.quick)
    if not args.no_scaling:
        scaling(repeats, [int(s) for s in args.sizes.split(",")], args.points)


if __name__ == "__main__":
    main()
