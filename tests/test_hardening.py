"""Hostile or unlucky input, each made here: a clear one-line error, nothing written or read
outside the output folder, no hang, and what was written complete."""

import json
import os
import threading

import numpy as np
import pytest

import aej
from aej import cli, runs
from aej.errors import SpecError
from codegen import cli as gen_cli
from codegen.urdf import chain_joints

HEADER = '<?xml version="1.0"?>\n'
SHORT = """robot: planar_4p
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 1, points: 40}
initial: {d1: 1.065, d4: 0.0}
solver: {method: fixed}
"""


def _urdf(tmp_path, body, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(HEADER + body)
    return path


def _joint(name, parent, child, axis="0 0 1", xyz="0 0 0.1"):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
            f'<limit lower="-1" upper="1"/></joint>\n')


def test_a_huge_axis_is_normalized_not_overflowed(tmp_path):
    body = ('<robot name="x">' + _joint("j1", "base", "a", axis="1e200 0 0")
            + _joint("j2", "a", "tip", axis="0 0 1e-200") + "</robot>")
    chain, _ = chain_joints(_urdf(tmp_path, body), "base", "tip")
    assert chain[0].axis == (1.0, 0.0, 0.0) and chain[1].axis == (0.0, 0.0, 1.0)


@pytest.mark.parametrize("body, message", [
    ('<robot name="x">' + _joint("j1", "base", "tip", xyz="1e308 0 0") + "</robot>",
     "larger than 1e\\+06 in magnitude"),
    ('<robot name="x"><link name="base"/>' + _joint("j1", "tip", "a") + _joint("j2", "a", "tip")
     + "</robot>", "form a cycle"),
    ('<robot name="x">' + _joint("j1", "base", "tip") + _joint("j2", "base", "tip") + "</robot>",
     "already the child of joint 'j1'"),
    ('<robot name="x"><link name="base"/><link name="tip"/>' + _joint("j1", "base", "tip")
     + "</robot>", None),
])
def test_broken_trees_and_huge_origins_are_refused(tmp_path, body, message):
    path = _urdf(tmp_path, body)
    if message is None:
        with pytest.raises(SpecError, match=r"no link 'nolink' \(--tip\); links: base, tip"):
            chain_joints(path, "base", "nolink")
        return
    with pytest.raises(SpecError, match=message):
        chain_joints(path, "base", "tip")


