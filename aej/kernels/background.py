"""Optimized libraries built after the run that needed them, by a process of their own.

A kernel the cache lacks runs at the quick level first (``aej.kernels.compile``). Once a
command has its answer, ``hand_over`` saves the functions of the kernels that ran below the
optimized level (CasADi's own serialization) in a private folder of the cache, with the list
of libraries to build, and starts ``python -m aej.kernels.background FOLDER`` in a session of
its own, its output discarded: the command exits at once, and a later run loads the
optimized libraries from the cache. The process runs at a lower priority (nice 10), one
compiler per core, largest kernel first; it skips a library the cache holds by then, builds
each exactly as a run would (``aej.kernels.builds.build_library``: written whole, its
digest beside it), and removes its folder when done. While it runs, each library it is to
build has a marker ``<library>.building`` naming its process: another command does not hand
the same library over again. A build folder a killed build left is removed after a day.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import casadi as ca

from ..errors import SpecError
from ..files import read_regular
from . import builds, cache

MANIFEST = "builds.json"
PRIORITY = 10               # the background builds' niceness: runs come first
STALE_AFTER_S = 86400.0     # a build folder this old was left by a killed build: removed


def marker(library: Path) -> Path:
    return library.with_name(library.name + ".building")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def being_built(library: Path) -> bool:
    """A background build of ``library`` is running (its marker names a live process)."""
    try:
        pid = int(read_regular(marker(library), 32, "build marker").decode("ascii"))
    except (SpecError, ValueError, UnicodeDecodeError):
        return False
    return pid > 0 and _alive(pid)


class Handed(NamedTuple):
    """A background build started: its process and the kernels it builds."""
    process: subprocess.Popen
    names: list[str]


def hand_over(wanted: list[tuple[ca.Function, Path, str]]) -> Handed | None:
    """Start a background process building ``wanted`` (function, library, level), those the
    cache lacks and no other background build is making; None where there is nothing to
    build (or the cache is this process's temporary one, gone at its exit)."""
    wanted = [(fn, library, level) for fn, library, level in wanted
              if not cache.is_temporary(library.parent) and cache.checked_bytes(library) is None
              and not being_built(library)]
    if not wanted or builds.compiler() is None:
        return None
    wanted.sort(key=lambda item: -item[0].n_nodes())
    _sweep(wanted[0][1].parent)
    folder = None
    try:
        folder = Path(tempfile.mkdtemp(prefix=".background-", dir=wanted[0][1].parent))
        entries = []
        for k, (function, library, level) in enumerate(wanted):
            saved = f"kernel{k}.casadi"
            function.save(str(folder / saved))
            entries.append({"function": saved, "library": library.name, "level": level})
        (folder / MANIFEST).write_text(json.dumps(entries))
        process = subprocess.Popen([sys.executable, "-m", __name__, str(folder)],
                                   stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, start_new_session=True,
                                   close_fds=True)
    except (OSError, RuntimeError, subprocess.SubprocessError):
        # A cache that cannot be written, a process that cannot start: the command's
        # answer stands, and a later run builds what it lacks.
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
        return None
    for _, library, _ in wanted:
        try:
            marker(library).write_text(f"{process.pid}")
        except OSError:
            pass
    return Handed(process, [fn.name() for fn, _, _ in wanted])


def _sweep(directory: Path) -> None:
    """Remove the build folders of killed background builds (older than a day)."""
    now = time.time()
    try:
        stale = [p for p in directory.glob(".background-*")
                 if now - p.stat().st_mtime > STALE_AFTER_S]
    except OSError:
        return
    for folder in stale:
        shutil.rmtree(folder, ignore_errors=True)


def _build_one(cc: str, name: str, source: bytes, library: Path, level: str) -> None:
    try:
        if cache.checked_bytes(library) is None:
            builds.build_library(cc, name, source, library, level)
    except (OSError, subprocess.SubprocessError):
        pass                                # a later run builds it
    finally:
        marker(library).unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    """Build the libraries listed in the folder ``argv[0]`` (written by ``hand_over``), then
    remove the folder."""
    folder = Path((argv if argv is not None else sys.argv[1:])[0])
    try:
        os.nice(PRIORITY)
    except OSError:
        pass
    cc = builds.compiler()
    entries = []
    if cc is None:
        shutil.rmtree(folder, ignore_errors=True)
        return 1
    try:
        entries = json.loads(read_regular(folder / MANIFEST, 1 << 20, "build list"))
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            for entry in entries:
                library = folder.parent / Path(entry["library"]).name
                function = ca.Function.load(str(folder / Path(entry["function"]).name))
                # The C is written here, in this thread (CasADi's), the compilers run apart.
                source = cache.c_source(cache.shared_form(function))
                pool.submit(_build_one, cc, function.name(), source, library, entry["level"])
    except (SpecError, OSError, ValueError, KeyError, TypeError, RuntimeError):
        return 1
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        for entry in entries if isinstance(entries, list) else []:
            name = Path(str(entry.get("library", ""))).name if isinstance(entry, dict) else ""
            if name:                        # a marker written after its build was done
                marker(folder.parent / name).unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
