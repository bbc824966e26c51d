"""A run's figures drawn in a worker process while the next method solves.

``aej-run`` writes each run's folder, then hands the folder to ``Figures``: one spawned
worker process reads the run back (``aej.load_result``) with its robot's model and writes
its figures (and, asked, its animation) there, while the command goes on to the next
method; the report waits for them. Drawing is a third of the paper's case study's time
and the points use one core: on two cores the two overlap. The worker writes each file
atomically; an interrupt stops it (a file it was writing is removed, never left half
written), and a worker that cannot start leaves the drawing to the calling process.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from .saved import load_result
from .tasks import load_task

# The worker pays where it takes more drawing off the command than its start costs: a run's
# figures take 0.5-0.7 s to draw (the paper's case study: 11.6 s for 16 runs), the worker's
# start (an interpreter importing aej and matplotlib) 1-1.5 s, and the run it draws overlaps
# the next method's points. From three runs on (and for short runs of two it was slower:
# 2.1-2.7 s against 1.6-1.9 s for two 80-point runs).
MIN_RUNS = 3
# The worker reads a second copy of the run's arrays: above this many points (some 100 MB a
# run for a 7-joint arm) the run is drawn in the calling process, from the arrays it has.
MAX_POINTS = 1_000_000
STOP_GRACE_S = 0.5   # a stopped worker's time to end its drawing before it is killed
_MODELS = {}     # in the worker: (task file, generated folder) -> model
_DRAWING = [False]   # in the worker: whether a drawing is under way


@dataclass
class _Run:
    """A run read back from its folder, with its robot's model: what the plots read."""

    saved: object
    robot: object

    def __getattr__(self, name):
        return getattr(self.saved, name)


def _stopped(signum, frame):
    if _DRAWING[0]:
        raise KeyboardInterrupt     # the file being written is removed on the way out
    os._exit(0)


def _worker_started():
    # The command stops its worker itself (SIGTERM, ``Figures.stop``): Ctrl-C at a terminal,
    # which reaches the worker too, is the command's to handle.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stopped)
    from . import animation, plots  # noqa: F401  (matplotlib's imports, while the first run solves)


def draw_run(task_path: str, generated: str | None, run_dir: str, title: str,
             animate: bool) -> tuple[list[str], bool]:
    """Write the figures of the run in ``run_dir`` (and its animation where asked):
    (figure names, whether the animation was written)."""
    from . import plots
    from .animation import write_animation

    key = (str(task_path), str(generated))
    if key not in _MODELS:
        task = load_task(task_path)
        _MODELS[key] = (task.model(generated), task.held_joints)
    model, held = _MODELS[key]
    run = _Run(load_result(run_dir), model)
    _DRAWING[0] = True
    try:
        names = plots.save_run_figures(run, run_dir, title, held)
        animated = None
        if animate:
            animated = write_animation(run, os.path.join(run_dir, "animation.gif"), title)
    finally:
        _DRAWING[0] = False
    return names, animated


class Figures:
    """The figures of a command's runs, drawn by one worker process (spawned at the first
    run, kept for the command's later tasks)."""

    def __init__(self):
        self._pool = None
        self._broken = False

    def start(self) -> None:
        """Spawn the worker now: its imports overlap the first method's setup and points."""
        self._call(int)

    def submit(self, task_path: str | os.PathLike, generated: str | None,
               run_dir: str | os.PathLike, title: str, animate: bool) -> Future | None:
        """A future of ``draw_run``, or None where no worker could start (draw in-process)."""
        return self._call(draw_run, str(task_path), str(generated) if generated else None,
                          str(run_dir), title, animate)

    def _call(self, function, *args):
        if self._broken:
            return None
        try:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_worker_started)
            return self._pool.submit(function, *args)
        except (OSError, RuntimeError, BrokenProcessPool):
            self._broken = True
            return None

    def stop(self) -> None:
        """End the worker now: a drawing in progress is interrupted (its file removed), and
        a worker still busy after ``STOP_GRACE_S`` (in matplotlib's C code, which takes the
        signal only when it returns: 2-4 s on a 7-joint arm's first run, its kernels
        compiling beside it) is killed; its file being written had no name yet (``aej.atomic``)."""
        if self._pool is None:
            return
        processes = [process for process in
                     list((getattr(self._pool, "_processes", None) or {}).values())
                     if process.is_alive()]
        for process in processes:
            os.kill(process.pid, signal.SIGTERM)
        for process in processes:
            process.join(STOP_GRACE_S)
            if process.is_alive():
                process.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def close(self) -> None:
        """End the worker once its drawings are done."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
