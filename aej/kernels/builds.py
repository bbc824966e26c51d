"""The compiler processes: kernel libraries built on compiler threads, one per core.

``Builds`` owns every build of the process (``BUILDS``): it starts them (the C written
beforehand in the calling thread, since CasADi is called from that thread only), knows which
are still running, stops them all at once (an interrupted command leaves no compiler
behind), and keeps the statistics a run reports (``Builds.statistics``). A compiler runs in
a process group of its own, killed whole on a timeout or an interrupt.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
import warnings
from concurrent.futures import CancelledError, Future, ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Iterable

import casadi as ca

from . import cache

FLAGS = ("-fPIC", "-shared", "-ffp-contract=off")
COMPILE_TIMEOUT_S = 600     # one kernel; beyond it the kernel runs interpreted (same results)
# What a failed or stopped build raises where its result is asked for.
BUILD_ERRORS = (CancelledError, OSError, subprocess.SubprocessError)


def compiler() -> str | None:
    """The system C compiler (``$CC``, else cc, gcc or clang), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


_RUNNING: set[subprocess.Popen] = set()      # compiler processes running now


def _kill(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _kill_all() -> None:
    for process in list(_RUNNING):
        _kill(process)


def run_compiler(command: list[str], timeout: float | None = None) -> None:
    """Run the compiler in a process group of its own; on a timeout, an interrupt or any
    other exception the whole group is killed (the driver's own children, cc1 and as,
    outlived a timeout that killed only the driver, at gigabytes of memory each)."""
    timeout = COMPILE_TIMEOUT_S if timeout is None else timeout
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True)
    _RUNNING.add(process)
    try:
        out, err = process.communicate(timeout=timeout)
    except BaseException:
        _kill(process)
        process.communicate()
        raise
    finally:
        _RUNNING.discard(process)
    if process.returncode:
        raise subprocess.CalledProcessError(process.returncode, command, out, err)


def build_library(cc: str, name: str, source: bytes, library: Path, level: str) -> bytes:
    """Compile the C ``source`` at ``level`` into ``library`` and record its digest; its
    bytes. The library is written whole or not at all (built aside, then renamed)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as work:
        c_file = Path(work, f"{name}.c")
        c_file.write_bytes(source)
        built = Path(work, library.name)
        run_compiler([cc, level, *FLAGS, "-o", str(built), str(c_file), "-lm"])
        data = built.read_bytes()
        os.replace(built, library)
    cache.record_digest(library, data)
    return data


class Build:
    """A kernel's library compiled at ``level`` on a compiler thread. ``loaded()`` loads
    the library once it is built (in the calling thread); ``function`` is the CasADi function it
    is built from."""

    def __init__(self, owner: Builds, function: ca.Function, name: str, library: Path,
                 level: str, future: Future):
        self.owner, self.function, self.name = owner, function, name
        self.library, self.level = library, level
        self.seconds: float | None = None     # the compiler's time, once built
        self.taken = False                    # by a kernel (counted as built for its run)
        self.failed = False
        self._loaded: ca.Function | None = None
        self._future = future

    def done(self) -> bool:
        return self._future.done()

    def wait(self) -> None:
        """Until the compiler is done (an interrupt stops every compiler, and is raised)."""
        self.owner.wait([self])

    def loaded(self) -> ca.Function | None:
        """The library's function once built and loaded; None while it builds, or where the
        build failed (said once, as a warning: the kernel stays as it was). The compiler's
        time counts in the statistics when the library is first loaded."""
        if self._loaded is not None or self.failed or not self._future.done():
            return self._loaded
        try:
            self._loaded = cache.load(self.name, self._future.result())
        except (*BUILD_ERRORS, RuntimeError) as exc:
            self.failed = True
            detail = (getattr(exc, "stderr", b"") or b"").decode("utf-8", "replace")
            warnings.warn(f"compiling {self.name} ({self.level}) failed ({type(exc).__name__}"
                          f"{': ' + detail.splitlines()[0][:120] if detail else ''}); the "
                          f"kernel keeps its present form (same results)", stacklevel=3)
        else:
            self.owner.compiler_s += self.seconds
        return self._loaded


class Builds:
    """Every kernel build of this process, by library, and what a run reports of them:
    ``built`` (taken by kernels), ``cached`` (loaded from the cache), ``compiler_s`` (their
    compiler's seconds, each kernel's own) and ``taken``, every build a kernel took, in
    order (``mark`` and ``since`` give a run its share)."""

    def __init__(self) -> None:
        self.by_library: dict[Path, Build] = {}
        self.taken: list[Build] = []
        self.built = self.cached = 0
        self.compiler_s = 0.0
        # Told (name, level, upgrade) before each build (a command's progress lines).
        self.on_start: Callable[[str, str, bool], None] | None = None
        self._pool: ThreadPoolExecutor | None = None
        self._stopping = False

    def statistics(self) -> dict:
        return {"built": self.built, "cached": self.cached, "build_s": self.compiler_s}

    def start(self, cc: str, function: ca.Function, name: str, source: bytes,
              library: Path, level: str, upgrade: bool = False) -> Build:
        """Build ``source`` into ``library`` on a compiler thread (``upgrade``: a build at a
        higher level of a kernel built before, said as such)."""
        if self.on_start is not None:
            self.on_start(name, level, upgrade)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 1,
                                            thread_name_prefix="aej-compiler")
        build: Build

        def compile_it():
            if self._stopping:
                raise subprocess.SubprocessError("kernel builds stopped")
            started = time.perf_counter()
            data = build_library(cc, name, source, library, level)
            build.seconds = time.perf_counter() - started
            return data

        build = Build(self, function, name, library, level, self._pool.submit(compile_it))
        self.by_library[library] = build
        return build

    def take(self, build: Build) -> Build:
        """``build`` taken by a kernel: counted as built (for the run that takes it first)."""
        if not build.taken:
            build.taken = True
            self.built += 1
            self.taken.append(build)
        return build

    def mark(self) -> int:
        return len(self.taken)

    def since(self, mark: int) -> list[Build]:
        """The builds taken since ``mark``."""
        return self.taken[mark:]

    def pending(self) -> list[Build]:
        """The builds still running."""
        return [build for build in self.by_library.values() if not build.done()]

    def wait(self, builds: Iterable[Build]) -> None:
        """Until every build of ``builds`` is done; an interrupt stops every compiler at
        once and is raised."""
        try:
            for build in builds:
                try:
                    build._future.result()
                except BUILD_ERRORS:
                    continue                # said where the kernel takes it
        except BaseException:
            _kill_all()
            raise

    def stop(self) -> None:
        """Stop every build: those waiting for a compiler thread never start, the compilers
        running are killed (their kernels stay as they are; a later run builds them)."""
        if not self.pending():
            return
        self._stopping = True
        try:
            for build in self.by_library.values():
                build._future.cancel()
            _kill_all()
            for library, build in list(self.by_library.items()):
                try:
                    build._future.result()
                except BUILD_ERRORS:
                    build.failed = True         # nothing said: it was stopped
                    del self.by_library[library]
        finally:
            self._stopping = False


def compile_seconds(builds: Iterable[Build]) -> float:
    """The compiler's seconds of those of ``builds`` that are built (each kernel's own)."""
    return sum(b.seconds for b in builds if b.done() and b.seconds is not None)


BUILDS = Builds()
