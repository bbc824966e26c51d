"""Compiling CasADi functions to native code, once per function, cached on disk.

``compile_function`` generates C for a CasADi function, builds it with the
system C compiler into a shared library named by the SHA-256 of the source,
and loads it with ``casadi.external``. The library is reused on later runs
(the cache lives in ``$AEJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/aej``, else
``~/.cache/aej``). Where no compiler works, the function is returned as it is
(CasADi's interpreted SX evaluation, same results, a few times slower) and
``compiled`` is False. ``AEJ_COMPILE=0`` in the environment asks for the
interpreted evaluation everywhere (the test suite uses it: same results, no
compiler time).

A cache entry is trusted only as far as it can be checked, since loading a
library runs its code: each ``<name>-<source digest>.so`` has beside it the
SHA-256 of its own bytes, written when it was built. An entry is read once,
its bytes checked against that digest, and loaded from a private copy of
exactly those bytes; an entry that is missing its digest, truncated or
changed is rebuilt, never loaded, and never fatal. A cache folder that others
can write to is not used (a private temporary one is, removed at exit).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import signal
import stat
import subprocess
import tempfile
import time
import warnings
import weakref
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca

from ..atomic import write_text
from ..errors import SpecError
from ..files import read_regular

# -O1: the kernels are CasADi's straight-line arithmetic, where -O2's further passes took
# 35-55% more compile time; the time per point differed between the levels in both
# directions from run to run, within the machine's noise (python bench/compile_flags.py:
# the paper's circle, the 8R chain, the Panda pose task; docs/results/compile-flags.md).
CFLAGS = ("-O1", "-fPIC", "-shared")
# Kernels built with the C compiler and loaded from the cache in this process, and the
# compiler's time, each kernel's own (kernels built side by side count their sum);
# ``aej.api`` reports a run's share of them as its setup.
STATS = {"built": 0, "cached": 0, "build_s": 0.0}
ON_BUILD = None     # told the kernel's name before each build (the command line's progress)
COMPILE_TIMEOUT_S = 600     # one kernel; beyond it the kernel runs interpreted (same results)
MAX_LIBRARY_BYTES = 256 << 20
_private = {}


def cache_dir():
    if os.environ.get("AEJ_CACHE_DIR"):
        return Path(os.environ["AEJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "aej"


def _trusted_dir():
    """The cache folder, made private (0700) if new; a private temporary one where the
    configured folder belongs to someone else or others can write to it."""
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = directory.stat()
        shared = (info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)) or (
            hasattr(os, "getuid") and info.st_uid != os.getuid())
    except OSError:
        shared = True
    if not shared:
        return directory
    if "fallback" not in _private:
        _private["fallback"] = Path(tempfile.mkdtemp(prefix="aej-cache-"))
        atexit.register(shutil.rmtree, _private["fallback"], ignore_errors=True)
        warnings.warn(f"the kernel cache {directory} is not private to this user; using a "
                      f"temporary one", stacklevel=3)
    return _private["fallback"]


def compiler():
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _digest(data):
    return hashlib.sha256(data).hexdigest()


def _checked_bytes(library):
    """The library's bytes where they match the digest recorded beside it, else None."""
    record = library.with_name(library.name + ".sha256")
    try:
        # Read as regular files only, without blocking: a FIFO or a device in the cache is
        # a bad entry (rebuilt), never a wait.
        expected = read_regular(record, 256, "kernel digest").decode("ascii").strip()
        data = read_regular(library, MAX_LIBRARY_BYTES, "kernel")
    except (SpecError, UnicodeDecodeError):
        return None
    if len(data) > MAX_LIBRARY_BYTES or _digest(data) != expected:
        return None
    return data


def _load(name, data):
    """``casadi.external`` of a private copy of ``data``, in a private folder of its own;
    both are removed once the library is loaded (the loader keeps its mapping)."""
    folder = tempfile.mkdtemp(prefix="aej-kernels-")
    try:
        handle, path = tempfile.mkstemp(dir=folder, suffix=".so")
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(data)
            return ca.external(name, path)
        finally:
            os.unlink(path)
    finally:
        os.rmdir(folder)


_RUNNING = set()      # compiler processes running now (prebuild runs several)
_PREBUILT = {}        # library -> compiler seconds: built by prebuild, not loaded yet


