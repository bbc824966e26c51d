"""The figure of the docs' front page: the CI along the paper's two tests, from Fig. 4's
posture, for fixed, the paper's grid search, adaptive and optimal.

    aej-run paper --out results          # the runs (about 3 minutes)
    python docs/make_figures.py --results results

It reads the runs back with aej.load_result and writes docs/figures/paper-ci.png.
"""

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import aej

METHODS = (("fixed", "fixed (1, -1)"), ("adaptive-grid", "adaptive-grid (the paper's)"),
           ("adaptive", "adaptive"), ("optimal", "optimal"))
TESTS = (("paper_test1", "Test 1: the rectangle, 1600 points"),
         ("paper_test2", "Test 2: twelve laps of the circle, 4000 points"))


def main(results, out):
    fig = Figure(figsize=(11, 4.4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (task, title) in zip(axes, TESTS):
        for method, label in METHODS:
            run = aej.load_result(Path(results) / task / method)
            gci = f"{run.gci:.3f}" if run.gci is not None else "-"
            ax.plot(np.arange(run.solved), run.ci, lw=0.9,
                    label=f"{label}: {run.solved} point{'s' * (run.solved != 1)}, GCI {gci}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("point")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    axes[0].set_ylabel("CI of S")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results", help="the output of aej-run paper")
    parser.add_argument("--out", default=str(Path(__file__).parent / "figures" / "paper-ci.png"))
    args = parser.parse_args()
    main(args.results, args.out)
