"""The C library: compiled with the system compiler, run on a shipped task, against Python."""

import shutil
import subprocess

import numpy as np
import pytest

import aej
from codegen import cli as gen_cli

COMPILER = shutil.which("cc") or shutil.which("gcc")


def _follow(out, method, targets, q0, tmp_path, more=()):
    """The example program's postures (one Tracker step a target) and its stderr."""
    (tmp_path / "targets.csv").write_text(
        "x,y\n" + "\n".join(",".join(repr(float(v)) for v in t) for t in targets) + "\n")
    done = subprocess.run([str(out / "example"), method, str(tmp_path / "targets.csv"),
                           *(repr(float(v)) for v in q0), *more], capture_output=True,
                          text=True)
    rows = [[float(v) for v in line.split(",")[1:-1]] for line in done.stdout.splitlines()]
    return np.array(rows), done


@pytest.fixture(scope="module")
def built(tmp_path_factory, root):
    """The planar_4p library, its Tracker and example program, with the paper's rectangle
    task's solver settings, built once for the module (at -O0, with the Makefile's flags:
    the same IEEE arithmetic as its -O2, in a tenth of the time)."""
    out = tmp_path_factory.mktemp("export") / "c"
    assert gen_cli.main(["--emit", "c", "--out", str(out), "--task-file",
                         str(root / "tasks" / "paper_test1.yaml"),
                         str(root / "robots" / "planar_4p.yaml")]) == 0
    if COMPILER is not None:
        # The library and the Tracker as objects (probes link them too), and the example;
        # the Makefile itself is run by the c_export example's test.
        flags = ["-O0", "-std=c99", "-ffp-contract=off"]
        subprocess.run([COMPILER, *flags, "-c", "aej_planar_4p.c", "aej_planar_4p_tracker.c"],
                       cwd=out, check=True, capture_output=True)
        subprocess.run([COMPILER, *flags, "-o", "example", "example.c", "aej_planar_4p.o",
                        "aej_planar_4p_tracker.o", "-lm"], cwd=out, check=True,
                       capture_output=True)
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
    assert "steps (0 from the memory, 0 slowed): median" in done.stderr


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
@pytest.mark.parametrize("period", [None, 1333])
def test_the_c_tracker_keeps_the_circle_cyclic_as_the_python_tracker_does(tmp_path, root,
                                                                         built, period):
    """The paper's circle, three periods of 1333 points, the period found in the targets or
    given: the C steps are aej.Tracker's to 1e-9 at every point (its period lock, closing
    and locked points, and its memory of answers, in C), and the last period repeats the
    one before to 1e-9."""
    task = aej.load_task(root / "tasks" / "paper_test2.yaml")
    model = task.model()
    targets = task.path(model).targets
    q0 = aej.start_posture(task).q
    c, done = _follow(built, "adaptive", targets, q0, tmp_path,
                      [] if period is None else [f"period={period}"])
    assert done.returncode == 0, done.stderr
    tracker = aej.Tracker(task, method="adaptive", period=period)
    python = np.array([tracker.step(target) for target in targets])
    assert tracker.repeated > 0 and c.shape == (4000, model.n + model.p)
    np.testing.assert_allclose(c[:, :model.n], python, atol=1e-9, rtol=0)
    assert np.abs(c[2666:3999, :model.n] - c[1333:2666, :model.n]).max() <= 1e-9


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


PROBE = r"""
#include <stdio.h>
#include <stdlib.h>
#include "aej_planar_4p_tracker.h"
static aej_tracker t;
int main(int argc, char** argv) {
  casadi_real q[AEJ_N], target[AEJ_M];
  for (int j = 0; j < AEJ_N; ++j) q[j] = atof(argv[1 + j]);
  aej_tracker_init(&t, AEJ_ADAPTIVE, q);
  while (scanf("%lf,%lf", &target[0], &target[1]) == 2) {
    if (aej_tracker_step(&t, target, q)) { printf("refused %ld: %s\n", t.k, t.reason); continue; }
    printf("%.17g,%.17g,%.17g,%.17g\n", q[0], q[1], q[2], q[3]);
  }
  return 0;
}
"""


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
def test_a_refused_c_step_leaves_the_tracker_as_it_was(tmp_path, root, built):
    """A target out of reach between two of the rectangle's: refused with its reason, and the
    steps after it are those of the path without it (solve's joints to 1e-9)."""
    (tmp_path / "probe.c").write_text(PROBE)
    subprocess.run([COMPILER, "-O0", "-std=c99", "-I", str(built), "-o", str(tmp_path / "probe"),
                    str(tmp_path / "probe.c"), str(built / "aej_planar_4p.o"),
                    str(built / "aej_planar_4p_tracker.o"), "-lm"], check=True,
                   capture_output=True)
    task = aej.load_task(root / "tasks" / "paper_test1.yaml")
    targets = task.path(task.model()).targets[:60]
    lines = [f"{a!r},{b!r}" for a, b in targets.tolist()]
    lines.insert(30, "40.0,40.0")
    done = subprocess.run([str(tmp_path / "probe"), *(repr(float(v)) for v in
                                                      aej.start_posture(task).q)],
                          input="\n".join(lines) + "\n", capture_output=True, text=True,
                          check=True)
    out = done.stdout.splitlines()
    assert out[30].startswith("refused 30: not reached with the adaptive kernel")
    c = np.array([[float(v) for v in line.split(",")] for line in out[:30] + out[31:]])
    np.testing.assert_allclose(c, aej.solve(task, "adaptive").joints[:60], atol=1e-9, rtol=0)


