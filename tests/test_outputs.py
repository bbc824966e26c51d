"""The mechanism drawn moving, and the one-page report of a run."""

import json
import os

import numpy as np
from PIL import Image

import aej
from aej import cli, runs
from aej.animation import MAX_FRAMES, write_animation

ARC = {"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5, "laps": 0.5, "points": 300}


def test_the_paper_robot_is_drawn_as_in_fig_3(model):
    q = model.configurations["home"]
    x = model.task_position(q)
    points = model.draw(q, x)
    assert model.drawing["points"] == ["O", "A", "B", "E"]
    np.testing.assert_allclose(points[:, 0], [0, 0])
    np.testing.assert_allclose(points[:, 1], [q[2], 0])        # A = (d4, 0)
    np.testing.assert_allclose(points[:, 2], [q[0], 0])        # B = (d1, 0)
    np.testing.assert_allclose(points[:, 3], x)                # E, the task point
    # the legs have the lengths of their prismatic pairs: |A E| = d6, |B E| = d3
    assert abs(np.hypot(*(points[:, 3] - points[:, 1])) - q[3]) < 1e-12
    assert abs(np.hypot(*(points[:, 3] - points[:, 2])) - q[1]) < 1e-12


def test_a_chain_is_drawn_from_its_frame_origins():
    panda = aej.load_robot("panda_position")
    q = panda.configurations["home"]
    points = panda.draw(q, panda.task_position(q))
    assert points.shape == (3, len(panda.drawing["points"]))
    np.testing.assert_allclose(points[:, 0], 0.0)
    np.testing.assert_allclose(points[:, -1], panda.task_position(q), atol=1e-12)


def test_the_animation_is_a_bounded_gif(model, tmp_path):
    result = aej.solve(aej.Task(model, path=ARC, initial={"d1": 1.065, "d4": 0.0}), "fixed")
    assert write_animation(result, tmp_path / "a.gif", "arc", count=12)
    with Image.open(tmp_path / "a.gif") as gif:
        assert 1 < gif.n_frames <= 13
        frames = []
        for i in range(gif.n_frames):
            gif.seek(i)
            frames.append(np.asarray(gif.convert("RGB"), dtype=int))
    # The mechanism moves from frame to frame, and the points reached (coloured by their CI,
    # neither grey nor the links' red) accumulate.
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:]))
    red = np.array([214, 39, 40])

    def coloured(frame):
        spread = frame.max(axis=2) - frame.min(axis=2)
        return np.count_nonzero((spread > 60) & (np.abs(frame - red).sum(axis=2) > 90))

    counts = [coloured(f) for f in frames]
    assert counts[0] < counts[-1]
    from aej.animation import frames_of
    assert len(frames_of(result)) <= MAX_FRAMES + 1 and frames_of(result)[-1] == result.solved - 1


def test_a_run_writes_a_self_contained_report(tmp_path, model):
    task = tmp_path / "arc.yaml"
    task.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5325, 0.8], radius: 0.5, "
                    "laps: 0.5, points: 20}\ninitial: {d1: 1.065, d4: 0.0}\n")
    out = tmp_path / "out"
    assert cli.main([str(task), "--method", "fixed,adaptive", "--out", str(out), "--quiet",
                     "--animate"]) == 0
    page = (out / "report.html").read_text()
    assert "GCI" in page and "<h2>fixed</h2>" in page and "<h2>adaptive</h2>" in page
    assert page.count("data:image/png;base64,") >= 8 and "data:image/gif;base64," in page
    assert (out / "adaptive" / "animation.gif").stat().st_size > 1000


def test_figures_drawn_by_the_worker_are_those_drawn_in_process(tmp_path):
    # Three runs: the figures are drawn by the worker process from the written folders; one
    # run alone is drawn in the calling process from the result in memory. The same bytes.
    task = tmp_path / "arc.yaml"
    task.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5325, 0.8], radius: 0.5, "
                    "laps: 0.5, points: 40}\ninitial: {d1: 1.065, d4: 0.0}\n")
    both, alone = tmp_path / "both", tmp_path / "alone"
    assert cli.main([str(task), "--method", "fixed,pinv,adaptive", "--out", str(both),
                     "--quiet"]) == 0
    assert cli.main([str(task), "--method", "adaptive", "--out", str(alone), "--quiet"]) == 0
    names = sorted(p.name for p in (alone / "adaptive").glob("*.png"))
    assert names == ["ci.png", "coefficients.png", "joints.png", "path.png"]
    for name in names:
        assert (both / "adaptive" / name).read_bytes() == (alone / "adaptive" / name).read_bytes()
    drawn = sum(len(list((both / m).glob("*.png"))) for m in ("fixed", "pinv", "adaptive"))
    assert drawn == 4 + 3 + 4           # pinv has no coefficients
    assert (both / "report.html").read_text().count("data:image/png;base64,") == drawn + 1


