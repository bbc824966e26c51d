"""One task file followed with each of its methods, as ``aej-run`` does it: the progress a
run shows, what each run writes and says, the methods side by side, and the output folders
(one per task, locked while a run writes it).

The command line itself (its options, the other commands) is ``aej.cli``.
"""

from __future__ import annotations

import fcntl
import os
import re
import secrets
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import reach, render, signals, speeds, timing
from .api import check_methods, solve_checked, start_posture
from .atomic import atomic_file, write_text
from .errors import SpecError
from .files import read_regular
from .grid import NEAR_SINGULAR_CI, best_ci_at
from .kernels import compile as kernel_compile
from .methods import method_class, method_names
from .report import comparison_cells, html_report, to_json, write_run, write_timed_csv
from .start import check_search
from .tasks import load_task

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .result import Result


class Progress:
    """A tqdm bar on a terminal. Elsewhere (a log, a pipe) plain lines: one when the points
    start, one every ``LOG_EVERY_S`` seconds of a long run, and the end line."""

    LOG_EVERY_S = 30.0

    def __init__(self, label: str, total: int, quiet: bool):
        self.bar = None
        self.label = label
        self.quiet = quiet
        self.total = total
        self.solved = 0
        self.started = self.logged = None   # when the points started; the last plain line
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=label, unit="pt", leave=False, mininterval=0.2)

    def building(self, name: str, level: str, upgrade: bool) -> None:
        """A kernel's build starts (seconds, once: it is cached)."""
        if self.quiet:
            return
        line = f"{self.label}: {_build_line(name, level, upgrade)}"
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def setup(self, figures: dict, builds: Sequence = ()) -> None:
        """The method's setup is done: say what its kernels cost where they were built, and
        which still build while its points run interpreted."""
        self.built = figures
        if self.quiet or not figures["kernels_built"]:
            return
        waiting = [b.name for b in builds if not b.done()]
        built = kernel_compile.compile_seconds(builds)
        done = figures["kernels_built"] - len(waiting)
        parts = [f"compiled {done} kernel(s), {built:.1f} s of compiler time"] if done else []
        if waiting:
            parts.append(f"{len(waiting)} kernel(s) still compiling ({', '.join(waiting)}): "
                         f"the points run interpreted (same results) until each is built")
        print(f"{self.label}: {'; '.join(parts)} (cached for later runs)", file=sys.stderr)

    def __call__(self, count):
        if self.bar is not None:
            self.bar.update(count)
            return
        if self.quiet:
            return
        self.solved += count
        now = time.monotonic()
        if self.logged is None:
            self.started = now
            print(f"{self.label}: solving {self.total} points ...", file=sys.stderr, flush=True)
            self.logged = now
        elif now - self.logged >= self.LOG_EVERY_S:
            print(f"{self.label}: {self.solved}/{self.total} points, {now - self.started:.0f} s",
                  file=sys.stderr, flush=True)
            self.logged = now

    def close(self, result: Result) -> None:
        if self.bar is not None:
            self.bar.close()
        if not self.quiet:
            state = "done" if result.complete else "STOPPED"
            setup = getattr(self, "built", None)
            extra = f", setup {setup['setup_s']:.2f} s" if setup else ""
            summary = result.summary
            if summary.get("kernels_built"):
                building = summary.get("kernels_building", 0)
                extra += (f", {summary['compile_s']:.1f} s of compiler time" +
                          (f", {building} kernel(s) still compiling" if building else ""))
            print(f"{self.label}: {result.solved}/{len(result.targets)} points in "
                  f"{result.elapsed_s:.2f} s{extra} ({state})", file=sys.stderr)


