"""One target at a time, for a control loop: ``aej.Tracker``.

    tracker = aej.Tracker(task)                 # or aej.Tracker("panda_pose", q0=..., ...)
    for target in targets_as_they_come():
        q = tracker.step(target)                # the next joints, (n,)

A Tracker drives a method exactly as ``aej.solve`` does (``aej.driver.follow``), one point
per ``step``: the method sees the targets given so far, never one ahead, and keeps its state
(coefficients, steering) from step to step. Fed a task's targets one at a time it gives
``solve``'s joints wherever ``solve`` does not use what it knows of the whole path: for
``adaptive``, until its period lock takes hold (after the first lap of a closed path).

**Cyclicity online.** A closed path's period is not known to a Tracker; it finds it in the
targets. Each recent target is kept with its step's number: where the target of step k
equals (to ``TARGET_TOLERANCE``) that of step k - P, the targets repeat with period P. A
method with a period lock (``adaptive``: ``aej.methods.lock``) is then given one, seeded with
the postures and coefficients of the last P steps, as ``solve`` gives it one from the path's
definition: it joins its record at once where the run has come back to itself within one step,
else closes onto it over the next period, and from then on each posture repeats the one a
period earlier. Where the targets stop repeating with that
period, the lock is dropped and the method runs free. ``period`` gives the period instead
(a lock from the first step, as ``solve``'s).

Besides, a step whose target and starting posture and coefficients equal an earlier step's
(to ``TARGET_TOLERANCE`` and ``REPEAT_TOLERANCE``) returns that step's answer: a method whose
point is a function of where it starts (``fixed``; a locked ``adaptive``) then repeats its
answers exactly, at the cost of a lookup. ``memory`` steps are kept (the longest period).

**Limits per step.** Where the joint limits are bounds (``solver.limits``, the default) a
posture the method returns outside them is solved again inside them (``aej.limits``), or the
step is refused. With ``dt`` (the tick, seconds) a step whose joint moves would pass a joint's
``velocity_limits`` within ``dt`` is solved again without a self-motion (plain RMC, the
coefficients and the constraint levels held: the least joint motion the method allows),
and refused where that too is too fast. A refused step raises ``aej.PointFailure`` with
the reason and leaves the Tracker as it was: its posture, task position, coefficients and
memory (a method's own counters may have moved).
"""

from __future__ import annotations

import os
from collections import OrderedDict

import numpy as np
from numpy.typing import ArrayLike

from .api import load_robot, start_posture
from .driver import kept_point
from .errors import PointFailure, SpecError
from .limits import LimitGuard, any_outside
from .methods import make_method
from .model import Model
from .tasks import Task

WHOLE_PATH = ("optimal", "fixed-search")     # methods that need every target before the first
TARGET_TOLERANCE = 1e-12                     # targets this close count as equal
REPEAT_TOLERANCE = 1e-9                      # a repeated step's posture and coefficients
MEMORY = 20_000                              # steps kept (20 s at 1 kHz): the longest period


class _Seen:
    """The targets a method may look at: the one of the current step, at its index (a
    method indexes its targets by the point's number; only the current one is kept)."""

    def __init__(self, m):
        self.k = -1
        self.target = np.zeros(m)

    def __len__(self):
        return self.k + 1

    def __getitem__(self, index):
        if isinstance(index, slice):
            start, stop, _ = index.indices(self.k + 1)
            return np.tile(self.target, (max(stop - start, 0), 1))
        index = np.asarray(index)
        if index.ndim == 0:
            if int(index) not in (self.k, -1):
                raise IndexError(f"a Tracker's method sees only the current target ({self.k})")
            return self.target
        return np.tile(self.target, (index.size, 1)).reshape(index.shape + self.target.shape)


