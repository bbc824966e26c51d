"""Reading files that may come from anyone, without hanging or filling the memory.

``read_regular`` opens without blocking (a FIFO cannot hold the run), checks on
the open descriptor that it is a regular file (a link to ``/dev/zero`` or a
device is refused) of at most ``limit`` bytes, and reads at most that many:
the file is judged and read through the same descriptor, so it cannot be
swapped in between.
"""

from __future__ import annotations

import os
import stat

from .errors import SpecError


def read_regular(path: str | os.PathLike, limit: int, what: str = "file",
                 follow: bool = True) -> bytes:
    """The bytes of the regular file at ``path``, at most ``limit`` of them, or SpecError;
    with ``follow`` false a symbolic link at ``path`` is refused, not followed."""
    path = os.fspath(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    if not follow:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise SpecError(f"{path}: cannot read {what}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = ("a directory" if stat.S_ISDIR(info.st_mode) else "a FIFO"
                    if stat.S_ISFIFO(info.st_mode) else "a device" if
                    stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "not a file")
            raise SpecError(f"{path}: the {what} is {kind}; only regular files are read")
        if info.st_size > limit:
            raise SpecError(f"{path}: the {what} is {info.st_size} bytes; at most {limit} "
                            f"are read")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise SpecError(f"{path}: the {what} grew beyond {limit} bytes while being read")
        return b"".join(chunks)
    except OSError as exc:
        raise SpecError(f"{path}: cannot read {what}: {exc.strerror}") from None
    finally:
        os.close(fd)
