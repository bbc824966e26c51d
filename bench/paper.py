"""Benchmark: the paper's two tests, repeatability, latency, cost, and the optimum.

    python bench/paper.py              # the tables of docs/results/paper.md (about fifteen minutes)
    python bench/paper.py --quick      # fewer repeats and starts, no 0.05-step grid
    python bench/paper.py --scaling    # also time against the number of coefficients
    python bench/paper.py --optimal-starts   # also optimal from the seeded starts
    python bench/paper.py --page docs/results/paper-table.md   # also write the docs page

Prints markdown tables, every figure measured in this one process:
1. per test and method: hold (position or velocity level), points solved, GCI, CI min, the
   task GCI and task CI min (the robot's own task Jacobian's), the largest joint
   difference at equal targets in the last period and where the joints settle,
   the largest joint step and joint value, time per point (median of --repeats
   runs) beside the paper's, and GCI as a fraction of the optimum's (optimal also
   with grid_warm_start, a second program from adaptive-grid's solution);
2. adaptive (as the tasks steer it, eliminated at speed 10; with the package
   defaults, the task Jacobian at speed 2; with the earlier defaults, extended at speed 1;
   and with steer: false) from seeded starts d1 = 1.065 +- 0.05, d4 = 0 +- 0.05
   (--starts of them): min, median and max of GCI and of the last period's
   drift, how many settle within two laps, the largest joint step against the
   first lap's, the largest joint value;
3. adaptive one point per call, as a control loop calls it: median, 99th
   percentile and worst time of a point (its least over three identical runs),
   and the raw worst;
4. cost: adaptive against adaptive-grid (one run of each a round, back to back;
   the median of the rounds' ratios, and their range) and against pinv on every
   shipped robot task with at most 6 coefficients;
5. adaptive's steering measure and speed (steer_measure, steer_speed) on every
   shipped task whose robot eliminates joints;
6. the paper's robot given Fig. 4's stroke (d3, d6 in [0, 2]) as joint limits:
   adaptive from the seeded starts, its self-motion steered by the limits or not
   (steer_limits), optimal, and adaptive from the searched start;
7. optimal: time and GCI against the number of points on the paper's circle.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from aej.methods.adaptive import Adaptive, AdaptiveOptions  # noqa: E402
from aej.methods.optimal import OptimalOptions  # noqa: E402
from aej.paths import circle  # noqa: E402
from page import page  # noqa: E402

PAPER_US = {("paper_test1", "fixed"): 400.0, ("paper_test1", "adaptive"): 11250.0,
            ("paper_test2", "fixed"): 350.0, ("paper_test2", "adaptive"): 1000.0}
PAPER_GCI = {("paper_test1", "fixed"): 0.35276, ("paper_test1", "adaptive"): 0.98313,
             ("paper_test2", "fixed"): 0.30633, ("paper_test2", "adaptive"): 0.99978}


def task(name):
    return aej.load_task(ROOT / "tasks" / f"{name}.yaml")


def searching(t):
    """The task with adaptive's search (steer: false) instead of its default steering."""
    options = dict(t.settings.method_options, adaptive=AdaptiveOptions(steer=False))
    return t.with_settings(method_options=options)


def steered_by(measure, speed, limits=False):
    """The change of a task to adaptive's steering with another measure, speed and limits."""
    def change(t):
        chosen = AdaptiveOptions(steer_measure=measure, steer_speed=speed, steer_limits=limits)
        return t.with_settings(method_options=dict(t.settings.method_options, adaptive=chosen))
    return change


# The paper's task files steer adaptive by eliminated at speed 10; the package defaults
# climb the robot's task Jacobian at speed 2 on the paper's robot (its constraint rows depend
# on the posture), where they were extended at speed 1 before.
MODES = (("adaptive (the tasks' steering: eliminated, speed 10)", lambda t: t),
         ("adaptive, the package defaults (task, speed 2)", steered_by("task", 2.0)),
         ("adaptive, the earlier defaults (extended, speed 1)", steered_by("extended", 1.0)),
         ("adaptive, steer: false", searching))


def second_warm_start(t):
    """The task with optimal also solved from adaptive-grid's solution."""
    options = dict(t.settings.method_options, optimal=OptimalOptions(grid_warm_start=True))
    return t.with_settings(method_options=options)