@pytest.fixture(scope="module")
def paced(tmp_path_factory, root):
    """The paper's robot with velocity limits of 0.12 per second (paced_4p): its folder, with
    the model and the C library built with the rectangle task's settings."""
    folder = tmp_path_factory.mktemp("paced")
    text = (root / "robots" / "planar_4p.yaml").read_text().replace(
        "name: planar_4p", "name: paced_4p").replace(
        "joints: [d1, d3, d4, d6]\n", "joints: [d1, d3, d4, d6]\n"
        "velocity_limits: {d1: 0.12, d3: 0.12, d4: 0.12, d6: 0.12}\n", 1)
    (folder / "paced_4p.yaml").write_text(text)
    assert gen_cli.main([str(folder / "paced_4p.yaml"), "--out", str(folder)]) == 0
    assert gen_cli.main(["--emit", "c", "--out", str(folder / "c"), "--task-file",
                         str(root / "tasks" / "paper_test1.yaml"),
                         str(folder / "paced_4p.yaml")]) == 0
    if COMPILER is not None:
        subprocess.run([COMPILER, "-O0", "-std=c99", "-ffp-contract=off", "-o", "example",
                        "example.c", "aej_paced_4p.c", "aej_paced_4p_tracker.c", "-lm"],
                       cwd=folder / "c", check=True, capture_output=True)
    return folder


@pytest.mark.skipif(COMPILER is None, reason="no C compiler on this machine")
@pytest.mark.parametrize("dt", [1.0, 2 / 3])
def test_with_a_tick_the_c_tracker_keeps_the_joints_speeds_as_python_does(tmp_path, root,
                                                                           paced, dt):
    """The paper's robot with velocity limits of 0.12, the rectangle: the Python Tracker's
    joints (same dt) to 1e-9 up to the first step solved again without a self-motion (there
    C runs the fixed-coefficient kernel where Python runs numpy's RMC: equal to rounding,
    which the steering then carries); at one step a second every step within the limits and
    on the target, a few of them slowed; at 2/3 s the step that cannot be slowed enough is
    refused with Python's reason."""
    limit = 0.12
    paper = aej.load_task(root / "tasks" / "paper_test1.yaml")
    robot = aej.load_robot(str(paced / "paced_4p.yaml"), paced)
    task = aej.Task(robot, path={"kind": "raster", "x": [-0.2675, 1.3325], "y": [1.4, 0.2],
                                 "rows": 40, "points_per_row": 40},
                    solver=paper.settings, initial={"d1": 1.065, "d4": 0.0})
    targets = task.path(robot).targets
    c, done = _follow(paced / "c", "adaptive", targets, aej.start_posture(task).q, tmp_path,
                      [f"dt={dt!r}"])
    tracker, python, first_slowed = aej.Tracker(task, method="adaptive", dt=dt), [], None
    for target in targets:
        try:
            python.append(tracker.step(target))
        except aej.PointFailure as refused:
            assert done.returncode == 1
            assert f"point {len(python)}: {refused.reason}" in done.stderr
            break
        if tracker.slowed and first_slowed is None:
            first_slowed = len(python) - 1
    assert len(c) == len(python) and (dt < 1) == (len(python) < len(targets))
    assert first_slowed is not None and (dt < 1 or " 0 slowed" not in done.stderr)
    np.testing.assert_allclose(c[:first_slowed + 1, :robot.n], python[:first_slowed + 1],
                               atol=1e-9, rtol=0)
    q = np.vstack([aej.start_posture(task).q, c[:, :robot.n]])
    assert np.all(np.abs(np.diff(q, axis=0)) / dt <= limit)
    for target, posture in zip(targets, c[:, :robot.n]):
        assert np.linalg.norm(robot.closure(target, posture)) <= 1e-9
