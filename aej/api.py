"""aej's Python interface: load a robot, describe a task, solve it, look at the result.

    import aej
    robot = aej.load_robot("planar_4p")
    task = aej.Task(robot, path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                 "laps": 1, "points": 200}, initial={"d1": 1.065, "d4": 0.0})
    result = aej.solve(task, method="adaptive")
    result.joints, result.ci, result.gci, result.summary

``solve`` follows the task's path point by point from its start posture
(given joints, the others solved at the first target; or searched, for
``initial: auto``) and returns a ``Result`` whether the run ends well or not:
``result.failure`` says where and why it stopped, and the arrays hold the
points solved before it.
"""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields, is_dataclass

import numpy as np

from .driver import MAX_MEMORY_BYTES, follow, memory_estimate
from .errors import SpecError
from .methods import make_method, method_class
from .kernels import compile as kernel_compile
from .metrics import summarize, task_ci_of_run
from .model import Model, load_model
from .result import Result
from .start import search_start
from .tasks import Task, check_eliminate, initial_posture

if TYPE_CHECKING:
    from .methods.base import Method, SolverSettings
    from .paths import TaskPath


def load_robot(robot: str | os.PathLike, generated: str | os.PathLike | None = None) -> Model:
    """The model of a robot.

    Args:
        robot: a shipped robot's name (``planar_4p``), or the path of a robot YAML file.
        generated: the folder of generated models for a robot file kept elsewhere
            (``aej-gen FILE --out DIR``); default: the project's ``generated/``.

    Raises:
        SpecError: an unknown robot, or a model out of step with its robot file.
    """
    return load_model(robot, generated)


def check_memory(model: Model, points: int, where: str) -> None:
    """Refuse up front a run that would not fit (see ``aej.driver.memory_estimate``)."""
    need = memory_estimate(model, points)
    if need > MAX_MEMORY_BYTES:
        raise SpecError(f"{where}: {points} points of {model.name} need about {need / 2**30:.1f} "
                        f"GiB; at most {MAX_MEMORY_BYTES / 2**30:.0f} GiB are allowed")


@dataclass
class Start:
    """A task's start posture, and the search report where it was searched."""

    q: np.ndarray                 # (n,) the posture
    search: dict | None = None    # the start search's report ('auto' joints), else None


def start_posture(task: Task, progress: Callable | None = None,
                  targets: np.ndarray | None = None) -> Start:
    """The posture the task starts from: given joints and the closure at the first target,
    or, where joints are 'auto', the best start found by the start search.

    Args:
        task: the task.
        progress: optional callable given the count of candidates tried.
        targets: the task's targets where the caller has them already (default: read from
            the task's path here).

    Returns:
        The start posture, and the search's report where it was searched.
    """
    model = task.model()
    targets = task.path(model).targets if targets is None else targets
    search = None
    if task.searched_joints:
        q0, search = search_start(task, model, targets, make_method("adaptive", model,
                                                                     task.settings), progress)
    else:
        q0 = initial_posture(task, model, targets[0])
    with np.errstate(all="ignore"):
        x0 = model.task_position(q0, targets[0])
    if np.all(np.isfinite(x0)):
        check_eliminate(model, q0, x0, task)
    return Start(q0, search)


def check_methods(task: Task, methods: Sequence[str], path: TaskPath) -> None:
    """Refuse (``SpecError``) up front a task that one of ``methods`` cannot run on
    ``path`` (the task's): settings the method cannot use there, or a path too long to fit
    in memory."""
    model = task.model()
    for name in methods:
        method_class(name).check_task(task, path)
    check_memory(model, len(path.targets), task.source)


def settings_record(settings: SolverSettings, solver: Method) -> dict:
    """The settings a run used, for its summary: the solver section's shared settings and,
    for a method with options of its own, those under its key (defaults filled in)."""
    record = {f.name: getattr(settings, f.name) for f in fields(settings)
              if f.name != "method_options"}
    key = getattr(type(solver), "options_key", None)
    options = getattr(solver, "options", None)
    if key and is_dataclass(options):
        record[key] = asdict(options)
    return record


