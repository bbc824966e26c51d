"""In a control loop: the Panda's tip follows a figure-eight computed tick by tick, one
``aej.Tracker.step`` a tick at 1 kHz (simulated: the loop does not sleep), with the period
unknown to the Tracker; printed: the step times and how exactly the last lap repeats.

    python examples/control_loop.py [--points N]     # ticks a lap (default 1000: 1 s)
"""

import argparse
import time

import numpy as np

import aej

ROBOT = "panda_position"
TICK = 0.001           # seconds
SIZE = 0.04            # the figure-eight's half-width, metres


def main(points=1000, laps=4):
    robot = aej.load_robot(ROBOT)
    home = robot.configurations["home"]
    tip = robot.task_position(home)
    tracker = aej.Tracker(robot, q0=home, method="adaptive", dt=TICK)
    steps, joints = [], []
    for tick in range(laps * points):
        phase = 2 * np.pi * (tick % points) / points          # the target, as it comes
        target = tip + SIZE * np.array([np.sin(phase), 0.5 * np.sin(2 * phase), 0.0])
        started = time.perf_counter()
        try:
            q = tracker.step(target)
        except aej.PointFailure as failure:     # the robot would stay where it is
            print(f"tick {tick}: refused: {failure.reason}")
            return 1
        steps.append(time.perf_counter() - started)
        joints.append(q)
    steps = np.array(steps) * 1e6
    joints = np.array(joints)
    last = np.max(np.abs(joints[-points:] - joints[-2 * points:-points]))
    print(f"{laps * points} ticks of {TICK * 1e3:g} ms: step median {np.median(steps):.0f} us, "
          f"p99 {np.percentile(steps, 99):.0f} us, max {steps.max():.0f} us")
    print(f"last lap against the one before: largest joint difference {last:.1e} rad "
          f"({tracker.repeated} steps repeated from the Tracker's memory)")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=1000)
    raise SystemExit(main(parser.parse_args().points))
