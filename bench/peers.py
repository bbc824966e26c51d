"""Benchmark: the Panda tasks with aej beside roboticstoolbox-python and Pinocchio.

    pip install roboticstoolbox-python pin   # optional, development only
    python bench/peers.py [--points 800] [--repeats 5]

Both peers get the same robot (the Franka Panda's modified DH table with the
flange, built here and checked against aej's model), the same targets, and
the previous solution as the seed of each point: roboticstoolbox's
``ikine_LM`` (a Levenberg-Marquardt solver), and a damped least-squares loop on
Pinocchio's frame Jacobian (lambda = 0.01) that stops, like aej, when
max|dq| <= tolerance. Every row reports the CI of J_q at the postures reached
(so the columns compare like with like; aej's own GCI column is that of the
matrix each of its methods inverts). Times per point are medians of ``--repeats``
runs, side by side in one process (aej's ``optimal``, which takes tens of seconds
a run, is timed once).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from page import page  # noqa: E402

from aej.driver import follow  # noqa: E402
from aej.methods import make_method  # noqa: E402
from aej.model import load_model  # noqa: E402
from aej.metrics import cyclicity, limit_violations  # noqa: E402
from aej.tasks import initial_posture, load_task  # noqa: E402

DH = [(0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
      (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
      (0.088, 0.0, np.pi / 2)]
FLANGE = 0.107


def jq_ci(model, q, target):
    x = model.task_position(q, target)
    _, J_q, _ = model.linearize(x, q)
    s = np.linalg.svd(J_q, compute_uv=False)
    return s[-1] / s[0]


def metrics(model, task, name, qs, targets, seconds, residual):
    q = np.array(qs)
    steps = np.diff(q, axis=0)
    ci = [jq_ci(model, qk, t) for qk, t in zip(q, targets)]
    violations = limit_violations(model, q)
    path = task.path(model)
    drift, _ = cyclicity(q, path.period, path.period_reason)
    shown = f"{drift['last_period']:.2e}" if drift else "-"
    return (f"| {name} | {len(q)}/{len(targets)} | {seconds / max(len(q), 1) * 1e6:.1f} | "
            f"{residual:.1e} | {np.mean(ci):.4f} | {np.min(ci):.4f} | "
            f"{np.linalg.norm(steps, axis=1).sum():.3f} | {np.abs(steps).max():.4f} | "
            f"{violations['points'] if violations else '-'} | {shown} |")


def rtb_robot():
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = [rtb.RevoluteMDH(a=a, d=d, alpha=alpha) for a, d, alpha in DH]
    return rtb.DHRobot(links, tool=SE3.Tz(FLANGE), name="panda")


def pinocchio_model():
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i, (a, d, alpha) in enumerate(DH):
        placement = (pin.SE3(pin.utils.rotate("x", alpha), np.zeros(3))
                     * pin.SE3(np.eye(3), np.array([a, 0.0, 0.0]))
                     * pin.SE3(np.eye(3), np.array([0.0, 0.0, d])))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
    frame = model.addFrame(pin.Frame("flange", parent, 0,
                                     pin.SE3(np.eye(3), np.array([0.0, 0.0, FLANGE])),
                                     pin.FrameType.OP_FRAME))
    return model, model.createData(), frame


def run_rtb(robot, model, targets, q0, pose, reference):
    from spatialmath import SE3

    mask = [1, 1, 1, 1, 1, 1] if pose else [1, 1, 1, 0, 0, 0]
    q, qs = q0.copy(), []
    start = time.perf_counter()
    for target in targets:
        rotation = reference if pose else np.eye(3)
        Tep = SE3.Rt(rotation, target[:3])
        solution = robot.ikine_LM(Tep, q0=q, mask=mask, tol=1e-12, ilimit=100, slimit=1)
        if not solution.success:
            break
        q = solution.q
        qs.append(q.copy())
    return qs, time.perf_counter() - start


def run_rtb_cpp(robot, model, targets, q0, pose, reference):
    """roboticstoolbox's C++ Levenberg-Marquardt (``ETS.ik_LM``), seeded point by point."""
    from spatialmath import SE3

    ets = robot.ets()
    mask = np.array([1, 1, 1, 1, 1, 1] if pose else [1, 1, 1, 0, 0, 0], dtype=float)
    q, qs = q0.copy(), []
    start = time.perf_counter()
    for target in targets:
        rotation = reference if pose else np.eye(3)
        Tep = SE3.Rt(rotation, target[:3]).A
        solution = ets.ik_LM(Tep, q0=q, ilimit=100, slimit=1, tol=1e-12, mask=mask,
                             joint_limits=False)
        if not solution.success:
            break
        q = np.asarray(solution.q, dtype=float)
        qs.append(q.copy())
    return qs, time.perf_counter() - start


