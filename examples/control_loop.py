"""In a control loop: the Panda's tip follows a figure-eight computed tick by tick, one
``aej.Tracker.step`` a tick, a lap a second at 1 kHz (simulated: the loop does not sleep),
with the period unknown to the Tracker; printed: the step times, how exactly the last lap
repeats, and the joint speeds against the robot's limits.

    python examples/control_loop.py [--points N]     # ticks a lap of 1 s (default 1000: 1 kHz)
"""

import argparse
import time

import numpy as np

import aej

ROBOT = "panda_position"
LAP_S = 1.0            # seconds a lap of the figure-eight takes
SIZE = 0.04            # the figure-eight's half-width, metres


def main(points=1000, laps=4):
    robot = aej.load_robot(ROBOT)
    home = robot.configurations["home"]
    tip = robot.task_position(home)
    tick = LAP_S / points                                     # 1 ms at the default
    tracker = aej.Tracker(robot, q0=home, method="adaptive", dt=tick)
    steps, joints = [], []
    for k in range(laps * points):
        phase = 2 * np.pi * (k % points) / points             # the target, as it comes
        target = tip + SIZE * np.array([np.sin(phase), 0.5 * np.sin(2 * phase), 0.0])
        started = time.perf_counter()
        try:
            q = tracker.step(target)
        except aej.PointFailure as failure:     # the robot would stay where it is
            print(f"tick {k}: refused: {failure.reason}")
            return 1
        steps.append(time.perf_counter() - started)
        joints.append(q)
    steps = np.array(steps) * 1e6
    joints = np.array(joints)
    last = np.max(np.abs(joints[-points:] - joints[-2 * points:-points]))
    print(f"{laps * points} ticks of {tick * 1e3:g} ms: step median {np.median(steps):.0f} us, "
          f"p99 {np.percentile(steps, 99):.0f} us, max {steps.max():.0f} us")
    print(f"last lap against the one before: largest joint difference {last:.1e} rad "
          f"({tracker.repeated} steps repeated from the Tracker's memory)")
    speeds = np.max(np.abs(np.diff(joints, axis=0)), axis=0) / tick / robot.max_speeds
    print(f"joint speeds up to {speeds.max():.0%} of their limits ({tracker.slowed} steps "
          f"solved again without a self-motion, to keep within them)")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=1000)
    raise SystemExit(main(parser.parse_args().points))