def test_a_run_too_large_for_a_second_copy_is_drawn_in_process(tmp_path, monkeypatch):
    from aej import render

    monkeypatch.setattr(render, "MAX_POINTS", 30)
    sent = []
    monkeypatch.setattr(render.Figures, "submit", lambda self, *args: sent.append(args))
    task = tmp_path / "arc.yaml"
    task.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5325, 0.8], radius: 0.5, "
                    "laps: 0.5, points: 40}\ninitial: {d1: 1.065, d4: 0.0}\n")
    out = tmp_path / "out"
    assert cli.main([str(task), "--method", "fixed,pinv,adaptive", "--out", str(out),
                     "--quiet"]) == 0
    assert sent == [] and (out / "adaptive" / "path.png").stat().st_size > 1000


def test_a_drawing_stopped_leaves_no_file_half_written(tmp_path, model):
    import time

    from aej.render import Figures

    task = tmp_path / "arc.yaml"
    task.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5325, 0.8], radius: 0.5, "
                    "laps: 1, points: 2000}\ninitial: {d1: 1.065, d4: 0.0}\n")
    run = tmp_path / "out" / "fixed"
    aej.solve(aej.load_task(task), "fixed").save(run)
    before = sorted(p.name for p in run.iterdir())
    drawer = Figures()
    drawing = drawer.submit(task, None, run, "arc", True)
    deadline = time.monotonic() + 60
    while not list(run.glob("*.png")) and time.monotonic() < deadline:
        time.sleep(0.02)            # stopped once it has started writing
    drawer.stop()
    assert drawing.done()
    left = sorted(p.name for p in run.iterdir())
    assert not [name for name in left if name.startswith(".")], left
    assert set(before) <= set(left) and "animation.gif" not in left   # it never finished


def test_a_figure_worker_that_does_not_end_when_stopped_is_killed():
    """A worker busy where the stop signal cannot reach it (matplotlib's C code, here a
    worker with SIGTERM blocked) is killed after the grace period, not waited for."""
    import signal
    import time

    from aej import render

    figures = render.Figures()
    figures._call(signal.pthread_sigmask, signal.SIG_BLOCK, [signal.SIGTERM]).result(timeout=120)
    sleeping = figures._call(time.sleep, 60)
    while not sleeping.running():
        time.sleep(0.05)
    time.sleep(0.5)                                  # the worker is in the call now
    workers = list(figures._pool._processes.values())
    started = time.monotonic()
    figures.stop()
    assert time.monotonic() - started < 10
    assert workers and not any(worker.is_alive() for worker in workers)


def test_an_animation_asked_of_a_robot_without_a_drawing_is_refused_aloud(root, tmp_path,
                                                                          capsys):
    from codegen import cli as gen_cli
    text = (root / "robots" / "planar_4p.yaml").read_text()
    robot = tmp_path / "plain.yaml"
    robot.write_text(text.split("\ndrawing:")[0].replace("name: planar_4p", "name: plain") + "\n")
    assert gen_cli.main([str(robot), "--out", str(tmp_path)]) == 0
    task = tmp_path / "arc.yaml"
    task.write_text(f"robot: {robot}\npath: {{kind: circle, center: [0.5325, 0.8], radius: 0.5, "
                    "laps: 0.5, points: 20}\ninitial: {d1: 1.065, d4: 0.0}\n"
                    "solver: {compile: false}\n")
    out = tmp_path / "out"
    assert cli.main([str(task), "--method", "fixed", "--out", str(out), "--quiet", "--animate",
                     "--generated", str(tmp_path)]) == 0
    assert "no animation.gif: plain has no drawing" in capsys.readouterr().err
    assert not (out / "fixed" / "animation.gif").exists() and (out / "fixed" / "path.png").exists()


