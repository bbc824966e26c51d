"""Compiling CasADi functions to native code, once per function and level, cached on disk.

A kernel's function is built from its ``shared_form`` (its common subexpressions shared):
C generated for it, built by the system C compiler into a shared library named by the
SHA-256 of the function's serialized graph and CasADi's version, the flags and
``BUILD_FORM``, and loaded with ``casadi.external``. The library is reused on later runs
(the cache lives in ``$AEJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/aej``, else
``~/.cache/aej``).

Two levels, as a JIT tiers its code. A kernel the cache lacks is built first at ``QUICK``
(-O0: half the compiler time of -Og on a 7-joint arm's kernels, for 1.1-2.6 times its time
per point, about 1.7 times on most). It is rebuilt at ``OPTIMIZED`` (-Og) once its calls
below that level, in this run and earlier ones (their seconds are recorded beside the
library: ``aej.kernels.rent``), have taken as long as that build is expected to take
(``OPTIMIZED_S_PER_INSTRUCTION`` of its instructions): the rule of renting skis until the
rent paid equals the price, which never spends more than twice what the best choice made in
hindsight would. Short runs do not wait for the slower build until their calls have paid
for it; a long run pays for it with its own. Kernels whose ``OPTIMIZED`` builds are expected
to keep the compiler threads busy for less than ``QUICK_FROM_S`` (those ``prebuild`` is
given together, or one by itself) are built ``OPTIMIZED`` at once: there the quick level
would save less than a run's start-up. ``wait`` (the ``compile_wait`` setting, the
benchmarks) builds ``OPTIMIZED`` at once too.

``kernel_function`` never waits: where the cache lacks a library, the build starts on a
compiler thread (one per core, ``prebuild`` orders several largest first) and the caller
evaluates the shared form interpreted until the ``Build`` is done; the interpreted form
and the libraries of every level run the same operations (no fast-math, no contraction of
products and sums), so the results are the same to the last bit whenever a kernel moves.
``compile_function`` and ``prebuild(wait=True)`` wait for the build. Where no compiler works,
the shared form runs interpreted (a few times slower) and ``compiled`` is False.
``AEJ_COMPILE=0`` in the environment asks for the interpreted evaluation everywhere (the
test suite uses it: same results, no compiler time). ``stop_builds`` stops every build of
the process (an interrupted command leaves no compiler behind).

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
from concurrent.futures import CancelledError, ThreadPoolExecutor
from pathlib import Path

import casadi as ca

from ..atomic import write_text
from ..errors import SpecError
from ..files import read_regular
from . import rent

# The levels (python bench/compile_flags.py; docs/results/compile-flags.md). -Og: the kernels
# are CasADi's straight-line arithmetic, where -O1's further passes took up to 2.6 times the
# compile time (a 7-joint arm's adaptive kernels: 24.9 s of compiler against 13.3 s) for a
# time per point within the machine's noise of -Og's on every case measured side by side.
# -O0 took about half -Og's compile time (7.5 s against 13.3 s) for 1.1-2.6 times its time
# per point (about 1.7 on most cases; two runs of the benchmark). No level changes the
# arithmetic: no fast-math, and -ffp-contract=off keeps every product and sum apart on
# machines with fused multiply-add (x86-64 has none by default).
QUICK, OPTIMIZED = "-O0", "-Og"
FLAGS = ("-fPIC", "-shared", "-ffp-contract=off")
# What an OPTIMIZED build is expected to take, per instruction of the kernel's function:
# 0.035-0.09 ms for a 7-joint arm's kernels of 19,000-146,000 instructions built one at a time
# (1.1-6.1 s each; 0.24 ms for one of 1,000).
OPTIMIZED_S_PER_INSTRUCTION = 5e-5
# Kernels whose OPTIMIZED builds together are expected to keep the compiler threads busy for
# less are built OPTIMIZED at once: there -O0 would save about a second, the length of a run's
# own start-up, for points 1.5-1.8 times slower (the paper's robot: its four adaptive kernels
# build at -Og in 1.7-2.0 s each, side by side, against 1.0 s at -O0, and its adaptive took
# 30-37 us a point at -O0 against 18-30 at -Og).
QUICK_FROM_S = 2.0
# Kernels built with the C compiler and loaded from the cache in this process, and the
# compiler's time, each kernel's own (kernels built side by side count their sum);
# ``aej.api`` reports a run's share of them as its setup.
STATS = {"built": 0, "cached": 0, "build_s": 0.0}
ON_BUILD = None     # told (name, level, upgrade) before each build (the command's progress)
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


_RUNNING = set()      # compiler processes running now (one per core at most)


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


def _build(cc, name, source, directory, library, level):
    """Compile the C ``source`` at ``level`` into ``library`` and record its digest; its
    bytes."""
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as work:
        c_file = Path(work, f"{name}.c")
        c_file.write_bytes(source)
        built = Path(work, library.name)
        _run_compiler([cc, level, *FLAGS, "-o", str(built), str(c_file), "-lm"])
        data = built.read_bytes()
        os.replace(built, library)
    write_text(library.with_name(library.name + ".sha256"), _digest(data) + "\n")
    return data


def _wanted(enabled):
    return enabled and os.environ.get("AEJ_COMPILE", "1") != "0"


_DIGESTS = weakref.WeakKeyDictionary()     # function -> digest of its graph
_SHARED = weakref.WeakKeyDictionary()      # function -> its form with shared subexpressions
# Part of each library's cache key: how its C is written from the function's (``shared_form``).
BUILD_FORM = "cse"


def _generate(function):
    """The C source of ``function`` (CasADi's code generator)."""
    name = function.name()
    with tempfile.TemporaryDirectory() as work:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        generator.generate(work + os.sep)
        return Path(work, f"{name}.c").read_bytes()


def _library(function, level):
    """(name, cache library path) of ``function`` built at ``level``: the library is named by
    the digest of the function's serialized graph (what its C is generated from, with
    CasADi's version), the level and flags and ``BUILD_FORM``, the graph's taken once per
    function object (``prebuild`` and ``kernel_function`` both ask). The C is generated only
    where the library is built: a cached run never writes it (the serialization takes half
    the code generator's time)."""
    if function not in _DIGESTS:
        graph = function.serialize().encode()
        _DIGESTS[function] = _digest(graph + f" casadi {ca.__version__}".encode())
    name = function.name()
    digest = _digest((_DIGESTS[function] + " ".join((level,) + FLAGS + (BUILD_FORM,))).encode())[:24]
    return name, _trusted_dir() / f"{name}-{digest}.so"


def shared_form(function):
    """``function`` with its common subexpressions shared (CasADi's ``cse``), where it is an
    SX function: what a kernel evaluates, compiled or interpreted. A third fewer operations
    in a 7-joint arm's steered point, so less for the compiler and for every call; and the
    compiled library and the interpreted function run the same operations in the same
    order, so a run that takes the compiled kernel halfway gets the results it would have
    got with either throughout."""
    if not function.is_a("SXFunction"):
        return function
    if function not in _SHARED:
        _SHARED[function] = ca.Function(function.name(), function.sx_in(),
                                        function.call(function.sx_in()), function.name_in(),
                                        function.name_out(), {"cse": True})
    return _SHARED[function]


_POOL = []            # the compiler threads' executor, made at the first build
_BUILDS = {}          # library -> its Build in this process
CLAIMED = []          # every Build a kernel took, in order (``aej.api`` counts a run's share)


def _pool():
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(max_workers=os.cpu_count() or 1,
                                        thread_name_prefix="aej-compiler"))
    return _POOL[0]


