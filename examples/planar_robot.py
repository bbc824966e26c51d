"""A shipped planar 3R chain (r = 1) following a circle with every method, side by side on
one measure: the CI of the robot's own task Jacobian at the postures reached.

    python examples/planar_robot.py [--points N]
"""

import argparse

import aej

ROBOT = "planar_3r"
PATH = {"kind": "circle", "center": [0.9, 1.2], "radius": 0.3, "laps": 1}
START = {"q1": 0.3}
METHODS = ("pinv", "nullspace", "fixed", "adaptive")


def main(points=200):
    # The robot: its generated model, with its joints, limits and coefficient box.
    robot = aej.load_robot(ROBOT)
    task = aej.Task(robot, path={**PATH, "points": points}, initial=START)
    for method in METHODS:
        result = aej.solve(task, method)
        s = result.summary
        print(f"{method:10} {result.solved}/{s['points']} points, task GCI {s['task_gci']:.4f}, "
              f"own matrix ({s['ci_matrix']}) GCI {s['gci']:.4f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=200)
    main(parser.parse_args().points)
