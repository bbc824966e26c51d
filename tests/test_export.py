"""The C library: compiled with the system compiler, run on a shipped task, against Python."""

import shutil
import subprocess

import numpy as np
import pytest

import aej
from codegen import cli as gen_cli

COMPILER = shutil.which("cc") or shutil.which("gcc")


def _follow(out, method, targets, q0, tmp_path):
    """The example program's postures (one Tracker step a target) and its stderr."""
    (tmp_path / "targets.csv").write_text(
        "x,y\n" + "\n".join(",".join(repr(float(v)) for v in t) for t in targets) + "\n")
    done = subprocess.run([str(out / "example"), method, str(tmp_path / "targets.csv"),
                           *(repr(float(v)) for v in q0)], capture_output=True, text=True)
    rows = [[float(v) for v in line.split(",")[1:-1]] for line in done.stdout.splitlines()]
    return np.array(rows), done


@pytest.fixture(scope="module")
def built(tmp_path_factory, root):
    """The planar_4p library, its Tracker and example program, with the paper's rectangle
    task's solver settings, built once for the module (at -O0, the Makefile's CFLAGS given:
    the same IEEE arithmetic as its -O2, in a tenth of the time)."""
    out = tmp_path_factory.mktemp("export") / "c"
    assert gen_cli.main(["--emit", "c", "--out", str(out), "--task-file",
                         str(root / "tasks" / "paper_test1.yaml"),
                         str(root / "robots" / "planar_4p.yaml")]) == 0
    subprocess.run(["make", "-s", "CFLAGS=-O0"], cwd=out, check=True, capture_output=True)
    return out


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
def test_the_c_tracker_follows_the_rectangle_with_solves_adaptive_postures(tmp_path, root,
                                                                           built):
    """Fig. 4's posture, the paper's rectangle, one C step a target: every point, and
    aej.solve's adaptive joints to 1e-9 (the global pass at the first point, the steered
    kernel and its continuation, in C)."""
    task = aej.load_task(root / "tasks" / "paper_test1.yaml")
    model = task.model()
    targets = task.path(model).targets
    c, done = _follow(built, "adaptive", targets, aej.start_posture(task).q, tmp_path)
    assert done.returncode == 0, done.stderr
    solved = aej.solve(task, "adaptive")
    assert solved.complete and c.shape == (1600, model.n + model.p)
    np.testing.assert_allclose(c[:, :model.n], solved.joints, atol=1e-9, rtol=0)
    assert "steps: median" in done.stderr


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
def test_the_c_tracker_with_fixed_coefficients_is_solves_fixed(tmp_path, root, built):
    task = aej.load_task(root / "tasks" / "paper_test2.yaml")
    model = task.model()
    targets = task.path(model).targets[:600]
    c, done = _follow(built, "fixed", targets, aej.start_posture(task).q, tmp_path)
    assert done.returncode == 0, done.stderr
    solved = aej.solve(task, "fixed")
    np.testing.assert_allclose(c[:, :model.n], solved.joints[:600], atol=1e-9, rtol=0)
    for target, q in zip(targets, c[:, :model.n]):
        assert np.linalg.norm(model.closure(target, q)) <= 1e-9


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
def test_a_target_the_c_tracker_cannot_reach_stops_the_example_with_the_reason(
        tmp_path, root, built):
    """A target out of the mechanism's reach halfway: the steps before it are solve's, the
    step at it is refused with its reason (every fallback tried), exit 1."""
    task = aej.load_task(root / "tasks" / "paper_test1.yaml")
    model = task.model()
    targets = np.array(task.path(model).targets[:40])
    targets[20] = [40.0, 40.0]
    c, done = _follow(built, "adaptive", targets, aej.start_posture(task).q, tmp_path)
    assert done.returncode == 1 and len(c) == 20
    assert "point 20: not reached with the adaptive kernel" in done.stderr
    solved = aej.solve(task, "adaptive")
    np.testing.assert_allclose(c[:, :model.n], solved.joints[:20], atol=1e-9, rtol=0)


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
