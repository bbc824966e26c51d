"""Every kind of mistake in a robot or task file: one clear line, exit code 2.

The robot cases go through ``aej-gen``, the task cases through ``aej-run``;
each asserts the message names the file and the problem, and that it is a
single line (no traceback).
"""

import os

import pytest

from aej import cli as run_cli
from codegen import cli as gen_cli

GOOD = """\
name: bot
joints: [d1, d3, d4, d6]
task: [x, y]
closure:
  - x*(d1 - d4) - (d1**2 - d3**2 - d4**2 + d6**2)/2
  - y**2*(d1 - d4)**2 - d3**2*(d1 - d4)**2 + ((d1 - d4)**2 + d3**2 - d6**2)**2/4
forward:
  x: (d1**2 - d3**2 - d4**2 + d6**2)/(2*(d1 - d4))
  y: sqrt(d6**2 - (x - d4)**2)
constraints:
  - (d1**2 + f4*d4**2)/2
  - (d3**2 + f6*d6**2)/2
coefficients:
  f4: {range: [-4, 4], step: 0.5, fixed: 1}
  f6: {range: [-4, 4], step: 0.5, fixed: -1}
conditioning:
  eliminate: [d1, d3]
configurations:
  home: {d1: 1.065, d3: 1.0, d4: 0.0, d6: 1.0}
"""


def _sub(old, new):
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


