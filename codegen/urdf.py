"""Serial chains from URDF files: the joints from a base link to a tip link.

    chain: {urdf: panda.urdf, base: panda_link0, tip: panda_link8, position: [px, py, pz]}

The URDF is untrusted XML: it is read as a regular file of at most 4 MiB and
parsed by ``defusedxml``, which refuses DTDs, entities and external references
(no billion laughs, no file disclosure). Revolute, continuous, prismatic and
fixed joints are taken, each as the transform of its ``origin`` (xyz, then rpy:
R = Rz(yaw) Ry(pitch) Rx(roll)) followed by its motion about or along its
``axis``; ``mimic`` joints and floating or planar ones are refused. Joint
limits become the robot's limits. Mistakes are one line naming file, line,
element and what is allowed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import json
import math
import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass

import sympy
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from aej.errors import SpecError
from aej.files import read_regular

from .design import UrdfArm, design, rotation_rpy

if TYPE_CHECKING:
    from collections.abc import Mapping

MAX_URDF_BYTES = 4 << 20
# Lengths, angles and limits beyond this are no robot's, and would overflow the printer.
MAX_MAGNITUDE = 1e6
MOVING = ("revolute", "continuous", "prismatic")
TAKEN = MOVING + ("fixed",)


@dataclass
class UrdfJoint:
    name: str
    kind: str
    xyz: tuple
    rpy: tuple
    axis: tuple
    limits: tuple | None
    line: int
    velocity: float | None = None     # the <limit velocity="..."> speed limit, where given


class _Lines(ElementTree.TreeBuilder):
    """A tree builder that remembers the line each element starts on."""

    def __init__(self):
        super().__init__()
        self.lines = {}
        self.parser = None

    def start(self, tag, attrs):
        element = super().start(tag, attrs)
        self.lines[id(element)] = self.parser.parser.CurrentLineNumber
        return element


def parse(path: str | os.PathLike) -> tuple[ElementTree.Element, dict]:
    """(root element, line of each element) of the URDF at ``path``."""
    if os.fspath(path).endswith(".xacro"):
        raise SpecError(f"{path}: a xacro file, not a URDF: run xacro first "
                        f"(xacro {os.path.basename(os.fspath(path))} > robot.urdf)")
    raw = read_regular(path, MAX_URDF_BYTES, "URDF file")
    builder = _Lines()
    parser = DefusedXMLParser(target=builder, forbid_dtd=True, forbid_entities=True,
                              forbid_external=True)
    builder.parser = parser
    try:
        parser.feed(raw)
        root = parser.close()
    except DefusedXmlException as exc:
        raise SpecError(f"{path}: refused: {type(exc).__name__} (DTDs, entities and external "
                        f"references are not allowed in a URDF)") from None
    except ElementTree.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else "?"
        raise SpecError(f"{path}:{line}: not well-formed XML ({str(exc).split(':')[0]})") from None
    if root.tag != "robot":
        raise SpecError(f"{path}:1: <{root.tag}>: a URDF's root element is <robot>")
    return root, builder.lines


def _numbers(path, lines, element, attribute, count, default=None, bounded=True):
    text = element.get(attribute)
    where = f"{path}:{lines.get(id(element), '?')}: <{element.tag}> {attribute}"
    if text is None:
        if default is None:
            raise SpecError(f"{where}: missing; give {count} numbers")
        return default
    parts = text.split()
    if len(parts) != count:
        raise SpecError(f"{where}: expected {count} numbers, got {len(parts)}")
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise SpecError(f"{where}: {part[:20]!r} is not a number") from None
        if not math.isfinite(value):
            raise SpecError(f"{where}: {part[:20]!r} is not a finite number")
        if bounded and abs(value) > MAX_MAGNITUDE:
            raise SpecError(f"{where}: {part[:20]!r} is larger than {MAX_MAGNITUDE:g} in "
                            f"magnitude (metres, radians): not a robot's")
        values.append(value)
    return tuple(values)


def chain_joints(path: str | os.PathLike, base: str, tip: str) -> tuple[list[UrdfJoint], str]:
    """The joints from ``base`` to ``tip``, in order, and the robot's name."""
    root, lines = parse(path)
    by_child = _joints_by_child(root, path, lines)
    links = [link.get("name") for link in root.findall("link") if link.get("name")]
    for joint, parent in by_child.values():
        for name in (parent, joint.find("child").get("link")):
            if name and name not in links:
                links.append(name)
    for role, name in (("base", base), ("tip", tip)):
        if name not in links:
            shown = ", ".join(links[:40]) + (", ..." if len(links) > 40 else "")
            raise SpecError(f"{path}: no link '{name[:60]}' (--{role}); links: {shown}")
    chain = _chain_to(by_child, path, base, tip)
    return [_urdf_joint(joint, path, lines) for joint in chain], root.get("name") or "robot"


