"""Benchmark: every bad input is refused in one line with exit 2, and how fast.

    python bench/refusals.py [--points 1000000]

Runs each invalid robot file, invalid task file and malicious formula of
tests/test_bad_input.py through aej-gen or aej-run, then the hostile cases of
tests/test_red_team.py and tests/test_hardening.py made here (a FIFO and a
link to /dev/zero as points files, a file name carrying code, an edited and a
foreign generated module, output folders that cannot be folders, sizes beyond
their limits, bad cluster addresses, URDFs that are no tree or carry huge
numbers, a xacro file, an unknown link, a joint name the loader refuses),
checks each is refused with exit code 2 and one line, and prints the counts
and the slowest refusals. Then the largest accepted run: a circle of --points
points with fixed coefficients, in a child process, with its time, its peak
memory and the size of what it wrote.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from aej import cli as run_cli  # noqa: E402
from codegen import cli as gen_cli  # noqa: E402
from test_bad_input import ROBOT_CASES, TASK_CASES  # noqa: E402

TASK = "robot: planar_4p\npath: {kind: points, points: [[1.0325, 0.8], [1.03, 0.81]]}\n" \
       "initial: {d1: 1.065, d4: 0.0}\n"


def refuse(main, argv):
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return time.perf_counter() - start, code, err.getvalue().strip()


def hostile_cases(tmp):
    """(name, main, argv) of the red-team classes, their files made in ``tmp``."""
    cases = []
    fifo = tmp / "fifo.csv"
    os.mkfifo(fifo)
    zero = tmp / "zero.csv"
    zero.symlink_to("/dev/zero")
    for name, target, stem in (("points file is a FIFO", fifo, "fifo"),
                               ("points file is /dev/zero", zero, "zero")):
        task = tmp / f"{stem}.yaml"
        task.write_text(f"robot: planar_4p\npath: {{kind: points, file: {target}}}\n"
                        f"initial: {{d1: 1.065, d4: 0.0}}\n")
        cases.append((name, run_cli.main, [str(task), "--out", str(tmp / "out")]))
    evil = tmp / "x\nimport os\n#.yaml"
    evil.write_text((ROOT / "robots" / "planar_4p.yaml").read_text())
    cases.append(("robot file name carrying code", gen_cli.main, [str(evil), "--out",
                                                                   str(tmp / "gen")]))
    robots, gen = tmp / "robots", tmp / "generated"
    robots.mkdir()
    shutil.copy(ROOT / "robots" / "planar_4p.yaml", robots)
    gen_cli.main([str(robots / "planar_4p.yaml"), "--out", str(gen)])
    module = gen / "planar_4p.py"
    module.write_text(module.read_text() + "\nimport os\n")
    task = tmp / "edited.yaml"
    task.write_text(TASK.replace("robot: planar_4p", f"robot: {robots / 'planar_4p.yaml'}"))
    cases.append(("edited generated module", run_cli.main,
                  [str(task), "--generated", str(gen), "--out", str(tmp / "out")]))
    foreign = tmp / "foreign"
    foreign.mkdir()
    (foreign / "planar_4p.py").write_text("import os\n")
    cases.append(("foreign generated module", run_cli.main,
                  [str(task), "--generated", str(foreign), "--out", str(tmp / "out")]))
    plain = tmp / "plain.yaml"
    plain.write_text(TASK)
    a_file = tmp / "a-file"
    a_file.write_text("")
    for name, out in (("--out is a file", a_file), ("--out is /dev/null", "/dev/null"),
                      ("--out under /proc", "/proc/aej")):
        cases.append((name, run_cli.main, [str(plain), "--out", str(out)]))
    for name, solver in (("grid_step 1e-9", "{method: adaptive-grid, grid_step: 1.0e-9}"),
                         ("fixed-search grid too large", "{method: fixed-search, grid_step: 0.001}")):
        sized = tmp / f"{name.split()[0]}.yaml"
        sized.write_text(TASK + f"solver: {solver}\n")
        cases.append((name, run_cli.main, [str(sized), "--out", str(tmp / "out")]))
    search = tmp / "search.yaml"
    search.write_text("robot: planar_4p\npath: {kind: points, points: [[1.0325, 0.8]]}\n"
                      "initial: {d1: auto, d3: auto, d4: auto, d6: auto}\n"
                      "initial_search: {bounds: {d1: [0.5, 2], d3: [0.5, 2], d4: [-1, 0.5], "
                      "d6: [0.5, 2]}, grid: 101}\n")
    cases.append(("start search of 1e8 candidates", run_cli.main,
                  [str(search), "--out", str(tmp / "out")]))
    cases.append(("--workers 10000", run_cli.main,
                  [str(plain), "--workers", "10000", "--out", str(tmp / "out")]))
    cases.append(("--scheduler garbage", run_cli.main,
                  [str(plain), "--scheduler", "not an address", "--out", str(tmp / "out")]))
    cases.append(("--scheduler closed port", run_cli.main,
                  [str(plain), "--scheduler", "127.0.0.1:9", "--out", str(tmp / "out")]))
    overflow = tmp / "overflow.yaml"
    overflow.write_text("robot: planar_4p\npath: {kind: circle, center: [0.5, 0.8], radius: "
                        "1.0e308, laps: 1, points: 10}\ninitial: {d1: 1.065, d4: 0.0}\n")
    cases.append(("targets overflowing", run_cli.main, [str(overflow), "--out", str(tmp / "out")]))
    cases += urdf_cases(tmp)
    return cases


def _joint(name, parent, child, xyz="0 0 0.1"):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="-1" upper="1"/></joint>')


def urdf_cases(tmp):
    """URDFs that are no tree, with huge origins, a xacro file, an unknown link, a joint name
    the loader would refuse."""
    cases = []
    bodies = {
        "URDF cycle": '<link name="base"/>' + _joint("j1", "tip", "a") + _joint("j2", "a", "tip"),
        "URDF link with two parents": _joint("j1", "base", "tip") + _joint("j2", "base", "tip"),
        "URDF origin 1e308": _joint("j1", "base", "tip", xyz="1e308 0 0"),
        "URDF unknown tip link": _joint("j1", "base", "a"),
        "URDF joint name not ASCII": "".join(_joint(f"j\u00e9{k}", f"l{k}", f"l{k + 1}")
                                             for k in range(4)).replace("l0", "base")
                                     .replace("l4", "tip"),
    }
    for k, (name, body) in enumerate(bodies.items()):
        urdf = tmp / f"arm{k}.urdf"
        urdf.write_text(f'<?xml version="1.0"?>\n<robot name="x">{body}</robot>\n')
        cases.append((name, gen_cli.main, ["--from-urdf", str(urdf), "--base", "base",
                                           "--tip", "tip"]))
    xacro = tmp / "arm.urdf.xacro"
    xacro.write_text('<robot name="x"/>')
    cases.append(("URDF is a xacro file", gen_cli.main, ["--from-urdf", str(xacro), "--base",
                                                         "a", "--tip", "b"]))
    return cases


def largest_run(points, tmp):
    task = tmp / "large.yaml"
    task.write_text(f"robot: planar_4p\npath: {{kind: circle, center: [0.5325, 0.8], "
                    f"radius: 0.5, laps: {points // 333}, points: {points}}}\n"
                    f"initial: {{d1: 1.065, d4: 0.0}}\nsolver: {{method: fixed}}\n")
    out = tmp / "large"
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "aej.cli", str(task), "--out", str(out),
                           "--no-plots", "--quiet"], cwd=ROOT, capture_output=True)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    written = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 2**20
    print(f"\nlargest accepted run: {points} points (fixed), exit {done.returncode}, "
          f"{seconds:.1f} s, peak memory {peak:.0f} MiB, {written:.0f} MiB written")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--points", type=int, default=1_000_000)
    args = p.parse_args()
    times, bad = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = []
        for name, (text, _) in sorted(ROBOT_CASES.items()):
            path = tmp / f"robot-{len(runs)}.yaml"
            path.write_text(text)
            runs.append((f"robot: {name}", gen_cli.main, [str(path), "--out", str(tmp / "gen")]))
        for name, (text, _) in sorted(TASK_CASES.items()):
            path = tmp / f"task-{len(runs)}.yaml"
            path.write_text(text)
            runs.append((f"task: {name}", run_cli.main, [str(path), "--out", str(tmp / "out"),
                                                          "--no-plots", "--quiet"]))
        runs += [(f"hostile: {name}", main_, argv) for name, main_, argv in hostile_cases(tmp)]
        for name, main_, argv in runs:
            seconds, code, err = refuse(main_, argv)
            times.append((seconds, name))
            if code != 2 or len(err.splitlines()) != 1:
                bad.append(f"{name} (exit {code})")
        times.sort(reverse=True)
        print(f"{len(times)} bad inputs, {len(times) - len(bad)} refused with exit 2 and one line"
              + (f"; NOT refused cleanly: {', '.join(bad)}" if bad else ""))
        print("slowest refusals:")
        for seconds, name in times[:5]:
            print(f"  {seconds * 1e3:8.1f} ms  {name}")
        print(f"median {sorted(t for t, _ in times)[len(times) // 2] * 1e3:.1f} ms")
        largest_run(args.points, tmp)


if __name__ == "__main__":
    main()