def run_pinocchio(pmodel, data, frame, targets, q0, pose, reference, tolerance=1e-10):
    import pinocchio as pin

    q, qs = q0.copy(), []
    frame_type = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    start = time.perf_counter()
    for target in targets:
        for _ in range(100):
            pin.framesForwardKinematics(pmodel, data, q)
            placement = data.oMf[frame]
            error = target[:3] - placement.translation
            J = pin.computeFrameJacobian(pmodel, data, q, frame, frame_type)
            if pose:
                error = np.concatenate([error, pin.log3(reference @ placement.rotation.T)])
            else:
                J = J[:3]
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(len(error)), error)
            q = q + dq
            if np.max(np.abs(dq)) <= tolerance:
                break
        else:
            break
        qs.append(q.copy())
    return qs, time.perf_counter() - start


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--points", type=int, default=None, help="first N points of each task")
    p.add_argument("--repeats", type=int, default=5, help="runs per solver; the median is shown")
    p.add_argument("--page", default=None, help="also write the tables as this docs page")
    args = p.parse_args()
    with page(args.page, "Beside other solvers: every table"):
        run(args)


def run(args):
    robot = rtb_robot()
    pmodel, data, frame = pinocchio_model()
    import pinocchio as pin
    import roboticstoolbox

    rtb_version = roboticstoolbox.__version__

    for task_name, pose in (("panda_position_circle", False), ("panda_pose_circle", True)):
        task = load_task(ROOT / "tasks" / f"{task_name}.yaml")
        model = load_model(task.robot)
        targets = task.path(model).targets
        if args.points:
            targets = targets[: args.points]
        q0 = initial_posture(task, model, targets[0])
        reference = None
        check = []
        for q in np.random.default_rng(1).uniform(-1, 1, (20, 7)):
            T = robot.fkine(q).A
            pin.framesForwardKinematics(pmodel, data, q)
            check.append(max(np.abs(T[:3, 3] - model.task_position(q)[:3]).max(),
                             np.abs(data.oMf[frame].translation - T[:3, 3]).max()))
        if pose:
            reference = robot.fkine(model.configurations["home"]).A[:3, :3]
        print(f"\n### {task_name} ({len(targets)} points; forward kinematics of the three "
              f"models agree to {max(check):.1e} m)\n")
        print("| solver | solved | us/point | max position error | mean CI of J_q | min CI of J_q "
              "| joint path length | max joint step | limit violations | drift, last period |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name in ("pinv", "dls", "nullspace", "fixed", "adaptive", "optimal"):
            if name != "optimal":   # build and compile outside the timing
                waited = task.with_settings(compile_wait=True).settings
                follow(model, make_method(name, model, waited), targets[:5], q0)
            path = task.path(model)
            seconds = []
            for _ in range(1 if name == "optimal" else args.repeats):
                result = follow(model, make_method(name, model, task.settings), targets, q0,
                                path=path)
                seconds.append(result.elapsed_s)
            residual = float(np.max(result.residual)) if result.solved else float("nan")
            print(metrics(model, task, f"aej {name}", result.q, targets,
                          float(np.median(seconds)), residual))
        for label, runner in ((f"roboticstoolbox {rtb_version} ik_LM (C++)",
                               lambda: run_rtb_cpp(robot, model, targets, q0, pose, reference)),
                              (f"roboticstoolbox {rtb_version} ikine_LM (Python)",
                               lambda: run_rtb(robot, model, targets, q0, pose, reference)),
                              (f"Pinocchio {pin.__version__} frame-Jacobian DLS loop",
                               lambda: run_pinocchio(pmodel, data, frame, targets, q0, pose,
                                                     reference))):
            runs = [runner() for _ in range(args.repeats)]
            qs, seconds = runs[-1][0], float(np.median([t for _, t in runs]))
            error = max((np.linalg.norm(model.task_position(q, t)[:3] - t[:3])
                         for q, t in zip(qs, targets)), default=float("nan"))
            print(metrics(model, task, label, qs, targets, seconds, error))


if __name__ == "__main__":
    main()
