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
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import cm, colors
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from .atomic import atomic_file

if TYPE_CHECKING:
    from .result import Result

MAX_FRAMES = 120
FPS = 12
DPI = 80
MAX_PATH_POINTS = 2000


def frames_of(result: Result, count: int = MAX_FRAMES) -> list[int]:
    step = max(1, math.ceil(result.solved / count))
    indices = list(range(0, result.solved, step))
    if indices and indices[-1] != result.solved - 1:
        indices.append(result.solved - 1)
    return indices


def _figure(dims):
    fig = Figure(figsize=(6.4, 5.6), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d" if dims == 3 else None)
    return fig, ax


def _drawn(ax, artist):
    """``artist`` drawn onto the canvas as it is now (a 3-D collection projected first, as the
    axes' own draw does)."""
    if hasattr(artist, "do_3d_projection"):
        artist.do_3d_projection()
    ax.draw_artist(artist)


def write_animation(result: Result, path: str | os.PathLike, title: str = "",
                    count: int = MAX_FRAMES) -> bool:
    """Write ``path`` (a GIF) of ``result``'s mechanism moving; False where it cannot be drawn.

    The axes, the path and the points reached are drawn once onto a background that each
    frame's newly reached points are added to; a frame draws only the mechanism and its
    title over it (a full redraw of the axes, ticks and all, took 70-100 ms a frame)."""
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
    # The path is drawn through at most MAX_PATH_POINTS of its points.
    path_step = max(1, math.ceil(len(targets) / MAX_PATH_POINTS))
    trace = targets[::path_step]
    reached = np.arange(0, result.solved, path_step)
    colour = cm.viridis(norm(result.ci[reached]))
    ax.plot(*trace[:, :dims].T, lw=0.5, color="0.6")
    for axis, lo, hi in zip("xyz", low, high):
        getattr(ax, f"set_{axis}lim")(lo - pad, hi + pad)
    if dims == 2:
        ax.set_aspect("equal")
    # The mechanism and the title: drawn anew at each frame, never into the background.
    bars = [ax.plot(*np.zeros((dims, 2)), color="C3", lw=2, animated=True)[0] for _ in links]
    joints = ax.plot(*np.zeros((dims, 1)), "ko", ms=2 * math.sqrt(3) if dims == 3 else 4,
                     animated=True)[0]
    ax.set_title(" \n ", fontsize=9)
    ax.title.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    names = [c.name for c in model.coefficients]
    frames, done = [], 0
    for frame, k in enumerate(indices):
        P = shapes[frame]
        upto = int(np.searchsorted(reached, k, side="right"))
        canvas.restore_region(background)
        if upto > done:
            # The points reached since the last frame join the background (CI colours as
            # they are: no depth shading in 3-D).
            new = targets[reached[done:upto], :dims].T
            extra = {"depthshade": False} if dims == 3 else {}
            dots = ax.scatter(*new, c=colour[done:upto], s=3 if dims == 3 else 4,
                              animated=True, **extra)
            _drawn(ax, dots)
            dots.remove()
            background = canvas.copy_from_bbox(fig.bbox)
            done = upto
        _mechanism_drawn(ax, bars, joints, links, P)
        f = ("" if result.coefficients is None else "  " + ", ".join(
            f"{n}={v:.3g}" for n, v in zip(names, result.coefficients[k])))
        ax.title.set_text(f"{title}\npoint {k}/{len(targets) - 1}  CI {result.ci[k]:.3f}{f}")
        ax.title.set_parse_math(False)
        _drawn(ax, ax.title)
        frames.append(Image.frombuffer("RGBA", canvas.get_width_height(),
                                       bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1))
    _write_gif(frames, path)
    return True


def _mechanism_drawn(ax, bars, joints, links, P):
    """The mechanism at one frame (its points P, dims x points) drawn over the background."""
    dims = P.shape[0]
    for bar, (a, b) in zip(bars, links):
        if dims == 3:
            bar.set_data_3d(*np.c_[P[:, a], P[:, b]])
        else:
            bar.set_data([P[0, a], P[0, b]], [P[1, a], P[1, b]])
        _drawn(ax, bar)
    if dims == 3:
        joints.set_data_3d(*P)
    else:
        joints.set_data(P[0], P[1])
    _drawn(ax, joints)


def _write_gif(frames, path):
    """The frames as a looping GIF at ``FPS``, written whole or not at all."""
    with tempfile.TemporaryDirectory() as work:
        temporary = os.path.join(work, "animation.gif")
        frames[0].save(temporary, save_all=True, append_images=frames[1:],
                       duration=int(1000 / FPS), loop=0)
        with open(temporary, "rb") as handle, atomic_file(path) as out:
            out.write(handle.read())
