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
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

CFLAGS = ("-O2", "-fPIC", "-shared")


def cache_dir():
    if os.environ.get("AEJ_CACHE_DIR"):
        return Path(os.environ["AEJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "aej"


def compiler():
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def compile_function(function, enabled=True):
    """(function, compiled): a native build of ``function``, or ``function`` itself."""
    if not enabled or os.environ.get("AEJ_COMPILE", "1") == "0":
        return function, False
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler found; using interpreted CasADi evaluation", stacklevel=2)
        return function, False
    name = function.name()
    with tempfile.TemporaryDirectory() as work:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        generator.generate(work + os.sep)
        source = Path(work, f"{name}.c").read_bytes()
    digest = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:24]
    directory = cache_dir()
    library = directory / f"{name}-{digest}.so"
    if not library.exists():
        try:
            directory.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=directory) as work:
                c_file = Path(work, f"{name}.c")
                c_file.write_bytes(source)
                built = Path(work, library.name)
                subprocess.run([cc, *CFLAGS, "-o", str(built), str(c_file), "-lm"], check=True,
                               capture_output=True, timeout=600)
                os.replace(built, library)
        except (OSError, subprocess.SubprocessError) as exc:
            detail = getattr(exc, "stderr", b"") or b""
            warnings.warn(f"compiling {name} failed ({exc}; {detail[:200]!r}); using interpreted "
                          f"CasADi evaluation", stacklevel=2)
            return function, False
    return ca.external(name, str(library)), True