def run_task(task_path: Path, methods: list[str] | None, out_dir: Path, figures: bool = True,
             quiet: bool = False, generated: str | None = None, animate: bool = False,
             drawer: render.Figures | None = None, reach: bool = False,
             timed: bool = False) -> tuple[list[dict], bool, str]:
    """Solve one task with each method; returns (summaries, interrupted, table).

    An interrupt stops the current method where it is; what it solved is written
    (the files being written are always finished), then the run ends. With ``drawer``
    (an ``aej.render.Figures``) each run's figures are drawn by its worker process while
    the next method solves. ``reach``: first say which targets are out of reach inside the
    joint limits (``aej.reach``); ``timed``: a timed trajectory per method (``aej.timing``)."""
    if figures:
        # matplotlib is imported only where figures are drawn (0.4-0.7 s of start-up).
        from . import plots
        from .animation import write_animation
    task = load_task(task_path)
    model = task.model(generated)
    path = task.path(model)
    methods = methods or task.methods
    check_methods(task, methods, path)
    if timed:
        timing.check_robot(model)
    start = _start(task, model, path, methods, quiet)
    _drop_earlier_runs(out_dir, methods, quiet)
    if reach:
        _check_reach(task, model, path.targets, start.q, out_dir, quiet)
    _prebuild(task, model, methods, quiet)
    summaries, results, interrupted, written, pending = [], [], False, {}, {}
    for name in methods:
        progress = Progress(f"{task.name} {name}", len(path.targets), quiet)
        kernel_compile.BUILDS.on_start = progress.building
        try:
            result = solve_checked(task, name, path, start, progress)
        except KeyboardInterrupt:   # before the first point (building kernels, say)
            interrupted = True
            break
        finally:
            kernel_compile.BUILDS.on_start = None
        progress.close(result)
        summary = result.summary
        run_dir = out_dir / name
        timed_run = _timed(task, name, model, result, quiet) if timed else None
        with signals.deferred():
            write_run(run_dir, result)
            if timed_run is not None:
                write_timed_csv(run_dir / "timed.csv", timed_run, model.joints)
        WRITTEN.append(run_dir)
        if not quiet:
            _said_of_run(task, name, result)
        summaries.append(summary)
        results.append(result)
        if result.failure and result.failure.get("reason") == "interrupted":
            interrupted = True
            break
        written[name] = []
        if figures and result.solved:
            title = f"{task.name} ({name})"
            drawing = (drawer.submit(task_path, generated, run_dir, title, animate)
                       if drawer is not None and result.solved <= render.MAX_POINTS else None)
            if drawing is not None:
                pending[name] = drawing
                continue
            try:
                animated = None
                written[name] = plots.save_run_figures(result, run_dir, title,
                                                       task.held_joints)
                if animate:
                    animated = write_animation(result, run_dir / "animation.gif", title)
                _animated(task, name, model, animated, written)
            except KeyboardInterrupt:
                interrupted = True
                break
    if pending:
        interrupted = _drawn(task, model, pending, written, drawer, interrupted)
    table = _compared(task, model, out_dir, summaries, results, written, figures, interrupted)
    if not quiet:
        print(table)
        print()
    return summaries, interrupted, table


def _start(task, model, path, methods, quiet):
    """The task's start posture (searched where it says so), with a warning where it is
    outside the joint limits or near a singularity for every coefficient."""
    if task.searched_joints:
        check_search(task, model)
        if not quiet:
            print(f"{task.name}: searching the start posture ({', '.join(task.searched_joints)})",
                  file=sys.stderr)
    start = start_posture(task, targets=path.targets)
    if quiet:
        return start
    if start.search is not None:
        found = ", ".join(f"{j}={v:.6g}" for j, v in zip(model.joints, start.q))
        print(f"{task.name}: start posture {found} (score {start.search['best_score']:.5f} "
              f"over {start.search['candidates_tried']} candidates)", file=sys.stderr)
    outside = [f"{j} = {start.q[model.joints.index(j)]:.6g} (limits [{model.limits[j][0]:g}, "
               f"{model.limits[j][1]:g}])" for j in model.outside_limits(start.q)]
    if outside:
        print(f"warning: {task.name}: the start posture is outside the joint limits: "
              f"{', '.join(outside)}", file=sys.stderr)
    if any(method_class(name).uses_coefficients for name in methods):
        with np.errstate(all="ignore"):
            x0 = model.task_position(start.q, path.targets[0])
        best = best_ci_at(model, start.q, x0) if np.all(np.isfinite(x0)) else None
        if best is not None and best < NEAR_SINGULAR_CI:
            print(f"warning: {task.name}: the start posture is near a singularity of the "
                  f"extended Jacobian for every coefficient of the box (best CI {best:.2g}); "
                  f"its first steps may jump far", file=sys.stderr)
    return start


def _said_of_run(task, name, result):
    """What a run's summary says that a reader should see: points below the CI warning or
    outside the limits, runs again, points moved inside the limits, the joint speeds."""
    summary = result.summary
    if summary["points_below_ci_warning"]:
        print(f"warning: {task.name} {name}: {summary['points_below_ci_warning']} point(s) "
              f"with CI below {task.ci_warning:g}", file=sys.stderr)
    outside = summary.get("limit_violations") or {}
    if outside.get("points"):
        joints = ", ".join(j for j, count in outside["per_joint"].items() if count)
        print(f"warning: {task.name} {name}: {outside['points']} of {result.solved} point(s) "
              f"outside the joint limits ({joints})", file=sys.stderr)
    again = summary.get("runs_again") or []
    if again:
        stops = ", ".join(str(r["stopped_at"]) for r in again)
        kept = summary.get("run_kept") or "the method as given"
        print(f"{task.name} {name}: ran the path {len(again) + 1} times after a stop "
              f"(adaptive: a wider near-limit barrier after a stop at the joint limits, a "
              f"slower self-motion after one where the target was in reach from another "
              f"posture); kept the run that got furthest ({result.solved} points, {kept}), "
              f"the others stopped at {stops}")
    held = summary.get("limits") or {}
    if held.get("points_held"):
        print(f"{task.name} {name}: {held['points_held']} point(s) moved inside the joint "
              f"limits (the first at point {held['first_point_held']})")
    pace = speeds.describe(summary.get("joint_speeds"))
    if pace:
        print(f"{task.name} {name}: {pace}")


