"""The documentation's examples are run: every Python block of docs/ and the README runs to
the end, every YAML block is a robot file that generates, a task file that loads with its
path, or a fragment of one that does; the reference pages name every output."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import aej
from codegen.derive import derive
from codegen.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def blocks(language):
    found = []
    for page in PAGES:
        for number, match in enumerate(BLOCK.finditer(page.read_text())):
            if match.group(1) == language:
                found.append(pytest.param(match.group(2), id=f"{page.relative_to(ROOT)}#{number}"))
    return found


def test_the_docs_have_examples_of_both_kinds():
    assert len(blocks("python")) >= 4 and len(blocks("yaml")) >= 6


@pytest.mark.parametrize("code", blocks("python"))
def test_python_example_runs(code, tmp_path):
    # Each block in a process of its own, from a folder holding the shipped task files, so
    # that it neither sees another block's registrations nor writes into the checkout.
    shutil.copytree(ROOT / "tasks", tmp_path / "tasks")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]


def _robot_file(text, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    shutil.copy(ROOT / "robots" / "panda.urdf", tmp_path / "panda.urdf")
    return path


@pytest.mark.parametrize("text", blocks("yaml"))
def test_yaml_example_is_valid(text, tmp_path):
    data = yaml.safe_load(text)
    assert isinstance(data, dict)
    if "robot" in data:                                  # a task file
        path = tmp_path / "task.yaml"
        path.write_text(text)
        task = aej.load_task(path)
        targets = task.path(task.model()).targets
        assert len(targets) >= 1
    elif "joints" in data:                               # a whole robot file
        derive(load_spec(_robot_file(text, tmp_path)))
    else:   # a section of a shipped robot file: the URDF Panda's chain, the paper's drawing
        assert set(data) in ({"drawing"}, {"chain"}), f"a fragment of unknown kind: {sorted(data)}"
        name = "panda_urdf" if "chain" in data else "planar_4p"
        base = yaml.safe_load((ROOT / "robots" / f"{name}.yaml").read_text())
        base.update(data)
        load_spec(_robot_file(yaml.safe_dump(base), tmp_path))


def test_outputs_reference_names_every_summary_key_and_column(tmp_path):
    task = aej.Task("planar_4p", path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                       "laps": 1, "points": 20},
                    initial={"d1": 1.065, "d4": 0.0})
    result = aej.solve(task, "adaptive")
    result.save(tmp_path, figures=False)
    page = (ROOT / "docs" / "reference" / "outputs.md").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    missing = [key for key in summary if f"`{key}`" not in page]
    assert not missing, f"summary.json keys not in reference/outputs.md: {missing}"
    header = (tmp_path / "trajectory.csv").read_text().split("\n", 1)[0].split(",")
    named = ["index", "ci", "task_ci", "iterations", "residual"]
    assert set(named) <= set(header)
    missing = [c for c in named if f"`{c}`" not in page]
    assert not missing, f"trajectory.csv columns not in reference/outputs.md: {missing}"


def test_readme_is_short_and_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    first = BLOCK.findall(text)[:2]
    assert [lang for lang, _ in first] == ["sh", "sh"]
    assert "aej-run paper" in first[0][1] and "pytest" in first[1][1]
