"""Constraint functions, coefficient box, eliminated joints and ``home`` for a serial arm.

The extended Jacobian J_eq = [J; H] (J the task Jacobian, H = dh/dq) is singular exactly
where the constraint rows H lose rank on the null space of J (det J_eq = 0 iff H N is
singular, N a basis of null(J)); it is as well conditioned as the robot allows where H's
rows span that null space. So, stated once (docs, "Adding your arm"):

1. **home** is the posture, within the middle half of every joint's range, where the robot
   itself is best conditioned: the largest CI of its task Jacobian (a pose task's
   translational rows divided by the base-to-tip distance), found by a seeded search
   (mid-range and ``SAMPLES`` uniform draws, the best ``REFINED`` refined by shrinking
   seeded steps). A joint whose range is 2 pi or more (a continuous-like joint) is searched
   within pi of its mid-range, so its "limits" do not stretch the search.
2. **eliminated joints**: the r joints through which the null space of J at home is best
   parameterized, chosen by a pivoted (Gram-Schmidt) factorization of N^T: each pivot is
   the joint whose column of N^T is largest after the earlier pivots are taken out. Their
   block N_a is then as well conditioned as the null space allows, and the Schur
   complement S = J_b - J_a H_a^-1 H_b exists wherever H_a = I does, that is everywhere.
3. **constraints**: one per eliminated joint a_i, linear in every kept joint b_j,
   h_i(q) = u_a_i + sum_j f_ij u_b_j, with u = q - home (a prismatic joint divided by the
   base-to-tip distance L, so that moving L counts as one radian). Their rows
   [I, F] turn with the coefficients towards any direction of the kept joints.
4. **coefficients**: ``fixed`` is F0 = N_a^-T N_b^T, the value whose rows span the null
   space at home (J_eq at home is then as well conditioned as the robot); each range is
   [-2, 2], widened to hold its fixed value with a margin of 1, so that the adaptive method
   can turn every row by as much again as the home design needs.

Everything here is numeric (numpy): the forward map of the URDF chain and its geometric
Jacobian, no symbolic step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aej.conditioning import conditioning_index as ci_of_matrix

SAMPLES = 256
REFINED = 8
REFINE_ROUNDS = 40
SEED = 0
BOX = 2.0
MARGIN = 1.0


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), a URDF origin's rotation (numeric)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_rotation(axis, angle):
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


class UrdfArm:
    """The numeric forward map and geometric Jacobian of a URDF chain (``urdf.chain_joints``)."""

    def __init__(self, chain: list):
        self.chain = chain
        self.moving = [j for j in chain if j.kind in ("revolute", "continuous", "prismatic")]
        self.n = len(self.moving)
        self.prismatic = np.array([j.kind == "prismatic" for j in self.moving])
        self.fixed_origins = [(rotation_rpy(*j.rpy), np.array(j.xyz, dtype=float))
                              for j in chain]

    def frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """(tip rotation, tip position, [(axis, origin) of each moving joint in the base])."""
        R, p, axes, k = np.eye(3), np.zeros(3), [], 0
        for joint, (R_o, p_o) in zip(self.chain, self.fixed_origins):
            p = p + R @ p_o
            R = R @ R_o
            if joint.kind == "fixed":
                continue
            axis = np.array(joint.axis, dtype=float)
            axes.append((R @ axis, p.copy()))
            if joint.kind == "prismatic":
                p = p + R @ axis * q[k]
            else:
                R = R @ _axis_rotation(axis, q[k])
            k += 1
        return R, p, axes

    def tip(self, q: np.ndarray) -> np.ndarray:
        return self.frames(q)[1]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The geometric Jacobian [J_v; J_w] (6 x n) of the tip at q, in the base frame."""
        _, tip, axes = self.frames(q)
        J = np.zeros((6, self.n))
        for k, (axis, origin) in enumerate(axes):
            if self.prismatic[k]:
                J[:3, k] = axis
            else:
                J[:3, k] = np.cross(axis, tip - origin)
                J[3:, k] = axis
        return J


def task_jacobian(arm: UrdfArm, q: np.ndarray, pose: bool,
                  length: float | None = None) -> np.ndarray:
    """The task Jacobian the design conditions: the translational rows, and for a pose task
    the rotational rows too, the translational ones divided by the base-to-tip distance (at
    q unless ``length`` is given)."""
    J = arm.jacobian(q)
    if not pose:
        return J[:3]
    length = length or max(float(np.linalg.norm(arm.tip(q))), 1e-9)
    return np.vstack([J[:3] / length, J[3:]])


