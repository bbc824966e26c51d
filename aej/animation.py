"""The mechanism drawn moving along a solved path, as an animated GIF.

Each frame shows the path, the points reached so far coloured by their CI, the
mechanism at the frame's posture (the points and links of the robot's
drawing: a chain's frame origins, or a closed chain's ``drawing:`` section),
and the frame's point index, CI and coefficients. Frames are every k-th point,
at most ``MAX_FRAMES`` of them.
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np
from matplotlib import animation, cm, colors
from matplotlib.figure import Figure

from .atomic import atomic_file

MAX_FRAMES = 120
MAX_PATH_POINTS = 2000


def frames_of(result, count=MAX_FRAMES):
    step = max(1, math.ceil(result.solved / count))
    indices = list(range(0, result.solved, step))
    if indices and indices[-1] != result.solved - 1:
        indices.append(result.solved - 1)
    return indices


def _figure(dims):
    fig = Figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d" if dims == 3 else None)
    return fig, ax


def write_animation(result, path, title="", count=MAX_FRAMES):
    """Write ``path`` (a GIF) of ``result``'s mechanism moving; False where it cannot be drawn."""
    model = result.robot
    if model.drawing is None or not result.solved:
        return False
    targets = result.targets
    indices = frames_of(result, count)
    # The mechanism is drawn at the frames only; the axes hold every frame's drawing.
    shapes = [model.draw(result.joints[k], model.task_position(result.joints[k], targets[k]))
              for k in indices]
    dims = shapes[0].shape[0]
    fig, ax = _figure(dims)
    every = np.concatenate([s.T for s in shapes] + [targets[:, :dims].min(axis=0, keepdims=True),
                                                    targets[:, :dims].max(axis=0, keepdims=True)])
    low, high = every.min(axis=0), every.max(axis=0)
    pad = 0.05 * float(np.max(high - low) or 1.0)
    norm = colors.Normalize(0.0, 1.0)
    links = model.drawing["links"]
    # Every frame draws the path through at most MAX_PATH_POINTS of its points: drawing
    # costs the frames, not the points.
    path_step = max(1, math.ceil(len(targets) / MAX_PATH_POINTS))
    trace = targets[::path_step]
    reached = np.arange(0, result.solved, path_step)
    colour = cm.viridis(norm(result.ci[reached]))

    def draw(frame):
        ax.clear()
        k = indices[frame]
        P = shapes[frame]
        upto = int(np.searchsorted(reached, k, side="right"))
        if dims == 3:
            ax.plot(*trace[:, :3].T, lw=0.5, color="0.6")
            ax.scatter(*targets[reached[:upto], :3].T, c=colour[:upto], s=3)
            for a, b in links:
                ax.plot(*np.c_[P[:, a], P[:, b]], color="C3", lw=2)
            ax.scatter(*P, color="k", s=12)
            ax.set_xlim(low[0] - pad, high[0] + pad)
            ax.set_ylim(low[1] - pad, high[1] + pad)
            ax.set_zlim(low[2] - pad, high[2] + pad)
        else:
            ax.plot(trace[:, 0], trace[:, 1], lw=0.5, color="0.6")
            ax.scatter(targets[reached[:upto], 0], targets[reached[:upto], 1],
                       c=colour[:upto], s=4)
            for a, b in links:
                ax.plot([P[0, a], P[0, b]], [P[1, a], P[1, b]], color="C3", lw=2)
            ax.plot(P[0], P[1], "ko", ms=4)
            ax.set_xlim(low[0] - pad, high[0] + pad)
            ax.set_ylim(low[1] - pad, high[1] + pad)
            ax.set_aspect("equal")
        names = [c.name for c in model.coefficients]
        f = ("" if result.coefficients is None else "  " + ", ".join(
            f"{n}={v:.3g}" for n, v in zip(names, result.coefficients[k])))
        ax.set_title(f"{title}\npoint {k}/{len(targets) - 1}  CI {result.ci[k]:.3f}{f}",
                     fontsize=9, parse_math=False)
        return []

    movie = animation.FuncAnimation(fig, draw, frames=len(indices), blit=False)
    with tempfile.TemporaryDirectory() as work:
        temporary = os.path.join(work, "animation.gif")
        movie.save(temporary, writer=animation.PillowWriter(fps=12), dpi=80)
        with open(temporary, "rb") as handle, atomic_file(path) as out:
            out.write(handle.read())
    return True
