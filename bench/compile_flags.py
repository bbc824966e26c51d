"""The C compiler's optimization level for the kernels: compile time against time per point.

    python bench/compile_flags.py [--levels -O1,-O2] [--repeats 5]

For each level, an empty kernel cache of its own, then each task's methods: the setup (the
kernels built) and the median time per point over --repeats runs, side by side in one run.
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


def main(levels, repeats):
    print("| task | method | level | kernels built | compile s | us/point (median) |")
    print("|---|---|---|---|---|---|")
    for name, methods in CASES:
        # The kernels built before the first point (their compiler time is the setup's).
        task = aej.load_task(ROOT / "tasks" / f"{name}.yaml").with_settings(compile_wait=True)
        for method in methods.split(","):
            for level in levels:
                kernel_compile.CFLAGS = (level, "-fPIC", "-shared")
                with tempfile.TemporaryDirectory() as cache:
                    os.environ["AEJ_CACHE_DIR"] = cache
                    first = aej.solve(task, method)
                    per = [first.summary["time_per_point_s"]] + [
                        aej.solve(task, method).summary["time_per_point_s"]
                        for _ in range(repeats - 1)]
                print(f"| {name} | {method} | {level} | {first.summary['kernels_built']} | "
                      f"{first.summary['compile_s']:.1f} | {statistics.median(per) * 1e6:.1f} |",
                      flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", default="-O1,-O2")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--page", default=None, help="also write the table as this docs page")
    args = parser.parse_args()
    with page(args.page, "The kernels' optimization level"):
        main(args.levels.split(","), args.repeats)