def _joints_by_child(root, path, lines) -> dict:
    """{child link: (its joint element, the parent link)} of the robot's kinematic joints,
    each defined once, each link the child of one joint at most."""
    by_child, names = {}, set()
    # The kinematic joints are the <robot>'s own children; <joint> elements inside
    # <transmission>, <ros2_control> or <gazebo> only name them.
    for joint in root.findall("joint"):
        where = f"{path}:{lines.get(id(joint), '?')}: <joint>"
        name = joint.get("name")
        kind = joint.get("type")
        parent, child = joint.find("parent"), joint.find("child")
        if not name or parent is None or child is None or not kind:
            raise SpecError(f"{where}: a joint needs a name, a type, a <parent> and a <child>")
        if name in names:
            raise SpecError(f"{where}: joint '{name[:40]}' is defined twice")
        names.add(name)
        child_link = child.get("link")
        if child_link in by_child:
            raise SpecError(f"{where}: link '{str(child_link)[:40]}' is already the child of "
                            f"joint '{by_child[child_link][0].get('name')[:40]}'; a link has "
                            f"one parent joint")
        by_child[child_link] = (joint, parent.get("link"))
    return by_child


def _chain_to(by_child, path, base, tip) -> list:
    """The joint elements from ``base`` down to ``tip``, in order (a tree's one path)."""
    chain, link, seen = [], tip, {tip}
    while link != base:
        if link not in by_child:
            raise SpecError(f"{path}: no chain of joints from link '{base}' to link '{tip}': "
                            f"'{link}' is a root of the tree, and '{base}' is not on the way "
                            f"to it")
        joint, parent = by_child[link]
        chain.append(joint)
        link = parent
        if link in seen:
            raise SpecError(f"{path}: the joints above link '{tip}' form a cycle through link "
                            f"'{str(link)[:40]}': a URDF is a tree")
        seen.add(link)
        if len(chain) > 64:
            raise SpecError(f"{path}: the chain from '{base}' to '{tip}' has more than 64 joints")
    chain.reverse()
    return chain


def _urdf_joint(joint, path, lines) -> UrdfJoint:
    """One joint element of the chain read: its type, origin, unit axis, position limits
    (none where they are no limits) and velocity limit."""
    where = f"{path}:{lines.get(id(joint), '?')}: <joint name={joint.get('name')[:40]!r}>"
    kind = joint.get("type")
    if joint.find("mimic") is not None:
        raise SpecError(f"{where}: mimic joints are not supported; give the joint its own "
                        f"variable or fix it")
    if kind not in TAKEN:
        raise SpecError(f"{where}: type '{kind}' is not supported; supported: "
                        f"{', '.join(TAKEN)}")
    origin = joint.find("origin")
    xyz = rpy = (0.0, 0.0, 0.0)
    if origin is not None:
        xyz = _numbers(path, lines, origin, "xyz", 3, (0.0, 0.0, 0.0))
        rpy = _numbers(path, lines, origin, "rpy", 3, (0.0, 0.0, 0.0))
    axis = (1.0, 0.0, 0.0)
    if joint.find("axis") is not None:
        axis = _numbers(path, lines, joint.find("axis"), "xyz", 3, (1.0, 0.0, 0.0),
                        bounded=False)
    # Scaled by its largest entry first: the norm of (1e200, 0, 0) does not overflow.
    largest = max(abs(a) for a in axis)
    if kind in MOVING and largest == 0:
        raise SpecError(f"{where}: the axis is zero")
    if largest:
        axis = tuple(a / largest for a in axis)
        norm = math.sqrt(sum(a * a for a in axis))
        axis = tuple(a / norm for a in axis)
    limits = None
    limit = joint.find("limit")
    if kind in ("revolute", "prismatic") and limit is not None:
        low = _numbers(path, lines, limit, "lower", 1, (0.0,), bounded=False)[0]
        high = _numbers(path, lines, limit, "upper", 1, (0.0,), bounded=False)[0]
        # Limits beyond MAX_MAGNITUDE (1e308 for "none", say) are no limits.
        if low < high and max(abs(low), abs(high)) <= MAX_MAGNITUDE:
            limits = (low, high)
    velocity = None
    if kind in MOVING and limit is not None and limit.get("velocity") is not None:
        speed = _numbers(path, lines, limit, "velocity", 1, (0.0,), bounded=False)[0]
        # 0 or beyond MAX_MAGNITUDE: no speed limit stated.
        velocity = speed if 0 < speed <= MAX_MAGNITUDE else None
    return UrdfJoint(joint.get("name"), kind, xyz, rpy, axis, limits, lines.get(id(joint), 0),
                     velocity)