def _compared(task, model, out_dir, summaries, results, written, figures, interrupted):
    """The methods side by side: table.txt, compare.json, compare_ci.png and report.html;
    returns the table."""
    comparison = comparison_cells(task, summaries) if summaries else None
    table = comparison.text() if comparison else f"{task.name}: nothing solved"
    with signals.deferred():
        write_text(out_dir / "table.txt", table + "\n")
        write_text(out_dir / "compare.json", to_json(
            {"task": task.name, "robot": model.name, "methods": summaries,
             "reference": task.reference or None}))
    if not figures:
        return table
    from . import plots
    if len(results) > 1 and not interrupted:
        fig, axes = plots.figure(1, 1, (9, 3.8))
        plots.plot_compare_ci(results, axes[0, 0])
        axes[0, 0].set_title(f"{task.name}: CI by method", parse_math=False)
        with signals.deferred():
            plots.save(fig, out_dir / "compare_ci.png")
    # Only the figures this run wrote, each read as the regular file it wrote (a link or a
    # FIFO put in its place is left out, never followed or waited on).
    runs = [(r.method, _figures_written(out_dir / r.method, written.get(r.method, [])))
            for r in results]
    compare = (_figures_written(out_dir, ["compare_ci.png"]).get("compare_ci.png")
               if len(results) > 1 and not interrupted else None)
    with signals.deferred():
        write_text(out_dir / "report.html",
                   html_report(task.name, model.name, comparison, runs, compare))
    return table


def _drop_earlier_runs(out_dir, methods, quiet):
    """The method folders an earlier run wrote into ``out_dir`` for methods this run does
    not have, removed: the folder then holds one run, the one its compare.json describes.
    Only folders named after a method and holding a summary.json are taken."""
    import shutil

    for name in method_names():
        folder = out_dir / name
        if name in methods or folder.is_symlink() or not (folder / "summary.json").is_file():
            continue
        shutil.rmtree(folder)
        if not quiet:
            print(f"removed {folder}: an earlier run's, not among this run's methods",
                  file=sys.stderr)


def _check_reach(task, model, targets, q_start, out_dir, quiet):
    """``--reach``: the targets out of reach inside the limits, printed and in reach.json."""
    if not quiet:
        print(f"{task.name}: checking that the {len(targets)} targets can be reached inside "
              f"the joint limits ...", file=sys.stderr, flush=True)
    started = time.perf_counter()
    found = reach.check_targets(model, targets, q_start)
    with signals.deferred():
        write_text(out_dir / "reach.json", to_json({"task": task.name, **found.record()}))
    if not quiet:
        print(f"{task.name}: {found.describe()} ({time.perf_counter() - started:.1f} s)")


def _timed(task, name, model, result, quiet):
    """``--timed``: the timing of a run's solved postures (its record in the summary), or
    None where there is none."""
    if result.solved < 2:
        return None
    try:
        timed_run = timing.timed_path(model, result.joints)
    except timing.TimingError as exc:
        result.summary["timed"] = {"failure": str(exc)}
        if not quiet:
            print(f"warning: {task.name} {name}: no timed.csv: {exc}", file=sys.stderr)
        return None
    result.summary["timed"] = timed_run.record()
    if not quiet:
        acceleration = (f", accelerations up to {timed_run.acceleration_ratio:.0%} of their "
                        f"limits" if timed_run.acceleration_ratio is not None
                        else "; the robot file gives no acceleration_limits")
        print(f"{task.name} {name}: timed.csv: {timed_run.duration:.4g} s within the joint "
              f"limits (speeds up to {timed_run.speed_ratio:.0%} of their limits"
              f"{acceleration})")
    return timed_run


def _build_line(name, level, upgrade):
    """What a kernel build starting is said as (``upgrade``: of a kernel built before at the
    quick level, see ``aej.kernels.compile``)."""
    if upgrade:
        return (f"optimizing kernel {name} ({level}): its calls have taken as long as this "
                f"build is expected to ...")
    return f"compiling kernel {name} ({level}) ..."


