"""What a per-point kernel function is built from (``aej.kernels.point``), by name.

Each builder takes the model and a few of these: how resolved-motion iterates
(``Iterations``), how the coefficients are chosen and improved (``Coefficients``), what
the self-motion climbs (``SelfMotion``), a classic solver's rule (``BaselineRule``). They are
frozen, so that a builder's settings can key the functions built once per model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Iterations:
    """Resolved-motion iterations at a point: a point converges once max|dq| <=
    ``tolerance``; one call takes at most ``unroll`` iterations."""

    tolerance: float
    unroll: int


@dataclass(frozen=True)
class Coefficients:
    """How a point chooses and improves its coefficients.

    ``steps`` projected ascent steps on log psi (Newton steps while there are at most
    ``newton_limit`` coefficients, else gradient steps) before each of the first
    ``improve_iterations`` RMC iterations (None: all) or, where the coefficients are
    chosen once at the input posture, on each start; 0: the coefficients are fixed.
    ``final_steps`` more at the posture reached, with the weight ``proximal`` of
    -|(f - f_start)/span|^2. ``candidates`` (count x p): the box's candidates a steered
    point ranks at every posture.
    """

    steps: int = 0
    newton_limit: int = 6
    final_steps: int = 0
    proximal: float = 0.0
    improve_iterations: int | None = None
    candidates: np.ndarray | None = None

    def uses_newton(self, p: int) -> bool:
        """Whether ``p`` coefficients take Newton steps (else gradient steps)."""
        return p <= self.newton_limit


FIXED = Coefficients()


@dataclass(frozen=True)
class SelfMotion:
    """What a steered point's self-motion climbs (``aej.kernels.steering.steering_measure``)
    and how fast: ``measure``, the limits' term ``limits`` (True: the full barrier; a
    number: the near-limit margin; False: none), the robot's own task Jacobian too
    (``task``, its term weighed by ``task_weight``), at most ``speed`` times the joint
    motion the target step asks for."""

    measure: str = "extended"
    speed: float = 1.0
    limits: bool | float = False
    task: bool = False
    task_weight: float = 1.0


@dataclass(frozen=True)
class BaselineRule:
    """A classic solver's point: ``rule`` pinv, dls or nullspace; dls's ``damping``
    (``adaptive_damping``: only near singularities); nullspace's secondary step of
    ``gain`` up the ``objective`` (manipulability or the CI), at a point's first
    iteration."""

    rule: str
    damping: float
    adaptive_damping: bool
    gain: float
    objective: str
