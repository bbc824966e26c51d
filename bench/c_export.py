"""Benchmark: the exported C solvers beside the same solvers called from Python.

    python bench/c_export.py [--repeats 5] [--page docs/results/c-export.md]

For the paper's two tests and the Panda circle, exports the robot (aej-gen --emit c),
compiles the example program with the system compiler (-O2), and times it following
the task's targets with the fixed and the adaptive point solver (median of --repeats
runs of the whole program, start-up included, divided by the points); beside it the
same CasADi point function compiled by aej and called point by point from Python (the
buffer interface), with the same loop. Both must give the same postures (checked).
"""

from __future__ import annotations

import argparse
import contextlib
import io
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
from aej.export import point_solvers  # noqa: E402
from aej.kernels.buffer import Kernel  # noqa: E402
from aej.kernels.compile import compile_function  # noqa: E402
from codegen import cli as gen_cli  # noqa: E402
from page import page  # noqa: E402

TASKS = ("paper_test1", "paper_test2", "panda_position_circle")


def python_loop(kernel, q, f, targets):
    x, out = np.array(targets[0]), []
    q, f = q.copy(), f.copy()
    for target in targets:
        total = 0
        while True:
            res = kernel(q, f, x, target)
            q, f, x = res[0].copy(), res[1].copy(), res[2].copy()
            total += int(res[4][0])
            if res[5][0] > 0.5 or total >= 100 or res[4][0] == 0:
                break
        if not (res[5][0] > 0.5 and res[7][0] <= 1e-10 and res[6][0] > 1e-8):
            break                                  # not reached: the run stops, as in C
        out.append(np.r_[q, f])
    return np.array(out)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--page", default=None, help="also write the table as this docs page")
    args = p.parse_args()
    if not shutil.which("cc"):
        print("no C compiler: nothing to measure")
        return
    with page(args.page, "The C library"):
        measure(args)


def measure(args):
    print("The exported C library beside the same CasADi point function compiled by aej and "
          "called point by point from Python: whole program runs, start-up included, median of "
          f"{args.repeats}, divided by the points solved. Where the C program stops, it stops "
          "where the point solver alone cannot go on (adaptive's fallbacks stay in Python).\n")
    print("| task | solver | points | C us/point | Python us/point | Python / C | same postures |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in TASKS:
            task = aej.load_task(ROOT / "tasks" / f"{name}.yaml")
            model = task.model()
            targets = task.path(model).targets
            q0 = aej.start_posture(task).q
            out = tmp / name
            with contextlib.redirect_stdout(io.StringIO()):
                gen_cli.main(["--emit", "c", "--out", str(out),
                              str(ROOT / "robots" / f"{model.name}.yaml")])
            subprocess.run(["make", "-s"], cwd=out, check=True, capture_output=True)
            csv = tmp / f"{name}.csv"
            csv.write_text("\n".join(",".join(repr(float(v)) for v in t) for t in targets) + "\n")
            fixed, adaptive = point_solvers(model)
            for solver, function in (("fixed", fixed), ("adaptive", adaptive)):
                c_times, lines = [], None
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    done = subprocess.run([str(out / "example"), solver, str(csv),
                                           *(repr(float(v)) for v in q0)],
                                          capture_output=True, text=True)
                    c_times.append(time.perf_counter() - start)
                    lines = done.stdout.splitlines()
                c = np.array([[float(v) for v in line.split(",")[1:-1]] for line in lines])
                kernel = Kernel(compile_function(function)[0])
                py_times, python = [], None
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    python = python_loop(kernel, q0, model.fixed_coefficients(), targets)
                    py_times.append(time.perf_counter() - start)
                solved = len(c)
                same = (solved == len(python[:solved]) and
                        np.allclose(c, python[:solved], atol=1e-10, rtol=0))
                tc = np.median(c_times) / max(solved, 1) * 1e6
                tp = np.median(py_times) / max(len(python), 1) * 1e6
                print(f"| {name} | {solver} | {solved}/{len(targets)} | {tc:.1f} | {tp:.1f} | "
                      f"{tp / tc:.1f}x | {'yes' if same else 'NO'} |", flush=True)


if __name__ == "__main__":
    main()