ROBOT_CASES = {
    "duplicate key": (GOOD + "task: [u, v]\n", "duplicate key (first given on line 3)"),
    "alias": (_sub("task: [x, y]", "task: &t [x, y]\ndescription: *t"), "anchors"),
    "bare alias": (GOOD + "description: *nothing\n", "aliases"),
    "merge key": (_sub("  f6: {range", "  f6: {<<: {step: 1}, range"), "merge keys"),
    "python tag": ("!!python/object/apply:os.system ['true']\n", "tag"),
    "python tag in value": (_sub("name: bot", "name: !!python/name:os.system"), "not allowed"),
    "custom tag": (_sub("name: bot", "name: !secret bot"), "tag !secret is not allowed"),
    "unknown key": (GOOD + "colour: red\n", "colour: unknown key; allowed:"),
    "missing key": (_sub("constraints:\n  - (d1**2 + f4*d4**2)/2\n  - (d3**2 + f6*d6**2)/2\n", ""),
                    "missing key 'constraints'"),
    "joints not a list": (_sub("joints: [d1, d3, d4, d6]", "joints: d1"), "expected a list"),
    "yes as a number": (_sub("step: 0.5, fixed: 1}", "step: 0.5, fixed: yes}"),
                        "expected a number, got 'yes'"),
    "true as a number": (_sub("step: 0.5, fixed: 1}", "step: 0.5, fixed: true}"),
                         "expected a number, got True"),
    "sexagesimal": (_sub("step: 0.5, fixed: 1}", "step: 0.5, fixed: 1:30}"),
                    "expected a number, got '1:30'"),
    "hexadecimal": (_sub("step: 0.5, fixed: 1}", "step: 0.5, fixed: 0x1}"),
                    "expected a number, got '0x1'"),
    "string as a number": (_sub("step: 0.5, fixed: 1}", "step: 0.5, fixed: '1'}"),
                           "expected a number, got '1'"),
    "reversed range": (_sub("range: [-4, 4], step: 0.5, fixed: 1", "range: [4, -4], step: 0.5, fixed: 1"),
                       "low < high"),
    "empty range": (_sub("range: [-4, 4], step: 0.5, fixed: 1", "range: [1, 1], step: 0.5, fixed: 1"),
                    "low < high"),
    "range of three": (_sub("range: [-4, 4], step: 0.5, fixed: 1", "range: [1, 2, 3], step: 0.5, fixed: 1"),
                       "exactly 2 items"),
    "zero step": (_sub("step: 0.5, fixed: 1", "step: 0, fixed: 1"), "greater than 0.0"),
    "negative step": (_sub("step: 0.5, fixed: 1", "step: -1, fixed: 1"), "greater than 0.0"),
    "fixed outside range": (_sub("fixed: 1}", "fixed: 5}"), "outside the range [-4, 4]"),
    "infinite number": (_sub("fixed: 1}", "fixed: .inf}"), "finite number"),
    "duplicate name": (_sub("task: [x, y]", "task: [x, d1]"), "already declared as a joint"),
    "coefficient named like a joint": (_sub("  f6: {range", "  d4: {range"), "already declared"),
    "reserved name": (_sub("task: [x, y]", "task: [x, sin]"), "reserved"),
    "python keyword": (_sub("task: [x, y]", "task: [x, lambda]"), "Python keyword"),
    "soft keyword": (_sub("task: [x, y]", "task: [x, match]"), "Python keyword"),
    "dunder name": (_sub("task: [x, y]", "task: [x, __class__]"), "not a valid name"),
    "bad name": (_sub("task: [x, y]", "task: [x, y-1]"), "not a valid name"),
    "number as name": (_sub("task: [x, y]", "task: [x, 3]"), "not a valid name"),
    "too few closure": (_sub("  - x*(d1 - d4) - (d1**2 - d3**2 - d4**2 + d6**2)/2\n", ""),
                        "expected 2 closure equations"),
    "too many constraints": (_sub("  - (d3**2 + f6*d6**2)/2\n", "  - (d3**2 + f6*d6**2)/2\n  - d1\n"),
                             "expected 2 constraint functions (r = n - m = 4 - 2 = 2)"),
    "not redundant": (_sub("joints: [d1, d3, d4, d6]", "joints: [d1, d3]"), "more joints than task"),
    "eliminate size": (_sub("eliminate: [d1, d3]", "eliminate: [d1]"), "exactly r = 2 joints"),
    "eliminate unknown": (_sub("eliminate: [d1, d3]", "eliminate: [d1, z]"), "'z' is not a joint"),
    "eliminate twice": (_sub("eliminate: [d1, d3]", "eliminate: [d1, d1]"), "listed twice"),
    "not affine": (_sub("(d1**2 + f4*d4**2)/2", "(d1**2 + f4**2*d4**2)/2"), "not affine"),
    "product of coefficients": (_sub("(d1**2 + f4*d4**2)/2", "(d1**2 + f4*f6*d4**2)/2"), "not affine"),
    "unused coefficient": (_sub("(d3**2 + f6*d6**2)/2", "(d3**2 + d6**2)/2"),
                           "appears in no constraint"),
    "unknown name": (_sub("x*(d1 - d4)", "x*(d1 - z)"), "unknown name 'z'"),
    "coefficient in closure": (_sub("x*(d1 - d4)", "x*(d1 - f4)"), "unknown name 'f4'"),
    "task name in constraint": (_sub("(d1**2 + f4*d4**2)/2", "(x + f4*d4**2)/2"), "unknown name 'x'"),
    "attribute": (_sub("x*(d1 - d4)", "x.real*(d1 - d4)"), "attribute access is not allowed"),
    "call": (_sub("x*(d1 - d4)", "open(x)*(d1 - d4)"), "call of 'open' is not allowed"),
    "huge power": (_sub("x*(d1 - d4)", "9**9**9*x*(d1 - d4)"), "exponent 387420489 too large"),
    "long formula": (_sub("x*(d1 - d4)", "x*(d1 - d4)" + " + d1" * 2000), "characters"),
    "deep formula": (_sub("x*(d1 - d4)", "(" * 80 + "x" + ")" * 80), "nested too deeply"),
    "syntax": (_sub("x*(d1 - d4)", "x*(d1 - d4"), "not a valid formula"),
    "division by zero": (_sub("x*(d1 - d4)", "x/0*(d1 - d4)"), "division by zero"),
    "forward key": (_sub("  x: (d1**2", "  z: (d1**2"), "'z' is not a task coordinate"),
    "forward missing": (_sub("  y: sqrt(d6**2 - (x - d4)**2)\n", ""), "missing entries"),
    "configuration missing joint": (_sub("home: {d1: 1.065, d3: 1.0, d4: 0.0, d6: 1.0}",
                                         "home: {d1: 1.065, d3: 1.0, d4: 0.0}"), "missing key 'd6'"),
    "top-level list": ("- a\n- b\n", "expected a mapping"),
    "empty file": ("", "empty file"),
    "invalid yaml": ("name: [bot\n", "invalid YAML"),
    "tab indentation": ("name: bot\n\tjoints: [a]\n", "invalid YAML"),
    "deep nesting": ("a: " + "[" * 40 + "]" * 40 + "\n", "nested deeper than 32"),
    "non-string key": (GOOD + "1: x\n", "keys must be plain names"),
}


