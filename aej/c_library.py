"""The exported C Tracker called from this process: the step of ``aej.Tracker(compiled=True)``.

The robot's C Tracker (``aej.export.export_c``, with the Tracker's solver settings) is
compiled once into a shared library in the kernel cache, named by the SHA-256 of its sources,
the compiler flags and the memory length, and trusted as the kernels are
(``aej.kernels.cache``: its digest beside it, loaded from a private copy of checked bytes).
A step is then one call into it with the target, the state in a buffer of the struct's size
that the ``CompiledStep`` owns: no Python runs between the kernels. What the C step does is
the Python Tracker's step of the same method (``aej.c_tracker``), but for one thing: a
posture outside the joint limits is refused, where the Python Tracker first looks for one
inside them.
"""

from __future__ import annotations

import ctypes
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import AejError, PointFailure, SpecError
from .export import export_c
from .kernels import builds, cache
from .methods.base import SolverSettings
from .model import Model

# The exported Makefile's arithmetic (no fused multiply-add, as aej's own kernels), at LEVEL.
LEVEL = "-O2"
FLAGS = ("-std=c99", "-ffp-contract=off", "-fPIC", "-shared")
METHODS = {"fixed": 0, "adaptive": 1, "pinv": 2, "dls": 3, "nullspace": 4}   # AEJ_FIXED, ...
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _pointer(array: np.ndarray):
    return array.ctypes.data_as(_DOUBLE_P)


def _library(model: Model, settings: SolverSettings, memory: int) -> ctypes.CDLL:
    """The robot's C Tracker library for ``settings``: from the cache, else built."""
    cc = builds.compiler()
    if cc is None:
        raise SpecError("Tracker(compiled=True): no C compiler on this machine (cc, gcc or "
                        "clang; $CC)")
    name = f"aej_{model.name}"
    with tempfile.TemporaryDirectory(prefix="aej-tracker-c-") as work:
        export_c(model, work, settings)
        text = b"".join(Path(work, n).read_bytes() for n in sorted(os.listdir(work)))
        define = f"-DAEJ_TRACKER_MEMORY={memory}"
        flags = (LEVEL, *FLAGS, define)
        key = cache.digest(text + " ".join(flags).encode())[:24]
        library = cache.trusted_dir() / f"{name}_tracker-{key}.so"
        data = cache.checked_bytes(library)
        if data is None:
            # Built aside in the cache folder, then renamed: written whole or not at all.
            with tempfile.TemporaryDirectory(dir=library.parent) as aside:
                built = Path(aside, library.name)
                try:
                    builds.run_compiler([cc, *flags, "-o", str(built),
                                         str(Path(work, f"{name}_tracker.c")),
                                         str(Path(work, f"{name}.c")), "-lm"])
                except builds.BUILD_ERRORS as exc:
                    said = getattr(exc, "stderr", b"") or b""
                    first = said.decode(errors="replace").strip().splitlines()[:1]
                    raise AejError(f"Tracker(compiled=True): {cc} did not build the C "
                                   f"Tracker of {model.name}: {first[0] if first else exc}"
                                   ) from None
                data = built.read_bytes()
                os.replace(built, library)
            cache.record_digest(library, data)
    return _load(data)


def _load(data: bytes) -> ctypes.CDLL:
    """ctypes' library of a private copy of ``data``, removed once it is loaded (the loader
    keeps its mapping)."""
    folder = tempfile.mkdtemp(prefix="aej-tracker-")
    path = os.path.join(folder, "tracker.so")
    try:
        with open(path, "wb") as out:
            out.write(data)
        return ctypes.CDLL(path)
    finally:
        os.unlink(path)
        os.rmdir(folder)


class CompiledStep:
    """The C Tracker of ``model`` built with ``settings``: ``step``, ``reset``, and its state
    after each (``q``, ``f``, ``x``: arrays overwritten by the next call; ``counts``)."""

    def __init__(self, model: Model, settings: SolverSettings, method: str, memory: int,
                 period: int | None, dt: float | None) -> None:
        if method not in METHODS:
            raise SpecError(f"Tracker(compiled=True): method {method} is not in the C "
                            f"Tracker; one of {', '.join(METHODS)}")
        if settings.limits != "bounds":
            raise SpecError("Tracker(compiled=True): the C Tracker holds the joint limits "
                            "as bounds (solver.limits: bounds)")
        self.model = model
        lib = self._lib = _library(model, settings, max(int(memory), 1))
        lib.aej_tracker_size.restype = ctypes.c_size_t
        lib.aej_tracker_reason.restype = ctypes.c_char_p
        lib.aej_tracker_reason.argtypes = [ctypes.c_void_p]
        lib.aej_tracker_configure.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_double]
        lib.aej_tracker_init.argtypes = [ctypes.c_void_p, ctypes.c_int, _DOUBLE_P]
        lib.aej_tracker_step.argtypes = [ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P]
        lib.aej_tracker_state.argtypes = [ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P,
                                          ctypes.POINTER(ctypes.c_long)]
        # The struct (every work buffer and the memory of recent steps), 64-byte aligned.
        size = lib.aej_tracker_size()
        self._bytes = np.zeros(size + 64, dtype=np.uint8)
        address = self._bytes.ctypes.data
        self._struct = ctypes.c_void_p(address + (-address) % 64)
        # The target in, and the state out, through arrays bound once.
        self._target = np.zeros(model.m)
        self.q, self.x = np.zeros(model.n), np.zeros(model.m)
        self._f = np.zeros(max(model.p, 1))
        self.f = self._f[:model.p]
        self._counts = np.zeros(3, dtype=np.dtype(ctypes.c_long))
        self._state_args = (self._struct, _pointer(self.q), _pointer(self._f),
                            _pointer(self.x), self._counts.ctypes.data_as(
                                ctypes.POINTER(ctypes.c_long)))
        self._step_args = (self._struct, _pointer(self._target), _pointer(self.q))
        self._method, self._period, self._dt = METHODS[method], period or 0, dt or 0.0
        self._step, self._state = lib.aej_tracker_step, lib.aej_tracker_state

    def reset(self, q: np.ndarray) -> None:
        """Start again from ``q`` (the C Tracker's init: its settings and memory cleared)."""
        q = np.ascontiguousarray(q, dtype=float)
        self._lib.aej_tracker_init(self._struct, self._method, _pointer(q))
        self._lib.aej_tracker_configure(self._struct, self._period, self._dt)
        self._state(*self._state_args)

    def step(self, target: np.ndarray) -> None:
        """One step to ``target``: ``q``, ``f``, ``x`` and ``counts`` then hold the state;
        PointFailure with the C Tracker's reason where refused (the state as it was)."""
        self._target[:] = target
        if self._step(*self._step_args):
            reason = self._lib.aej_tracker_reason(self._struct).decode(errors="replace")
            raise PointFailure(reason or "refused by the C Tracker", self.q.copy(), 0)
        self._state(*self._state_args)

    @property
    def counts(self) -> tuple[int, int, int]:
        """(steps taken, steps answered from the memory, steps slowed)."""
        k, repeated, slowed = self._counts.tolist()
        return k, repeated, slowed