def _rotation_rpy(roll, pitch, yaw):
    """The origin's rotation (``design.rotation_rpy``) with the round-off taken out."""
    return sympy.Matrix(rotation_rpy(roll, pitch, yaw).tolist()).applyfunc(_clean)


def _clean(value):
    """Round-off of trigonometry at multiples of pi/2 taken out: |v| < 1e-15 is 0."""
    value = float(value)
    return sympy.Integer(0) if abs(value) < 1e-15 else (
        sympy.Integer(round(value)) if abs(value - round(value)) < 1e-15 else sympy.Float(value))


def _homogeneous(R, p):
    T = sympy.eye(4)
    T[:3, :3] = R
    for i in range(3):
        T[i, 3] = p[i]
    return T


def _axis_rotation(axis, angle):
    """Rotation by ``angle`` (a symbol) about the unit ``axis`` (Rodrigues)."""
    x, y, z = (_clean(a) for a in axis)
    c, s = sympy.cos(angle), sympy.sin(angle)
    C = 1 - c
    return sympy.Matrix([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                         [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                         [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def transforms(joints: list[UrdfJoint],
               q_syms: Mapping[str, sympy.Symbol]) -> list[sympy.Matrix]:
    """The homogeneous transform of every joint of the chain, its motion included."""
    out = []
    for joint in joints:
        T = _homogeneous(_rotation_rpy(*joint.rpy), [_clean(v) for v in joint.xyz])
        if joint.kind in ("revolute", "continuous"):
            T = T * _homogeneous(_axis_rotation(joint.axis, q_syms[joint.name]), [0, 0, 0])
        elif joint.kind == "prismatic":
            T = T * _homogeneous(sympy.eye(3), [_clean(a) * q_syms[joint.name]
                                                 for a in joint.axis])
        out.append(T)
    return out


TASKS = {"position": 3, "pose": 6}


SINGULAR_CI = 1e-9      # a home search's best task CI at or below this: singular everywhere


def plain_name(text: str) -> str:
    """``text`` as a robot name: ASCII letters, digits and _, starting with a letter."""
    name = "".join(c if c.isascii() and (c.isalnum() or c == "_") else "_" for c in text)
    name = name or "robot"
    return name if name[0].isalpha() else "robot_" + name


def starter_yaml(path: str | os.PathLike, base: str, tip: str, shown_path: str,
                 task: str = "position", name: str | None = None) -> tuple:
    """(text, design, tip at home, name) of a robot file for the chain of ``path`` from
    ``base`` to ``tip``: its moving joints (limits from the URDF), a ``position`` or ``pose``
    task, and the constraint basis, coefficient box, eliminated joints and ``home`` of
    ``codegen.design``. Its name is ``name`` where given (the user's), else the URDF's robot
    name (with ``_pose`` for a pose task)."""
    if task not in TASKS:
        raise SpecError(f"--task {task}: one of {', '.join(TASKS)}")
    m = TASKS[task]
    chain, robot = chain_joints(path, base, tip)
    moving = _moving_joints(chain, path, base, tip, task, m)
    n = len(moving)
    arm = UrdfArm(chain)
    d = design(arm, [j.limits for j in moving], m)
    if not d.home_ci > SINGULAR_CI:
        raise SpecError(f"{path}: the chain from '{base}' to '{tip}' cannot move its tip along "
                        f"every {task} direction: its task Jacobian is singular at every "
                        f"posture the home search tried (best task CI {d.home_ci:.2g}); "
                        f"check the joint axes, --base and --tip"
                        + (", or use --task position" if task == "pose" else ""))
    names = [j.name for j in moving]
    urdf_name = robot
    if name is None:
        name = plain_name(robot) + ("_pose" if task == "pose" else "")
    tip_at_home = arm.tip(d.home)
    position = "[px, py, pz]"
    lines = [f"# Written by aej-gen --from-urdf from {os.path.basename(shown_path)} ({task} task,",
             f"# r = n - m = {n} - {m} = {n - m}). The constraints, coefficients, eliminated joints",
             "# and home follow one principle (docs: \"Adding your arm\"):",
             "# - home: within the middle half of every joint's range, the posture where the",
             "#   robot's own task Jacobian is best conditioned (seeded search); its task CI is",
             f"#   {d.home_ci:.4f} and the tip is at ({', '.join(f'{v:.4f}' for v in tip_at_home)}).",
             "# - eliminate: the joints that parameterize the null space of the task Jacobian at",
             "#   home best (a pivoted factorization of the null space).",
             "# - constraints: h_i = u_a_i + sum_j f_i_j u_b_j, u = q - home (a prismatic joint",
             f"#   divided by the base-to-tip distance {d.length:.4f}), linear in every kept joint.",
             "# - coefficients: fixed at the values whose rows span the null space at home (the",
             f"#   CI of S there is {d.best_ci:.4f}); ranges [-2, 2] widened to hold them with a",
             "#   margin of 1.",
             f"# The URDF's own name for the robot: {plain_name(urdf_name)}.",
             f"name: {name}",
             f"joints: [{', '.join(names)}]",
             f"task: [px, py, pz{', ox, oy, oz' if m == 6 else ''}]",
             "chain:",
             f"  urdf: {_yaml_string(shown_path)}",
             f"  base: {_yaml_string(base)}",
             f"  tip: {_yaml_string(tip)}",
             f"  position: {position}"]
    if m == 6:
        lines += ["  orientation: [ox, oy, oz]", "  reference: home"]
    constraint_lines, coefficient_lines = _basis_lines(d, names)
    lines += ["constraints:", *constraint_lines, "coefficients:", *coefficient_lines]
    lines += ["conditioning:", f"  eliminate: [{', '.join(names[a] for a in d.eliminate)}]",
              "configurations:",
              "  home: {" + ", ".join(f"{j}: {v:.10g}" for j, v in zip(names, d.home)) + "}"]
    speeds = {j.name: j.velocity for j in moving if j.velocity is not None}
    if speeds:
        lines += ["# Each joint's speed limit from the URDF (rad/s, m/s for a prismatic joint).",
                  "velocity_limits: {" + ", ".join(f"{j}: {v:.10g}" for j, v in speeds.items())
                  + "}"]
    return "\n".join(lines) + "\n", d, tip_at_home, name


def _moving_joints(chain, path, base, tip, task, m) -> list:
    """The chain's moving joints: more than the task's m, each named as a variable can be."""
    moving = [j for j in chain if j.kind in MOVING]
    if len(moving) <= m:
        raise SpecError(f"{path}: {len(moving)} moving joints from '{base}' to '{tip}'; a "
                        f"redundant robot for a {task} task needs more than {m}")
    for joint in moving:
        if not SAFE_NAME.fullmatch(joint.name):
            raise SpecError(f"{path}:{joint.line}: joint name {joint.name[:40]!r} is not usable "
                            f"as a variable name (ASCII letters, digits and _, not first a "
                            f"digit or _); rename it in the URDF")
    return moving


def _basis_lines(d, names) -> tuple[list, list]:
    """(constraint lines, coefficient lines) of the design ``d``: h_i = u_a_i + sum_j f_i_j
    u_b_j, u = q - home (divided by the joint's scale), each coefficient with its box, its
    fixed value and the joint it multiplies."""
    def term(k):
        joint = names[k]
        offset = d.home[k]
        shifted = joint if offset == 0 else f"({joint} {'-' if offset > 0 else '+'} {abs(offset):.10g})"
        return shifted if d.scale[k] == 1 else f"{shifted}/{d.scale[k]:.10g}"

    constraint_lines, coefficient_lines = [], []
    for i, a in enumerate(d.eliminate, 1):
        parts = [term(a)]
        for j, b in enumerate(d.keep, 1):
            coefficient = f"f{i}_{j}"
            parts.append(f"{coefficient}*{term(b)}")
            coefficient_lines.append(
                f"  {coefficient}: {{range: [{d.low[i - 1, j - 1]:g}, {d.high[i - 1, j - 1]:g}], "
                f"step: 0.5, fixed: {d.fixed[i - 1, j - 1] + 0.0:.4g}}}   # on {names[b]}")
        constraint_lines.append(f"  - {' + '.join(parts)}")
    return constraint_lines, coefficient_lines


SAFE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def _yaml_string(text):
    """``text`` as a YAML scalar that reads back as the same string."""
    return json.dumps(text)