class Build:
    """A kernel's library compiled at ``level`` on a compiler thread (one per core), the C
    written beforehand in the calling thread. ``function()`` loads the library once it is
    built (in the calling thread: CasADi is called from that thread only)."""

    def __init__(self, cc, name, source, library, level, upgrade=False):
        # upgrade: an OPTIMIZED build of a kernel with a QUICK library (said as such)
        self.name, self.library, self.level = name, library, level
        self.seconds = None             # the compiler's time, once built
        self.claimed = False            # taken by a kernel (counted as built for its run)
        self.failed = False
        self._loaded = None
        if ON_BUILD is not None:
            ON_BUILD(name, level, upgrade)
        self._future = _pool().submit(self._compile, cc, source)

    def _compile(self, cc, source):
        if _STOPPING:
            raise subprocess.SubprocessError("kernel builds stopped")
        started = time.perf_counter()
        data = _build(cc, self.name, source, self.library.parent, self.library, self.level)
        self.seconds = time.perf_counter() - started
        return data

    def done(self):
        return self._future.done()

    def wait(self):
        """Until the compiler is done (an interrupt stops every compiler, and is raised)."""
        wait_all([self])

    def function(self):
        """The library's function once built and loaded; None while it builds, or where the
        build failed (said once, as a warning: the kernel stays as it was). The compiler's
        time counts in ``STATS`` when the library is first loaded."""
        if self._loaded is not None or self.failed or not self._future.done():
            return self._loaded
        try:
            self._loaded = _load(self.name, self._future.result())
        except (CancelledError, OSError, subprocess.SubprocessError, RuntimeError) as exc:
            self.failed = True
            detail = (getattr(exc, "stderr", b"") or b"").decode("utf-8", "replace")
            warnings.warn(f"compiling {self.name} ({self.level}) failed ({type(exc).__name__}"
                          f"{': ' + detail.splitlines()[0][:120] if detail else ''}); the "
                          f"kernel keeps its present form (same results)", stacklevel=3)
        else:
            STATS["build_s"] += self.seconds
        return self._loaded