def solve(task: Task, method: str | None = None, start: Start | None = None,
          progress: Callable | None = None) -> Result:
    """Follow ``task`` with ``method``, point by point from its start posture.

    Args:
        task: what to follow (``aej.Task`` or ``aej.load_task``).
        method: a method's name (``aej.method_names()``); default: the task's first.
        start: the start posture (``aej.start_posture(task)``); default: found here.
        progress: optional callable given the count of points solved so far.

    Returns:
        The run, whether it ends well or not: ``result.failure`` says where and why it
        stopped, and the arrays hold the points solved before it.

    Raises:
        SpecError: settings the method cannot use on this task, or a path too long to fit
            in memory.
    """
    name = method or task.methods[0]
    path = task.path(task.model())
    check_methods(task, [name], path)
    return solve_checked(task, name, path, start, progress)


def _run_again(model, solver, run, start, progress, path):
    """(run, method, the other runs' records): where a method can follow the path again
    another way after its stop (``Method.widened``: adaptive widens its near-limit barrier
    where it stopped at the joint limits, and slows its self-motion where it stopped at a
    target it could reach from another posture), it does, while each run gets further than
    the one before; the run that got furthest is kept, its time counting every run's."""
    runs = [(run, solver)]
    while not run.complete and (wider := solver.widened(run.failure)) is not None:
        solver = wider
        run = follow(model, solver, path.targets, start.q, progress, path)
        runs.append((run, solver))
        if not (run.complete or run.solved > runs[-2][0].solved):
            break
    kept = max(range(len(runs)), key=lambda i: (runs[i][0].complete, runs[i][0].solved, -i))
    others = [r for i, (r, _) in enumerate(runs) if i != kept]
    run, solver = runs[kept]
    run.elapsed_s += sum(r.elapsed_s for r in others)
    return run, solver, [{"stopped_at": r.failure["point"], "reason": r.failure["reason"],
                          "elapsed_s": r.elapsed_s, "method": s.variant}
                         for i, (r, s) in enumerate(runs) if i != kept and r.failure]


def solve_checked(task: Task, name: str, path: TaskPath, start: Start | None = None,
                  progress: Callable | None = None) -> Result:
    """``solve`` on the task's ``path``, once ``check_methods`` has passed it with ``name``
    among its methods."""
    model = task.model()
    start = start or start_posture(task, targets=path.targets)
    builds_of = kernel_compile.BUILDS
    before, started = builds_of.statistics(), time.perf_counter()
    mark = builds_of.mark()
    solver = make_method(name, model, task.settings)
    builds = builds_of.since(mark)
    after = builds_of.statistics()
    setup = {"setup_s": time.perf_counter() - started,
             "kernels_built": after["built"] - before["built"],
             "kernels_cached": after["cached"] - before["cached"]}
    if progress is not None and hasattr(progress, "setup"):
        progress.setup(setup, builds)
    solver.start_is_free = start.search is not None
    run = follow(model, solver, path.targets, start.q, progress, path)
    run, solver, again = _run_again(model, solver, run, start, progress, path)
    # The kernels built for this run, apart from the points' time: the compiler's seconds
    # of those built by the run's end (each kernel's own), and how many were still building
    # (their points ran interpreted, same results).
    builds = builds_of.since(mark)                    # with those started by the points
    setup["kernels_built"] = len(builds)
    setup["compile_s"] = kernel_compile.compile_seconds(builds)
    setup["kernels_building"] = sum(not b.done() for b in builds)
    task_ci = task_ci_of_run(model, run)
    summary = summarize(model, task.name, run, task.settings, path, solver.hold, task_ci,
                        task.pace)
    summary["ci_matrix"] = solver.ci_matrix
    # The method's one-off setup (its kernels built or loaded), apart from the points' time.
    summary.update(setup)
    summary["settings"] = settings_record(task.settings, solver)
    summary.update(solver.report())
    if again:
        summary["runs_again"] = again
        summary["run_kept"] = solver.variant
    if start.search is not None:
        summary["initial_search"] = start.search
    uses_f = getattr(solver, "uses_coefficients", True)
    return Result(
        robot=model, task=task, method=name, targets=path.targets,
        joints=run.q, coefficients=run.f if uses_f else None, ci=run.ci, task_ci=task_ci,
        iterations=run.iterations, residuals=run.residual, failure=run.failure, summary=summary,
        start=start.q, elapsed_s=run.elapsed_s, path_result=run)
