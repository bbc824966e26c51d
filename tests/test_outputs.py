"""The mechanism drawn moving, and the one-page report of a run."""

import numpy as np
from PIL import Image

import aej
from aej import cli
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
