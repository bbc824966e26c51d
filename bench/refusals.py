"""Benchmark: how fast every bad input of the test suite is refused.

    python bench/refusals.py

Runs each invalid robot file, invalid task file and malicious formula of
tests/test_bad_input.py through aej-gen or aej-run, checks it is refused with
exit code 2 and one line, and prints the count and the slowest refusals.
"""

import contextlib
import io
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


def refuse(main, argv):
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return time.perf_counter() - start, code, err.getvalue().strip()


def main():
    times, bad = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, (text, _) in sorted(ROBOT_CASES.items()):
            path = tmp / "bot.yaml"
            path.write_text(text)
            seconds, code, err = refuse(gen_cli.main, [str(path), "--out", str(tmp / "gen")])
            times.append((seconds, f"robot: {name}"))
            if code != 2 or len(err.splitlines()) != 1:
                bad.append(name)
        for name, (text, _) in sorted(TASK_CASES.items()):
            path = tmp / "task.yaml"
            path.write_text(text)
            seconds, code, err = refuse(run_cli.main, [str(path), "--out", str(tmp / "out"),
                                                       "--no-plots", "--quiet"])
            times.append((seconds, f"task: {name}"))
            if code != 2 or len(err.splitlines()) != 1:
                bad.append(name)
    times.sort(reverse=True)
    print(f"{len(times)} bad inputs, {len(times) - len(bad)} refused with exit 2 and one line"
          + (f"; NOT refused cleanly: {', '.join(bad)}" if bad else ""))
    print("slowest refusals:")
    for seconds, name in times[:5]:
        print(f"  {seconds * 1e3:8.1f} ms  {name}")
    print(f"median {sorted(t for t, _ in times)[len(times) // 2] * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
