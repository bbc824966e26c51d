"""An arm from its URDF, out of the box: aej-gen --from-urdf writes the robot file (home,
constraints, coefficients and eliminated joints by one principle), aej-gen generates it, and
a 5 cm circle about the tip at home is followed, pose and all, by pinv and adaptive.

    python examples/arm_from_urdf.py [ARM.urdf --base LINK --tip LINK] [--points N]

Without a URDF it writes one: a 7-joint arm of the KUKA iiwa's layout.
"""

import argparse
import tempfile
from pathlib import Path

import aej
from codegen import cli as aej_gen

# (axis, the joint's origin in its parent link, limit): the arm written when none is given
ARM = [("0 0 1", "0 0 0.15", 2.96), ("0 1 0", "0 0 0.19", 2.09), ("0 0 1", "0 0 0.21", 2.96),
       ("0 -1 0", "0 0 0.19", 2.09), ("0 0 1", "0 0 0.21", 2.96), ("0 1 0", "0 0 0.19", 2.09),
       ("0 0 1", "0 0 0.08", 3.05)]
RADIUS = 0.05


def write_arm(path):
    joints = "".join(
        f'<joint name="j{k + 1}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/>'
        f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="{-limit}" upper="{limit}"/></joint>\n'
        for k, (axis, xyz, limit) in enumerate(ARM))
    links = "".join(f'<link name="l{k}"/>' for k in range(8))
    path.write_text(f'<?xml version="1.0"?>\n<robot name="arm7">{links}\n{joints}</robot>\n')
    return path, "l0", "l7"


def main(urdf=None, base=None, tip=None, points=400, task_kind="pose"):
    folder = Path(tempfile.mkdtemp(prefix="aej-arm-"))
    if urdf is None:
        urdf, base, tip = write_arm(folder / "arm7.urdf")
    # 1. The robot file, written by the principle (it prints where the tip is at home).
    robot_file = folder / "arm.yaml"
    assert aej_gen.main(["--from-urdf", str(urdf), "--base", base, "--tip", tip,
                         "--task", task_kind, "--out", str(robot_file)]) == 0
    # 2. Its model.
    assert aej_gen.main([str(robot_file), "--out", str(folder / "gen")]) == 0
    robot = aej.load_robot(str(robot_file), folder / "gen")
    # 3. A circle about the tip at home (the orientation coordinates stay 0: home's).
    centre = [float(v) for v in robot.task_position(robot.configurations["home"])]
    path = {"kind": "circle", "center": centre, "radius": RADIUS, "laps": 1, "points": points}
    for method in ("pinv", "adaptive"):
        result = aej.solve(aej.Task(robot, path=path, solver={"method": method}))
        s = result.summary
        print(f"{method:9} {result.solved}/{s['points']} points, task GCI {s['task_gci']:.4f}, "
              f"joints outside their limits at {s['limit_violations']['points']} points")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", nargs="?", type=Path, default=None)
    parser.add_argument("--base", default=None)
    parser.add_argument("--tip", default=None)
    parser.add_argument("--task", default="pose", choices=("position", "pose"))
    parser.add_argument("--points", type=int, default=400)
    args = parser.parse_args()
    main(args.urdf, args.base, args.tip, args.points, args.task)