class Tracker:
    """Solve one target at a time from the robot's state (the module's rule).

    Args:
        task_or_robot: an ``aej.Task`` (its robot, solver settings and start posture), or a
            robot: a name, a robot YAML path or an ``aej.Model``.
        q0: the start posture (default: the task's, else the robot's ``home``).
        method: a method's name (default: the task's first, else ``adaptive``).
        dt: the tick in seconds: a step that would move a joint faster than its velocity
            limit is solved again without a self-motion, else refused (default: none).
        period: the targets' period in steps, where it is known (default: found in the
            targets, the module's rule).
        memory: recent steps kept for cyclicity online, the longest period found (0: none).
        compiled: step with the robot's C Tracker (``aej.c_library``; fixed, adaptive,
            pinv, dls and nullspace; built once with these settings into the kernel cache,
            which needs a C compiler):
            the same step without Python between the kernels, except that a posture outside
            the joint limits is refused where this Tracker first looks for one inside them.
        **settings: solver settings (``aej-run options``) over the task's.

    Raises:
        SpecError: an unknown setting or method, one that needs the whole path, or a start
            posture of the wrong size.
    """

    def __init__(self, task_or_robot: Task | Model | str | os.PathLike,
                 q0: ArrayLike | None = None, method: str | None = None,
                 dt: float | None = None, period: int | None = None, memory: int = MEMORY,
                 compiled: bool = False, **settings) -> None:
        if isinstance(task_or_robot, Task):
            task = task_or_robot.with_settings(**settings) if settings else task_or_robot
        else:
            model = (task_or_robot if isinstance(task_or_robot, Model)
                     else load_robot(task_or_robot))
            task = Task(model, targets=np.zeros((1, model.m)), solver=settings or None,
                        name="tracker")
        self.model = model = task.model()
        self.method_name = method or (task.methods[0] if isinstance(task_or_robot, Task)
                                      else "adaptive")
        if self.method_name in WHOLE_PATH:
            raise SpecError(f"Tracker: method {self.method_name} needs the whole path before "
                            f"its first point; use aej.solve")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise SpecError(f"Tracker: dt = {dt!r}; give a tick in seconds > 0")
        self.dt = dt
        if period is not None and not (isinstance(period, int) and 1 <= period <= memory):
            raise SpecError(f"Tracker: period = {period!r}; give a whole number of steps from "
                            f"1 to memory ({memory})")
        self.period = period
        self.memory = int(memory)
        self.settings = task.settings
        if q0 is None:
            if isinstance(task_or_robot, Task):
                q0 = start_posture(task).q
            else:
                q0 = model.configurations.get("home")
                if q0 is None:
                    raise SpecError(f"Tracker: robot {model.name} has no home posture; give q0")
        q0 = np.array(q0, dtype=float).reshape(-1)
        if q0.shape != (model.n,) or not np.all(np.isfinite(q0)):
            raise SpecError(f"Tracker: q0 needs {model.n} finite joints ({', '.join(model.joints)})")
        self._compiled = None
        if compiled:
            from .c_library import CompiledStep

            self._compiled = CompiledStep(model, self.settings, self.method_name, self.memory,
                                          period, dt)
            self.method = None
        else:
            self.method = make_method(self.method_name, model, self.settings)
        self.reset(q0)

    def reset(self, q: ArrayLike) -> None:
        """Start again from the posture ``q``: the method's state and the memory cleared."""
        q = np.array(q, dtype=float).reshape(-1)
        if q.shape != (self.model.n,) or not np.all(np.isfinite(q)):
            raise SpecError(f"Tracker.reset: q needs {self.model.n} finite joints")
        if self._compiled is not None:
            self._compiled.reset(q)
            self._follow_compiled()
            return
        self.q = q
        self.x = None
        self.f = self.model.fixed_coefficients()
        self.k = 0
        self._seen = _Seen(self.model.m)
        self._answers = OrderedDict()
        self._last_seen = {}          # a target's key -> the last step that had it
        size = max(self.memory, 1)
        model = self.model
        self._ring_target = np.full((size, model.m), np.nan)
        self._ring_q = np.zeros((size, model.n))
        self._ring_f = np.zeros((size, model.p))
        self._begun = False
        self.guard = (LimitGuard(self.model, self.method, q)
                      if self.settings.limits == "bounds" else None)
        self.repeated = 0          # steps answered from the memory
        self.slowed = 0            # steps solved again without a self-motion, for the speeds

    def step(self, target: ArrayLike) -> np.ndarray:
        """The joints (n,) that reach ``target`` (m,) from the current posture.

        Raises:
            PointFailure: the target cannot be reached from here (inside the limits, at the
                joints' speeds where ``dt`` is given); the Tracker is left as it was.
        """
        model = self.model
        target = np.array(target, dtype=float).reshape(-1)
        if target.shape != (model.m,) or not np.isfinite(target).all():
            raise SpecError(f"Tracker.step: a target is {model.m} finite task coordinates "
                            f"({', '.join(model.task)})")
        if self._compiled is not None:
            self._compiled.step(target)
            self._follow_compiled()
            return self.q.copy()
        if not self._begun:
            self._seen.k, self._seen.target = 0, target
            with np.errstate(all="ignore"):
                self.x = model.task_position(self.q, target)
            self.method.begin(self._seen, self.q, None)
            self.method.targets = self._seen       # begin keeps a copy: the live view instead
            self._begun = True
        key = np.round(target / TARGET_TOLERANCE).tobytes()
        gap = self._period_of(key, target)
        run = self.method.run
        lock_before = run.lock if run is not None else None
        self._follow_period(gap, target)
        try:
            point = self._repeated(key, target)
            if point is None:
                point = self._solved(target)
            point = self._within_speed(point, target)
        except PointFailure:
            if run is not None:
                run.lock = lock_before
            raise
        self._keep(key, target, point)
        self.q, self.x, self.f = point.q, point.x, point.f
        self.k += 1
        return np.array(self.q)

    def _follow_compiled(self):
        """The C Tracker's state as this Tracker's attributes."""
        compiled = self._compiled
        self.k, self.repeated, self.slowed = compiled.counts
        self.q, self.f = compiled.q.copy(), compiled.f.copy()
        self.x = compiled.x.copy() if self.k else None

    def _period_of(self, key, target):
        """P where this step's target is that of P steps before (within the memory), or
        None."""
        earlier = self._last_seen.get(key)
        if earlier is None or not 0 < self.k - earlier:
            return None
        gap = self.k - earlier
        return gap if self._repeats(gap, target) else None

    def _follow_period(self, gap, target):
        """Give the method a period lock where the targets repeat (the module's rule), or
        drop it where they no longer repeat with its period."""
        method = self.method
        if method.run is None or method.levels is None:
            return
        lock = method.run.lock
        if lock is not None:
            if self.k >= lock.period and not self._repeats(lock.period, target):
                method.run.lock = None              # the targets left the period
            return
        want = self.period if self.period is not None else gap
        if want is None:
            return
        if self.period is not None and self.k > 0 and gap != want:
            return
        method.run.lock = self._new_lock(want)

    def _repeats(self, period, target):
        """Whether ``target`` (this step's) is that of ``period`` steps before."""
        if period > self.memory:
            return False
        earlier = self._ring_target[(self.k - period) % self.memory]
        return bool(np.max(np.abs(earlier - target)) <= TARGET_TOLERANCE)

    def _new_lock(self, period):
        """A period lock of ``period`` steps, seeded with the last ``period`` steps."""
        from types import SimpleNamespace

        from .methods.lock import PeriodLock

        # Told the path ends two periods from now, the lock joins its record at once where
        # the run is back to itself, else closes onto it over the next period (``solve``
        # waits up to a lap for the run to come back, knowing the path's length).
        lock = PeriodLock(SimpleNamespace(period=period, lap=period), self.model,
                          self.k + 2 * period, join=self.method.joins)
        first = self.k - period
        if first >= 0:
            steps = [j % self.memory for j in range(first, self.k)]
            for j, slot in zip(range(first, self.k), steps):
                lock.observe(j, self._ring_f[slot], self._ring_q[slot])
            # Back to itself within the largest joint step of the last period (as the first
            # lap's, which ``solve``'s lock measures).
            q = self._ring_q[steps]
            lock.join_within = float(np.max(np.abs(np.diff(q, axis=0)), initial=0.0))
        return lock

    def _keep(self, key, target, point):
        """Remember this step: its target, answer, and the posture it started from."""
        if not self.memory:
            return
        slot = self.k % self.memory
        self._ring_target[slot] = target
        self._ring_q[slot] = point.q
        self._ring_f[slot] = np.asarray(point.f, dtype=float).reshape(self.model.p)
        self._last_seen[key] = self.k
        if len(self._last_seen) > 2 * self.memory:
            old = self.k - self.memory
            self._last_seen = {k: j for k, j in self._last_seen.items() if j > old}
        self._answers[key] = (target, self.q, np.array(self.f, dtype=float), point)
        self._answers.move_to_end(key)
        while len(self._answers) > self.memory:
            self._answers.popitem(last=False)

    def _repeated(self, key, target):
        """The answer of an earlier step at this target from this posture, or None."""
        seen = self._answers.get(key)
        if seen is None:
            return None
        seen_target, q_in, f_in, point = seen
        f = np.asarray(self.f, dtype=float)
        if (np.max(np.abs(seen_target - target)) <= TARGET_TOLERANCE
                and np.max(np.abs(q_in - self.q)) <= REPEAT_TOLERANCE
                and (f.shape != f_in.shape or np.max(np.abs(f_in - f), initial=0.0)
                     <= REPEAT_TOLERANCE)):
            self.repeated += 1
            # The method's own state follows the answer, as after a point it solved.
            self.method.moved(self.k, point)
            return point
        return None

    def _solved(self, target):
        """The method's point at ``target`` (inside the limits where they are bounds)."""
        model, k = self.model, self.k
        self._seen.k, self._seen.target = k, target
        with np.errstate(all="ignore"):
            try:
                points = self.method.solve_points(self.q, self.x, k, self.f)
            except PointFailure as failure:
                reason = failure.reason + (self.guard.reach_clause(target) if self.guard else "")
                raise PointFailure(reason, failure.q, failure.iterations) from None
            except np.linalg.LinAlgError as exc:
                raise PointFailure(f"linear algebra: {exc}", self.q, 0) from None
        point = points[0]
        outside = self.guard is not None and bool(any_outside(model, point.q)[0])
        # The driver's own checks of a point (a Rejected is a PointFailure).
        return kept_point(model, self.method, self.guard, point, outside, self.q, self.f,
                          target, k)[0]

    def _within_speed(self, point, target):
        """``point``, where its joint moves keep within the velocity limits over ``dt``; else,
        for a method with constraint rows, the step solved again without a self-motion (plain
        RMC with the coefficients held and the constraints at their levels: the least motion
        the method allows), where that keeps within them; else the step is refused."""
        too_fast = self._too_fast(point.q)
        if too_fast is None:
            return point
        if getattr(self.method, "uses_coefficients", False):
            try:
                with np.errstate(all="ignore"):
                    held = self.method.resolve_point(self.q, self.x, target, self.f)
            except PointFailure:
                held = None
            if (held is not None and self._too_fast(held.q) is None
                    and not (self.guard is not None and any_outside(self.model, held.q)[0])):
                self.method.moved(self.k, held)
                self.slowed += 1
                return held
        raise PointFailure(too_fast, self.q, 0)

    def _too_fast(self, q):
        """Why moving to ``q`` within ``dt`` passes a velocity limit, or None."""
        if self.dt is None:
            return None
        limits = self.model.max_speeds
        speeds = np.abs(q - self.q) / self.dt
        over = np.flatnonzero(speeds > limits)
        if not over.size:
            return None
        j = int(over[np.argmax(speeds[over] / limits[over])])
        return (f"too fast for one tick of {self.dt:g} s: {self.model.joints[j]} would move at "
                f"{speeds[j]:.4g} per second, above its velocity limit {limits[j]:g}")