def conditioning_index(matrix: np.ndarray) -> float:
    """The CI of one matrix (``aej.conditioning``'s, as a float)."""
    return float(ci_of_matrix(matrix))


def search_box(limits: list[tuple[float, float] | None], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the box ``home`` is searched in: the middle half of its range (a range of
    2 pi or more, or none, taken as pi either side of its middle)."""
    low, high = np.empty(n), np.empty(n)
    for k, bounds in enumerate(limits):
        if bounds is None:
            centre, half = 0.0, math.pi
        else:
            centre = 0.5 * (bounds[0] + bounds[1])
            half = min(0.5 * (bounds[1] - bounds[0]), math.pi)
        low[k], high[k] = centre - half / 2, centre + half / 2
    return low, high


def find_home(arm: UrdfArm, limits: list[tuple[float, float] | None],
              pose: bool) -> tuple[np.ndarray, float]:
    """The posture of largest task CI within ``search_box`` (seeded; see the module notes)."""
    low, high = search_box(limits, arm.n)
    rng = np.random.default_rng(SEED)
    starts = np.vstack([(low + high) / 2, low + (high - low) * rng.random((SAMPLES, arm.n))])

    def score(q):
        return conditioning_index(task_jacobian(arm, q, pose))

    scores = np.array([score(q) for q in starts])
    best_q, best_score = starts[0], scores[0]
    for index in np.argsort(-scores, kind="stable")[:REFINED]:
        q, value, step = starts[index].copy(), scores[index], (high - low) / 8
        for _ in range(REFINE_ROUNDS):
            trial = np.clip(q + step * rng.standard_normal(arm.n), low, high)
            trial_value = score(trial)
            if trial_value > value:
                q, value = trial, trial_value
            else:
                step = step * 0.9
        if value > best_score:
            best_q, best_score = q, value
    return best_q, best_score


def pivoted_columns(M: np.ndarray, count: int) -> list[int]:
    """``count`` column indices of M chosen by Gram-Schmidt with column pivoting: each the
    column of largest norm once the chosen ones are projected out."""
    R = np.array(M, dtype=float)
    chosen = []
    for _ in range(count):
        norms = np.linalg.norm(R, axis=0)
        norms[chosen] = -1.0
        k = int(np.argmax(norms))
        chosen.append(k)
        v = R[:, k] / np.linalg.norm(R[:, k])
        R = R - np.outer(v, v @ R)
    return chosen


@dataclass
class Design:
    home: np.ndarray
    home_ci: float            # the task CI at home
    eliminate: list           # joint indices a
    keep: list                # joint indices b
    fixed: np.ndarray         # r x m: F0
    low: np.ndarray           # r x m
    high: np.ndarray          # r x m
    scale: np.ndarray         # per joint: 1, or the base-to-tip distance for a prismatic one
    best_ci: float            # the CI of S at home with F0
    length: float             # the base-to-tip distance at home


def design(arm: UrdfArm, limits: list[tuple[float, float] | None], m: int) -> Design:
    """The design of the module notes for a task of ``m`` coordinates (3: position, 6: pose)."""
    pose = m == 6
    home, home_ci = find_home(arm, limits, pose)
    length = max(float(np.linalg.norm(arm.tip(home))), 1e-9)
    scale = np.where(arm.prismatic, length, 1.0)
    J = task_jacobian(arm, home, pose, length) * scale        # columns in u = (q - home)/scale
    r = arm.n - m
    _, _, Vt = np.linalg.svd(J)
    N = Vt[m:].T                                               # n x r, orthonormal
    a = sorted(pivoted_columns(N.T, r))
    b = [k for k in range(arm.n) if k not in a]
    F0 = np.linalg.solve(N[a].T, N[b].T)                       # rows [I, F0] span N^T
    F0 = np.round(F0, 4)
    low = np.minimum(-BOX, np.floor(F0 - MARGIN))
    high = np.maximum(BOX, np.ceil(F0 + MARGIN))
    S = J[:, b] - J[:, a] @ F0
    return Design(home, home_ci, a, b, F0, low, high, scale, conditioning_index(S), length)
