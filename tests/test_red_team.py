"""Hostile and broken inputs, one per class: nothing runs, nothing is lost, nothing runs away."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import aej
from aej import cli
from aej.errors import SpecError, StaleModelError
from aej.model import load_model
from codegen import cli as gen_cli

GOOD = open(os.path.join(os.path.dirname(__file__), "..", "robots", "planar_4p.yaml")).read()
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(argv, capsys):
    code = cli.main(argv)
    return code, capsys.readouterr().err.strip()


def _robot(tmp_path, name="bot", text=GOOD):
    robots = tmp_path / "robots"
    robots.mkdir(exist_ok=True)
    path = robots / f"{name}.yaml"
    path.write_text(text.replace("name: planar_4p", f"name: {name}"))
    return path


# -- code that runs when it must not -------------------------------------------------

def test_a_file_name_cannot_reach_generated_code(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    evil = tmp_path / "x\nimport os; os.system('touch MARKER')\n#.yaml"
    evil.write_text(GOOD)
    code = gen_cli.main([str(evil), "--out", str(tmp_path / "gen")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "plain printable" in err
    assert not (tmp_path / "gen").exists() and not marker.exists()


def test_an_edited_or_foreign_module_is_refused_before_it_runs(tmp_path):
    marker = tmp_path / "MARKER"
    yaml_path = _robot(tmp_path)
    gen = tmp_path / "gen"
    assert gen_cli.main([str(yaml_path), "--out", str(gen)]) == 0
    load_model(str(yaml_path), gen)                                  # as written: loads
    module = gen / "bot.py"
    text = module.read_text()
    module.write_text(text + f"\nimport os\nos.system('touch {marker}')\n")
    with pytest.raises(SpecError, match="changed after aej-gen wrote it"):
        load_model(str(yaml_path), gen)
    module.write_text(f"import os\nos.system('touch {marker}')\n")
    with pytest.raises(SpecError, match="not a model aej-gen wrote"):
        load_model(str(yaml_path), gen)
    # a well-formed header over a body of someone else's
    lines = text.split("\n", 4)
    module.write_text("\n".join(lines[:4]) + f"\nimport os\nos.system('touch {marker}')\n")
    with pytest.raises(SpecError, match="changed after aej-gen wrote it"):
        load_model(str(yaml_path), gen)
    assert not marker.exists()
    module.write_text(text)
    yaml_path.write_text(yaml_path.read_text() + "# edited\n")
    with pytest.raises(StaleModelError):
        load_model(str(yaml_path), gen)


@pytest.fixture
def private_cache(tmp_path, monkeypatch, compiled):
    cache = tmp_path / "cache"
    monkeypatch.setenv("AEJ_CACHE_DIR", str(cache))
    return cache


def _compile_small(model):
    from aej.kernels.compile import compile_function
    from aej.kernels.point import extended_jacobian_point
    from aej.kernels.settings import Iterations

    return compile_function(extended_jacobian_point(model, Iterations(1e-10, 2)))


def test_a_bad_cache_entry_is_rebuilt_never_loaded(model, private_cache, tmp_path):
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler on this machine")
    function, compiled = _compile_small(model)
    assert compiled
    libraries = sorted(private_cache.glob("*.so"))
    assert libraries and all(p.with_name(p.name + ".sha256").exists() for p in libraries)
    library = libraries[0]
    good = library.read_bytes()
    library.write_bytes(good[:1000])                                 # truncated
    _, compiled = _compile_small(model)
    assert compiled and library.read_bytes() == good
    marker = tmp_path / "MARKER"
    evil_c = tmp_path / "evil.c"
    evil_c.write_text(textwrap.dedent(f"""
        #include <stdio.h>
        __attribute__((constructor)) static void run(void) {{
            FILE *f = fopen("{marker}", "w"); if (f) fclose(f);
        }}
    """))
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(library), str(evil_c)], check=True)
    _, compiled = _compile_small(model)                              # planted, digest kept
    assert compiled and not marker.exists() and library.read_bytes() == good
    library.with_name(library.name + ".sha256").unlink()             # no digest: rebuilt
    _, compiled = _compile_small(model)
    assert compiled and library.with_name(library.name + ".sha256").exists()


def test_a_cached_kernel_is_found_without_writing_its_c(model, private_cache, monkeypatch):
    """The cache is keyed on the function's graph: the same kernel built again (a new
    function object, as in a later run) is loaded from the cache, its C never generated;
    a kernel that differs gets its own entry."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler on this machine")
    from aej.kernels import compile as kernel_compile
    from aej.kernels.point import extended_jacobian_point
    from aej.kernels.settings import Iterations

    assert _compile_small(model)[1]
    before = sorted(private_cache.glob("*.so"))
    generated = []
    original = kernel_compile.c_source
    monkeypatch.setattr(kernel_compile, "c_source",
                        lambda fn: generated.append(fn.name()) or original(fn))
    function, compiled = _compile_small(model)
    assert compiled and generated == [] and sorted(private_cache.glob("*.so")) == before
    other = kernel_compile.compile_function(extended_jacobian_point(model, Iterations(1e-9, 2)))
    assert other[1] and len(generated) == 1 and len(list(private_cache.glob("*.so"))) == 2


