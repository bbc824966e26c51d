"""The C library: compiled with the system compiler, run on a shipped task, against Python."""

import shutil
import subprocess

import numpy as np
import pytest

import aej
from aej.export import held_solvers, point_solvers
from codegen import cli as gen_cli

COMPILER = shutil.which("cc") or shutil.which("gcc")


def _python_postures(function, held, q, f, targets, max_iterations=100):
    """The example program's loop, in Python, on the same CasADi functions: a point's first
    call from its start, then the held function from the iterate with the coefficients and
    the level the point's start fixed."""
    x, out = np.array(targets[0], dtype=float), []
    q, f = np.array(q, dtype=float), np.array(f, dtype=float)
    for target in targets:
        total, f_start = 0, f
        res = function(q, f, x, target)
        while True:
            q, f, x = (np.ravel(np.array(r)) for r in res[:3])
            f_held, level = (np.ravel(np.array(r)) for r in res[-2:])
            total += int(res[4])
            if float(res[5]) > 0.5:
                break
            assert total < max_iterations and int(res[4]) > 0
            res = held(q, f_held, x, level, f_start, target)
        out.append(np.r_[q, f])
    return np.array(out)


@pytest.fixture(scope="module")
def built(tmp_path_factory, root):
    """The planar_4p library and its example program, built once for the module (at -O0, the
    Makefile's CFLAGS given: the same IEEE arithmetic as its -O2, in a quarter of the time)."""
    out = tmp_path_factory.mktemp("export") / "c"
    assert gen_cli.main(["--emit", "c", "--out", str(out),
                         str(root / "robots" / "planar_4p.yaml")]) == 0
    subprocess.run(["make", "-s", "CFLAGS=-O0"], cwd=out, check=True, capture_output=True)
    return out


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
@pytest.mark.parametrize("solver", ["fixed", "adaptive"])
def test_the_exported_solver_follows_a_shipped_task_as_python_does(tmp_path, root, built,
                                                                   solver):
    out = built
    task = aej.load_task(root / "tasks" / "paper_test2.yaml")
    model = task.model()
    targets = task.path(model).targets[:300]
    q0 = aej.start_posture(task).q
    (tmp_path / "targets.csv").write_text(
        "x,y\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in targets) + "\n")
    done = subprocess.run([str(out / "example"), solver, str(tmp_path / "targets.csv"),
                           *(repr(float(v)) for v in q0)], capture_output=True, text=True, check=True)
    c = np.array([[float(v) for v in line.split(",")[1:-1]] for line in done.stdout.splitlines()])
    fixed, adaptive = point_solvers(model)
    fixed_held, adaptive_held = held_solvers(model)
    python = _python_postures(*((adaptive, adaptive_held) if solver == "adaptive"
                                else (fixed, fixed_held)), q0, model.fixed_coefficients(),
                              targets)
    assert c.shape == python.shape == (300, model.n + model.p)
    np.testing.assert_allclose(c, python, atol=1e-10, rtol=0)
    for target, q in zip(targets, c[:, :model.n]):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9


def test_an_export_refuses_files_already_there_and_replaces_links_without_following(
        tmp_path, root):
    robot = str(root / "robots" / "planar_4p.yaml")
    out = tmp_path / "c"
    out.mkdir()
    (out / "Makefile").write_text("mine\n")
    assert gen_cli.main(["--emit", "c", "--out", str(out), robot]) == 2
    assert (out / "Makefile").read_text() == "mine\n"
    assert not (out / "example.c").exists()
    elsewhere = tmp_path / "elsewhere.c"
    elsewhere.write_text("not aej's\n")
    (out / "Makefile").unlink()
    (out / "aej_planar_4p.c").symlink_to(elsewhere)
    assert gen_cli.main(["--emit", "c", "--out", str(out), robot]) == 2
    assert gen_cli.main(["--emit", "c", "--out", str(out), "--force", robot]) == 0
    assert elsewhere.read_text() == "not aej's\n"
    assert not (out / "aej_planar_4p.c").is_symlink()
    assert "casadi" in (out / "aej_planar_4p.c").read_text()
