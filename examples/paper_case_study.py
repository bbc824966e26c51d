"""The paper's case study: its two tests with the classic fixed coefficients and with aej's
adaptive extended Jacobian, the GCI beside the paper's (Tables 3-4).

    python examples/paper_case_study.py [--points N]
"""

import argparse
from pathlib import Path

import aej

TASKS = Path(__file__).resolve().parents[1] / "tasks"
TESTS = {"rectangle (test 1)": "paper_test1.yaml", "circle (test 2)": "paper_test2.yaml"}
METHODS = ("fixed", "adaptive")


def main(points=None):
    for label, file_name in TESTS.items():
        # The task file: the path, Fig. 4's start posture, the solver settings, the paper's figures.
        task = aej.load_task(TASKS / file_name)
        paper = (task.reference or {}).get("methods", {})
        if points:
            # A shorter run: the first points of the path only.
            targets = task.path(task.model()).targets[:points]
            task = aej.Task(task.model(), targets=targets, initial=task.initial,
                            solver=task.settings)
        for method in METHODS:
            # Follow the path; the result keeps what was solved, and why a run stopped.
            result = aej.solve(task, method)
            stopped = f", stopped at point {result.failure['point']}" if result.failure else ""
            reference = paper.get(method if method != "adaptive" else "adaptive-grid", {})
            print(f"{label:20} {method:9} GCI {result.gci or 0:.4f} (paper "
                  f"{reference.get('gci', float('nan')):.4f}), {result.solved}/"
                  f"{len(result.targets)} points{stopped}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=None, help="the first N points only")
    main(parser.parse_args().points)
