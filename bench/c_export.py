"""Benchmark: the exported C Tracker beside aej.Tracker in Python and aej.solve.

    python bench/c_export.py [--tasks paper_test1,panda_pose_circle] [--page docs/results/c-export.md]

For each task (the paper's two tests, the Panda pose circle, the Panda from its URDF), the
robot is exported with the task's solver settings (``aej-gen --emit c --task-file``) and
built with the system compiler at the Makefile's -O2; its example program steps through the
task's targets from the task's start (one ``aej_tracker_step`` a target, timed in C). Beside
it, in the same run: ``aej.Tracker`` stepping through the same targets in Python, and
``aej.solve``'s time a point. Printed: points followed, the steps' median, p99 and largest
time in microseconds (C and Python), solve's time a point, and how far the C postures follow
solve's and the Python Tracker's: to 1e-9 up to which point (on a closed path the Trackers
lock onto the period they find in the targets, where solve locks onto the one it knows).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from codegen import cli as gen_cli  # noqa: E402
from page import page  # noqa: E402

TASKS = ("paper_test1", "paper_test2", "panda_pose_circle", "panda_urdf_circle")
METHODS = ("fixed", "adaptive")
STEPS = re.compile(r"median ([0-9.]+) us, p99 ([0-9.]+) us, max ([0-9.]+) us")  # example.c's


def c_steps(out, method, targets, q0, folder):
    """(postures, (median, p99, max) in us) of the example program's steps."""
    csv = folder / "targets.csv"
    csv.write_text("\n".join(",".join(repr(float(v)) for v in t) for t in targets) + "\n")
    done = subprocess.run([str(out / "example"), method, str(csv), *(repr(float(v)) for v in q0)],
                          capture_output=True, text=True)
    n = len(q0)
    q = np.array([[float(v) for v in line.split(",")[1:1 + n]]
                  for line in done.stdout.splitlines()]).reshape(-1, n)
    found = STEPS.search(done.stderr)
    return q, tuple(float(v) for v in found.groups()) if found else (np.nan,) * 3


def python_steps(task, method, targets):
    """(joints, (median, p99, max) in us) of aej.Tracker's steps through ``targets``."""
    tracker = aej.Tracker(task, method=method)
    times, joints = [], []
    for target in targets:
        started = time.perf_counter()
        try:
            joints.append(tracker.step(target))
        except aej.PointFailure:
            break
        times.append(time.perf_counter() - started)
    times = np.array(times) * 1e6
    return np.array(joints), (np.median(times), np.percentile(times, 99), times.max())


def followed(c, joints):
    """The points up to which the C postures are solve's to 1e-9."""
    count = min(len(c), len(joints))
    apart = np.flatnonzero(np.abs(c[:count] - joints[:count]).max(axis=1) > 1e-9)
    return int(apart[0]) if apart.size else count


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--page", default=None, help="also write the table as this docs page")
    args = p.parse_args(argv)
    if not shutil.which("cc"):
        print("no C compiler: nothing to measure")
        return
    with page(args.page, "The C Tracker"):
        print("One target a step, from the task's start: the exported C Tracker (example.c, "
              "-O2) and aej.Tracker in Python, each step timed; aej.solve's time a point in "
              "the same run. Steps in microseconds (median / p99 / max).\n")
        print("| task | method | C points | C step | Python step | solve a point | "
              "C is solve's to 1e-9 up to | C is the Python Tracker's to 1e-9 up to |")
        print("|---|---|---|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as folder:
            for name in args.tasks.split(","):
                measure(name, Path(folder))


def measure(name, folder):
    task = aej.load_task(ROOT / "tasks" / f"{name}.yaml").with_settings(compile_wait=True)
    model = task.model()
    targets = task.path(model).targets
    q0 = aej.start_posture(task).q
    out = folder / name
    with contextlib.redirect_stdout(io.StringIO()):
        gen_cli.main(["--emit", "c", "--out", str(out), "--task-file",
                      str(ROOT / "tasks" / f"{name}.yaml"),
                      str(ROOT / "robots" / f"{model.name}.yaml")])
    subprocess.run(["make", "-s"], cwd=out, check=True, capture_output=True)
    for method in METHODS:
        solved = aej.solve(task, method)
        c, (c_med, c_p99, c_max) = c_steps(out, method, targets, q0, folder)
        python, (py_med, py_p99, py_max) = python_steps(task, method, targets)
        per_point = solved.summary["time_per_point_s"] * 1e6
        print(f"| {name} | {method} | {len(c)}/{len(targets)} | {c_med:.1f} / {c_p99:.1f} / "
              f"{c_max:.0f} | {py_med:.1f} / {py_p99:.1f} / {py_max:.0f} | {per_point:.1f} | "
              f"{followed(c, solved.joints)} of {solved.solved} | "
              f"{followed(c, python)} of {len(python)} |", flush=True)


if __name__ == "__main__":
    main()
