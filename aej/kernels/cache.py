"""The kernel cache: where compiled libraries live, how they are named, and when one is trusted.

A kernel's library is named by the SHA-256 of its function's serialized graph (what its C
is generated from) with CasADi's version, the build's level and flags and ``BUILD_FORM``, so
that a later run finds it from the function alone, without writing its C. The cache lives
in ``$AEJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/aej``, else ``~/.cache/aej``.

An entry is trusted only as far as it can be checked, since loading a library runs its
code: each ``<name>-<digest>.so`` has beside it the SHA-256 of its own bytes, written when
it was built. An entry is read once, its bytes checked against that digest, and loaded from
a private copy of exactly those bytes; an entry that is missing its digest, truncated or
changed is rebuilt, never loaded, and never fatal. A cache folder that others can write to
is not used (a private temporary one is, removed at exit).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import stat
import tempfile
import warnings
import weakref
from pathlib import Path

import casadi as ca

from ..atomic import write_text
from ..errors import SpecError
from ..files import read_regular

MAX_LIBRARY_BYTES = 256 << 20
# Part of each library's name: how its C is written from the function's (``shared_form``).
BUILD_FORM = "cse"
_private: dict[str, Path] = {}


def cache_dir() -> Path:
    """The configured cache folder (it need not exist, nor be private)."""
    if os.environ.get("AEJ_CACHE_DIR"):
        return Path(os.environ["AEJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "aej"


def trusted_dir() -> Path:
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


def is_temporary(directory: Path) -> bool:
    """``directory`` is the private temporary cache of this process (gone at its exit)."""
    return _private.get("fallback") == directory


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def digest_record(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def checked_bytes(library: Path) -> bytes | None:
    """The library's bytes where they match the digest recorded beside it, else None."""
    try:
        # Read as regular files only, without blocking: a FIFO or a device in the cache is
        # a bad entry (rebuilt), never a wait.
        expected = read_regular(digest_record(library), 256, "kernel digest").decode(
            "ascii").strip()
        data = read_regular(library, MAX_LIBRARY_BYTES, "kernel")
    except (SpecError, UnicodeDecodeError):
        return None
    if len(data) > MAX_LIBRARY_BYTES or digest(data) != expected:
        return None
    return data


def forget(library: Path) -> None:
    """Drop ``library``'s digest: the entry is rebuilt, never loaded."""
    digest_record(library).unlink(missing_ok=True)


def record_digest(library: Path, data: bytes) -> None:
    """Write the digest of ``data``, the bytes just written to ``library``, beside it."""
    write_text(digest_record(library), digest(data) + "\n")


def load(name: str, data: bytes) -> ca.Function:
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


_GRAPHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # function -> graph digest
_SHARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # function -> shared form


def library(function: ca.Function, level: str, flags: tuple[str, ...]) -> tuple[str, Path]:
    """(name, cache path) of ``function``'s library built at ``level`` with ``flags``; the
    graph is serialized once per function object. The C is generated only where the library
    is built: a cached run never writes it (the serialization takes half the code
    generator's time)."""
    if function not in _GRAPHS:
        graph = function.serialize().encode()
        _GRAPHS[function] = digest(graph + f" casadi {ca.__version__}".encode())
    name = function.name()
    key = digest((_GRAPHS[function] + " ".join((level, *flags, BUILD_FORM))).encode())[:24]
    return name, trusted_dir() / f"{name}-{key}.so"


def shared_form(function: ca.Function) -> ca.Function:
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


def c_source(function: ca.Function) -> bytes:
    """The C of ``function`` (CasADi's code generator)."""
    name = function.name()
    with tempfile.TemporaryDirectory() as work:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        generator.generate(work + os.sep)
        return Path(work, f"{name}.c").read_bytes()
