"""A QP differential-IK peer for bench/arms.py: pink (on Pinocchio, quadprog) with the joint
limits as constraints, on the same URDF, chain and targets as aej's robot file.

pink is an optional development dependency (``pip install pin-pink qpsolvers quadprog``): the
peer's row is left out where it is absent. Each target is followed as pink's users do in a
loop, here to convergence: QP steps of ``solve_ik`` (the tip's frame task, position only for
a position task, and a posture task of cost ``POSTURE_COST`` toward ``home``; pink's
configuration and velocity limits from the URDF; ``DT`` = 1 s, so a step is a whole
Gauss-Newton step bounded by the limits) until |F| <= ``TOLERANCE`` or ``MAX_STEPS`` steps. A
target is counted solved when the posture meets it to ``TOLERANCE``: aej's closure F(target,
q), computed from aej's model, is the common judge. Pose targets are turned into frames from
aej's orientation coordinates (vee(R_e - R_e^T) / 2 = axis sin(angle), R_e = R_ref^T R), with
R_ref the tip's rotation at home, computed by Pinocchio.
"""

from __future__ import annotations

import time

import numpy as np

POSTURE_COST = 1e-6
DT = 1.0
TOLERANCE = 1e-6
MAX_STEPS = 50


def available() -> bool:
    try:
        import pink  # noqa: F401
        import qpsolvers
    except ImportError:
        return False
    return "quadprog" in qpsolvers.available_solvers


class Peer:
    """pink on the chain of ``model`` (aej's robot file from ``urdf``, ``base`` to ``tip``)."""

    def __init__(self, urdf, model, base, tip):
        import pinocchio as pin

        self.pin = pin
        full = pin.buildModelFromUrdf(str(urdf))
        chain = set(model.joints)
        locked = [i for i in range(1, full.njoints) if full.names[i] not in chain]
        self.robot = pin.buildReducedModel(full, locked, pin.neutral(full))
        self.data = self.robot.createData()
        self.model = model
        self.tip = self.robot.getFrameId(tip)
        self.base = self.robot.getFrameId(base)
        # each aej joint's slot in Pinocchio's q (a continuous joint takes cos, sin)
        self.slots = [(self.robot.idx_qs[self.robot.getJointId(j)],
                       self.robot.nqs[self.robot.getJointId(j)]) for j in model.joints]
        home = model.configurations["home"]
        base_T_tip = self._frame(self.to_pin(home))
        self.world_T_base = self._world(self.base)
        self.reference = base_T_tip.rotation.copy()
        mismatch = np.max(np.abs(base_T_tip.translation - model.task_position(home)[:3]))
        if mismatch > 1e-9:
            raise RuntimeError(f"pink's tip at home is {mismatch:.3g} from aej's")

    def to_pin(self, q):
        out = self.pin.neutral(self.robot)
        for (start, width), value in zip(self.slots, q):
            if width == 2:
                out[start:start + 2] = np.cos(value), np.sin(value)
            else:
                out[start] = value
        return out

    def from_pin(self, q_pin, near):
        out = np.empty(self.model.n)
        for i, ((start, width), previous) in enumerate(zip(self.slots, near)):
            if width == 2:
                angle = np.arctan2(q_pin[start + 1], q_pin[start])
                out[i] = angle + 2 * np.pi * np.round((previous - angle) / (2 * np.pi))
            else:
                out[i] = q_pin[start]
        return out

    def _world(self, frame):
        return self.data.oMf[frame].copy()

    def _frame(self, q_pin):
        pin = self.pin
        pin.forwardKinematics(self.robot, self.data, q_pin)
        pin.updateFramePlacements(self.robot, self.data)
        return self._world(self.base).actInv(self._world(self.tip))

    def target_frame(self, target):
        """The world frame of an aej target (position, and orientation coordinates)."""
        pin, model = self.pin, self.model
        rotation = self.reference
        if model.orientation:
            o = np.asarray(target)[list(model.orientation)]
            s = np.linalg.norm(o)
            if s > 0:
                rotation = self.reference @ pin.exp3(o / s * np.arcsin(min(s, 1.0)))
        position = np.asarray(target)[[i for i in range(model.m) if i not in model.orientation]]
        return self.world_T_base.act(pin.SE3(rotation, position))

    def follow(self, targets, q0):
        """(joints of the targets solved in a row, us a point)."""
        import pink
        from pink.tasks import FrameTask, PostureTask

        model = self.model
        frame = FrameTask(self.robot.frames[self.tip].name, position_cost=1.0,
                          orientation_cost=1.0 if model.orientation else 0.0)
        posture = PostureTask(cost=POSTURE_COST)
        posture.set_target(self.to_pin(model.configurations["home"]))
        q_pin = self.to_pin(q0)
        q = np.asarray(q0, dtype=float)
        solved = []
        started = time.perf_counter()
        for target in targets:
            frame.set_target(self.target_frame(target))
            for _ in range(MAX_STEPS):
                configuration = pink.Configuration(self.robot, self.data, q_pin)
                velocity = pink.solve_ik(configuration, [frame, posture], DT, solver="quadprog")
                q_pin = self.pin.integrate(self.robot, q_pin, velocity * DT)
                q = self.from_pin(q_pin, q)
                if np.linalg.norm(model.closure(target, q)) <= TOLERANCE:
                    break
            if np.linalg.norm(model.closure(target, q)) > TOLERANCE:
                break
            solved.append(q.copy())
        elapsed = time.perf_counter() - started
        return np.array(solved).reshape(-1, model.n), elapsed / max(len(solved), 1) * 1e6
