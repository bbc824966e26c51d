"""A benchmark's printed tables as a page of the docs, stamped with the commit and machine.

    python bench/optimal.py --page docs/results/optimal.md

Everything the benchmark prints goes to the terminal as before and into the page, under a
header saying which command, commit and machine measured it, and when.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def stamp():
    """The commit (with a + where the tree has changes) and the machine, in one line."""
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "aej",
                                "codegen", "generated", "robots", "tasks", "bench"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "unknown", ""
    machine = (f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores, "
               f"Python {platform.python_version()}")
    return f"commit {commit or 'unknown'}{'+' if dirty else ''}; {machine}"


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self):
        for stream in self.streams:
            stream.flush()


@contextlib.contextmanager
def page(path, title, text=False):
    """Print as usual, and write what was printed to ``path`` as a stamped page (``text``:
    in a preformatted block). Without ``path``, only print."""
    if path is None:
        yield
        return
    captured = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, captured)):
        yield
    # The command as run, without the options that name this machine's folders.
    private = ("--page", "--out")
    command = "python " + " ".join(Path(a).name if i == 0 else a
                                   for i, a in enumerate(sys.argv) if a not in private
                                   and (i == 0 or sys.argv[i - 1] not in private))
    body = captured.getvalue().rstrip("\n")
    if text:
        body = f"```text\n{body}\n```"
    header = (f"# {title}\n\nMeasured by `{command.replace('python ', 'python bench/', 1)}` "
              f"on {datetime.date.today().isoformat()} ({stamp()}); written by the benchmark "
              f"itself.\n\n")
    Path(path).write_text(header + body + "\n")
