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
import sys
import warnings
from pathlib import Path

import numpy as np

from . import parallel, render, signals
from .atomic import write_text
from .conditioning import ci_of
from .errors import AejError, OutputError, SpecError
from .kernels import compile as kernel_compile
from .grid import grid_values
from .methods import SolverSettings, method_names, option_sections
from .model import load_model
from .options import describe
from .resources import tasks_dir
from .runs import (MAX_WORKERS, WRITTEN, check_output_dir, finish_builds, output_dirs,
                   run_task, run_task_quietly)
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


def run_main(argv: list[str]) -> int:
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
        futures = [client.submit(run_task_quietly, str(path.resolve()), methods,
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
    finish_builds(args.quiet)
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


def ci_map_main(argv: list[str]) -> int:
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


def options_main(argv: list[str]) -> int:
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


def paper_main(argv: list[str]) -> int:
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    WRITTEN.clear()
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
        print("aej-run: interrupted; the runs solved so far are written" if WRITTEN else
              "aej-run: interrupted before anything was solved", file=sys.stderr)
        return signals.exit_code()
    finally:
        kernel_compile.stop_builds()        # after an error or an interrupt: none left running
        kernel_compile.optimize_none_later()


if __name__ == "__main__":
    sys.exit(main())
