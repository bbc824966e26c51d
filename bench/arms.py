"""Real arms from URDF, out of the box: every method on each arm's own robot file.

For each arm of a public robot-description package (``example-robot-data``, an optional
development dependency: ``pip install example-robot-data``) the robot file is written by
``aej-gen --from-urdf`` exactly as a user gets it, generated, and followed on a 5 cm
horizontal circle about the tip at ``home``, three laps of 400 points (``--path`` for the
harder ones: a 0.20 m vertical circle, a line out to 90% of the reach and back, a tool
tilting by +-30 degrees), with the position task for every arm and the pose task for the arms
of 7 joints or more. The start is solved
from ``home`` (no joint given). Each method runs with ``solver: {method: NAME}`` and nothing
else. Printed per arm, task and method: solved points, task GCI and CI min (the robot's own
task Jacobian), the method's own matrix's CI min, drift at equal targets over the last lap,
points outside the limits the URDF states (counted from the URDF itself), us/point, and the
reason of a stop; then the spread over arms of adaptive against the others.

    python bench/arms.py [--arms panda,xarm7] [--methods pinv,nullspace,adaptive] [--out DIR]
                         [--path circle|vertical|line|tilt] [--peer]

--peer adds a QP differential-IK peer with the limits as constraints, pink
(``bench/qp_peer.py``; ``pip install pin-pink qpsolvers quadprog``), and the spread of
adaptive against it: the paths it follows whole that adaptive does too, and the task GCI there.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import aej  # noqa: E402
from aej.limits import sample_postures  # noqa: E402
from codegen import cli as gen_cli  # noqa: E402
from page import page  # noqa: E402

# (name, URDF under the package's robots/ folder, base link, tip link)
ARMS = [
    ("panda", "panda_description/urdf/panda.urdf", "panda_link0", "panda_link8"),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", "link_base", "link7"),
    ("baxter_left", "baxter_description/urdf/baxter.urdf", "left_arm_mount", "left_wrist"),
    ("talos_left", "talos_data/robots/talos_reduced.urdf", "torso_2_link", "arm_left_7_link"),
    ("tiago", "tiago_description/robots/tiago.urdf", "torso_fixed_link", "arm_7_link"),
    ("pr2_left", "pr2_description/urdf/pr2.urdf", "torso_lift_link", "l_wrist_roll_link"),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", "base_link", "ee_link"),
    ("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_link_base",
     "j2s6s200_end_effector"),
]
METHODS = ("pinv", "nullspace", "adaptive")
PEER = "pink"       # the QP peer's method name (bench/qp_peer.py; where pink is installed)
RADIUS, LAPS, PER_LAP = 0.05, 3, 400


def robots_folder():
    """The robots/ folder of the installed example-robot-data, or None."""
    try:
        import example_robot_data   # noqa: F401
    except ImportError:
        pass
    for base in map(Path, sys.path):
        candidate = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    prefix = Path(sys.prefix) / "lib"
    for candidate in prefix.glob("python*/site-packages/cmeel.prefix/share/example-robot-data/"
                                 "robots"):
        return candidate
    return None


def arm_robot(folder, work, name, urdf, base, tip, task):
    """The generated model of the robot file ``aej-gen --from-urdf`` writes for an arm."""
    robot = work / f"{name}_{task}.yaml"
    if not robot.exists():
        said = io.StringIO()     # the files written and the next commands: the work folder's
        with contextlib.redirect_stdout(said):
            code = gen_cli.main(["--from-urdf", str(folder / urdf), "--base", base, "--tip",
                                 tip, "--task", task, "--out", str(robot)])
            if code == 0:
                assert gen_cli.main([str(robot), "--out", str(work / "gen")]) == 0
        if code != 0:
            return None
        print(next(line for line in said.getvalue().splitlines() if line.startswith("home:")))
    return aej.load_robot(str(robot), work / "gen")


ADAPTIVE = {}    # --adaptive: solver.adaptive settings for the experiment (default: none)


# --path: what each arm follows, from the tip at home.
#   circle: RADIUS in the base's x-y plane, LAPS laps of PER_LAP points;
#   vertical: 0.20 m in the base's x-z plane through the tip at home, where it starts,
#             three laps in 301 points;
#   line: out along the base-to-tip direction to 90% of the reach and back (201 points),
#     the reach being the farthest tip of 4096 seeded postures inside the limits;
#   tilt: pose tasks only, the tool tilted about the base's y axis by 30 sin(2 pi s) degrees
#     at the home position, three laps in 301 points (one lap of 100 repeated: period 100).
PATHS = ("circle", "vertical", "line", "tilt")
LAP_POINTS = {"circle": PER_LAP, "vertical": 100, "tilt": 100, "line": 200}   # points a lap


def reach(model, samples=4096, seed=0):
    """The farthest the tip gets from the base over seeded postures inside the limits."""
    q = sample_postures(model, samples, seed)
    position = [i for i in range(model.m) if i not in model.orientation]
    home = model.configurations["home"]
    x = model.task_position(home)
    return max(float(np.linalg.norm(model.task_position(p, x)[position])) for p in q)


def path_task(model, method, kind="circle"):
    """The task of path ``kind`` (``PATHS``) for ``method``, or None where it does not apply."""
    home = model.configurations["home"]
    tip = model.task_position(home)
    centre = list(map(float, tip))
    position = [i for i in range(model.m) if i not in model.orientation]
    # The kernels built before the first point: the time per point is the compiled
    # kernels' (the first run on an empty cache counts the compiler apart, compile_s).
    solver = {"method": method, "compile_wait": True,
              **({"adaptive": ADAPTIVE} if ADAPTIVE else {})}
    if kind == "circle":
        path = {"kind": "circle", "center": centre, "radius": RADIUS, "laps": LAPS,
                "points": LAPS * PER_LAP + 1}
        return aej.Task(model, path=path, solver=solver)
    if kind == "vertical":
        # Through the tip at home, where it starts: the centre 0.20 m from it along x.
        start_centre = list(centre)
        start_centre[position[0]] -= 0.20
        path = {"kind": "circle", "center": start_centre, "radius": 0.20, "laps": 3,
                "points": 301, "plane": [model.task[position[0]], model.task[position[2]]]}
        return aej.Task(model, path=path, solver=solver)
    if kind == "line":
        start = tip[position]
        out = start / np.linalg.norm(start) * 0.9 * reach(model)
        s = 0.5 - 0.5 * np.cos(np.linspace(0.0, 2 * np.pi, 201))
        targets = np.tile(tip, (len(s), 1))
        targets[:, position] = start + np.outer(s, out - start)
        return aej.Task(model, targets=targets, solver=solver)
    if kind == "tilt":
        if not model.orientation:
            return None
        # One lap of 100 points repeated exactly (and closed): a path of period 100.
        s = np.linspace(0.0, 1.0, 101)[:-1]
        lap = np.tile(tip, (len(s), 1))
        lap[:, model.orientation[1]] = np.sin(np.radians(30.0) * np.sin(2 * np.pi * s))
        targets = np.vstack([lap] * 3 + [lap[:1]])
        return aej.Task(model, path={"kind": "points", "points": targets.tolist(),
                                     "period": 100}, solver=solver)
    raise ValueError(kind)


def circle_task(model, method):
    """The 5 cm circle of the arm criteria (``path_task``'s circle)."""
    return path_task(model, method, "circle")


def urdf_outside(urdf, model, q):
    """Points of ``q`` outside the joint limits the URDF itself states (read here with
    ElementTree, not through aej's robot file)."""
    import xml.etree.ElementTree as ElementTree
    limits = {}
    for joint in ElementTree.parse(urdf).getroot().iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic") and limit is not None:
            limits[joint.get("name")] = (float(limit.get("lower", 0)), float(limit.get("upper", 0)))
    bad = np.zeros(len(q), dtype=bool)
    for i, name in enumerate(model.joints):
        if name in limits:
            low, high = limits[name]
            bad |= (q[:, i] < low) | (q[:, i] > high)
    return int(bad.sum())


def lap_drift(q, path_kind):
    """The largest joint difference at equal targets between the last lap of the joints ``q``
    and the one before (None where there are not two laps)."""
    period = LAP_POINTS[path_kind]
    if len(q) < 2 * period:
        return None
    return float(np.max(np.abs(q[-period:] - q[-2 * period:-period])))


def run(arms, methods, work, kinds=("position", "pose"), path_kind="circle"):
    folder = robots_folder()
    if folder is None:
        print("example-robot-data is not installed: pip install example-robot-data")
        return 1
    rows = []
    print("drift: the summary's last period (as aej-run's table); lap drift: the last lap "
          "against the one before it, at equal targets")
    header = (f"{'arm':12} {'task':8} {'method':10} {'solved':>11} {'task GCI':>9} "
              f"{'task min':>9} {'own min':>9} {'drift':>8} {'lap drift':>9} {'limits':>6} "
              f"{'us/pt':>8}")
    print(header)
    for name, urdf, base, tip in ARMS:
        if arms and name not in arms:
            continue
        for task_kind in kinds:
            if task_kind == "pose" and rows and rows[-1][0] == name and rows[-1][4] < 7:
                continue
            model = arm_robot(folder, work, name, urdf, base, tip, task_kind)
            if model is None:
                continue
            for method in methods:
                task = path_task(model, method if method != PEER else "pinv", path_kind)
                if task is None:
                    continue
                if method == PEER:
                    rows.append(peer_row(folder, urdf, base, tip, model, task, name,
                                         task_kind, path_kind))
                    continue
                result = aej.solve(task)
                s = result.summary
                limits = urdf_outside(folder / urdf, model, result.joints)
                cyclic = s["cyclicity"] or {}
                last = cyclic.get("last_period", float("nan"))
                lap = lap_drift(result.joints, path_kind)
                rows.append((name, task_kind, method, s, model.n))
                print(f"{name:12} {task_kind:8} {method:10} "
                      f"{result.solved:>5}/{s['points']:<5} "
                      f"{s['task_gci'] or 0:9.4f} {s['task_ci_min'] or 0:9.4f} "
                      f"{float(np.min(result.ci)) if result.solved else 0:9.2e} "
                      f"{last:8.1e} {lap if lap is not None else float('nan'):9.1e} "
                      f"{limits:>6} {(s['time_per_point_s'] or 0) * 1e6:8.1f}"
                      + (f"  stop: {result.failure['reason'][:160]}" if result.failure else ""),
                      flush=True)
    spread(rows)
    return rows


def peer_row(folder, urdf, base, tip, model, task, name, task_kind, path_kind):
    """The QP peer's row (``bench/qp_peer.py``), measured as aej's runs are: solved points in
    a row, the task CI of the robot's own Jacobian, lap drift, points outside the URDF's
    limits, us a point."""
    import qp_peer

    targets = task.path(model).targets
    peer = qp_peer.Peer(folder / urdf, model, base, tip)
    q, us = peer.follow(targets, model.configurations["home"])
    ci = np.array([float(model.task_ci(model.task_position(p, t), p))
                   for p, t in zip(q, targets)])
    lap = lap_drift(q, path_kind)
    lap = float("nan") if lap is None else lap
    limits = urdf_outside(folder / urdf, model, q)
    summary = {"task_gci": float(ci.mean()) if len(q) else None,
               "task_ci_min": float(ci.min()) if len(q) else None, "limit_violations": None,
               "time_per_point_s": us * 1e-6, "points": len(targets), "solved_points": len(q)}
    print(f"{name:12} {task_kind:8} {PEER:10} {len(q):>5}/{len(targets):<5} "
          f"{summary['task_gci'] or 0:9.4f} {summary['task_ci_min'] or 0:9.4f} {'-':>9} "
          f"{'-':>8} {lap:9.1e} {limits:>6} {us:8.1f}"
          + ("" if len(q) == len(targets) else
             f"  stop: |F| > {qp_peer.TOLERANCE:g} after {qp_peer.MAX_STEPS} QP steps"),
          flush=True)
    return (name, task_kind, PEER, summary, model.n)


def spread(rows):
    """adaptive against the best classic solver on the task GCI, and its time against pinv's,
    over the arms: min / median / max per task kind."""
    by = {(r[0], r[1], r[2]): r[3] for r in rows}
    for kind in ("position", "pose"):
        margins, ratios, ahead, count, within = [], [], 0, 0, 0
        for (name, task_kind, method), s in by.items():
            if task_kind != kind or method != "adaptive":
                continue
            others = [by[(name, kind, m)] for m in ("pinv", "nullspace") if (name, kind, m) in by]
            if not others or s["task_gci"] is None:
                continue
            best = max(o["task_gci"] or 0 for o in others)
            margins.append(s["task_gci"] - best)
            ahead += s["task_gci"] >= best
            # against the runs a robot can make: those that keep every joint within its limits
            inside = [o["task_gci"] or 0 for o in others
                      if not (o["limit_violations"] or {}).get("points")]
            within += s["task_gci"] >= max(inside, default=0)
            count += 1
            pinv = by.get((name, kind, "pinv"))
            if pinv and pinv["time_per_point_s"]:
                ratios.append(s["time_per_point_s"] / pinv["time_per_point_s"])
        if margins:
            print(f"{kind}: adaptive's task GCI minus the best of pinv and nullspace over "
                  f"{count} arms: {min(margins):+.4f} / {np.median(margins):+.4f} / "
                  f"{max(margins):+.4f} (min / median / max); ahead or equal on {ahead}, "
                  f"on {within} against those within the joint limits")
        if ratios:
            print(f"{kind}: adaptive's time per point over pinv's: {min(ratios):.2f} / "
                  f"{np.median(ratios):.2f} / {max(ratios):.2f}")
        peer_spread(by, kind)


def peer_spread(by, kind):
    """adaptive against the QP peer: the paths the peer follows whole that adaptive does too,
    and the task GCI over the arms both follow whole."""
    whole = lambda s: s["solved_points"] == s["points"]     # noqa: E731
    pairs = [(s, by[(name, kind, "adaptive")]) for (name, task_kind, method), s in by.items()
             if task_kind == kind and method == PEER and (name, kind, "adaptive") in by]
    if not pairs:
        return
    followed = [(peer, ours) for peer, ours in pairs if whole(peer)]
    also = sum(whole(ours) for _, ours in followed)
    margins = [ours["task_gci"] - peer["task_gci"] for peer, ours in followed if whole(ours)]
    line = (f"{kind}: {PEER} follows {len(followed)} of {len(pairs)} paths whole inside the "
            f"limits, adaptive {also} of those")
    if margins:
        line += (f"; adaptive's task GCI minus {PEER}'s there: {min(margins):+.4f} / "
                 f"{np.median(margins):+.4f} / {max(margins):+.4f}")
    print(line)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arms", default="", help="comma-separated arm names (default: all)")
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--out", type=Path, default=None, help="folder for the robot files")
    p.add_argument("--tasks", default="position,pose", help="task kinds: position, pose")
    p.add_argument("--path", default="circle", choices=PATHS,
                   help="the path each arm follows (see PATHS in the source)")
    p.add_argument("--peer", action="store_true",
                   help="also the QP peer, pink with the limits as constraints "
                        "(bench/qp_peer.py; where pink is installed)")
    p.add_argument("--page", default=None, help="also write the table as this docs page")
    p.add_argument("--adaptive", default="", help="solver.adaptive settings as KEY=VALUE,... "
                                                  "(an experiment; default: the package's)")
    args = p.parse_args(argv)
    work = args.out or Path(tempfile.mkdtemp(prefix="aej-arms-"))
    work.mkdir(parents=True, exist_ok=True)
    arms = [a for a in args.arms.split(",") if a]
    import yaml
    for item in filter(None, args.adaptive.split(",")):
        key, _, value = item.partition("=")
        ADAPTIVE[key.strip()] = yaml.safe_load(value)
    methods = args.methods.split(",")
    if args.peer:
        import qp_peer
        if qp_peer.available():
            methods.append(PEER)
        else:
            print("--peer: pink is not installed (pip install pin-pink qpsolvers quadprog); "
                  "its rows are left out")
    with page(args.page, "Real arms: every method, package defaults", text=True):
        rows = run(arms, methods, work, args.tasks.split(","), args.path)
    return 0 if isinstance(rows, list) else rows


if __name__ == "__main__":
    sys.exit(main())
