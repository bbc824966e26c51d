"""Figures in the manner of the paper's: joints, CI, coefficients, path, CI maps.

Every figure is written atomically as PNG. matplotlib runs headless (Agg).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .atomic import atomic_path  # noqa: E402


def _save(fig, path):
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)


def _grid(count):
    cols = min(count, 2 if count <= 4 else 4)
    rows = int(np.ceil(count / cols))
    return rows, cols


def plot_joints(model, result, path, title):
    """Joint variables along the path (Figs. 6-9, 14-17)."""
    q = np.array(result.q)
    rows, cols = _grid(model.n)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 2.6 * rows), squeeze=False, sharex=True)
    for i, joint in enumerate(model.joints):
        ax = axes.flat[i]
        ax.plot(np.arange(len(q)), q[:, i], lw=0.9)
        ax.set_ylabel(joint)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[model.n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("point")
    fig.suptitle(f"{title}: joint variables")
    _save(fig, path)


def plot_coefficients(model, result, path, title):
    """The coefficients chosen at each point (Figs. 11-12, 18-19)."""
    f = np.array(result.f)
    fig, axes = plt.subplots(model.p, 1, figsize=(8, 2.4 * model.p), squeeze=False, sharex=True)
    for j, c in enumerate(model.coefficients):
        ax = axes[j, 0]
        ax.plot(np.arange(len(f)), f[:, j], lw=0.8)
        ax.set_ylim(c.low - 0.05 * (c.high - c.low), c.high + 0.05 * (c.high - c.low))
        ax.set_ylabel(c.name)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("point")
    fig.suptitle(f"{title}: coefficients")
    _save(fig, path)


def plot_ci(model, result, path, title):
    """CI along the path, and over the task plane as a map (Fig. 10)."""
    ci = np.array(result.ci)
    targets = result.targets[: result.solved]
    two_d = model.m >= 2
    fig, axes = plt.subplots(1, 2 if two_d else 1, figsize=(12 if two_d else 7, 4), squeeze=False)
    ax = axes[0, 0]
    ax.plot(np.arange(len(ci)), ci, lw=0.8)
    ax.set_xlabel("point")
    ax.set_ylabel("CI")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(f"GCI = {np.mean(ci):.4f}" if len(ci) else "no point solved")
    if two_d and len(ci):
        ax = axes[0, 1]
        shown = ax.scatter(targets[:, 0], targets[:, 1], c=ci, s=14, marker="s", cmap="viridis",
                           vmin=0, vmax=1)
        fig.colorbar(shown, ax=ax, label="CI")
        ax.set_xlabel(model.task[0])
        ax.set_ylabel(model.task[1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("CI at each target")
    fig.suptitle(f"{title}: conditioning index")
    _save(fig, path)


def workspace_samples(model, fixed, count=6000, seed=0):
    """Task positions reached by joints drawn in their limits, ``fixed`` joints held."""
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
                points.append(x[:2])
    return np.array(points) if points else None


def plot_path(model, result, path, title, fixed_joints):
    """The path over the workspace (Figs. 4-5, 13): targets and the positions reached."""
    if model.m < 2:
        return
    fig, ax = plt.subplots(figsize=(6.5, 6))
    cloud = workspace_samples(model, fixed_joints)
    if cloud is not None:
        held = ", ".join(f"{k}={v:g}" for k, v in fixed_joints.items())
        ax.scatter(cloud[:, 0], cloud[:, 1], s=1, color="0.8",
                   label=f"workspace ({held})" if held else "workspace")
    targets = result.targets
    ax.plot(targets[:, 0], targets[:, 1], lw=0.6, color="C0", label="path")
    ax.plot(targets[0, 0], targets[0, 1], "o", color="C2", label="start")
    if result.solved:
        reached = np.array([model.task_position(q, t) for q, t in zip(result.q, targets)])
        ax.plot(reached[:, 0], reached[:, 1], ".", ms=2, color="C1", label="reached")
    if result.failure and result.failure.get("target"):
        t = result.failure["target"]
        ax.plot(t[0], t[1], "x", color="C3", ms=9, label="failed point")
    ax.set_xlabel(model.task[0])
    ax.set_ylabel(model.task[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{title}: path")
    _save(fig, path)


def plot_ci_map(model, names, axes_values, ci, path, title, best):
    """CI over the coefficient box at one posture (Fig. 1); 1 or 2 coefficients."""
    fig, ax = plt.subplots(figsize=(6.5, 5.2))
    if len(names) == 1:
        ax.plot(axes_values[0], ci)
        ax.set_xlabel(names[0])
        ax.set_ylabel("CI")
        ax.plot(best[0], best[-1], "r*", ms=12)
    else:
        shown = ax.pcolormesh(axes_values[0], axes_values[1], ci.T, shading="auto",
                              cmap="viridis", vmin=0)
        fig.colorbar(shown, ax=ax, label="CI")
        ax.contour(axes_values[0], axes_values[1], ci.T, levels=10, colors="k", linewidths=0.3)
        ax.plot(best[0], best[1], "r*", ms=12, label=f"max CI = {best[-1]:.4f}")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    _save(fig, path)


def plot_compare_ci(results, path, title):
    """CI along the path for several methods, overlaid."""
    fig, ax = plt.subplots(figsize=(9, 3.8))
    for result in results:
        if result.solved:
            ax.plot(np.arange(result.solved), result.ci, lw=0.8,
                    label=f"{result.method} (GCI {np.mean(result.ci):.4f})")
    ax.set_xlabel("point")
    ax.set_ylabel("CI")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{title}: CI by method")
    _save(fig, path)
