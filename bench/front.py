"""The front between the two measures on the paper's tests: S's GCI against the task GCI.

    python bench/front.py [--weights 0,0.25,0.5,0.75,1] [--figure docs/figures/front.png]
                          [--page docs/results/front.md]

On each of the paper's tests from Fig. 4's posture, ``optimal`` with the program's measure
(1 - w) mu(S) + w kappa_32(J_t) (``solver.optimal.task_weight``) for each weight w, each
solved from two warm starts (adaptive steered as the task files steer it, and as the package
defaults do) and the one with the higher mean measure kept: the front IPOPT finds between
the paper's measure (the CI of S, the extended Jacobian's) and the robot's own (the CI of its
task Jacobian J_x^-1 J_q). Beside it, each method as a user runs it: fixed, pinv, adaptive
with the task files' steering, with the package defaults, and with the defaults' earlier
steering (S and J_eq climbed at the target's pace); and adaptive's front, the points its
other steerings reach (``STEERINGS``: S and H_a with the task term weighed by
``steer_task_weight``, or the task term alone, at several speeds). Prints a table per test
and draws both tests in one figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from aej.methods.adaptive import Adaptive  # noqa: E402
from aej.methods.adaptive_options import AdaptiveOptions  # noqa: E402
from aej.methods.optimal import OptimalOptions  # noqa: E402
from page import page  # noqa: E402

TESTS = (("paper_test1", "the rectangle, 1600 points"),
         ("paper_test2", "twelve laps of the circle, 4000 points"))
EARLIER = {"steer_measure": "extended", "steer_speed": 1.0}
# adaptive's other steerings: (measure, the task term's weight, speed); interpreted kernels
# (the same answers as compiled ones, no builds for a one-off run).
STEERINGS = tuple(("eliminated", w, s) for w in (0.25, 0.5, 1.0) for s in (2.0, 3.0, 10.0)) + \
    tuple(("task", 1.0, s) for s in (1.0, 3.0, 10.0))


def _defaults(task):
    """The task with the task file's method options removed (the package defaults)."""
    return task.with_settings(method_options={})


def _point(result):
    s = result.summary
    return {"solved": f"{s['solved_points']}/{s['points']}",
            "gci": s.get("gci") if result.coefficients is not None else None,
            "task_gci": s["task_gci"], "task_ci_min": s.get("task_ci_min"),
            "complete": result.complete}


def methods(task):
    defaults = _defaults(task)
    runs = {
        "fixed": aej.solve(task, "fixed"),
        "pinv": aej.solve(task, "pinv"),
        "adaptive, the task file's steering": aej.solve(task, "adaptive"),
        "adaptive, the package defaults": aej.solve(defaults, "adaptive"),
        "adaptive, the defaults' earlier steering": aej.solve(
            defaults.with_settings(method_options={"adaptive": AdaptiveOptions(**EARLIER)}),
            "adaptive"),
    }
    return {name: _point(run) for name, run in runs.items()}


def steerings(task):
    """{(measure, weight, speed): point} of adaptive steered so, the rest the defaults."""
    defaults = _defaults(task).with_settings(compile=False)
    points = {}
    for measure, weight, speed in STEERINGS:
        options = AdaptiveOptions(steer_measure=measure, steer_task=True, steer_speed=speed,
                                  steer_task_weight=weight)
        result = aej.solve(defaults.with_settings(method_options={"adaptive": options}),
                           "adaptive")
        points[(measure, weight, speed)] = _point(result)
    return points


def front(task, weights):
    """{w: point} of optimal at each weight, the better of the two warm starts."""
    file_steering = task.settings.options_for(Adaptive)
    warm = {"the task file's steering": file_steering, "the package defaults": AdaptiveOptions()}
    points = {}
    for w in weights:
        best = None
        for label, adaptive in warm.items():
            options = {"adaptive": adaptive, "optimal": OptimalOptions(task_weight=w)}
            result = aej.solve(task.with_settings(method_options=options), "optimal")
            measure = result.summary["optimal"].get("mean_measure")
            if result.complete and measure is not None and (best is None or measure > best[0]):
                best = (measure, label, result)
        if best is not None:
            points[w] = {**_point(best[2]), "warm": best[1], "measure": best[0]}
    return points


def main(weights, figure):
    fig = Figure(figsize=(11, 4.6))
    axes = fig.subplots(1, 2)
    for ax, (name, title) in zip(axes, TESTS):
        task = aej.load_task(ROOT / "tasks" / f"{name}.yaml")
        shown = methods(task)
        optimum = front(task, weights)
        others = steerings(task)
        print(f"\n{name} ({title}), from Fig. 4's posture:\n")
        print("| run | solved | GCI of S | task GCI | task CI min |")
        print("|---|---|---|---|---|")
        for w, p in optimum.items():
            print(f"| optimal, w = {w:g} (from {p['warm']}) | {p['solved']} | {p['gci']:.4f} | "
                  f"{p['task_gci']:.4f} | {p['task_ci_min']:.4f} |")
        for label, p in shown.items():
            gci = "-" if p["gci"] is None else f"{p['gci']:.4f}"
            print(f"| {label} | {p['solved']} | {gci} | {p['task_gci']:.4f} | "
                  f"{p['task_ci_min']:.4f} |")
        for (measure, weight, speed), p in others.items():
            print(f"| adaptive, {measure}, task weight {weight:g}, speed {speed:g} | "
                  f"{p['solved']} | {p['gci']:.4f} | {p['task_gci']:.4f} | "
                  f"{p['task_ci_min']:.4f} |")
        xs = [p["gci"] for p in optimum.values()]
        ys = [p["task_gci"] for p in optimum.values()]
        ax.plot(xs, ys, "-o", color="0.3", label="optimal, (1 - w) S + w task, w = "
                + ", ".join(f"{w:g}" for w in optimum))
        whole = [p for p in others.values() if p["complete"]]
        ax.plot([p["gci"] for p in whole], [p["task_gci"] for p in whole], ".", color="0.55",
                markersize=7, label=f"adaptive, {len(whole)} other steerings (the table)")
        markers = {"fixed": "s", "adaptive, the task file's steering": "^",
                   "adaptive, the package defaults": "*",
                   "adaptive, the defaults' earlier steering": "v"}
        for label, p in shown.items():
            if p["gci"] is None:
                ax.axhline(p["task_gci"], linestyle="--", color="tab:red",
                           label=f"{label} (no S): task GCI {p['task_gci']:.3f}")
                continue
            ax.plot(p["gci"], p["task_gci"], markers[label], markersize=10 if "*" ==
                    markers[label] else 7, label=f"{label}"
                    + ("" if p["complete"] else f", stops ({p['solved']})"))
        ax.set_title(f"Test {1 if name.endswith('1') else 2}: {title}")
        ax.set_xlabel("GCI of S (the paper's measure)")
        ax.set_ylabel("task GCI (the robot's own)")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    if figure:
        fig.savefig(figure, dpi=120)
        print(f"\n![The front on both tests]({Path('../figures') / Path(figure).name})")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights", default="0,0.25,0.5,0.75,1")
    parser.add_argument("--figure", default=None, help="write the figure here (PNG)")
    parser.add_argument("--page", default=None, help="also write the tables as this docs page")
    args = parser.parse_args()
    with page(args.page, "The front between the two measures"):
        main([float(w) for w in args.weights.split(",")], args.figure)
