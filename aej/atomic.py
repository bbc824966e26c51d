"""Writing files so that neither a crash, an interrupt nor ``kill -9`` leaves half of one.

A file is written into an unnamed temporary file in its own directory
(``O_TMPFILE``, where the system has it: the kernel drops it if the process
dies) and given its name only once complete: linked under a hidden temporary
name and renamed over the target (``os.replace`` is atomic on one file system),
so the hidden name lives for microseconds. Where ``O_TMPFILE`` is missing a
named temporary file is used instead, and hidden temporaries of earlier,
killed runs are swept from the directory before each write.
"""

from __future__ import annotations

import os
import secrets
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

PREFIX = ".aej-partial-"
SUFFIX = ".tmp"
STALE_AFTER_S = 60.0


def _sweep(directory):
    """Remove hidden temporaries older than a minute (left by a killed run)."""
    now = time.time()
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return
    for entry in entries:
        if entry.name.startswith(PREFIX) and entry.name.endswith(SUFFIX):
            try:
                if now - entry.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S:
                    os.unlink(entry.path)
            except OSError:
                pass


def _mode():
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _link_unnamed(fd, name):
    """Give the O_TMPFILE file ``fd`` the name ``name`` (linkat through /proc, following)."""
    proc = os.open("/proc", os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        # A directory descriptor makes os.link call linkat(.., AT_SYMLINK_FOLLOW).
        os.link(f"self/fd/{fd}", name, src_dir_fd=proc, follow_symlinks=True)
    finally:
        os.close(proc)


def _tmpfile_works(directory):
    """O_TMPFILE files can be created and named in ``directory``."""
    try:
        fd = os.open(directory, os.O_TMPFILE | os.O_WRONLY, 0o600)
    except (OSError, AttributeError):
        return False
    name = os.path.join(directory, f"{PREFIX}{secrets.token_hex(8)}{SUFFIX}")
    try:
        _link_unnamed(fd, name)
        os.unlink(name)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


_WORKS = {}


@contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yield a binary file object; on success it becomes ``path``, whole. An OSError on the
    way (a full disk, a size limit, a folder in the way) names ``path``."""
    try:
        with _atomic_file(path) as handle:
            yield handle
    except OSError as exc:
        if exc.filename == os.fspath(path):
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), os.fspath(path)) from None


@contextmanager
def _atomic_file(path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _sweep(path.parent)
    fd, named = None, None
    directory = str(path.parent.resolve())
    if directory not in _WORKS:
        _WORKS[directory] = _tmpfile_works(directory)
    if _WORKS[directory]:
        try:
            fd = os.open(directory, os.O_TMPFILE | os.O_WRONLY, _mode())
        except OSError:
            fd = None
    if fd is None:
        fd, named = tempfile.mkstemp(dir=path.parent, prefix=PREFIX, suffix=SUFFIX)
        os.chmod(named, _mode())
    try:
        with os.fdopen(fd, "wb", closefd=False) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        if named is None:
            named = str(path.parent / f"{PREFIX}{secrets.token_hex(8)}{SUFFIX}")
            _link_unnamed(fd, named)
        os.replace(named, path)
        named = None
    finally:
        os.close(fd)
        if named is not None and os.path.exists(named):
            os.unlink(named)


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_file(path) as handle:
        handle.write(text.encode("utf-8"))
