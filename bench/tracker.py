"""One target at a time: aej.Tracker's step against aej.solve's time a point.

For each shipped task (the paper's rectangle, the Panda pose circle, the Panda from its
URDF) and method, the task is solved whole (``aej.solve``, kernels built before the first
point) and then fed to a Tracker one target at a time, in the same process; printed: the
step's median, p99 and max in microseconds, solve's time a point, their ratio, and the
largest joint difference from solve's joints (0 where the Tracker follows solve exactly; after
a period, adaptive's Tracker closes onto the period it finds in the targets, its own way).
For every method also the Tracker with ``compiled=True`` (the robot's C Tracker, built
once into the kernel cache before the steps are timed), as the method's "(C)" row.

    python bench/tracker.py [--tasks paper_test1,panda_pose_circle] [--methods pinv,adaptive]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from page import page  # noqa: E402

TASKS = ("paper_test1", "panda_pose_circle", "panda_urdf_circle")
METHODS = ("fixed", "pinv", "nullspace", "adaptive")


COMPILED = ("fixed", "pinv", "dls", "nullspace", "adaptive")     # the C Tracker's methods


def measure(task_name, method, compiled=False):
    task = aej.load_task(ROOT / "tasks" / f"{task_name}.yaml").with_settings(compile_wait=True)
    result = aej.solve(task, method)
    tracker = aej.Tracker(task, method=method, compiled=compiled)
    steps, joints = [], []
    for target in result.targets[:result.solved]:
        started = time.perf_counter()
        joints.append(tracker.step(target))
        steps.append(time.perf_counter() - started)
    steps = np.array(steps) * 1e6
    per_point = result.summary["time_per_point_s"] * 1e6
    difference = float(np.max(np.abs(np.array(joints) - result.joints))) if joints else 0.0
    return (result.solved, np.median(steps), np.percentile(steps, 99), steps.max(), per_point,
            difference, tracker.repeated)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--page", default=None, help="also write the table as this docs page")
    args = p.parse_args(argv)
    with page(args.page, "One target at a time: the Tracker's step", text=True):
        print(f"{'task':20} {'method':13} {'points':>6} {'step med':>9} {'p99':>8} "
              f"{'max':>8} {'solve/pt':>9} {'ratio':>6} {'max diff':>9} {'repeated':>8}")
        for task_name in args.tasks.split(","):
            for method in args.methods.split(","):
                if task_name == "paper_test1" and method == "fixed":
                    continue           # the rectangle stops fixed at its first point
                for compiled in (False, True) if method in COMPILED else (False,):
                    solved, med, p99, top, per_point, diff, repeated = measure(
                        task_name, method, compiled)
                    label = f"{method} (C)" if compiled else method
                    print(f"{task_name:20} {label:13} {solved:>6} {med:9.1f} {p99:8.1f} "
                          f"{top:8.1f} {per_point:9.1f} {med / per_point:6.2f} {diff:9.1e} "
                          f"{repeated:>8}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