def wait_all(builds):
    """Until every build of ``builds`` is done; an interrupt stops every compiler at once
    and is raised."""
    try:
        for build in builds:
            try:
                build._future.result()
            except (CancelledError, OSError, subprocess.SubprocessError):
                continue                    # said where the kernel takes it (Build.function)
    except BaseException:
        _stop_compilers()
        raise


_STOPPING = []


def stop_builds():
    """Stop every build of this process: those waiting for a compiler thread never start,
    the compilers running are killed (their kernels stay as they are; a later run builds
    them). For an interrupted or failed command: nothing of it outlives it."""
    if not pending():
        return
    _STOPPING.append(True)
    try:
        for build in _BUILDS.values():
            build._future.cancel()
        _stop_compilers()
        for library, build in list(_BUILDS.items()):
            try:
                build._future.result()
            except (CancelledError, OSError, subprocess.SubprocessError):
                build.failed = True             # nothing said: it was stopped
                del _BUILDS[library]
    finally:
        _STOPPING.clear()


def pending():
    """The builds of this process still running."""
    return [build for build in _BUILDS.values() if not build.done()]


_FIRST = weakref.WeakKeyDictionary()    # function -> the level its first build is at


def _first_level(functions):
    """The level the first builds of ``functions`` (built together) are at: ``QUICK`` where
    their ``OPTIMIZED`` builds are expected to keep the compiler threads busy for
    ``QUICK_FROM_S`` or more (the largest build, or their sum shared among the threads),
    else ``OPTIMIZED``."""
    if QUICK == OPTIMIZED or not functions:
        return OPTIMIZED
    prices = [price(fn) for fn in functions]
    busy = max(max(prices), sum(prices) / (os.cpu_count() or 1))
    return QUICK if busy >= QUICK_FROM_S else OPTIMIZED


def _first(function):
    """The level ``function``'s first build is at (as decided with the others of its
    ``prebuild``, else by itself)."""
    if function not in _FIRST:
        _FIRST[function] = _first_level([function])
    return _FIRST[function]


