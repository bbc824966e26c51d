"""The C library: compiled with the system compiler, run on a shipped task, against Python."""

import shutil
import subprocess

import numpy as np
import pytest

import aej
from aej.export import point_solvers
from codegen import cli as gen_cli

COMPILER = shutil.which("cc") or shutil.which("gcc")


def _python_postures(function, q, f, targets, max_iterations=100):
    """The example program's loop, in Python, on the same CasADi function."""
    x, out = np.array(targets[0], dtype=float), []
    q, f = np.array(q, dtype=float), np.array(f, dtype=float)
    for target in targets:
        total = 0
        while True:
            res = function(q, f, x, target)
            q, f, x = (np.ravel(np.array(r)) for r in res[:3])
            total += int(res[4])
            if float(res[5]) > 0.5:
                break
            assert total < max_iterations and int(res[4]) > 0
        out.append(np.r_[q, f])
    return np.array(out)


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
@pytest.mark.parametrize("solver", ["fixed", "adaptive"])
def test_the_exported_solver_follows_a_shipped_task_as_python_does(tmp_path, root, solver):
    out = tmp_path / "c"
    assert gen_cli.main(["--emit", "c", "--out", str(out),
                         str(root / "robots" / "planar_4p.yaml")]) == 0
    subprocess.run(["make", "-s"], cwd=out, check=True, capture_output=True)
    task = aej.load_task(root / "tasks" / "paper_test2.yaml")
    model = task.model()
    targets = task.path(model).targets[:300]
    q0 = aej.start_posture(task).q
    (tmp_path / "targets.csv").write_text("x,y\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in targets) + "\n")
    done = subprocess.run([str(out / "example"), solver, str(tmp_path / "targets.csv"),
                           *(repr(float(v)) for v in q0)], capture_output=True, text=True, check=True)
    c = np.array([[float(v) for v in line.split(",")[1:-1]] for line in done.stdout.splitlines()])
    fixed, adaptive = point_solvers(model)
    python = _python_postures(adaptive if solver == "adaptive" else fixed, q0,
                              model.fixed_coefficients(), targets)
    assert c.shape == python.shape == (300, model.n + model.p)
    np.testing.assert_allclose(c, python, atol=1e-10, rtol=0)
    for target, q in zip(targets, c[:, :model.n]):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9
