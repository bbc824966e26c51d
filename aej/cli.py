"""``aej-run``: follow task paths with the extended-Jacobian methods.

Examples:
  aej-run tasks/paper_test1.yaml                       # the task's own method
  aej-run tasks/paper_test1.yaml tasks/paper_test2.yaml --method fixed,adaptive-grid
  aej-run tasks/paper_test2.yaml --method fixed --out results/circle
  aej-run ci-map planar_4p --at d1=-0.74,d3=2,d4=1,d6=2 --step 0.05
  aej-run options                                      # every solver option, documented
  aej-run paper --out results                          # the paper's case study (below)

Writes DIR/<method>/summary.json, trajectory.csv and PNG plots per method (DIR is
--out, or results/<task>; with several tasks DIR/<task>/<method>), and prints
the methods side by side. Exit codes: 0 every point solved, 1 a path stopped
at a point it could not solve (what was solved is written; --allow-incomplete
makes this 0), 2 invalid input, 3 an output file could not be written (a full disk,
a folder in the way; what was written before it is complete), 130 interrupted (what
was solved is written).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import secrets
import re
import sys
import time
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from . import parallel, reach, render, signals, speeds, timing
from .api import check_methods, solve_checked, start_posture
from .atomic import atomic_file, write_text
from .conditioning import ci_of
from .errors import AejError, OutputError, SpecError
from .files import read_regular
from .kernels import compile as kernel_compile
from .grid import NEAR_SINGULAR_CI, best_ci_at, grid_values
from .methods import SolverSettings, method_class, method_names, option_sections
from .model import load_model
from .options import describe
from .resources import tasks_dir
from .report import comparison_cells, html_report, to_json, write_run, write_timed_csv
from .start import check_search
from .tasks import load_task, parse_methods


def _run_parser():
    p = argparse.ArgumentParser(
        prog="aej-run", description="Follow task paths with the adaptive extended Jacobian.",
        epilog=__doc__.split("\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("tasks", nargs="+", type=Path, help="task YAML files")
    p.add_argument("--method", default=None,
                   help=f"comma-separated methods (default: the task's); one of "
                        f"{', '.join(method_names())}")
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--animate", action="store_true",
                   help="also write animation.gif per method: the mechanism moving along the path")
    p.add_argument("--quiet", action="store_true", help="no progress bar or table")
    p.add_argument("--allow-incomplete", action="store_true",
                   help="exit 0 even when a method stops at a point it cannot solve (the table "
                        "and summary.json still report it); for comparison runs")
    p.add_argument("--reach", action="store_true",
                   help="first check which targets can be reached inside the joint limits at "
                        "all (a bounded multi-start search per target); prints the points out "
                        "of reach and writes reach.json")
    p.add_argument("--timed", action="store_true",
                   help="also write timed.csv per method: the shortest timing of the solved "
                        "joint path within the robot's velocity (and acceleration) limits, by "
                        "TOPP-RA (pip install 'aej[timing]')")
    p.add_argument("--generated", type=Path, default=None,
                   help="directory of generated models (default: the project's generated/)")
    p.add_argument("--parallel", action="store_true",
                   help="run the task files in parallel through Dask (fixed-search always "
                        "runs its candidates through Dask)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use the Dask cluster at ADDRESS (default: a local cluster); its "
                        "workers must see the same files")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local Dask cluster (default: the cores)")
    return p


class _Progress:
    """A tqdm bar on a terminal. Elsewhere (a log, a pipe) plain lines: one when the points
    start, one every ``LOG_EVERY_S`` seconds of a long run, and the end line."""

    LOG_EVERY_S = 30.0

    def __init__(self, label, total, quiet):
        self.bar = None
        self.label = label
        self.quiet = quiet
        self.total = total
        self.solved = 0
        self.started = self.logged = None   # when the points started; the last plain line
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=label, unit="pt", leave=False, mininterval=0.2)

    def building(self, name, level, upgrade):
        """A kernel's build starts (seconds, once: it is cached)."""
        if self.quiet:
            return
        line = f"{self.label}: {_build_line(name, level, upgrade)}"
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def setup(self, figures, builds=()):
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

    def close(self, result):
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