def _start(cc, function, level, build=True):
    """(build, data) of ``function``'s library at ``level``: the Build in flight in this
    process (or built and not yet taken by a kernel); else, where the cache holds the
    library, no build and its checked bytes (a library built and taken is read from the
    cache like any other); else a new Build (none where ``build`` is False)."""
    name, library = _library(function, level)
    known = _BUILDS.get(library)
    if known is not None and not known.failed and not (known.claimed and known.done()):
        return known, None
    data = _checked_bytes(library)
    if data is not None or not build:
        return None, data
    upgrade = level == OPTIMIZED != QUICK and _library(function, QUICK)[1].exists()
    known = _BUILDS[library] = Build(cc, name, _generate(shared_form(function)), library, level,
                                     upgrade)
    return known, None


def _obtained(cc, function, level, build=True):
    """(build, loaded): ``_start``'s, with the cache's bytes loaded; bytes CasADi cannot use
    are built afresh, once."""
    for _ in range(2):
        known, data = _start(cc, function, level, build)
        if data is None:
            return known, None
        try:
            return None, _load(function.name(), data)
        except RuntimeError:
            library = _library(function, level)[1]
            library.with_name(library.name + ".sha256").unlink(missing_ok=True)
    return _start(cc, function, level, build)[0], None


def _claim(build):
    """``build`` taken by a kernel: counted as built (for the run that takes it first)."""
    if not build.claimed:
        build.claimed = True
        STATS["built"] += 1
        CLAIMED.append(build)
    return build


def compile_seconds(builds):
    """The compiler's seconds of those of ``builds`` that are built (each kernel's own)."""
    return sum(b.seconds for b in builds if b.done() and b.seconds is not None)


def prebuild(functions, enabled=True, wait=True, optimized=None):
    """Start building the libraries of ``functions`` that the cache does not hold, side by
    side (one compiler per core), the largest (by their operations) first: on two cores the
    steered and closing points of a 7-joint arm build together, the small kernels after.
    At ``OPTIMIZED`` where ``optimized`` (by default ``wait``), else at ``QUICK`` (a library of
    either level found in the cache is enough); with ``wait``, until they are built. The
    kernels then load them from the cache. An interrupt stops every compiler at once."""
    cc = compiler() if _wanted(enabled) else None
    if cc is None:
        return
    optimized = wait if optimized is None else optimized
    functions = sorted({id(fn): fn for fn in functions}.values(), key=lambda fn: -fn.n_nodes())
    missing = [fn for fn in functions
               if optimized or _checked_bytes(_library(fn, OPTIMIZED)[1]) is None]
    first = OPTIMIZED if optimized else _first_level(missing)
    builds = []
    for fn in missing:
        _FIRST.setdefault(fn, first)
        build, _ = _start(cc, fn, OPTIMIZED if optimized else _FIRST[fn])
        if build is not None:
            builds.append(build)
    if wait:
        wait_all(builds)


def price(function, instructions=None):
    """The seconds an ``OPTIMIZED`` build of ``function`` is expected to take (from its
    ``instructions`` where the caller keeps their count)."""
    count = function.n_instructions() if instructions is None else instructions
    return count * OPTIMIZED_S_PER_INSTRUCTION


def _rented(function):
    """``function``'s ``OPTIMIZED`` library, its rent known (``rent.known``)."""
    return rent.known(_library(function, OPTIMIZED)[1])


def _paid(function):
    return rent.paid(_rented(function)) >= price(function)


def charge(function, seconds, enabled=True):
    """``seconds`` of calls of ``function``'s library, counted towards its ``OPTIMIZED``
    build where that is not built (for callers that time the calls themselves: IPOPT's
    Hessian evaluations). Nothing where compiling is off."""
    if not _wanted(enabled) or compiler() is None:
        return
    library = _rented(function)
    if not library.exists():
        rent.charge(library, seconds)


