"""What a kernel's calls below the optimized level have cost, kept beside its library.

``aej.kernels.compile`` rebuilds a kernel at its optimized level once the calls of its
quicker library, in this run and earlier ones, have taken as long as that build is expected
to. This is the ledger: per optimized library (a path in the kernel cache, which need not
exist yet), the seconds charged, read once from the record ``<library>.rent`` written by
earlier runs, and written back at exit where they grew. A record is a plain number and is
read as nothing else: one that is missing, not a regular file, not a finite non-negative
number, or longer than a number, counts as 0.
"""

from __future__ import annotations

import atexit
import math

from ..atomic import write_text
from ..errors import SpecError
from ..files import read_regular

_PAID = {}       # optimized library -> seconds charged to it (with earlier runs')
_READ = {}       # optimized library -> the seconds its record held when first read


def record(library):
    """The path of ``library``'s record."""
    return library.with_name(library.name + ".rent")


def read(library):
    """The seconds recorded beside ``library`` (0 where there is no plain number)."""
    try:
        value = float(read_regular(record(library), 64, "kernel rent").decode("ascii"))
    except (SpecError, ValueError, UnicodeDecodeError):
        return 0.0
    return value if math.isfinite(value) and value >= 0.0 else 0.0


def known(library):
    """``library``, its record read (once per process)."""
    if library not in _PAID:
        if not _PAID:
            atexit.register(write_all)
        _PAID[library] = _READ[library] = read(library)
    return library


def paid(library):
    """The seconds charged to ``library`` so far (``known`` first)."""
    return _PAID[library]


def charge(library, seconds):
    _PAID[library] += seconds


def write_all():
    """Every record whose seconds grew in this process, where the library is still not
    built (at exit; a cache that is gone, a temporary one, keeps none)."""
    for library, seconds in _PAID.items():
        if seconds > _READ.get(library, 0.0) and not library.exists():
            try:
                write_text(record(library), f"{seconds!r}\n")
            except OSError:
                pass
