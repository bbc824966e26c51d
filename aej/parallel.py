"""Independent runs in parallel through Dask.

``client()`` gives a Dask distributed client: connected to ``--scheduler
ADDRESS`` where one was configured, else a local cluster of worker processes
(one thread each, ``--workers`` of them, default the number of cores), started
on first use and closed at exit. ``run_all`` sends one job per item to it as
plain data (a module-level function, arrays, settings), so any worker with aej
installed can run it; this module knows no method.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import re
from collections.abc import Callable

import numpy as np

from .errors import SpecError
from .model import Model, load_model

_config = {"scheduler": None, "workers": None}
_state = {"client": None, "cluster": None}


def configure(scheduler: str | None = None, workers: int | None = None) -> None:
    _config.update(scheduler=scheduler, workers=workers)


CONNECT_TIMEOUT_S = 5
_UNGUARDED = ("the Dask workers could not start ({}); a script that runs fixed-search or "
              "several tasks in parallel must start them under `if __name__ == \"__main__\":`")
_ADDRESS = re.compile(r"^(?:(?:tcp|tls)://)?[A-Za-z0-9.\-]+:[0-9]{1,5}$")


def importing_in_worker() -> bool:
    """Whether this process is a spawned worker still importing the calling script (a
    script that starts a run at import time would start it again there)."""
    return bool(getattr(multiprocessing.current_process(), "_inheriting", False))


def client() -> object:
    if _state["client"] is None:
        from distributed import Client, LocalCluster

        if _config["scheduler"]:
            address = _config["scheduler"]
            if not _ADDRESS.fullmatch(address):
                raise SpecError(f"--scheduler {address!r}: expected HOST:PORT or "
                                f"tcp://HOST:PORT")
            try:
                _state["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError, ValueError) as exc:
                reason = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
                raise SpecError(f"--scheduler {address}: no Dask scheduler answered within "
                                f"{CONNECT_TIMEOUT_S} s ({reason})") from None
        else:
            if importing_in_worker():
                # Said here, before the worker tries a cluster of its own.
                raise SpecError(_UNGUARDED.format("a worker process imported the script"))
            workers = _config["workers"] or os.cpu_count() or 1
            try:
                _state["cluster"] = LocalCluster(n_workers=workers, threads_per_worker=1,
                                                 processes=True, dashboard_address=None,
                                                 silence_logs=40)
            except RuntimeError as exc:
                # Worker processes are spawned: they import the calling script, and one
                # that starts the run at import time starts it again in every worker.
                raise SpecError(_UNGUARDED.format(str(exc)[:80])) from None
            _state["client"] = Client(_state["cluster"])
        atexit.register(close)
    return _state["client"]


def close() -> None:
    if _state["client"] is not None:
        _state["client"].close()
        _state["client"] = None
    if _state["cluster"] is not None:
        _state["cluster"].close()
        _state["cluster"] = None


def run_all(function: Callable, items: list, *shared: object, **keywords: object) -> list:
    """[function(*shared, item, **keywords) for item in items], one Dask job per item.

    Arrays among ``shared`` are sent to every worker once, not once per job.
    """
    dask = client()
    sent = [dask.scatter(value, broadcast=True) if isinstance(value, np.ndarray) else value
            for value in shared]
    futures = [dask.submit(function, *sent, item, pure=False, **keywords) for item in items]
    return dask.gather(futures)


_models = {}


def worker_model(robot: str, generated: str | None) -> Model:
    """The model of ``robot``, loaded once per worker process."""
    key = (robot, generated)
    if key not in _models:
        _models[key] = load_model(robot, generated)
    return _models[key]