def run_task(task_path, methods, out_dir, figures=True, quiet=False, generated=None,
             animate=False, drawer=None, reach=False, timed=False):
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
        progress = _Progress(f"{task.name} {name}", len(path.targets), quiet)
        kernel_compile.ON_BUILD = progress.building
        try:
            result = solve_checked(task, name, path, start, progress)
        except KeyboardInterrupt:   # before the first point (building kernels, say)
            interrupted = True
            break
        finally:
            kernel_compile.ON_BUILD = None
        progress.close(result)
        summary = result.summary
        run_dir = out_dir / name
        timed_run = _timed(task, name, model, result, quiet) if timed else None
        with signals.deferred():
            write_run(run_dir, result)
            if timed_run is not None:
                write_timed_csv(run_dir / "timed.csv", timed_run, model.joints)
        _WRITTEN.append(run_dir)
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
        print(f"{task.name} {name}: ran the path {len(again) + 1} times after a stop at the "
              f"joint limits (adaptive: a wider near-limit barrier each time); kept the run "
              f"that got furthest ({result.solved} points), the others stopped at {stops}")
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
    timed_run = timing.timed_path(model, result.joints)
    result.summary["timed"] = timed_run.record()
    if not quiet:
        acceleration = (f", accelerations up to {timed_run.acceleration_ratio:.3g} of their "
                        f"limits" if timed_run.acceleration_ratio is not None
                        else "; the robot file gives no acceleration_limits")
        print(f"{task.name} {name}: timed.csv: {timed_run.duration:.4g} s within the joint "
              f"limits (speeds up to {timed_run.speed_ratio:.3g} of their limits"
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
        kernel_compile.ON_BUILD = lambda name, level, upgrade: print(
            f"{task.name}: {_build_line(name, level, upgrade)}", file=sys.stderr)
    try:
        kernel_compile.prebuild(functions, task.settings.compile, task.settings.compile_wait)
    finally:
        kernel_compile.ON_BUILD = None


def _finish_builds(quiet):
    """The kernel builds still running once every run is written finish before aej-run
    exits, so that the next run starts compiled; an interrupt stops them (the runs are
    written: a later run builds them)."""
    left = kernel_compile.pending()
    if not left:
        return
    if not quiet:
        print(f"aej-run: every run is written; finishing {len(left)} kernel build(s) for later "
              f"runs ({', '.join(b.name for b in left)}; Ctrl-C skips them)", file=sys.stderr)
    started = time.perf_counter()
    try:
        kernel_compile.wait_all(left)
    except KeyboardInterrupt:
        print("aej-run: kernel builds stopped; a later run builds them", file=sys.stderr)
        return
    if not quiet:
        print(f"aej-run: kernels built and cached in {time.perf_counter() - started:.1f} s more",
              file=sys.stderr)


def _run_task_quietly(task_path, methods, out_dir, figures, generated, reach=False,
                      timed=False):
    """A task as one Dask job: outputs written by the worker, the table returned (the
    worker's kernel builds finished first)."""
    outcome = run_task(Path(task_path), methods, Path(out_dir), figures, True, generated,
                       reach=reach, timed=timed)
    kernel_compile.wait_all(kernel_compile.pending())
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


def output_dirs(tasks, out):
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


_LOCKS = []     # the output folders, open and locked until the process ends
_WRITTEN = []    # the method folders this process has written


def check_output_dir(directory):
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
    _LOCKS.append(fd)


def run_main(argv):
    if parallel.importing_in_worker():      # the figures' or Dask's worker
        raise SpecError("called while a worker process imported the calling "
                        "script; call it under `if __name__ == \"__main__\":`")
    args = _run_parser().parse_args(argv)
    methods = parse_methods(args.method, lambda m: SpecError(f"--method: {m}")) if args.method else None
    for path in args.tasks:
        if not path.is_file():
            raise SpecError(f"{path}: no such task file")
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise SpecError(f"--workers: {args.workers}; give 1 to {MAX_WORKERS} (four per core)")
    parallel.configure(args.scheduler, args.workers)
    if args.scheduler:
        parallel.client()          # an unreachable scheduler is refused before any work
    dirs = output_dirs(args.tasks, args.out)
    for directory in dirs:
        check_output_dir(directory)

    code = 0
    if args.parallel and len(args.tasks) > 1:
        # Check every file up front, so that a mistake is reported before any work.
        for path in args.tasks:
            load_task(path)
        client = parallel.client()
        futures = [client.submit(_run_task_quietly, str(path.resolve()), methods,
                                 str(directory.resolve()), not args.no_plots,
                                 str(args.generated) if args.generated else None, args.reach,
                                 args.timed, pure=False)
                   for path, directory in zip(args.tasks, dirs)]
        outcomes = client.gather(futures)
    else:
        outcomes = []
        # Figures drawn beside the points where there are enough runs to draw.
        runs = len(args.tasks) * len(methods or [None])
        drawer = render.Figures() if not args.no_plots and runs >= render.MIN_RUNS else None
        if drawer is not None:
            drawer.start()
        try:
            for path, directory in zip(args.tasks, dirs):
                outcomes.append(run_task(path, methods, directory, not args.no_plots,
                                         args.quiet, args.generated, args.animate, drawer,
                                         args.reach, args.timed))
                if outcomes[-1][1]:
                    break
        except BaseException:
            if drawer is not None:
                drawer.stop()
            raise
        if drawer is not None:
            drawer.close()
    for summaries, interrupted, table in outcomes:
        if args.parallel and len(args.tasks) > 1 and not args.quiet:
            print(table)
            print()
        if interrupted:
            print("aej-run: interrupted; the points solved so far are written", file=sys.stderr)
            return signals.exit_code()
        if any(not s["complete"] for s in summaries) and not args.allow_incomplete:
            code = 1
    _finish_builds(args.quiet)
    return code


def _assignments(text, names, option):
    values = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise SpecError(f"{option}: expected name=value pairs with names from "
                            f"{', '.join(names)}, got {part!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise SpecError(f"{option}: {key}: {value!r} is not a number") from None
        if not np.isfinite(values[key]):
            raise SpecError(f"{option}: {key}: {value!r} is not a finite number")
    return values


def ci_map_main(argv):
    p = argparse.ArgumentParser(
        prog="aej-run ci-map",
        description="CI over the coefficient box at one posture (the paper's Fig. 1).",
        epilog="example: aej-run ci-map planar_4p --at d1=-0.74,d3=2,d4=1,d6=2 --step 0.05")
    p.add_argument("robot", help="robot name or robot YAML file")
    p.add_argument("--at", required=True, help="the posture: every joint as name=value, comma-separated")
    p.add_argument("--x", default=None, help="task position guess, for robots with no forward map")
    p.add_argument("--coefficients", default=None,
                   help="the one or two coefficients to vary (others at their fixed values)")
    p.add_argument("--step", type=float, default=0.05, help="grid step (default 0.05)")
    p.add_argument("--out", type=Path, default=Path("results/ci_map"), help="output directory")
    p.add_argument("--generated", type=Path, default=None)
    args = p.parse_args(argv)
    model = load_model(args.robot, args.generated)
    at = _assignments(args.at, model.joints, "--at")
    missing = [j for j in model.joints if j not in at]
    if missing:
        raise SpecError(f"--at: give every joint; missing {', '.join(missing)}")
    q = np.array([at[j] for j in model.joints])
    names = [c.name for c in model.coefficients]
    chosen = names[:2] if args.coefficients is None else [
        c.strip() for c in args.coefficients.split(",") if c.strip()]
    if not 1 <= len(chosen) <= 2 or any(c not in names for c in chosen):
        raise SpecError(f"--coefficients: name one or two of {', '.join(names)}")
    if not args.step > 0:
        raise SpecError("--step: must be a positive number")
    guess = None
    if args.x is not None:
        xs = _assignments(args.x, model.task, "--x")
        guess = np.array([xs.get(t, 0.0) for t in model.task])
    elif not model.has_forward:
        raise SpecError(f"{model.name} has no forward map: give --x with a task position guess")
    x = model.task_position(q, guess)
    if not np.all(np.isfinite(x)):
        raise SpecError(f"--at: the posture has no real task position (x = {x})")
    index = [names.index(c) for c in chosen]
    axes = [grid_values(model.coefficients[i].low, model.coefficients[i].high, args.step)
            for i in index]
    mesh = np.meshgrid(*axes, indexing="ij")
    f = np.tile(model.fixed_coefficients(), (mesh[0].size, 1))
    for k, i in enumerate(index):
        f[:, i] = mesh[k].ravel()
    _, J_q, rows = model.linearize(x, q)
    ci = ci_of(model, J_q, rows, f).reshape(mesh[0].shape)
    best = np.unravel_index(int(np.argmax(ci)), ci.shape)
    best_values = [axes[k][best[k]] for k in range(len(index))] + [float(ci[best])]
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [",".join(chosen + ["ci"])]
    lines += [",".join(repr(float(v)) for v in list(f[k, index]) + [ci.ravel()[k]])
              for k in range(f.shape[0])]
    write_text(args.out / "ci_map.csv", "\n".join(lines) + "\n")
    posture = ", ".join(f"{j}={v:g}" for j, v in zip(model.joints, q))
    from . import plots

    fig, ax = plots.figure(1, 1, (6.5, 5.2))
    plots.plot_ci_map(chosen, axes, ci, best_values, ax[0, 0])
    ax[0, 0].set_title(f"{model.name}: CI at {posture}", parse_math=False)
    plots.save(fig, args.out / "ci_map.png")
    where = ", ".join(f"{c}={v:g}" for c, v in zip(chosen, best_values))
    print(f"{model.name} at {posture}: max CI {best_values[-1]:.6g} at {where} "
          f"(step {args.step:g}); min CI {float(ci.min()):.3g}")
    print(f"wrote {args.out / 'ci_map.png'} and {args.out / 'ci_map.csv'}")
    return 0


def options_main(argv):
    """Every solver option a task file may set, from its declaration."""
    argparse.ArgumentParser(prog="aej-run options", description=options_main.__doc__).parse_args(argv)
    print("solver:")
    for line in describe(SolverSettings):
        print(f"  {line}")
    for key, cls in option_sections().items():
        print(f"solver.{key}:")
        for line in describe(cls):
            print(f"  {line}")
    return 0


PAPER_TASKS = ("paper_test1", "paper_test2", "paper_test1_auto", "paper_test2_auto")
PAPER_METHODS = "fixed,adaptive-grid,adaptive,optimal"


def paper_main(argv):
    """The paper's case study: its two tests (the rectangle sweep, twelve laps of the
    circle), from Fig. 4's start posture and from a searched one, each with the classic
    fixed coefficients, the paper's adaptive grid search, adaptive and optimal. The tables
    print with the paper's figures beside; every run's files, figures and a report.html per
    task are written under DIR/<task>/. Exits 0 when every run is written, though fixed and
    the paper's grid search stop early on these paths (that is the paper's comparison)."""
    p = argparse.ArgumentParser(prog="aej-run paper", description=paper_main.__doc__)
    p.add_argument("--out", type=Path, default=Path("results"),
                   help="output directory (default: results)")
    p.add_argument("--method", default=PAPER_METHODS,
                   help=f"comma-separated methods (default: {PAPER_METHODS})")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar or table")
    args = p.parse_args(argv)
    tasks = [str(tasks_dir() / f"{name}.yaml") for name in PAPER_TASKS]
    return run_main(tasks + ["--method", args.method, "--out", str(args.out),
                             "--allow-incomplete"] + ["--no-plots"] * args.no_plots
                    + ["--quiet"] * args.quiet)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    text = str(message).strip().splitlines()
    print(f"aej-run: warning: {text[0] if text else category.__name__}", file=sys.stderr)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    _WRITTEN.clear()
    signals.reset()
    signals.install()
    # Numerical trouble is detected and reported where it matters; no raw warning lines.
    warnings.showwarning = _one_line_warning
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    try:
        if argv and argv[0] == "ci-map":
            return ci_map_main(argv[1:])
        if argv and argv[0] == "options":
            return options_main(argv[1:])
        if argv and argv[0] == "paper":
            return paper_main(argv[1:])
        return run_main(argv)
    except AejError as exc:
        print(f"aej-run: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        # Writing the outputs failed (the inputs are read and checked before any work).
        where = exc.filename or "an output file"
        print(f"aej-run: cannot write {where}: {exc.strerror or exc}; the files written "
              f"before it are complete", file=sys.stderr)
        return OutputError.exit_code
    except KeyboardInterrupt:
        print("aej-run: interrupted; the runs solved so far are written" if _WRITTEN else
              "aej-run: interrupted before anything was solved", file=sys.stderr)
        return signals.exit_code()
    finally:
        kernel_compile.stop_builds()        # after an error or an interrupt: none left running


if __name__ == "__main__":
    sys.exit(main())
