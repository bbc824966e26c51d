"""Figures in the manner of the paper's: joints, CI, coefficients, path, CI maps.

Every ``plot_*`` function draws into the matplotlib axes it is given (or, with
none, into a new pyplot figure) and never touches the backend, so it works in
a notebook as in a script. ``run_figures`` draws a run's four figures on
standalone ``Figure`` objects, and ``save`` writes one atomically as PNG; the
command-line tools use these, and need no display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .atomic import atomic_file
from .model import Model


class Run(Protocol):
    """What the plots read of a run: the fields of an ``aej.Result`` (``aej.solve``'s, or
    ``aej.load_result``'s with its ``robot`` model)."""

    robot: Model                       # the robot's model
    method: str                        # the method's name
    targets: np.ndarray                # (N, m) the path's targets
    joints: np.ndarray                 # (solved, n) the postures reached
    coefficients: np.ndarray | None    # (solved, p) the coefficients used, None without
    ci: np.ndarray                     # (solved,) the CI of the method's own matrix
    solved: int                        # points solved
    failure: dict | None               # where and why the run stopped, None if complete
    summary: dict                      # the run's summary (summary.json)


def _axes(ax, count=1, figsize=(8, 4), **kw):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    rows, cols = _grid(count) if count > 1 else (1, 1)
    _, axes = plt.subplots(rows, cols, figsize=figsize, squeeze=False, **kw)
    return axes.flat[0] if count == 1 else axes


def _grid(count):
    cols = min(count, 2 if count <= 4 else 4)
    rows = int(np.ceil(count / cols))
    return rows, cols


def figure(rows=1, cols=1, figsize=(8, 4), **kw):
    """A standalone figure (no pyplot, no backend) and its axes array."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, squeeze=False, **kw)


def save(fig, path):
    """Write ``fig`` as PNG at ``path``, atomically. At the figure's own size: a tight
    bounding box draws every figure twice, which was half of the paper's case study's
    time (68 figures, 0.57 s each; 0.26 s without)."""
    with atomic_file(path) as handle:
        fig.savefig(handle, dpi=110, format="png")


def plot_joints(result: Run, axes: Axes | np.ndarray | None = None) -> np.ndarray:
    """Joint variables along the path (Figs. 6-9, 14-17): one axes per joint.

    Args:
        result: a run (``aej.solve``'s, or ``aej.load_result``'s with its ``robot`` model).
        axes: at least n axes to draw into (default: a new pyplot figure).

    Returns:
        The axes drawn into.
    """
    model, q = result.robot, result.joints
    axes = np.ravel(_axes(axes, model.n, (10, 2.6 * _grid(model.n)[0]), sharex=True))
    for i, joint in enumerate(model.joints):
        ax = axes[i]
        ax.plot(np.arange(len(q)), q[:, i], lw=0.9)
        ax.set_ylabel(joint)
        ax.grid(alpha=0.3)
        ax.set_xlabel("point")
    for ax in axes[model.n:]:
        ax.set_visible(False)
    return axes


def plot_coefficients(result: Run, axes: Axes | np.ndarray | None = None) -> np.ndarray:
    """The coefficients chosen at each point (Figs. 11-12, 18-19): one axes per coefficient.

    Returns:
        The axes drawn into.
    """
    model, f = result.robot, result.coefficients
    axes = np.ravel(_axes(axes, model.p, (8, 2.4 * model.p), sharex=True))
    for j, c in enumerate(model.coefficients):
        ax = axes[j]
        if f is not None:
            ax.plot(np.arange(len(f)), f[:, j], lw=0.8)
        ax.set_ylim(c.low - 0.05 * c.span, c.high + 0.05 * c.span)
        ax.set_ylabel(c.name)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("point")
    return axes


def plot_ci(result: Run, ax: Axes | None = None) -> Axes:
    """CI along the path, of the method's own matrix.

    Returns:
        The axes drawn into.
    """
    ax = _axes(ax)
    ci = result.ci
    ax.plot(np.arange(len(ci)), ci, lw=0.8)
    ax.set_xlabel("point")
    ax.set_ylabel("CI")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(f"GCI = {np.mean(ci):.4f}" if len(ci) else "no point solved")
    return ax


def path_plane(targets):
    """The two task coordinates a path is drawn over: the two along which its targets
    spread most (in their order; the first two where they spread alike), so that a circle
    in the (px, pz) plane of a three-coordinate task is drawn as a circle, not a line."""
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2 or targets.shape[1] <= 2 or not len(targets):
        return 0, 1
    spread = np.ptp(targets, axis=0)
    order = np.argsort(-spread, kind="stable")
    return tuple(sorted(int(i) for i in order[:2]))


def plot_ci_over_targets(result: Run, ax: Axes | None = None) -> Axes:
    """CI at each target over the path's plane (``path_plane``; Fig. 10).

    Returns:
        The axes drawn into.
    """
    ax = _axes(ax)
    model, targets = result.robot, result.targets[: result.solved]
    a, b = path_plane(result.targets)
    shown = ax.scatter(targets[:, a], targets[:, b], c=result.ci, s=14, marker="s",
                       cmap="viridis", vmin=0, vmax=1)
    ax.figure.colorbar(shown, ax=ax, label="CI")
    ax.set_xlabel(model.task[a])
    ax.set_ylabel(model.task[b])
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("CI at each target")
    return ax


def workspace_samples(model, fixed, count=6000, seed=0, plane=(0, 1)):
    """Task positions reached by joints drawn in their ranges, ``fixed`` joints held, in the
    two task coordinates ``plane``."""
    if not model.has_forward:
        return None
    rng = np.random.default_rng(seed)
    names = [j for j in model.joints if j not in fixed]
    if any(j not in model.workspace for j in names):
        return None
    points = []
    base = np.array([fixed.get(j, 0.0) for j in model.joints], dtype=float)
    with np.errstate(all="ignore"):
        for _ in range(count):
            q = base.copy()
            for j in names:
                low, high = model.workspace[j]
                q[model.joints.index(j)] = rng.uniform(low, high)
            x = model.task_position(q)
            if np.all(np.isfinite(x)) and np.linalg.norm(model.closure(x, q)) < 1e-8:
                points.append(x[list(plane)])
    return np.array(points) if points else None


def plot_path(result: Run, ax: Axes | None = None, held: dict | None = None) -> Axes:
    """The path over the workspace (Figs. 4-5, 13): targets and the positions reached.

    Args:
        result: a run.
        ax: the axes to draw into (default: a new pyplot figure).
        held: joints (name -> value) fixed when sampling the workspace.

    Returns:
        The axes drawn into.
    """
    ax = _axes(ax, figsize=(6.5, 6))
    model, held = result.robot, held or {}
    a, b = path_plane(result.targets)
    cloud = workspace_samples(model, held, plane=(a, b))
    if cloud is not None:
        shown = ", ".join(f"{k}={v:g}" for k, v in held.items())
        ax.scatter(cloud[:, 0], cloud[:, 1], s=1, color="0.8",
                   label=f"workspace ({shown})" if shown else "workspace")
    targets = result.targets
    ax.plot(targets[:, a], targets[:, b], lw=0.6, color="C0", label="path")
    ax.plot(targets[0, a], targets[0, b], "o", color="C2", label="start")
    if result.solved:
        reached = np.array([model.task_position(q, t) for q, t in zip(result.joints, targets)])
        ax.plot(reached[:, a], reached[:, b], ".", ms=2, color="C1", label="reached")
    if result.failure and result.failure.get("target"):
        t = result.failure["target"]
        ax.plot(t[a], t[b], "x", color="C3", ms=9, label="failed point")
    ax.set_xlabel(model.task[a])
    ax.set_ylabel(model.task[b])
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_ci_map(names: list, axes_values: list, ci: np.ndarray, best: tuple,
                ax: Axes | None = None) -> Axes:
    """CI over the coefficient box at one posture (Fig. 1); 1 or 2 coefficients.

    Args:
        names: the coefficients' names.
        axes_values: each coefficient's grid values.
        ci: the CI at every grid point.
        best: the best grid point, marked: its coefficient values, then its CI.
        ax: the axes to draw into (default: a new pyplot figure).

    Returns:
        The axes drawn into.
    """
    ax = _axes(ax, figsize=(6.5, 5.2))
    if len(names) == 1:
        ax.plot(axes_values[0], ci)
        ax.set_xlabel(names[0])
        ax.set_ylabel("CI")
        ax.plot(best[0], best[-1], "r*", ms=12)
    else:
        shown = ax.pcolormesh(axes_values[0], axes_values[1], ci.T, shading="auto",
                              cmap="viridis", vmin=0)
        ax.figure.colorbar(shown, ax=ax, label="CI")
        ax.contour(axes_values[0], axes_values[1], ci.T, levels=10, colors="k", linewidths=0.3)
        ax.plot(best[0], best[1], "r*", ms=12, label=f"max CI = {best[-1]:.4f}")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.legend(loc="upper right", fontsize=8)
    return ax


def plot_compare_ci(results: list[Run], ax: Axes | None = None) -> Axes:
    """CI along the path for several runs, overlaid.

    Returns:
        The axes drawn into.
    """
    ax = _axes(ax, figsize=(9, 3.8))
    for result in results:
        if result.solved:
            ax.plot(np.arange(result.solved), result.ci, lw=0.8,
                    label=f"{result.method} (GCI {np.mean(result.ci):.4f})")
    ax.set_xlabel("point")
    ax.set_ylabel("CI")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def run_figures(result: Run, title, held=None):
    """{file name: Figure} of one run: joints, CI, coefficients and path."""
    model = result.robot
    figures = {}
    rows, cols = _grid(model.n)
    fig, axes = figure(rows, cols, (5 * cols, 2.6 * rows), sharex=True)
    plot_joints(result, axes)
    fig.suptitle(f"{title}: joint variables", parse_math=False)
    figures["joints.png"] = fig
    two_d = model.m >= 2
    fig, axes = figure(1, 2 if two_d else 1, (12 if two_d else 7, 4))
    plot_ci(result, axes[0, 0])
    if two_d and result.solved:
        plot_ci_over_targets(result, axes[0, 1])
    fig.suptitle(f"{title}: conditioning index", parse_math=False)
    figures["ci.png"] = fig
    if result.coefficients is not None:
        fig, axes = figure(model.p, 1, (8, 2.4 * model.p), sharex=True)
        plot_coefficients(result, axes)
        fig.suptitle(f"{title}: coefficients", parse_math=False)
        figures["coefficients.png"] = fig
    if model.m >= 2:
        fig, axes = figure(1, 1, (6.5, 6))
        plot_path(result, axes[0, 0], held)
        axes[0, 0].set_title(f"{title}: path", parse_math=False)
        figures["path.png"] = fig
    return figures


def save_run_figures(result: Run, directory, title, held=None):
    """Write ``run_figures`` into ``directory`` as PNG files; their file names."""
    names = []
    for name, fig in run_figures(result, title, held).items():
        save(fig, Path(directory) / name)
        names.append(name)
    return names
