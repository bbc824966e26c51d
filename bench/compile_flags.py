"""The C compiler's optimization level for the kernels: compile time against time per point.

    python bench/compile_flags.py [--levels -Og,-O1] [--repeats 5]

For each level, an empty kernel cache of its own, and each task's methods run once with their
kernels built before the first point: the compiler's time (each kernel's own, summed). Then
--repeats rounds, each running every case at every level back to back (so that all see the
same machine), and the median time per point of each.
"""

import argparse
import os
import statistics
import tempfile
from pathlib import Path

import aej
from page import page
from aej.kernels import compile as kernel_compile

ROOT = Path(__file__).resolve().parents[1]
CASES = (("paper_test2", "fixed,adaptive"), ("planar_8r_circle", "adaptive"),
         ("panda_pose_circle", "pinv,nullspace,adaptive"))


def at_level(level, cache):
    kernel_compile.QUICK = kernel_compile.OPTIMIZED = level
    os.environ["AEJ_CACHE_DIR"] = cache


def main(levels, repeats):
    cases = [(aej.load_task(ROOT / "tasks" / f"{name}.yaml").with_settings(compile_wait=True),
              method) for name, methods in CASES for method in methods.split(",")]
    with tempfile.TemporaryDirectory() as root:
        caches = {level: tempfile.mkdtemp(dir=root) for level in levels}
        built = {}
        for level in levels:
            at_level(level, caches[level])
            for task, method in cases:
                first = aej.solve(task, method).summary
                built[task.name, method, level] = (first["kernels_built"], first["compile_s"])
        per = {key: [] for key in built}
        for _ in range(repeats):
            for level in levels:
                at_level(level, caches[level])
                for task, method in cases:
                    summary = aej.solve(task, method).summary
                    per[task.name, method, level].append(summary["time_per_point_s"])
    print("| task | method | level | kernels built | compile s | us/point (median) | "
          "us/point (min-max) |")
    print("|---|---|---|---|---|---|---|")
    for (name, method, level), (count, seconds) in built.items():
        times = [t * 1e6 for t in per[name, method, level]]
        print(f"| {name} | {method} | {level} | {count} | {seconds:.1f} | "
              f"{statistics.median(times):.1f} | {min(times):.1f}-{max(times):.1f} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", default="-O0,-Og,-O1")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--page", default=None, help="also write the table as this docs page")
    args = parser.parse_args()
    with page(args.page, "The kernels' optimization level"):
        main(args.levels.split(","), args.repeats)
