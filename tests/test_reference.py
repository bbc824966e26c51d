"""aej against a reference written here from the definitions alone, on a robot other than
the paper's: the planar 4R chain, its kinematics and constraints written out by hand in numpy.

- ``fixed``: RMC steps J_eq dq = [J_x (target - x); c - h_f(q)], c = h_f(posture at the
  previous point) (position closure), or lower rows 0 (velocity closure, Eq. 4), until
  max|dq| <= tolerance. The CI is sigma_min / sigma_max of the Schur complement
  S = J_q,b - J_q,a H_a^-1 H_b (H = dh/dq, a = the eliminated q1, q2) at the posture reached.
- ``adaptive-grid``: at each point the CI over the coefficient grid at the current posture,
  the first maximum in grid order (first coefficient slowest), then the velocity-closure RMC.
"""

import itertools

import numpy as np
import pytest

import aej

LINK = 0.5
PATH = {"kind": "circle", "center": [1.2, 0.6], "radius": 0.3, "laps": 1.5, "points": 91}
START = {"q1": 0.3, "q2": 0.3}
TOLERANCE = 1e-10
FIXED = (1.0, 1.0)


def forward(q):
    angles = np.cumsum(q)
    return LINK * np.array([np.cos(angles).sum(), np.sin(angles).sum()])


def J_q(q):     # -dF/dq for F = x - forward(q): the chain's Jacobian
    angles = np.cumsum(q)
    return LINK * np.array([[-np.sin(angles[j:]).sum() for j in range(4)],
                            [np.cos(angles[j:]).sum() for j in range(4)]])


def h(q, f):    # q1 + f1 q3^2 / 2, q2 + f2 q4^2 / 2 (robots/planar_4r.yaml)
    return np.array([q[0] + f[0] * q[2] ** 2 / 2, q[1] + f[1] * q[3] ** 2 / 2])


def dh(q, f):
    return np.array([[1.0, 0.0, f[0] * q[2], 0.0], [0.0, 1.0, 0.0, f[1] * q[3]]])


def ci(q, f):
    M, H = J_q(q), dh(q, f)
    S = M[:, 2:] - M[:, :2] @ np.linalg.solve(H[:, :2], H[:, 2:])
    s = np.linalg.svd(S, compute_uv=False)
    return s[-1] / s[0]


def rmc(q, target, f, hold):
    start = q.copy()
    for _ in range(100):
        lower = h(start, f) - h(q, f) if hold == "position" else np.zeros(2)
        dq = np.linalg.solve(np.vstack([J_q(q), dh(q, f)]), np.r_[target - forward(q), lower])
        q = q + dq
        if np.max(np.abs(dq)) <= TOLERANCE:
            return q
    raise AssertionError("the reference did not converge")


def reference(q0, targets, method, closure):
    axis = np.linspace(-4.0, 4.0, 17)       # both ranges [-4, 4], step 0.5
    grid = list(itertools.product(axis, axis))
    q, joints, coefficients, cis = q0.copy(), [], [], []
    for target in targets:
        if method == "fixed":
            f = FIXED
        else:
            values = np.array([ci(q, g) for g in grid])
            f = grid[np.flatnonzero(values >= values.max() - 1e-12)[0]]
        q = rmc(q, target, f, closure)
        joints.append(q)
        coefficients.append(f)
        cis.append(ci(q, f))
    return np.array(joints), np.array(coefficients), np.array(cis)


@pytest.mark.parametrize("method, closure", [("fixed", "position"), ("fixed", "velocity"),
                                             ("adaptive-grid", "velocity")])
def test_a_method_follows_its_definition_on_the_4r_chain(method, closure):
    robot = aej.load_robot("planar_4r")
    task = aej.Task(robot, path=PATH, initial=START,
                    solver={"hold": closure, "tolerance": TOLERANCE})
    result = aej.solve(task, method)
    assert result.failure is None and result.summary["hold"] == closure
    assert abs(forward(result.start)[0] - result.targets[0][0]) < 1e-12
    joints, coefficients, cis = reference(result.start, result.targets, method, closure)
    np.testing.assert_allclose(result.joints, joints, atol=1e-9)
    np.testing.assert_allclose(result.coefficients, coefficients, atol=0)
    np.testing.assert_allclose(result.ci, cis, atol=1e-9)
    assert result.gci == pytest.approx(cis.mean(), abs=1e-9)
    if method == "adaptive-grid":
        assert len(np.unique(coefficients, axis=0)) > 1     # the choice moves along the path