def test_a_run_leaves_no_temporary_folders_behind(tmp_path):
    """The private copies kernels are loaded from, and the temporary cache used in place of a
    shared one, are gone when the process ends."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler on this machine")
    temporary, shared = tmp_path / "tmp", tmp_path / "shared"
    temporary.mkdir()
    shared.mkdir()
    shared.chmod(0o777)                                   # others can write: not used
    script = ("import casadi as ca, warnings; from aej.kernels.compile import compile_function\n"
              "warnings.simplefilter('ignore'); x = ca.SX.sym('x')\n"
              "f, compiled = compile_function(ca.Function('twice', [x], [2 * x]))\n"
              "assert compiled and float(f(3.0)) == 6.0\n"
              "import os; print(sorted(os.listdir(os.environ['TMPDIR'])))\n")
    env = dict(os.environ, TMPDIR=str(temporary), AEJ_CACHE_DIR=str(shared), AEJ_COMPILE="1")
    done = subprocess.run([sys.executable, "-c", script], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "aej-cache-" in done.stdout                   # in use while the process runs ...
    assert "aej-kernels-" not in done.stdout             # ... the copies gone once loaded
    assert list(temporary.iterdir()) == []               # ... and nothing left at exit


def _zombie(pid):
    """The process has ended and waits to be reaped (Linux's /proc; False elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def test_a_compiler_past_its_time_is_killed_with_its_children(tmp_path, monkeypatch):
    from aej.kernels import builds as kernel_builds

    pidfile = tmp_path / "child.pid"
    slow = tmp_path / "cc"           # a compiler driver whose own child runs on (as cc1 does)
    slow.write_text(f"#!/bin/sh\nsleep 60 &\necho $! > {pidfile}\nwait\n")
    slow.chmod(0o755)
    started = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        kernel_builds.run_compiler([str(slow)], timeout=1)
    assert time.monotonic() - started < 30
    child = int(pidfile.read_text())
    for _ in range(50):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        if _zombie(child):
            break                           # killed, not yet reaped by init
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the compiler's child outlived the timeout")


# -- models that cannot load ------------------------------------------------------------

@pytest.mark.parametrize("formula, message", [
    ("1e308*10*x", "constants must be finite"),
    ("sqrt(-1)*x", "complex constant"),
    ("log(-1)*x", "complex constant"),
    ("(-8)**(1/3)*x", "not real"),
    ("(10**60)**5*(10**60)**5*x", "constants must be finite"),
    ("atan2(0, atan2(0, 0))*x", "infinite or undefined"),     # sympy itself raised TypeError
])
def test_constants_that_cannot_be_printed_are_refused(tmp_path, capsys, formula, message):
    path = _robot(tmp_path, text=GOOD.replace("x*(d1 - d4) - (d1", f"{formula}*(d1 - d4) - (d1"))
    assert gen_cli.main([str(path), "--out", str(tmp_path / "gen")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "closure[0]" in err and len(err.splitlines()) == 1


def test_exp_1_is_printed_as_a_number_and_the_model_loads(tmp_path):
    path = _robot(tmp_path, text=GOOD.replace("x*(d1 - d4) - (d1", "exp(1)*x*(d1 - d4) - (d1"))
    assert gen_cli.main([str(path), "--out", str(tmp_path / "gen")]) == 0
    text = (tmp_path / "gen" / "bot.py").read_text()
    assert "2.718281828459045" in text and " E" not in text
    model = load_model(str(path), tmp_path / "gen")
    assert np.all(np.isfinite(model.closure(np.array([0.5, 1.0]), model.configurations["home"])))


def test_a_model_not_finite_at_home_is_refused_and_the_old_one_kept(tmp_path, capsys):
    path = _robot(tmp_path)
    gen = tmp_path / "gen"
    assert gen_cli.main([str(path), "--out", str(gen)]) == 0
    before = (gen / "bot.py").read_text()
    path.write_text(path.read_text().replace("x*(d1 - d4) - (d1", "log(d1 - 1.065)*(d1 - d4) - (d1"))
    assert gen_cli.main([str(path), "--out", str(gen)]) == 2
    assert "not finite at the 'home' configuration" in capsys.readouterr().err
    assert (gen / "bot.py").read_text() == before


# -- work lost after it was done --------------------------------------------------------

LONG = """
robot: planar_4p
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 300, points: 3000000}
initial: {d1: 1.065, d4: 0.0}
solver: {method: fixed}
"""


def _cpu_seconds(pid):
    """The CPU time a process has used (user and system), from /proc; 0 where unknown."""
    try:
        fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_keeps_what_was_solved(tmp_path, signum, code):
    task = tmp_path / "long.yaml"
    task.write_text(LONG)
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-m", "aej.cli", str(task), "--out", str(out),
                              "--no-plots"], cwd=ROOT, stderr=subprocess.PIPE,
                             stdout=subprocess.DEVNULL)
    # Signal it once its points run: the progress line its stderr gets (not a terminal) when
    # they start, then 0.5 s of its CPU time more (a cold start spends seconds importing).
    lines = []
    while not lines or (lines[-1] and b"solving 3000000 points" not in lines[-1]):
        lines.append(child.stderr.readline())    # b"" once it has exited
    assert lines[-1], b"".join(lines).decode()
    cpu = _cpu_seconds(child.pid)
    deadline = time.monotonic() + 60
    while _cpu_seconds(child.pid) < cpu + 0.5 and time.monotonic() < deadline:
        time.sleep(0.05)
    child.send_signal(signum)
    _, err = child.communicate(timeout=120)
    assert child.returncode == code, err.decode()[-500:]
    summary = json.loads((out / "fixed" / "summary.json").read_text())
    assert summary["complete"] is False and summary["failure"]["reason"] == "interrupted"
    assert 0 < summary["solved_points"] < 3_000_000
    rows = (out / "fixed" / "trajectory.csv").read_text().count("\n")
    assert rows == summary["solved_points"] + 1
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_an_interrupted_start_search_ends_the_run(tmp_path, monkeypatch, capsys, model):
    from aej import start

    calls = {"n": 0}
    original = start.follow

    def interrupted_on_the_third(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(start, "follow", interrupted_on_the_third)
    code, err = _run([os.path.join(ROOT, "tasks", "paper_test2_auto.yaml"), "--out",
                      str(tmp_path / "out"), "--quiet", "--no-plots"], capsys)
    assert code == 130 and "interrupted" in err
    assert not (tmp_path / "out" / "adaptive" / "summary.json").exists()


def test_a_killed_write_leaves_no_debris(tmp_path):
    script = textwrap.dedent(f"""
        import os
        from aej.atomic import atomic_file
        with atomic_file({str(tmp_path / 'result.csv')!r}) as handle:
            handle.write(b"x" * 1000000)
            os.kill(os.getpid(), 9)
    """)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT)
    assert done.returncode == -9
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out", ["file", "/dev/null", "/proc/aej-out"])
def test_an_output_folder_that_cannot_be_one_is_refused_before_any_work(tmp_path, capsys, out):
    if out == "file":
        out = tmp_path / "a-file"
        out.write_text("")
    start = time.perf_counter()
    code, err = _run([os.path.join(ROOT, "tasks", "paper_test2.yaml"), "--out", str(out)], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "--out" in err
    assert time.perf_counter() - start < 30   # refused before solving (not a timing bound)


def test_tasks_never_share_a_folder(tmp_path, capsys):
    text = "robot: planar_4p\npath: {kind: points, points: [[1.0325, 0.8], [1.03, 0.81]]}\n" \
           "initial: {d1: 1.065, d4: 0.0}\nsolver: {method: fixed}\n"
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "base.yaml").write_text(text)
    (tmp_path / "...yaml").write_text(text)
    out = tmp_path / "out"
    code, _ = _run([str(tmp_path / "a" / "base.yaml"), str(tmp_path / "b" / "base.yaml"),
                    str(tmp_path / "...yaml"), "--out", str(out), "--no-plots", "--quiet"],
                   capsys)
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["base", "base-2", "task"]
    assert not (tmp_path / "fixed").exists()


def test_non_finite_values_are_written_as_null():
    from aej.report import to_json

    assert json.loads(to_json({"a": float("inf"), "b": [1.0, float("nan")]})) == \
        {"a": None, "b": [1.0, None]}


def test_a_run_that_would_not_fit_is_refused_up_front(model, monkeypatch):
    from aej import api

    monkeypatch.setattr(api, "MAX_MEMORY_BYTES", 1 << 20)
    task = aej.Task(model, path={"kind": "circle", "center": [0.5, 0.8], "radius": 0.5,
                                 "laps": 1, "points": 100000}, initial={"d1": 1.065, "d4": 0.0})
    with pytest.raises(SpecError, match="GiB; at most"):
        aej.solve(task, "fixed")


# -- runaway time and memory from small files ---------------------------------------------

def _points_task(tmp_path, target):
    task = tmp_path / "task.yaml"
    task.write_text(f"robot: planar_4p\npath: {{kind: points, file: {target}}}\n"
                    f"initial: {{d1: 1.065, d4: 0.0}}\n")
    return task


@pytest.mark.parametrize("kind", ["fifo", "zero", "directory"])
def test_only_regular_files_are_read(tmp_path, capsys, kind):
    target = tmp_path / "points.csv"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "zero":
        target.symlink_to("/dev/zero")
    else:
        target.mkdir()
    code, err = _run([str(_points_task(tmp_path, target)), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "only regular files" in err


def test_a_file_not_ours_is_never_quoted(tmp_path, capsys):
    secret = tmp_path / "secret.csv"
    secret.write_text("root:x:0:0:hunter2\n1,2\n")
    code, err = _run([str(_points_task(tmp_path, secret)), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "hunter2" not in err and "x:0:0" not in err


@pytest.mark.parametrize("solver, message", [
    ("{method: adaptive-grid, grid_step: 1.0e-9}", "more than 1,000,000 values"),
    ("{method: fixed-search, grid_step: 0.001}", "candidates per point"),
])
def test_sizes_are_checked_before_allocation(tmp_path, capsys, solver, message):
    task = tmp_path / "task.yaml"
    task.write_text("robot: planar_4p\npath: {kind: points, points: [[1.0325, 0.8]]}\n"
                    f"initial: {{d1: 1.065, d4: 0.0}}\nsolver: {solver}\n")
    code, err = _run([str(task), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and message in err and len(err.splitlines()) == 1


def test_a_start_search_too_large_is_refused(tmp_path, capsys):
    task = tmp_path / "task.yaml"
    task.write_text("robot: planar_4p\npath: {kind: points, points: [[1.0325, 0.8]]}\n"
                    "initial: {d1: auto, d3: auto, d4: auto, d6: auto}\n"
                    "initial_search: {bounds: {d1: [0.5, 2], d3: [0.5, 2], d4: [-1, 0.5], "
                    "d6: [0.5, 2]}, grid: 101}\n")
    code, err = _run([str(task), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "at most 10000 are searched" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("argv, message", [
    (["--workers", "10000"], "--workers: 10000"),
    (["--scheduler", "not an address"], "expected HOST:PORT"),
    (["--scheduler", "127.0.0.1:9"], "no Dask scheduler answered"),
])
def test_cluster_options_are_checked(tmp_path, capsys, monkeypatch, argv, message):
    from aej import parallel
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 1)    # nothing listens on port 9
    code, err = _run([os.path.join(ROOT, "tasks", "paper_test1.yaml"), "--out",
                      str(tmp_path / "out"), *argv], capsys)
    assert code == 2 and message in err and len(err.splitlines()) == 1


# -- smaller ------------------------------------------------------------------------------

def test_a_flat_sum_of_many_terms_is_within_the_limits():
    import sympy

    from codegen.expressions import parse_expression

    x = sympy.Symbol("x")
    assert parse_expression(" + ".join(["x"] * 500), {"x": x}) == 500 * x


def test_aej_gen_output_and_check_problems_are_one_line(tmp_path, capsys):
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("")
    assert gen_cli.main([os.path.join(ROOT, "robots", "planar_4p.yaml"),
                         "--out", str(not_a_folder)]) == 2
    assert "not a directory" in capsys.readouterr().err
    gen = tmp_path / "gen"
    gen.mkdir()
    (gen / "planar_4p.py").write_bytes(b"\xff\xfe not text")
    assert gen_cli.main([os.path.join(ROOT, "robots", "planar_4p.yaml"), "--check",
                         "--out", str(gen)]) == 1
    assert "not UTF-8" in capsys.readouterr().out


def _spatial_chain(links_count):
    """A robot file of ``links_count`` revolute links at general twists, position task."""
    links = "\n".join(f"    - {{a: {0.1 + 0.01 * i}, alpha: {0.3 + 0.1 * i}, d: {0.2 + 0.01 * i}, "
                      f"joint: q{i + 1}}}" for i in range(links_count))
    n = links_count
    joints = ", ".join(f"q{i}" for i in range(1, n + 1))
    return (f"name: long{n}\njoints: [{joints}]\ntask: [px, py, pz]\nchain:\n  links:\n{links}\n"
            "  position: [px, py, pz]\nconstraints:\n"
            + "".join(f"  - q{i} + f{i}*q{i}**2/2\n" for i in range(1, n - 2))
            + "coefficients:\n"
            + "".join(f"  f{i}: {{range: [-4, 4], step: 1, fixed: 1}}\n" for i in range(1, n - 2))
            + "configurations:\n  home: {" + ", ".join(f"q{i}: 0.3" for i in range(1, n + 1))
            + "}\n")


def test_a_long_spatial_chain_generates_in_polynomial_size(tmp_path):
    """Revolute links at general twists: each frame's transform is defined from the one
    before, so the module grows with the chain's length, not with its products: twice the
    links, under 4 times the module (3.3 measured from 5 to 10 links: the constraint rows and
    the Jacobian have n columns each; expanded products of the transforms grow
    exponentially)."""
    sizes = {}
    for n in (5, 10):
        path = tmp_path / f"long{n}.yaml"
        path.write_text(_spatial_chain(n))
        assert gen_cli.main([str(path), "--out", str(tmp_path / "gen")]) == 0
        sizes[n] = (tmp_path / "gen" / f"long{n}.py").stat().st_size
    assert sizes[10] < 4 * sizes[5], sizes
    model = load_model(str(tmp_path / "long10.yaml"), tmp_path / "gen")
    q = np.full(10, 0.3)
    x = model.task_position(q)
    _, J_q, _ = model.linearize(x, q)
    step = 1e-6
    for j in (0, 4, 9):          # the Jacobian against central differences
        e = np.zeros(10)
        e[j] = step
        column = (model.task_position(q + e) - model.task_position(q - e)) / (2 * step)
        np.testing.assert_allclose(J_q[:, j], column, atol=1e-7)
