"""optimal on the paper's tests: time, IPOPT's iterations and the GCI reached, from Fig. 4's
posture and from the searched starts; then one lap of the circle as one program (cyclic:
false) at 250, 1000 and 4000 points, to see how time and iterations grow with the points.

    python bench/optimal.py [--sizes 250,1000,4000] [--starts 20]

With --starts, also optimal from that many seeded starts on each test (bench/paper.py's
seeded_starts: d1 = 1.065 +- 0.05, d4 = 0 +- 0.05), time and GCI as spreads.

Kernels as configured (compiled where a C compiler is found); one run each (a program's time
is seconds, its iterations are the repeatable figure).
"""

import argparse
import time
from pathlib import Path

import numpy as np

import aej
from page import page

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("paper_test1", "paper_test2", "paper_test1_auto", "paper_test2_auto")


def row(name, result, total):
    o = result.summary["optimal"]
    print(f"| {name} | {result.solved}/{len(result.targets)} | {o.get('status')} | "
          f"{o.get('iterations')} | {o.get('solve_s', float('nan')):.1f} | {total:.1f} | "
          f"{result.gci:.4f} | {result.ci.min():.3f} | {result.summary['task_gci']:.4f} | "
          f"{o.get('warm_start', 'adaptive')} |", flush=True)


def main(sizes, starts=0):
    print("| task | solved | IPOPT status | iterations | IPOPT s (last program) | total s | GCI | "
          "CI min | task GCI | warm start |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in TASKS:
        task = aej.load_task(ROOT / "tasks" / f"{name}.yaml")
        start = time.perf_counter()
        result = aej.solve(task, "optimal")
        row(name, result, time.perf_counter() - start)
    print("\nOne lap of the paper's circle as one program (cyclic: false), the paper's steering:\n")
    print("| points | solved | IPOPT status | iterations | IPOPT s | total s | GCI | CI min | "
          "task GCI | warm start |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for points in sizes:
        task = aej.Task("planar_4p", path={"kind": "circle", "center": [0.5325, 0.8],
                                           "radius": 0.5, "laps": 1, "points": points},
                        initial={"d1": 1.065, "d4": 0.0},
                        solver={"adaptive": {"steer_measure": "eliminated", "steer_speed": 10},
                                "optimal": {"cyclic": False}})
        start = time.perf_counter()
        result = aej.solve(task, "optimal")
        row(str(points), result, time.perf_counter() - start)
    assert np.isfinite(result.gci)
    if starts:
        from paper import optimal_spread

        optimal_spread(starts)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="250,1000,4000")
    parser.add_argument("--starts", type=int, default=0,
                        help="also optimal from this many seeded starts on each test")
    parser.add_argument("--page", default=None, help="also write the tables as this docs page")
    args = parser.parse_args()
    with page(args.page, "optimal on the paper's tests"):
        main([int(s) for s in args.sizes.split(",")], args.starts)