@pytest.mark.parametrize("case", sorted(ROBOT_CASES))
def test_bad_robot_file(case, tmp_path, capsys):
    text, message = ROBOT_CASES[case]
    path = tmp_path / "bot.yaml"
    path.write_text(text)
    code = gen_cli.main([str(path), "--out", str(tmp_path / "gen")])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert message in err
    assert len(err.splitlines()) == 1
    assert err.startswith(f"aej-gen: {path}")
    assert not (tmp_path / "gen").exists()


def test_oversized_and_binary_files(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    big.write_text("a: " + "x" * (1 << 20) + "\n")
    assert gen_cli.main([str(big), "--out", str(tmp_path / "gen")]) == 2
    assert "at most 1048576 are read" in capsys.readouterr().err
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    assert gen_cli.main([str(binary), "--out", str(tmp_path / "gen")]) == 2
    assert "not UTF-8" in capsys.readouterr().err


def test_billion_laughs_is_refused_at_once(tmp_path, capsys):
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    path = tmp_path / "laughs.yaml"
    path.write_text("\n".join(lines) + "\n")
    assert gen_cli.main([str(path), "--out", str(tmp_path / "gen")]) == 2
    assert "anchors" in capsys.readouterr().err


def test_nothing_runs_from_a_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    attacks = [
        f"!!python/object/apply:os.system ['touch {marker}']\n",
        _sub("name: bot", f"name: !!python/object/apply:os.system ['touch {marker}']"),
        _sub("x*(d1 - d4)", f"__import__('os').system('touch {marker}')"),
        _sub("x*(d1 - d4)", "(lambda: __import__('os'))()"),
        _sub("x*(d1 - d4)", "[c for c in ().__class__.__bases__[0].__subclasses__()]"),
        _sub("x*(d1 - d4)", "f'{x}'"),
        _sub("x*(d1 - d4)", "x.__class__"),
        _sub("x*(d1 - d4)", "sin(x, key=1)"),
        _sub("x*(d1 - d4)", "globals()"),
        _sub("x*(d1 - d4)", "x[0]"),
        _sub("x*(d1 - d4)", "(x := 1)"),
        _sub("name: bot", 'name: "bot\\nimport os"'),
    ]
    for text in attacks:
        (tmp_path / "evil.yaml").write_text(text)
        assert gen_cli.main([str(tmp_path / "evil.yaml"), "--out", str(tmp_path / "gen")]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not marker.exists()
    assert not (tmp_path / "gen").exists()


# -- task files ---------------------------------------------------------------

TASK = """\
robot: planar_4p
path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 2, points_per_row: 3}
initial: {d1: 1.065, d4: 0.0}
solver: {method: adaptive-grid, tolerance: 1.0e-10, max_iterations: 100}
"""


def _task_sub(old, new):
    assert old in TASK, old
    return TASK.replace(old, new, 1)


TASK_CASES = {
    "unknown robot": (_task_sub("robot: planar_4p", "robot: nobot"), "no generated model"),
    "robot not a name": (_task_sub("robot: planar_4p", "robot: '../etc/passwd'"), "not a valid name"),
    "unknown method": (_task_sub("method: adaptive-grid", "method: magic"), "unknown method 'magic'"),
    "unknown path kind": (_task_sub("kind: raster", "kind: spiral"), "allowed: raster, circle, points"),
    "raster without rows": (_task_sub("rows: 2, ", ""), "rows"),
    "raster one axis": (_task_sub("y: [1.4, 0.2]", "y: 1.0"), "two task coordinates"),
    "raster rows yes": (_task_sub("rows: 2", "rows: yes"), "expected a whole number, got 'yes'"),
    "raster rows true": (_task_sub("rows: 2", "rows: true"), "expected a whole number, got True"),
    "tolerance sexagesimal": (_task_sub("tolerance: 1.0e-10", "tolerance: 1:30"),
                              "expected a number, got '1:30'"),
    "huge integer": (_task_sub("tolerance: 1.0e-10", "tolerance: 1" + "0" * 400),
                     "too large"),
    "raster float rows": (_task_sub("rows: 2", "rows: 2.5"), "expected a whole number"),
    "circle negative radius": (_task_sub(
        "{kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 2, points_per_row: 3}",
        "{kind: circle, center: [0.5, 0.8], radius: -1, laps: 1, points: 10}"), "greater than 0.0"),
    "circle center size": (_task_sub(
        "{kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 2, points_per_row: 3}",
        "{kind: circle, center: [0.5], radius: 1, laps: 1, points: 10}"), "exactly 2 items"),
    "points file missing": (_task_sub(
        "{kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 2, points_per_row: 3}",
        "{kind: points, file: nowhere.csv}"), "cannot read"),
    "points wrong size": (_task_sub(
        "{kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 2, points_per_row: 3}",
        "{kind: points, points: [[0.5, 1.0, 2.0]]}"), "exactly 2 items"),
    "initial a configuration name": (_task_sub("{d1: 1.065, d4: 0.0}", "home"),
                                     "expected a mapping of joint names to values, got 'home'; "
                                     "the joints not given are solved"),
    "initial not a joint": (_task_sub("{d1: 1.065, d4: 0.0}", "{d1: 1.065, q9: 0.0}"),
                            "'q9' is not a joint"),
    "initial unsolvable": (_task_sub("{d1: 1.065, d4: 0.0}", "{d1: 1.065, d3: 1.0, d4: 0.0, d6: 1.0}"),
                           "4 joints are given, but 2 closure equations leave n - m = 2 free: "
                           "give at most 2"),
    "negative tolerance": (_task_sub("tolerance: 1.0e-10", "tolerance: -1"), "at least 1e-15"),
    "tolerance below rounding": (_task_sub("tolerance: 1.0e-10", "tolerance: 1.0e-17"),
                                 "must be at least 1e-15, got 1e-17"),
    "unknown solver key": (_task_sub("max_iterations: 100", "max_iterations: 100, speed: 11"),
                           "unknown key"),
    "unknown steering measure": (
        _task_sub("max_iterations: 100", "max_iterations: 100, adaptive: {steer_measure: s}"),
        "solver.adaptive.steer_measure: got 's'; allowed: auto, extended, eliminated"),
    "steering speed zero": (
        _task_sub("max_iterations: 100", "max_iterations: 100, adaptive: {steer_speed: 0}"),
        "solver.adaptive.steer_speed: must be greater than 0.0, got 0"),
    "unknown top key": (TASK + "colour: red\n", "unknown key"),
    "missing path": ("robot: planar_4p\n", "missing key 'path'"),
    "duplicate key": (TASK + "robot: planar_4p\n", "duplicate key"),
    "python tag": (_task_sub("robot: planar_4p", "robot: !!python/object/apply:os.getcwd []"), "tag"),
}


@pytest.mark.parametrize("case", sorted(TASK_CASES))
def test_bad_task_file(case, tmp_path, capsys):
    text, message = TASK_CASES[case]
    path = tmp_path / "task.yaml"
    path.write_text(text)
    code = run_cli.main([str(path), "--out", str(tmp_path / "out"), "--no-plots", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert message in err
    assert len(err.splitlines()) == 1
    assert str(path) in err or "no generated model" in err
    assert not os.path.exists(tmp_path / "out" / "adaptive-grid" / "summary.json")


def test_a_robot_file_not_generated_names_the_command_for_that_file(root, tmp_path, capsys):
    robot = tmp_path / "mine.yaml"
    robot.write_text((root / "robots" / "planar_4p.yaml").read_text()
                     .replace("name: planar_4p", "name: mine"))
    task = tmp_path / "task.yaml"
    task.write_text(_task_sub("robot: planar_4p", f"robot: {robot}"))
    code = run_cli.main([str(task), "--generated", str(tmp_path / "gen"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert f"run `aej-gen {robot} --out {tmp_path / 'gen'}`" in err
