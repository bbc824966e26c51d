"""A user's own folder is a project: the tutorial's commands run as written in an empty folder,
the robot keeps the name the user gave it, and nothing is written into aej's own folders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import aej
from aej import projects, resources
from aej.errors import SpecError
from conftest import ROOT

TINY_ARM = ROOT / "tests" / "data" / "tiny_arm.urdf"      # 4 revolute joints, URDF name
BIN = Path(sys.executable).parent                          # tiny_industrial


def _snapshot(*folders):
    """{path: (size, mtime)} of every file under ``folders`` but bytecode caches."""
    out = {}
    for folder in folders:
        for path in Path(folder).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts:
                stat = path.stat()
                out[path] = (stat.st_size, stat.st_mtime_ns)
    return out


def _aej_folders():
    data = resources.data_root()
    return [Path(aej.__file__).parent, data / "robots", data / "generated", data / "tasks"]


def _run(command, cwd, env):
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_tutorial_runs_as_written_in_an_empty_folder(tmp_path, monkeypatch):
    """The three commands of "Adding your arm from URDF", through the installed entry points,
    in a folder holding only the URDF: the robot file is named as the user named it, the
    model goes to the folder's generated/, the starter task runs whole with three methods,
    and nothing under aej's package or data folders changes."""
    if not (BIN / "aej-gen").is_file():
        pytest.skip("the entry points are not installed beside this Python")
    (tmp_path / "arm.urdf").write_text(TINY_ARM.read_text())
    env = {**os.environ, "AEJ_CACHE_DIR": str(tmp_path / "cache")}
    before = _snapshot(*_aej_folders())
    printed = _run([str(BIN / "aej-gen"), "--from-urdf", "arm.urdf", "--base", "base_link",
                    "--tip", "tool0", "--out", "robots/arm.yaml"], tmp_path, env)
    robot = (tmp_path / "robots" / "arm.yaml").read_text()
    assert "\nname: arm\n" in robot and "tiny_industrial" in robot
    assert (tmp_path / "tasks" / "arm_circle.yaml").is_file()
    assert ("next: aej-gen robots/arm.yaml && aej-run tasks/arm_circle.yaml --method "
            "pinv,nullspace,adaptive") in printed
    _run([str(BIN / "aej-gen"), "robots/arm.yaml"], tmp_path, env)
    assert (tmp_path / "generated" / "arm.py").is_file()
    _run([str(BIN / "aej-run"), "tasks/arm_circle.yaml", "--method", "pinv,nullspace,adaptive",
          "--no-plots", "--quiet"], tmp_path, env)
    for method in ("pinv", "nullspace", "adaptive"):
        summary = json.loads((tmp_path / "results" / "arm_circle" / method /
                              "summary.json").read_text())
        assert summary["complete"], (method, summary.get("failure"))
        assert summary["limit_violations"]["points"] == 0
    assert _snapshot(*_aej_folders()) == before
    # The model found by name from the folder itself, and from Python.
    monkeypatch.chdir(tmp_path)
    assert aej.load_robot("arm").n == 4


def test_a_robot_name_is_looked_for_in_the_task_files_project_first(tmp_path):
    """Two projects with a robot of the same name, a shipped name among them: each task finds
    its own project's model; a name found nowhere says where it was looked for and the
    command that makes it."""
    shipped = (ROOT / "robots" / "planar_4p.yaml").read_text()
    mine = tmp_path / "mine"
    (mine / "robots").mkdir(parents=True)
    (mine / "robots" / "planar_4p.yaml").write_text(
        shipped.replace("d3: [0, 2]    #", "d3: [0, 1.9]    #"))
    from codegen import cli as gen_cli

    assert gen_cli.main([str(mine / "robots" / "planar_4p.yaml")]) == 0
    assert (mine / "generated" / "planar_4p.py").is_file()
    (mine / "tasks").mkdir()
    task_file = mine / "tasks" / "t.yaml"
    task_file.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5325, 0.8], "
                         "radius: 0.5, laps: 1, points: 20}\ninitial: {d1: 1.065, d4: 0.0}\n")
    model = aej.load_task(task_file).model()
    assert list(model.workspace["d3"]) == [0.0, 1.9]
    assert list(aej.load_robot("planar_4p").workspace["d3"]) == [0.0, 2.0]     # the shipped
    other = tmp_path / "other" / "tasks"
    other.mkdir(parents=True)
    (other / "t.yaml").write_text("robot: nowhere\npath: {kind: circle, center: [0, 0], "
                                  "radius: 0.5, laps: 1, points: 20}\n")
    with pytest.raises(SpecError) as caught:
        aej.load_task(other / "t.yaml").model()
    message = str(caught.value)
    assert "no generated model nowhere.py (looked in" in message
    assert str(tmp_path / "other" / "generated") in message
    assert str(resources.generated_dir()) in message
    assert "run `aej-gen robots/nowhere.yaml`" in message


def test_a_task_robot_path_is_relative_to_the_task_file_and_says_so(tmp_path):
    task_file = tmp_path / "tasks" / "t.yaml"
    task_file.parent.mkdir()
    task_file.write_text("robot: robots/arm.yaml\npath: {kind: circle, center: [0, 0, 0], "
                         "radius: 0.5, laps: 1, points: 20}\n")
    with pytest.raises(SpecError, match=r"tasks/robots/arm.yaml: no such robot file \(a task's "
                                        r"robot path is relative to the task file\)"):
        aej.load_task(task_file).model()


def test_the_project_rule():
    assert projects.project_of("/p/robots/arm.yaml") == Path("/p")
    assert projects.project_of("/p/tasks/a.yaml") == Path("/p")
    assert projects.project_of("/p/cell/arm.yaml") == Path("/p/cell")
    assert projects.models_dir(resources.robots_dir() / "planar_4p.yaml") == \
        resources.generated_dir()