def test_a_xacro_file_is_refused_with_what_to_do(tmp_path, capsys):
    path = _urdf(tmp_path, '<robot name="x"/>', name="arm.urdf.xacro")
    assert gen_cli.main(["--from-urdf", str(path), "--base", "a", "--tip", "b"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run xacro first" in err


def test_the_starter_writes_a_file_it_reads_back_from_an_awkward_path(tmp_path):
    folder = tmp_path / "arm #2"
    folder.mkdir()
    links = "".join(_joint(f"j{k}", f"l{k}", f"l{k + 1}", axis=axis, xyz=xyz) for k, (axis, xyz)
                    in enumerate([("0 0 1", "0 0 0.3"), ("0 1 0", "0 0 0.1"),
                                  ("0 0 1", "0 0 0.3"), ("0 1 0", "0 0 0.3"),
                                  ("0 0 1", "0 0 0.2")]))
    urdf = _urdf(folder, '<robot name="arm">' + links + "</robot>", name="*arm.urdf")
    robot = folder / "arm.yaml"
    assert gen_cli.main(["--from-urdf", str(urdf), "--base", "l0", "--tip", "l5",
                         "--out", str(robot)]) == 0
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen")]) == 0
    model = aej.load_robot(str(robot), tmp_path / "gen")
    assert model.n == 5 and model.r == 2


def test_a_name_with_a_trailing_newline_is_refused(tmp_path, root, capsys):
    text = (root / "robots" / "planar_4p.yaml").read_text().replace(
        "joints: [d1, d3, d4, d6]", 'joints: [d1, d3, d4, "d6\\n"]')
    robot = tmp_path / "robot.yaml"
    robot.write_text(text)
    assert gen_cli.main([str(robot), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot.yaml:" in err


def _run(tmp_path, name="task.yaml", *extra, text=SHORT):
    task = tmp_path / name
    task.write_text(text)
    out = tmp_path / "out"
    return cli.main([str(task), "--out", str(out), "--quiet", *extra]), out


def test_the_report_embeds_only_the_figures_the_run_wrote(tmp_path):
    secret = tmp_path / "secret.png"
    secret.write_bytes(b"\x89PNG not for the page " * 10)
    out = tmp_path / "out"
    (out / "fixed").mkdir(parents=True)
    (out / "fixed" / "stolen.png").symlink_to(secret)
    os.mkfifo(out / "fixed" / "hang.png")
    done = {}

    def run():
        done["code"] = _run(tmp_path)[0]

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(120)
    assert not worker.is_alive(), "the report waited on a FIFO"
    assert done["code"] == 0
    page = (out / "report.html").read_text()
    assert "stolen.png" not in page and "hang.png" not in page and "joints.png" in page


def test_a_task_name_with_a_dollar_draws_plain_titles(tmp_path):
    code, out = _run(tmp_path, "cost$1.yaml")
    assert code == 0 and (out / "fixed" / "joints.png").stat().st_size > 1000


def test_an_output_that_cannot_be_written_is_one_line_and_leaves_no_false_summary(tmp_path,
                                                                                  capsys):
    out = tmp_path / "out"
    (out / "table.txt").mkdir(parents=True)
    code, _ = _run(tmp_path, "task.yaml", "--no-plots")
    assert code == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"aej-run: cannot write {out / 'table.txt'}: Is a directory; the files "
                   f"written before it are complete"]
    summary = json.loads((out / "fixed" / "summary.json").read_text())
    rows = (out / "fixed" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == summary["solved_points"] + 1


def test_a_method_folder_that_is_a_file_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fixed").write_text("mine\n")
    code, _ = _run(tmp_path, "task.yaml", "--no-plots")
    assert code == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write" in err[0]
    assert (out / "fixed").read_text() == "mine\n"


def test_a_second_writer_of_one_output_folder_is_refused(tmp_path):
    runs.check_output_dir(tmp_path / "out")
    try:
        with pytest.raises(SpecError, match="another aej-run is writing there"):
            runs.check_output_dir(tmp_path / "out")
    finally:
        os.close(runs.LOCKS.pop())
    assert os.listdir(tmp_path / "out") == []


@pytest.mark.parametrize("targets, message", [
    ([[1.0, 2.0], [1.0]], "ragged"),
    ([["1", "2"]], "got str"),
    (np.array([[1 + 1j, 2.0]]), "got complex"),
    ([[True, 1.0]], "got bool"),
    (np.broadcast_to(np.zeros(2), (400_000_000, 2)), "400000000 targets; at most"),
    ([[np.nan, 1.0]], "not finite"),
])
def test_targets_from_python_follow_the_task_files_rule(targets, message):
    with pytest.raises(SpecError, match=message):
        aej.Task("planar_4p", targets=targets)


def test_numpy_numbers_are_numbers():
    task = aej.Task("planar_4p", path={"kind": "circle", "center": [np.float64(0.5325), 0.8],
                                       "radius": 0.5, "laps": 1, "points": np.int64(20)},
                    initial={"d1": 1.065, "d4": 0.0})
    assert len(task.path(task.model()).targets) == 20
    assert aej.Task("planar_4p", targets=np.array([[1, 2]], dtype=np.int64)).path(
        task.model()).targets.dtype == float


def test_a_points_file_is_counted_as_it_is_read(tmp_path, monkeypatch, capsys):
    from aej import paths
    monkeypatch.setattr(paths, "MAX_POINTS", 100)
    (tmp_path / "points.csv").write_text("x,y\n" + "0.5,0.8\n" * 150 + "not,numbers\n")
    text = SHORT.replace("path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 1, "
                         "points: 40}", "path: {kind: points, file: points.csv}")
    code, _ = _run(tmp_path, "task.yaml", "--no-plots", text=text)
    assert code == 2
    assert "more than 100 points" in capsys.readouterr().err


def test_a_drawing_of_one_point_is_refused_at_generation(tmp_path, root, capsys):
    text = (root / "robots" / "planar_4p.yaml").read_text()
    start = text.index("drawing:")
    robot = tmp_path / "robot.yaml"
    robot.write_text(text[:start] + "drawing:\n  points: {O: [0, 0]}\n  links: []\n")
    assert gen_cli.main([str(robot), "--out", str(tmp_path)]) == 2
    assert "at least two points" in capsys.readouterr().err


def test_a_fifo_in_the_kernel_cache_is_rebuilt_not_waited_on(tmp_path, monkeypatch):
    from aej.kernels import compile as kernels
    monkeypatch.setenv("AEJ_COMPILE", "1")
    monkeypatch.setenv("AEJ_CACHE_DIR", str(tmp_path / "cache"))
    if kernels.compiler() is None:
        pytest.skip("no C compiler")
    import casadi as ca
    x = ca.SX.sym("x")
    function = ca.Function("aej_test_square", [x], [x * x])
    _, built = kernels.compile_function(function)
    assert built
    library = next((tmp_path / "cache").glob("aej_test_square-*.so"))
    library.unlink()
    os.mkfifo(library)
    done = {}
    worker = threading.Thread(target=lambda: done.update(
        result=kernels.compile_function(function)), daemon=True)
    worker.start()
    worker.join(120)
    assert not worker.is_alive(), "a FIFO in the cache was waited on"
    compiled, built = done["result"]
    assert built and float(compiled(3.0)) == 9.0


def test_limits_beyond_a_robots_are_no_limits_and_odd_names_are_refused_up_front(tmp_path,
                                                                               capsys):
    limitless = ('<robot name="x">' + _joint("j1", "base", "tip").replace(
        '<limit lower="-1" upper="1"/>', '<limit lower="-1e308" upper="1e308"/>') + "</robot>")
    chain, _ = chain_joints(_urdf(tmp_path, limitless), "base", "tip")
    assert chain[0].limits is None
    body = "".join(_joint(f"j\u00e9{k}", f"l{k}", f"l{k + 1}") for k in range(4))
    urdf = _urdf(tmp_path, '<robot name="x">' + body + "</robot>", name="odd.urdf")
    assert gen_cli.main(["--from-urdf", str(urdf), "--base", "l0", "--tip", "l4"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not usable as a variable name" in err