def _prebuild(task, model, methods, quiet):
    """Every method's kernels built side by side before the first method runs (where the
    cache lacks them): a first run on a new robot waits for the compiler once."""
    functions = [fn for name in methods
                 for fn in method_class(name).kernel_functions(model, task.settings)]
    if not quiet:
        kernel_compile.BUILDS.on_start = lambda name, level, upgrade: print(
            f"{task.name}: {_build_line(name, level, upgrade)}", file=sys.stderr)
    try:
        kernel_compile.prebuild(functions, task.settings.compile, task.settings.compile_wait)
    finally:
        kernel_compile.BUILDS.on_start = None


def finish_builds(quiet: bool) -> None:
    """Once every run is written: the kernel builds still running are stopped, and the
    optimized builds of the kernels that ran below that level go to a background process
    (``aej.kernels.background``), so that this command exits now and the next run starts
    with optimized kernels."""
    handed = kernel_compile.optimize_later()
    if handed is not None and not quiet:
        print(f"aej-run: every run is written; {len(handed.names)} optimized kernel(s) build "
              f"in the background for later runs ({', '.join(handed.names)})",
              file=sys.stderr)


def run_task_quietly(task_path: str, methods: list[str] | None, out_dir: str, figures: bool,
                     generated: str | None, reach: bool = False,
                     timed: bool = False) -> tuple[list[dict], bool, str]:
    """A task as one Dask job: outputs written by the worker, the table returned (the
    worker's optimized builds handed to a background process)."""
    outcome = run_task(Path(task_path), methods, Path(out_dir), figures, True, generated,
                       reach=reach, timed=timed)
    kernel_compile.optimize_later()
    return outcome


def _animated(task, name, model, animated, written):
    """Note the animation written, or say why there is none (``animated`` None: not asked)."""
    if animated:
        written[name].append("animation.gif")
    elif animated is not None:
        print(f"warning: {task.name} {name}: no animation.gif: {model.name} has no drawing "
              f"(give the robot file a 'drawing:' section)", file=sys.stderr)


def _drawn(task, model, pending, written, drawer, interrupted):
    """Wait for the figures the drawer's worker draws ({method: future}); an interrupt, or
    one before, stops it. Returns whether the run was interrupted."""
    if interrupted:
        drawer.stop()
        return True
    try:
        for name, drawing in pending.items():
            try:
                names, animated = drawing.result()
            except BrokenProcessPool:
                print(f"warning: {task.name} {name}: the figures were not drawn (their worker "
                      f"process ended)", file=sys.stderr)
                continue
            written[name] = list(names)
            _animated(task, name, model, animated, written)
    except KeyboardInterrupt:
        drawer.stop()
        return True
    return False


MAX_FIGURE_BYTES = 64 << 20


def _figures_written(directory, names):
    """{name: bytes} of the figures ``names`` in ``directory``, read without following links."""
    out = {}
    for name in names:
        try:
            out[name] = read_regular(directory / name, MAX_FIGURE_BYTES, "figure",
                                     follow=False)
        except SpecError as exc:
            print(f"warning: report.html: {exc}; left out", file=sys.stderr)
    return out


MAX_WORKERS = 4 * (os.cpu_count() or 1)
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


def output_dirs(tasks: list[str], out: Path | None) -> list[Path]:
    """One output folder per task, never shared: DIR/<stem> (results/<stem> without --out),
    a stem that is not a plain name taking the name 'task', and a repeated one -2, -3, ..."""
    if out is not None and len(tasks) == 1:
        return [out]
    base = out if out is not None else Path("results")
    taken, dirs = {}, []
    for path in tasks:
        stem = path.stem if _SAFE_NAME.fullmatch(path.stem) and path.stem not in (".", "..") else "task"
        count = taken.get(stem, 0) + 1
        taken[stem] = count
        dirs.append(base / (stem if count == 1 else f"{stem}-{count}"))
    return dirs


LOCKS = []     # the output folders, open and locked until the process ends
WRITTEN = []    # the method folders this process has written


def check_output_dir(directory: Path) -> None:
    """Refuse, before any work, a folder that is not one, cannot be written, or is being
    written by another aej-run (each run holds an advisory lock on the folder itself, so
    that nothing is left in it)."""
    if directory.exists() and not directory.is_dir():
        raise SpecError(f"--out {directory}: exists and is not a directory")
    check = directory / f".aej-write-check-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with atomic_file(check):
            pass
        check.unlink()
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        raise SpecError(f"--out {directory}: cannot write there ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise SpecError(f"--out {directory}: another aej-run is writing there; wait for it "
                        f"or choose another folder") from None
    LOCKS.append(fd)