def test_a_path_is_drawn_over_the_plane_it_moves_in():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aej.plots import path_plane

    robot = aej.load_robot("panda_position")
    start = robot.task_position(robot.configurations["home"])
    task = aej.Task(robot, path={"kind": "circle", "center": list(map(float, start)),
                                 "radius": 0.05, "laps": 1, "points": 40, "plane": ["px", "pz"]})
    assert path_plane(task.path(robot).targets) == (0, 2)
    result = aej.solve(task, "fixed")
    fig, axes = plt.subplots(1, 2)
    aej.plot_path(result, axes[0])
    aej.plot_ci_over_targets(result, axes[1])
    for ax in axes:
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("px", "pz")
    line = axes[0].lines[0]
    assert np.ptp(line.get_ydata()) > 0.09          # the circle, not its edge-on line
    plt.close(fig)
    assert path_plane(np.zeros((5, 2))) == (0, 1)
    assert path_plane(np.c_[np.zeros(5), np.arange(5.0), np.arange(5.0)]) == (1, 2)


def test_the_summary_counts_the_setup_apart_from_the_points(compiled):
    task = aej.Task("planar_3r", path={"kind": "circle", "center": [-0.9, -1.2], "radius": 0.2,
                                       "laps": 1, "points": 30}, initial={"q1": 3.3})
    summary = aej.solve(task, "pinv").summary
    assert summary["kernels_built"] + summary["kernels_cached"] >= 1
    assert summary["compile_s"] >= 0.0 and summary["kernels_building"] <= summary["kernels_built"]
    assert summary["time_per_point_s"] * summary["solved_points"] <= summary["elapsed_s"] + 1e-12


def test_kernels_built_side_by_side_are_counted_for_the_run_that_loads_them(compiled, tmp_path,
                                                                             monkeypatch):
    """prebuild compiles what the cache lacks, one compiler per core; the method that then
    loads them counts them as built for it (with their compiler time), none as cached, and
    a second load finds them cached."""
    import casadi as ca

    from aej.kernels import compile as kernel_compile
    monkeypatch.setenv("AEJ_CACHE_DIR", str(tmp_path / "cache"))
    x = ca.SX.sym("x", 3)
    functions = [ca.Function(f"side_by_side_{k}", [x], [ca.sin(x) * (k + 1)]) for k in range(3)]
    stats = kernel_compile.BUILDS.statistics
    before = stats()
    kernel_compile.prebuild(functions)
    assert stats() == before                          # counted where they are loaded
    assert not kernel_compile.pending()               # prebuild waits by default
    loaded = [kernel_compile.compile_function(fn) for fn in functions]
    assert all(compiled for _, compiled in loaded)
    assert stats()["built"] - before["built"] == 3
    assert stats()["cached"] == before["cached"]
    assert stats()["build_s"] > before["build_s"]
    for (native, _), fn in zip(loaded, functions):
        np.testing.assert_allclose(np.array(native([0.1, 0.2, 0.3])).ravel(),
                                   np.array(fn([0.1, 0.2, 0.3])).ravel(), rtol=1e-15)
    kernel_compile.compile_function(functions[0])
    assert stats()["cached"] == before["cached"] + 1


def test_a_second_run_into_the_same_folder_leaves_only_its_own_methods(tmp_path):
    """--out reused with fewer methods: the earlier run's other method folders are removed,
    so that the folder holds the run its compare.json describes; other files stay."""
    run_cli = cli
    out = tmp_path / "out"
    task = "tasks/paper_test2.yaml"
    assert run_cli.main([task, "--method", "fixed,pinv", "--out", str(out), "--no-plots",
                         "--quiet", "--allow-incomplete"]) == 0
    (out / "notes.txt").write_text("mine")
    assert (out / "pinv" / "summary.json").is_file()
    os.close(runs.LOCKS.pop())       # the first run's hold on the folder, as its exit would
    assert run_cli.main([task, "--method", "fixed", "--out", str(out), "--no-plots",
                         "--quiet", "--allow-incomplete"]) == 0
    assert not (out / "pinv").exists() and (out / "fixed" / "summary.json").is_file()
    assert (out / "notes.txt").read_text() == "mine"
    compare = json.loads((out / "compare.json").read_text())
    assert [m["method"] for m in compare["methods"]] == ["fixed"]
