"""Ctrl-C and SIGTERM: stop the run, keep what was solved, never lose a file half-written.

``install`` makes SIGINT and SIGTERM raise ``KeyboardInterrupt`` (the path driver
catches it, keeps the points solved and marks the run interrupted) and records
which arrived, so that the command exits 130 or 143. Inside ``deferred()`` a
signal is only recorded, and raised when the block ends: the files being
written are finished first.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

_state = {"signal": None, "deferring": 0, "pending": False, "count": 0}


def _handler(signum, frame):
    _state["signal"] = signum
    _state["count"] += 1
    if _state["deferring"]:
        _state["pending"] = True
        return
    raise KeyboardInterrupt


def install() -> None:
    """Route SIGINT and SIGTERM through ``_handler`` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)


@contextmanager
def deferred() -> Iterator[None]:
    """Record, not raise, an interrupt while the block runs; raise it once the block ends."""
    _state["deferring"] += 1
    try:
        yield
    finally:
        _state["deferring"] -= 1
    if _state["pending"] and not _state["deferring"]:
        _state["pending"] = False
        raise KeyboardInterrupt


def _noted_interrupt(signum, frame):
    _state["count"] += 1
    raise KeyboardInterrupt


@contextmanager
def watched() -> Iterator[Callable[[], bool]]:
    """Within the block, note every interrupt, where C code that runs it catches the
    ``KeyboardInterrupt`` it raises (CasADi's IPOPT interface takes it for an error and
    returns): yields a callable that tells whether one arrived. Python's own Ctrl-C handler
    is replaced by one that also notes it, for the block (main thread only)."""
    start = _state["count"]
    replaced = None
    if (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
        replaced = signal.signal(signal.SIGINT, _noted_interrupt)
    try:
        yield lambda: _state["count"] != start
    finally:
        if replaced is not None:
            signal.signal(signal.SIGINT, replaced)


def exit_code() -> int:
    """130 after SIGINT (or a KeyboardInterrupt of any origin), 143 after SIGTERM."""
    return 143 if _state["signal"] == signal.SIGTERM else 130


def reset() -> None:
    _state.update(signal=None, pending=False)
