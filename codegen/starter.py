"""The first task ``aej-gen --from-urdf`` writes with a robot file: a small closed path about
the tip at home, so that a new robot runs at once.

The path is a circle through the tip at ``home``, where it starts (the start is solved from
``home`` itself, so no joint needs to be given), in the plane of the first two position
coordinates, of radius ``RADIUS`` or a tenth of the base-to-tip distance at home where that is
less (a path a tenth of the arm's size away from a posture in the middle half of every joint's
range), two laps of ``POINTS_PER_LAP`` points. A pose robot holds the orientation it has at
home (its orientation coordinates 0: the reference is home).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

RADIUS = 0.05
POINTS_PER_LAP = 100
LAPS = 2


def starter_task_yaml(robot_name: str, tip_at_home: Sequence[float],
                      orientation: int) -> tuple[str, float]:
    """(text, radius) of the starter task of robot ``robot_name`` whose tip is at
    ``tip_at_home`` (3 numbers), with ``orientation`` coordinates (0 or 3)."""
    tip = np.asarray(tip_at_home, dtype=float)
    radius = float(min(RADIUS, 0.1 * np.linalg.norm(tip)))
    center = list(tip) + [0.0] * orientation
    center[0] -= radius
    numbers = ", ".join(f"{v:.10g}" for v in center)
    text = "\n".join([
        f"# A first task for {robot_name}, written by aej-gen --from-urdf: a circle of "
        f"{radius:g} m through",
        "# the tip at home, where it starts, in the base's x-y plane"
        + (", the orientation held at home's;" if orientation else ";"),
        f"# {LAPS} laps of {POINTS_PER_LAP} points. The start is solved from the robot's home.",
        f"robot: {robot_name}",
        "path:",
        "  kind: circle",
        f"  center: [{numbers}]",
        f"  radius: {radius:.10g}",
        f"  laps: {LAPS}",
        f"  points: {LAPS * POINTS_PER_LAP + 1}",
        ""])
    return text, radius
