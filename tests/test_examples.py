"""Every script of examples/ runs, on a short path, and prints what it promises."""

import os
import subprocess
import sys

import pytest

EXAMPLES = {
    "paper_case_study.py": ["rectangle (test 1)   adaptive", "circle (test 2)      fixed"],
    "planar_robot.py": ["adaptive", "task GCI"],
    "your_robot.py": ["adaptive  40/40 points"],
    "arm_from_urdf.py": ["adaptive  40/40 points", "outside their limits at 0 points"],
    "custom_method.py": ["damped-example  40/40 points"],
    "c_export.py": ["points solved in C"],
    "control_loop.py": ["ticks of 25 ms: step median", "last lap against the one before",
                        "joint speeds up to"],
}


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_an_example_runs(root, script, tmp_path):
    # CFLAGS: c_export.py's Makefile builds at -O0 here (its default -O2 takes four times as
    # long, for the same IEEE arithmetic).
    done = subprocess.run([sys.executable, str(root / "examples" / script), "--points", "40"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "CFLAGS": "-O0"})
    assert done.returncode == 0, done.stderr[-2000:]
    for expected in EXAMPLES[script]:
        assert expected in done.stdout, done.stdout


def test_every_example_is_tested(root):
    assert sorted(p.name for p in (root / "examples").glob("*.py")) == sorted(EXAMPLES)
