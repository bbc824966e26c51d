"""aej-gen: deterministic output, --check on the committed tree, and staleness."""

import shutil

import pytest

from aej.errors import StaleModelError
from aej.model import load_model
from codegen import cli


def test_check_passes_on_the_committed_tree(capsys):
    assert cli.main(["--check"]) == 0
    assert "in step" in capsys.readouterr().out


def test_generation_is_deterministic(root):
    name, first = cli.generate(root / "robots" / "planar_4p.yaml")
    _, second = cli.generate(root / "robots" / "planar_4p.yaml")
    assert first == second
    assert first == (root / "generated" / f"{name}.py").read_text()


def test_header_names_source_template_and_hash(root):
    import hashlib

    text = (root / "generated" / "planar_4p.py").read_text()
    digest = hashlib.sha256((root / "robots" / "planar_4p.yaml").read_bytes()).hexdigest()
    head = text.splitlines()[:3]
    assert "robots/planar_4p.yaml" in head[0] and "codegen/templates/model.py.jinja" in head[0]
    assert "Do not edit" in head[1]
    assert head[2] == f"# source-sha256: {digest}"


def test_a_changed_robot_file_makes_check_fail(tmp_path, root, capsys):
    robots, out = tmp_path / "robots", tmp_path / "generated"
    robots.mkdir()
    shutil.copy(root / "robots" / "planar_4p.yaml", robots)
    assert cli.main([str(robots / "planar_4p.yaml"), "--out", str(out)]) == 0
    assert cli.check([robots / "planar_4p.yaml"], out) == []
    text = (robots / "planar_4p.yaml").read_text().replace("step: 0.5, fixed: 1}", "step: 0.25, fixed: 1}")
    (robots / "planar_4p.yaml").write_text(text)
    stale = cli.check([robots / "planar_4p.yaml"], out)
    assert len(stale) == 1 and "planar_4p.py: out of date" in stale[0]
    (out / "orphan.py").write_text("")
    assert any("orphan.py: no robot file" in s for s in cli.check([robots / "planar_4p.yaml"], out))


def test_check_exit_code_is_1_when_stale(tmp_path, root, capsys):
    out = tmp_path / "generated"
    assert cli.main([str(root / "robots" / "planar_4p.yaml"), "--check", "--out", str(out)]) == 1
    assert "missing" in capsys.readouterr().out


def test_stale_model_is_refused_at_run_time(tmp_path, root):
    robots, out = tmp_path / "robots", tmp_path / "generated"
    robots.mkdir()
    yaml_path = robots / "planar_4p.yaml"
    shutil.copy(root / "robots" / "planar_4p.yaml", yaml_path)
    cli.main([str(yaml_path), "--out", str(out)])
    load_model(str(yaml_path), out)  # in step: loads
    yaml_path.write_text(yaml_path.read_text() + "\n# edited\n")
    with pytest.raises(StaleModelError, match="run `aej-gen"):
        load_model(str(yaml_path), out)
