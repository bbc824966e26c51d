"""Independent runs in parallel through Dask.

``client()`` gives a Dask distributed client: connected to ``--scheduler
ADDRESS`` where one was configured, else a local cluster of worker processes
(one thread each, ``--workers`` of them, default the number of cores), started
on first use and closed at exit. Work is sent as plain data (robot name, arrays,
settings) to module-level functions, so any worker with aej installed can run it.
"""

from __future__ import annotations

import atexit
import dataclasses
import os

_config = {"scheduler": None, "workers": None}
_state = {"client": None, "cluster": None}


def configure(scheduler=None, workers=None):
    _config.update(scheduler=scheduler, workers=workers)


def client():
    if _state["client"] is None:
        from distributed import Client, LocalCluster

        if _config["scheduler"]:
            _state["client"] = Client(_config["scheduler"])
        else:
            workers = _config["workers"] or os.cpu_count() or 1
            _state["cluster"] = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=40)
            _state["client"] = Client(_state["cluster"])
        atexit.register(close)
    return _state["client"]


def close():
    if _state["client"] is not None:
        _state["client"].close()
        _state["client"] = None
    if _state["cluster"] is not None:
        _state["cluster"].close()
        _state["cluster"] = None


_models = {}


def _model(robot, generated):
    from .model import load_model

    key = (robot, generated)
    if key not in _models:
        _models[key] = load_model(robot, generated)
    return _models[key]


def score_fixed(robot, generated, targets, q0, coefficients, settings):
    """Follow the whole task with fixed ``coefficients``: (sum of CI / points, solved)."""
    import numpy as np

    from .adaptive import Fixed
    from .driver import follow
    from .methods import SolverSettings

    model = _model(robot, generated)
    method = Fixed(model, SolverSettings(**settings), coefficients=np.asarray(coefficients))
    result = follow(model, method, targets, q0)
    return float(np.sum(result.ci)) / len(targets), result.solved


def settings_dict(settings):
    return dataclasses.asdict(settings)