class Tiers:
    """What a kernel moves to next: the library in flight once it is built, then, once its
    calls of a library below ``OPTIMIZED`` (with earlier runs') have taken as long as an
    ``OPTIMIZED`` build is expected to (``price``), that build (see the module's notes).
    ``advance()`` is asked before a call, ``charge(seconds)`` after it (both cheap: no file
    is looked at); ``final`` once there is nothing left to move to."""

    def __init__(self, cc, function, build, level):
        self.cc, self.function, self.build = cc, function, build
        self.level = level                  # the level the kernel runs now (None: interpreted)
        self.final = False
        self._optimized = _rented(function)
        self._instructions = function.n_instructions()

    def charge(self, seconds):
        """A call's seconds, counted where it ran a library below ``OPTIMIZED`` (what the
        optimized build would make faster; an interpreted call is the quick build's)."""
        if self.level is not None:
            rent.charge(self._optimized, seconds)

    def advance(self):
        """The library to run from now on where there is a new one, else None."""
        build = self.build
        if build is not None:
            if not build.done():
                return None
            self.build = None
            native = build.function()
            if native is None:
                self.final = True           # failed (said), or stopped: stays as it is
                return None
            self.level = build.level
            self.final = build.level == OPTIMIZED
            return native
        if rent.paid(self._optimized) < price(self.function, self._instructions):
            return None
        build, native = _obtained(self.cc, self.function, OPTIMIZED)
        if native is not None:              # built meanwhile by another kernel of the process
            self.level, self.final = OPTIMIZED, True
            return native
        self.build = _claim(build)
        return None


def kernel_function(function, enabled=True, wait=False):
    """(function, compiled, tiers): what a kernel evaluates now, whether it is a compiled
    library, and the ``Tiers`` of what it moves to later (None where nothing is left).

    The ``OPTIMIZED`` library where the cache holds it or, with ``wait``, once built. Else the
    ``QUICK`` library where the cache holds it, or the function's ``shared_form``,
    interpreted, while the ``QUICK`` library builds on a compiler thread (the points never
    wait for the compiler). Interpreted throughout where compiling is off (``enabled``,
    ``AEJ_COMPILE=0``) or no C compiler is found."""
    if not _wanted(enabled):
        return shared_form(function), False, None
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found; using interpreted CasADi evaluation", stacklevel=2)
        return shared_form(function), False, None
    build, native = _obtained(cc, function, OPTIMIZED, build=wait)
    if native is not None:
        STATS["cached"] += 1
        return native, True, None
    if wait:
        _claim(build).wait()
        native = build.function()
        return (native, True, None) if native is not None else (shared_form(function), False,
                                                                  None)
    if build is None:                   # no OPTIMIZED build in flight: the first level's
        level = _first(function)
        build, native = _obtained(cc, function, level)
        if native is not None:
            STATS["cached"] += 1
            return native, True, Tiers(cc, function, None, level)
    tiers = Tiers(cc, function, _claim(build), None)
    native = tiers.advance()            # built already (by prebuild, say)
    if native is not None:
        return native, True, (None if tiers.final else tiers)
    return shared_form(function), False, (None if tiers.final else tiers)


def compile_function(function, enabled=True, optimized=True):
    """(function, compiled): a library of ``function``, built now where the cache lacks it,
    or its interpreted ``shared_form``. With ``optimized`` at ``OPTIMIZED``; without, the
    ``OPTIMIZED`` library where the cache holds it or where the function's calls (``charge``)
    have paid for it, else the ``QUICK`` one."""
    if optimized or not _wanted(enabled) or compiler() is None or _paid(function):
        native, compiled, _ = kernel_function(function, enabled, wait=True)
        return native, compiled
    native, compiled, tiers = kernel_function(function, enabled)
    if tiers is not None and tiers.build is not None:
        tiers.build.wait()
        built = tiers.advance()
        if built is not None:
            native, compiled = built, True
    return native, compiled
