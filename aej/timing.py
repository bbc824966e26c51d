"""A timed trajectory along a solved joint path (``aej-run --timed``): the shortest timing
that keeps every joint within its velocity limit and, where the robot file gives them, its
acceleration limit, by time-optimal path parametrization (TOPP-RA, the ``toppra`` library:
``pip install 'aej[timing]'``).

The geometric path is the cubic spline through the solved postures, parametrized by
s_k = the joint-space distance travelled to posture k (so that s grows with every move and
each posture keeps its place; a posture equal to the one before it shares its time). TOPP-RA
gives the path speed sd at each posture, at rest at both ends, with the path acceleration
constant between postures; the time of posture k is sum_j 2 (s_(j+1) - s_j) / (sd_j +
sd_(j+1)). Its limits hold at the postures; the spline between them is then sampled
``CHECK_SAMPLES`` times a step, and where a speed or an acceleration passes its limit there,
the whole timing is slowed by the one factor that brings the worst back inside (a joint's
speed scales as 1/c and its acceleration as 1/c^2 when time is stretched by c), so that the
limits hold along the spline too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .errors import SpecError

if TYPE_CHECKING:
    from .model import Model

CHECK_SAMPLES = 8       # spline samples a step at which the limits are checked
SETTLE = 1e-9           # a relative tolerance on the limits at the samples (rounding)


class TimingError(Exception):
    """No timing within the limits could be had along the path (the reason)."""


@dataclass
class Timed:
    """The time of every solved posture and what the timing reaches."""

    t: np.ndarray                 # (N,) seconds, from 0
    q: np.ndarray                 # (N, n) the solved postures
    speed_ratio: float            # max over joints and samples of |qdot| / limit
    acceleration_ratio: float | None   # the same for |qddot| (None: no acceleration limits)
    stretched: float              # the factor applied after TOPP-RA (1: none needed)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def record(self) -> dict:
        """The summary's ``timed``."""
        return {"duration_s": self.duration, "max_speed_ratio": self.speed_ratio,
                "max_acceleration_ratio": self.acceleration_ratio,
                "stretched_by": self.stretched, "points": int(len(self.t)),
                "method": "TOPP-RA (toppra) on the cubic spline through the postures, at rest "
                          "at both ends"}


def available() -> bool:
    try:
        import toppra  # noqa: F401
    except ImportError:
        return False
    return True


def check_robot(model: Model) -> None:
    """Refuse, before any work, a timing that cannot be had: no toppra, or no speed limit."""
    if not available():
        raise SpecError("--timed needs the toppra library: pip install 'aej[timing]'")
    if not np.isfinite(model.max_speeds).any():
        raise SpecError(f"--timed: robot {model.name} gives no velocity_limits (the robot "
                        f"file's velocity_limits: {{joint: rad/s or m/s}}; aej-gen --from-urdf "
                        f"writes them from the URDF)")


def timed_path(model: Model, q: ArrayLike) -> Timed:
    """``Timed`` of the postures ``q`` (N, n) along the module's spline within the limits."""
    import toppra

    q = np.asarray(q, dtype=float)
    if len(q) < 2:
        return Timed(np.zeros(len(q)), q, 0.0, None, 1.0)
    moves = np.linalg.norm(np.diff(q, axis=0), axis=1)
    distinct = np.r_[True, moves > 0]
    s = np.r_[0.0, np.cumsum(moves)]
    if s[-1] == 0:
        return Timed(np.zeros(len(q)), q, 0.0, None, 1.0)
    s_kept, q_kept = s[distinct] / s[-1], q[distinct]
    path = toppra.SplineInterpolator(s_kept, q_kept)
    speeds = model.max_speeds
    constraints = [toppra.constraint.JointVelocityConstraint(np.c_[-speeds, speeds])]
    accelerations = model.max_accelerations
    limited_acc = np.isfinite(accelerations)
    if limited_acc.any():
        bound = np.where(limited_acc, accelerations, 1e12)
        constraints.append(toppra.constraint.JointAccelerationConstraint(
            np.c_[-bound, bound],
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation))
    try:
        solver = toppra.algorithm.TOPPRA(constraints, path, gridpoints=s_kept,
                                         parametrizer="ParametrizeConstAccel")
        _, sd, _ = solver.compute_parameterization(0, 0)
    except Exception as exc:  # noqa: BLE001 - the library's own failure, reported as such
        raise TimingError(f"TOPP-RA failed ({type(exc).__name__}: {exc})") from None
    if sd is None or not np.all(np.isfinite(sd)):
        raise TimingError("TOPP-RA found no timing within the limits along the path")
    ds = np.diff(s_kept)
    with np.errstate(divide="ignore"):
        t_kept = np.r_[0.0, np.cumsum(2 * ds / (sd[:-1] + sd[1:]))]
    speed_ratio, acc_ratio = _worst_ratios(path, s_kept, sd, t_kept, speeds,
                                           accelerations if limited_acc.any() else None)
    stretch = max(1.0, speed_ratio, np.sqrt(acc_ratio) if acc_ratio is not None else 1.0)
    if stretch > 1.0 + SETTLE:
        t_kept = t_kept * stretch
        speed_ratio /= stretch
        acc_ratio = acc_ratio / stretch ** 2 if acc_ratio is not None else None
    else:
        stretch = 1.0
    t = t_kept[np.cumsum(distinct) - 1]
    return Timed(t, q, float(speed_ratio),
                 float(acc_ratio) if acc_ratio is not None else None, float(stretch))


def _worst_ratios(path, s, sd, t, speeds, accelerations):
    """max |qdot| / limit and max |qddot| / limit over ``CHECK_SAMPLES`` points a step of
    the timing (constant path acceleration between postures)."""
    fraction = np.linspace(0.0, 1.0, CHECK_SAMPLES + 1)
    dt = np.diff(t)
    sdd = (sd[1:] - sd[:-1]) / np.where(dt > 0, dt, np.inf)     # constant a step
    # Within a step: s(tau) = s_k + sd_k tau + sdd tau^2 / 2, sd(tau) = sd_k + sdd tau.
    tau = dt[:, None] * fraction[None, :]
    ss = s[:-1, None] + sd[:-1, None] * tau + 0.5 * sdd[:, None] * tau ** 2
    ssd = sd[:-1, None] + sdd[:, None] * tau
    ss, ssd = ss.ravel(), ssd.ravel()
    ssdd = np.repeat(sdd, len(fraction))
    ss = np.clip(ss, s[0], s[-1])
    dq, ddq = path(ss, 1), path(ss, 2)
    qdot = dq * ssd[:, None]
    qddot = ddq * ssd[:, None] ** 2 + dq * ssdd[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        speed_ratio = float(np.nanmax(np.abs(qdot) / speeds))
        acc_ratio = (float(np.nanmax(np.abs(qddot) / accelerations))
                     if accelerations is not None else None)
    return speed_ratio, acc_ratio