def _kill(process):
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _stop_compilers():
    for process in list(_RUNNING):
        _kill(process)


def _run_compiler(command, timeout=None):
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


def _build(cc, name, source, directory, library):
    """Compile ``source`` into ``library`` and record its digest; its bytes."""
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as work:
        c_file = Path(work, f"{name}.c")
        c_file.write_bytes(source)
        built = Path(work, library.name)
        _run_compiler([cc, *CFLAGS, "-o", str(built), str(c_file), "-lm"])
        data = built.read_bytes()
        os.replace(built, library)
    write_text(library.with_name(library.name + ".sha256"), _digest(data) + "\n")
    return data


def _wanted(enabled):
    return enabled and os.environ.get("AEJ_COMPILE", "1") != "0"


_SOURCES = weakref.WeakKeyDictionary()     # function -> (name, C source)


def _source(function):
    """(name, C source, cache library path) of ``function``. The C code is generated once
    per function object: ``prebuild`` and ``compile_function`` both ask for it."""
    if function not in _SOURCES:
        name = function.name()
        with tempfile.TemporaryDirectory() as work:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(function)
            generator.generate(work + os.sep)
            source = Path(work, f"{name}.c").read_bytes()
        _SOURCES[function] = (name, source)
    name, source = _SOURCES[function]
    digest = _digest(source + " ".join(CFLAGS).encode())[:24]
    return name, source, _trusted_dir() / f"{name}-{digest}.so"


def prebuild(functions, enabled=True):
    """Build the libraries of ``functions`` that the cache does not hold, side by side (one
    compiler process per core), so that ``compile_function`` then loads each from the cache.
    A method's kernels are independent C files: on two cores its first run waits for the
    longest build, not for the sum. A build that fails here is left to ``compile_function``,
    which says why; an interrupt stops every compiler at once."""
    cc = compiler() if _wanted(enabled) else None
    if cc is None:
        return
    jobs = []
    for function in functions:
        name, source, library = _source(function)
        if _checked_bytes(library) is None and all(library != job[2] for job in jobs):
            jobs.append((name, source, library))
    if len(jobs) < 2:
        return               # nothing to do side by side: compile_function builds it
    for name, _, _ in jobs:
        if ON_BUILD is not None:
            ON_BUILD(name)

    def build(name, source, library):
        started = time.perf_counter()
        _build(cc, name, source, library.parent, library)
        return time.perf_counter() - started

    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        futures = [(library, pool.submit(build, name, source, library))
                   for name, source, library in jobs]
        try:
            for library, future in futures:
                try:
                    # Counted where compile_function loads it: a run's setup counts the
                    # kernels built for it, and their compiler time.
                    _PREBUILT[library] = future.result()
                except (OSError, subprocess.SubprocessError):
                    continue
        except BaseException:
            _stop_compilers()
            raise


def compile_function(function, enabled=True):
    """(function, compiled): a native build of ``function``, or ``function`` itself."""
    if not _wanted(enabled):
        return function, False
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found; using interpreted CasADi evaluation", stacklevel=2)
        return function, False
    name, source, library = _source(function)
    directory = library.parent
    data = _checked_bytes(library)
    for attempt in range(2):
        try:
            if data is None:
                if ON_BUILD is not None:
                    ON_BUILD(name)
                started = time.perf_counter()
                data = _build(cc, name, source, directory, library)
                STATS["built"] += 1
                STATS["build_s"] += time.perf_counter() - started
            elif library in _PREBUILT:
                STATS["built"] += 1             # built by prebuild, counted here
                STATS["build_s"] += _PREBUILT.pop(library)
            else:
                STATS["cached"] += 1
            return _load(name, data), True
        except (OSError, subprocess.SubprocessError) as exc:
            detail = (getattr(exc, "stderr", b"") or b"").decode("utf-8", "replace")
            warnings.warn(f"compiling {name} failed ({type(exc).__name__}"
                          f"{': ' + detail.splitlines()[0][:120] if detail else ''}); using "
                          f"interpreted CasADi evaluation", stacklevel=2)
            return function, False
        except RuntimeError:
            data = None          # loaded bytes CasADi cannot use: build afresh, once
    return function, False