def warm(t, method):
    """One run with the kernels built before its first point (``compile_wait``): the runs
    timed after it find them in the cache, and none of their points runs interpreted."""
    aej.solve(t.with_settings(compile_wait=True), method)


def timed(t, method, repeats, start=None):
    """(result of the last run, median seconds per solved point)."""
    start = start or aej.start_posture(t)
    times, result = [], None
    for _ in range(repeats):
        result = aej.solve(t, method, start)
        times.append(result.elapsed_s / max(result.solved, 1))
    return result, float(np.median(times))


def drift(result):
    c = result.summary.get("cyclicity")
    if not c:
        return "-", "-"
    settled = c["transient_points"]
    return f"{c['last_period']:.1e}", ("never" if settled is None else str(settled))


def paper_tables(repeats, quick):
    rows = {}
    for name in ("paper_test1", "paper_test2"):
        base = task(name)
        runs = [("fixed (Eq. 4)", "fixed", base.with_settings(hold="velocity"), repeats, "fixed"),
                ("fixed", "fixed", base, repeats, None),
                ("adaptive-grid, step 0.5 (the paper's algorithm)", "adaptive-grid", base,
                 max(1, repeats // 3), "adaptive"),
                ("adaptive (eliminated, speed 10)", "adaptive", base, repeats, None),
                ("adaptive, the package defaults (task, speed 2)", "adaptive",
                 steered_by("task", 2.0)(base), repeats, None),
                ("adaptive, the earlier defaults (extended, speed 1)", "adaptive",
                 steered_by("extended", 1.0)(base), repeats, None),
                ("adaptive, steer: false (search and lookahead)", "adaptive", searching(base),
                 repeats, None),
                ("optimal", "optimal", base, 1, None)]
        if not quick:
            runs.insert(3, ("adaptive-grid, step 0.05", "adaptive-grid",
                            base.with_settings(grid_step=0.05), 1, None))
            runs.append(("optimal, grid_warm_start", "optimal", second_warm_start(base), 1,
                         None))
        results = []
        for label, method, t, count, paper in runs:
            warm(t, method) if method != "optimal" else None
            result, per_point = timed(t, method, count)
            results.append((label, method, result, per_point, paper))
        for mode, change in MODES:
            searched = change(task(f"{name}_auto"))
            start, posture = searched_start(searched)
            result, per_point = timed(searched, "adaptive", repeats, start)
            results.append((f"{mode}, searched start ({posture})", "adaptive", result,
                            per_point, None))
        best = next(r.gci for label, _, r, _, _ in results if label == "optimal")
        print(f"\n### {name} ({len(base.path(base.model()).targets)} points, from Fig. 4's "
              f"posture unless marked)\n")
        print("| method | hold | solved | GCI | GCI / optimal | CI min | task GCI (min) "
              "| drift, last period | settled from point | max joint step | max abs joint "
              "| us/point | paper us/point | paper / ours |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for label, method, result, per_point, paper in results:
            steps = np.abs(np.diff(result.joints, axis=0)).max() if result.solved > 1 else 0.0
            d, settled = drift(result)
            us = per_point * 1e6
            ref = PAPER_US.get((name, paper))
            gci = f"{result.gci:.4f}" if result.gci is not None else "-"
            if paper:
                gci += f" (paper: {PAPER_GCI[(name, paper)]})"
            print(f"| {label} | {result.summary['hold'] or '-'} | {result.solved}/"
                  f"{len(result.targets)} | {gci} | "
                  f"{(result.gci or 0) / best:.4f} | {result.ci.min():.3f} | "
                  f"{result.summary['task_gci']:.3f} ({result.summary['task_ci_min']:.3f}) | "
                  f"{d} | {settled} | "
                  f"{steps:.3f} | {np.abs(result.joints).max():.2f} | {us:.1f} | {ref or '-'} | "
                  f"{f'{ref / us:.0f}x' if ref else '-'} |")
        rows[name] = results
    return rows


def searched_start(t):
    """A task's searched start (``aej.start_posture``) and its searched joints as text."""
    start = aej.start_posture(t)
    posture = ", ".join(f"{j} = {v:.3g}" for j, v in zip(t.model().joints, start.q)
                        if j in t.initial)
    return start, posture


def seeded_starts(count, seed=2024):
    rng = np.random.default_rng(seed)
    return [(1.065 + rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)) for _ in range(count)]


def spread_row(base, count):
    """adaptive on ``base`` from the seeded starts: the cells of a spread table's row."""
    path = base.path(base.model())
    gci, drifts, complete, settled, jumps, us, reach, outside = [], [], 0, 0, [], [], [], []
    for d1, d4 in seeded_starts(count):
        result = aej.solve(base.with_initial({"d1": d1, "d4": d4}), "adaptive")
        complete += result.complete
        gci.append(np.sum(result.ci) / len(result.targets))
        us.append(1e6 * result.elapsed_s / max(result.solved, 1))
        reach.append(np.abs(result.joints).max())
        outside.append((result.summary.get("limit_violations") or {}).get("points", 0))
        c = result.summary.get("cyclicity")
        if c:
            drifts.append(c["last_period"])
            settled += c["transient_points"] is not None and \
                c["transient_points"] <= 2 * path.lap
            steps = np.abs(np.diff(result.joints, axis=0)).max(axis=1)
            jumps.append(steps.max() / steps[:int(np.ceil(path.lap))].max())
    gci = np.array(gci)
    d = (f"{min(drifts):.1e} / {np.median(drifts):.1e} / {max(drifts):.1e}" if drifts
         else "- (no period)")
    return {"solved": f"{complete}/{count}", "gci": f"{gci.min():.4f} | {np.median(gci):.4f} | "
            f"{gci.max():.4f} | {gci.max() - gci.min():.4f}", "drift": d,
            "settled": f"{settled}/{count}" if drifts else "-",
            "jump": f"{max(jumps):.2f}" if jumps else "-", "reach": f"{max(reach):.2f}",
            "outside": str(max(outside)), "us": f"{np.median(us):.1f}"}


def spread(count):
    print(f"\n### adaptive from {count} seeded starts, d1 = 1.065 +- 0.05, d4 = 0 +- 0.05\n")
    print("| test | method | every point solved | GCI min | GCI median | GCI max | spread | "
          "drift (last period) min / median / max | settled within two laps | "
          "largest step / first lap's (max) | max abs joint (max) | us/point (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in ("paper_test2", "paper_test1"):
        for mode, change in MODES:
            r = spread_row(change(task(name)), count)
            print(f"| {name} | {mode} | {r['solved']} | {r['gci']} | {r['drift']} | "
                  f"{r['settled']} | {r['jump']} | {r['reach']} | {r['us']} |", flush=True)


def bounded_robot(directory):
    """The paper's robot given Fig. 4's stroke, d3, d6 in [0, 2], as joint limits (the paper
    states none), generated into ``directory``."""
    from codegen import cli as gen_cli

    text = (ROOT / "robots" / "planar_4p.yaml").read_text().replace(
        "name: planar_4p", "name: planar_4p_bounded")
    robot = Path(directory) / "planar_4p_bounded.yaml"
    robot.write_text(text + "limits:\n  d3: [0, 2]\n  d6: [0, 2]\n")
    if gen_cli.main([str(robot), "--out", str(Path(directory) / "generated")]) != 0:
        raise SystemExit("the bounded robot did not generate")
    return aej.load_robot(str(robot), Path(directory) / "generated")


def on_robot(model, t):
    """The task ``t`` on another robot of the same joints and task coordinates."""
    search = t.initial_search_field.value if t.initial_search_field.present else None
    return aej.Task(model, path=t.path_field.value, initial=dict(t.initial), solver=t.settings,
                    name=t.name, initial_search=search)


BOUNDED_MODES = (("adaptive, the package defaults", steered_by("task", 2.0)),
                 ("adaptive, the earlier defaults", steered_by("extended", 1.0)),
                 ("adaptive, steer_limits: true", steered_by("extended", 1.0, True)),
                 ("adaptive, steer_measure: eliminated, steer_limits: true",
                  steered_by("eliminated", 1.0, True)),
                 ("adaptive, steer_measure: eliminated, steer_speed: 10",
                  steered_by("eliminated", 10.0)),
                 ("adaptive, steer_measure: eliminated, steer_speed: 10, steer_limits: true",
                  steered_by("eliminated", 10.0, True)))


def bounded_spread(count):
    """The seeded starts on the paper's robot with Fig. 4's stroke as limits, and optimal."""
    import tempfile

    print(f"\n### the paper's robot with d3, d6 in [0, 2] as joint limits: adaptive from "
          f"{count} seeded starts, d1 = 1.065 +- 0.05, d4 = 0 +- 0.05; optimal from Fig. 4's "
          f"posture; adaptive from the start searched in the task's box (initial: auto)\n")
    print("| test | method | every point solved | GCI min | GCI median | GCI max | spread | "
          "drift (last period) min / median / max | settled within two laps | "
          "largest step / first lap's (max) | max abs joint (max) | "
          "points outside the limits (max) | us/point (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as directory:
        model = bounded_robot(directory)
        for name in ("paper_test2", "paper_test1"):
            for mode, change in BOUNDED_MODES:
                r = spread_row(change(on_robot(model, task(name))), count)
                print(f"| {name} | {mode} | {r['solved']} | {r['gci']} | {r['drift']} | "
                      f"{r['settled']} | {r['jump']} | {r['reach']} | {r['outside']} | "
                      f"{r['us']} |", flush=True)
            single = [("optimal", "optimal", on_robot(model, task(name)), None)]
            for mode, change in (BOUNDED_MODES[0], BOUNDED_MODES[-1]):
                searched = change(on_robot(model, task(f"{name}_auto")))
                start, posture = searched_start(searched)
                single.append((f"{mode}, searched start ({posture})", "adaptive", searched,
                               start))
            for label, method, t, start in single:
                result = aej.solve(t, method, start)
                outside = (result.summary.get("limit_violations") or {}).get("points", 0)
                drifted, settled = drift(result)
                print(f"| {name} | {label} | {result.solved}/{len(result.targets)} | "
                      f"{result.gci:.4f} | - | - | - | {drifted} | {settled} | - | "
                      f"{np.abs(result.joints).max():.2f} | {outside} | "
                      f"{1e6 * result.elapsed_s / max(result.solved, 1):.0f} |", flush=True)


def optimal_spread(count):
    """optimal from the seeded starts: the whole-path reference for the spread table."""
    print(f"\n### optimal from {count} seeded starts, d1 = 1.065 +- 0.05, d4 = 0 +- 0.05\n")
    print("| test | every point solved | IPOPT solved (not a stall, not a retry) | GCI min | "
          "GCI median | GCI max | spread | drift (last period) max | "
          "s per run min / median / max |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ("paper_test2", "paper_test1"):
        base = task(name)
        gci, drifts, complete, seconds, converged = [], [], 0, [], 0
        for d1, d4 in seeded_starts(count):
            result = aej.solve(base.with_initial({"d1": d1, "d4": d4}), "optimal")
            complete += result.complete
            o = result.summary["optimal"]
            converged += (o.get("status") in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
                          and not any(key in o for key in ("first_initialization", "free_start",
                                                           "task_steering_warm_start")))
            gci.append(np.sum(result.ci) / len(result.targets))
            seconds.append(result.elapsed_s)
            c = result.summary.get("cyclicity")
            if c:
                drifts.append(c["last_period"])
        gci = np.array(gci)
        d = f"{max(drifts):.1e}" if drifts else "- (no period)"
        print(f"| {name} | {complete}/{count} | {converged}/{count} | {gci.min():.4f} | "
              f"{np.median(gci):.4f} | {gci.max():.4f} | {gci.max() - gci.min():.4f} | {d} | "
              f"{min(seconds):.1f} / {np.median(seconds):.1f} / {max(seconds):.1f} |", flush=True)


def control_loop(t, mode_options):
    """Seconds of every point solved one per call, as a control loop calls the method."""
    model = t.model()
    path = t.path(model)
    q = aej.start_posture(t).q
    options = dataclasses.replace(mode_options, chunk=1)
    method = Adaptive.create(model, t.settings, options)
    method.begin(path.targets, q, path)
    f, x = model.fixed_coefficients(), model.task_position(q)
    times, ci = [], []
    for k in range(len(path.targets)):
        start = time.perf_counter()
        try:
            point = method.solve_points(q, x, k, f)[0]
        except aej.PointFailure:
            break                   # the run stops there, as aej.solve's would
        times.append(time.perf_counter() - start)
        q, x, f = point.q, point.x, point.f
        ci.append(point.ci)
    return np.array(times), float(np.mean(ci))


def latency(runs=3):
    print(f"\n### adaptive one point per call ({runs} identical runs; a point's time is its "
          f"least over the runs, which leaves out the machine's own interruptions; the raw "
          f"worst is the largest single time seen)\n")
    print("| test | method | median us | 99th percentile us | worst us | worst at point | "
          "raw worst us | GCI |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (mode, change) in [(n, m) for n in ("paper_test1", "paper_test2") for m in MODES]:
        t = change(task(name))
        measured = [control_loop(t, t.settings.options_for(Adaptive)) for _ in range(runs)]
        solved = min(len(m[0]) for m in measured)
        us = np.min([m[0][:solved] for m in measured], axis=0) * 1e6
        raw = max(m[0].max() for m in measured) * 1e6
        stopped = "" if solved == len(t.path(t.model()).targets) else f" (stops at point {solved})"
        print(f"| {name} | {mode}{stopped} | {np.median(us):.1f} | {np.percentile(us, 99):.1f} | "
              f"{us.max():.1f} | {int(np.argmax(us))} | {raw:.1f} | {measured[0][1]:.4f} |",
              flush=True)


def cost(paper_rows, repeats):
    print("\n### cost per point\n")
    print("| task | coefficients | adaptive us/point (GCI) | steer: false us/point (GCI) | "
          "other | other us/point (GCI) | adaptive / other | steer: false / other |")
    print("|---|---|---|---|---|---|---|---|")
    ratios = {}
    for name, results in paper_rows.items():
        b = next((r, pp) for label, m, r, pp, _ in results if label.startswith("adaptive, steer")
                 and "searched" not in label)
        t = task(name)
        (a, ta), (g, tg), ratio = side_by_side(t, ("adaptive", "adaptive-grid"), repeats)
        ratios[name] = ratio
        print(f"| {name} | 2 | {ta * 1e6:.1f} ({a.gci:.3f}) | {b[1] * 1e6:.1f} "
              f"({b[0].gci:.3f}) | adaptive-grid (step 0.5) | {tg * 1e6:.1f} ({g.gci:.3f}) | "
              f"{np.median(ratio):.0f}x faster | {tg / b[1]:.0f}x faster |")
    for path in sorted((ROOT / "tasks").glob("*.yaml")):
        t = aej.load_task(path)
        if path.stem.startswith("paper") or t.model().p > 6:
            continue
        runs = {}
        for label, method, variant in (("adaptive", "adaptive", t),
                                       ("search", "adaptive", searching(t)),
                                       ("pinv", "pinv", t)):
            warm(variant, method)
            runs[label] = timed(variant, method, repeats)
        (a, ta), (b, tb), (p, tp) = runs["adaptive"], runs["search"], runs["pinv"]
        print(f"| {path.stem} | {t.model().p} | {ta * 1e6:.1f} ({a.gci:.3f}) | {tb * 1e6:.1f} "
              f"({b.gci:.3f}) | pinv | {tp * 1e6:.1f} ({p.gci:.3f}) | {ta / tp:.1f}x | "
              f"{tb / tp:.1f}x |", flush=True)
    print("\nadaptive-grid / adaptive, run by run (each round one run of each, back to back):")
    for name, ratio in ratios.items():
        print(f"- {name}: median {np.median(ratio):.0f}x, min {min(ratio):.0f}x, max "
              f"{max(ratio):.0f}x over {len(ratio)} rounds")


def side_by_side(t, methods, rounds):
    """Each method run once a round, back to back, so that both see the same machine:
    ((result, median s/point) per method, the per-round ratios of the second to the first)."""
    for method in methods:
        warm(t, method)
    start = aej.start_posture(t)
    times = {method: [] for method in methods}
    results = {}
    for _ in range(rounds):
        for method in methods:
            results[method] = aej.solve(t, method, start)
            times[method].append(results[method].elapsed_s / max(results[method].solved, 1))
    first, second = methods
    ratio = [b / a for a, b in zip(times[first], times[second])]
    return ([(results[m], float(np.median(times[m]))) for m in methods] + [ratio])


# (measure, speed); ("auto", None) is the package defaults, resolved from the robot's rows
STEERING = (("auto", None), ("extended", 1.0), ("extended", 10.0), ("eliminated", 1.0),
            ("eliminated", 10.0), ("task", 2.0))
STEERING_TASKS = ("paper_test1", "paper_test2", "panda_position_circle", "panda_pose_circle",
                  "planar_3r_circle", "planar_8r_circle")


def steering_table(repeats):
    """adaptive's steering measure and speed on every shipped task whose robot eliminates
    joints (the package defaults are the first row of each task, "auto" at the default
    speed; the paper's tasks steer by the last)."""
    print("\n### adaptive's steering: measure (steer_measure) and speed (steer_speed)\n")
    print("| task | steer_measure | steer_speed | solved | GCI | CI min | drift, last period | "
          "settled from point | max joint step | max abs joint | limit violations | "
          "us/point |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in STEERING_TASKS:
        for measure, speed in STEERING:
            t = steered_by(measure, speed)(task(name))
            warm(t, "adaptive")
            result, per_point = timed(t, "adaptive", repeats)
            d, settled = drift(result)
            steps = np.abs(np.diff(result.joints, axis=0)).max()
            violations = result.summary.get("limit_violations")
            shown = "default" if speed is None else f"{speed:g}"
            print(f"| {name} | {measure} | {shown} | {result.solved}/{len(result.targets)} | "
                  f"{result.gci:.4f} | {result.ci.min():.3f} | {d} | {settled} | {steps:.3f} | "
                  f"{np.abs(result.joints).max():.2f} | "
                  f"{violations['points'] if violations else '-'} | {per_point * 1e6:.1f} |",
                  flush=True)


def optimal_growth(sizes):
    print("\n### optimal on one lap of the paper's circle, one program over all its points "
          "(cyclic: false), against the number of points\n")
    print("| points | period | program variables | IPOPT iterations | IPOPT s | total s | GCI | "
          "drift, last period |")
    print("|---|---|---|---|---|---|---|---|")
    base = task("paper_test2")
    model = base.model()
    for points in sizes:
        t = aej.Task(model, path={"kind": "circle", "center": [0.5325, 0.8], "radius": 0.5,
                                  "laps": 1, "points": points}, initial={"d1": 1.065, "d4": 0.0},
                     solver={"optimal": {"cyclic": False}})
        start = time.perf_counter()
        result = aej.solve(t, "optimal")
        total = time.perf_counter() - start
        o = result.summary["optimal"]
        d, _ = drift(result)
        print(f"| {points} | {o.get('period')} | {o.get('variables')} | {o.get('iterations')} | "
              f"{o.get('solve_s', float('nan')):.2f} | {total:.2f} | {result.gci:.4f} | {d} |")


def scaling(repeats, sizes, points):
    print(f"\n### scaling: planar nR chains, circle of {points} points, p = n - 2\n")
    print("| n | p | adaptive us/point | GCI | steer: false us/point | GCI | pinv us/point |")
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        model = aej.load_robot(f"planar_{n}r")
        home = model.configurations["home"]
        center = model.task_position(home) - np.array([0.3, 0.0])
        t = aej.Task(model, targets=circle(center, 0.3, 1, points, (0, 1)),
                     initial=dict(zip(model.joints[:-2], home[:-2])))
        for variant, method in ((t, "adaptive"), (searching(t), "adaptive"), (t, "pinv")):
            warm(variant, method)
        a, ta = timed(t, "adaptive", repeats)
        b, tb = timed(searching(t), "adaptive", repeats)
        _, tp = timed(t, "pinv", repeats)
        print(f"| {n} | {model.p} | {ta * 1e6:.1f} | {a.gci:.4f} | {tb * 1e6:.1f} | {b.gci:.4f} | "
              f"{tp * 1e6:.1f} |", flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--starts", type=int, default=20)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--scaling", action="store_true")
    p.add_argument("--optimal-starts", action="store_true",
                   help="also optimal from the seeded starts (about 3 minutes more)")
    p.add_argument("--page", default=None, help="also write the tables as this docs page")
    args = p.parse_args()
    with page(args.page, "The paper's robot: every table of bench/paper.py"):
        run(args)


def run(args):
    repeats = 3 if args.quick else args.repeats
    rows = paper_tables(repeats, args.quick)
    spread(5 if args.quick else args.starts)
    if args.optimal_starts:
        optimal_spread(5 if args.quick else args.starts)
    steering_table(repeats)
    bounded_spread(5 if args.quick else args.starts)
    latency()
    cost(rows, repeats)
    optimal_growth([250, 500, 1000, 2000, 4000])
    if args.scaling:
        scaling(repeats, [4, 6, 8, 12, 16, 20], 500)


if __name__ == "__main__":
    main()
