"""C export: the paper robot's model and point solvers as a C99 library, built with the system
compiler, and its example program following the first targets of the paper's circle.

    python examples/c_export.py [--points N] [--out DIR]
"""

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

import aej
from codegen import cli as aej_gen

ROOT = Path(__file__).resolve().parents[1]


def main(points=100, out=None):
    folder = Path(out or tempfile.mkdtemp(prefix="aej-c-"))
    # 1. The library, its documented header, example.c and a Makefile.
    assert aej_gen.main(["--emit", "c", "--out", str(folder / "c"),
                         str(ROOT / "robots" / "planar_4p.yaml")]) == 0
    if shutil.which("cc") is None:
        print("no C compiler: the library is written, not built")
        return
    subprocess.run(["make", "-s"], cwd=folder / "c", check=True)
    # 2. The targets and the start posture, from the shipped task.
    task = aej.load_task(ROOT / "tasks" / "paper_test2.yaml")
    targets = task.path(task.model()).targets[:points]
    (folder / "targets.csv").write_text(
        "x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in targets.tolist()))
    q0 = aej.start_posture(task).q
    # 3. Run it: one line per point, the joints, coefficients and iterations.
    done = subprocess.run([str(folder / "c" / "example"), "adaptive", str(folder / "targets.csv"),
                           *map(repr, q0.tolist())], capture_output=True, text=True, check=True)
    lines = done.stdout.splitlines()
    print(f"{len(lines)} points solved in C; the last: {lines[-1]}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=100)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    main(args.points, args.out)
