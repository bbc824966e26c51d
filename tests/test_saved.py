"""Result.save writes what aej-run writes; aej.load_result reads it back, from the binary
trajectory or from the CSV alone."""

import json

import numpy as np
import pytest

import aej


@pytest.fixture(scope="module")
def runs():
    task = aej.Task("planar_4p", path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                       "laps": 1, "points": 40},
                    initial={"d1": 1.065, "d4": 0.0})
    return {m: aej.solve(task, method=m) for m in ("adaptive", "pinv")}


@pytest.mark.parametrize("method", ["adaptive", "pinv"])
def test_save_then_load_gives_the_run_back(runs, method, tmp_path):
    result = runs[method]
    result.save(tmp_path / "run")
    names = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"summary.json", "trajectory.csv", "trajectory.npz", "joints.png", "ci.png"} <= names
    saved = aej.load_result(tmp_path / "run")
    assert saved.method == method and saved.robot == "planar_4p"
    assert saved.solved == result.solved == 40
    assert saved.gci == pytest.approx(result.gci, rel=0, abs=0)
    for name in ("targets", "joints", "ci", "task_ci", "iterations", "residuals"):
        assert np.array_equal(getattr(saved, name), getattr(result, name)), name
    if result.coefficients is None:
        assert saved.coefficients is None
    else:
        assert np.array_equal(saved.coefficients, result.coefficients)
    assert saved.joint_names == ["d1", "d3", "d4", "d6"]

    # The CSV alone gives the same arrays (floats are written in full).
    (tmp_path / "run" / "trajectory.npz").unlink()
    from_csv = aej.load_result(tmp_path / "run")
    for name in ("joints", "ci", "task_ci", "iterations", "residuals"):
        assert np.array_equal(getattr(from_csv, name), getattr(result, name)), name
    assert (from_csv.coefficients is None) == (result.coefficients is None)


def test_save_without_figures_and_summary_matches(runs, tmp_path):
    result = runs["adaptive"]
    result.save(tmp_path, figures=False)
    assert not list(tmp_path.glob("*.png"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["solved_points"] == 40 and summary["method"] == "adaptive"


def test_load_result_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(aej.SpecError, match="summary.json"):
        aej.load_result(tmp_path)
    (tmp_path / "summary.json").write_text("[1, 2]")
    with pytest.raises(aej.SpecError, match="not a run summary"):
        aej.load_result(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps({"initial_posture": {"a": 0}}))
    # A pickled object array is never loaded.
    np.savez(tmp_path / "trajectory.npz", targets=np.array([object()], dtype=object))
    with pytest.raises(aej.SpecError, match="trajectory"):
        aej.load_result(tmp_path)
