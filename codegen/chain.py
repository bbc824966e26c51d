"""Serial chains: a DH table expanded into the forward map and closure equations.

    chain:
      convention: modified          # Craig's: Rx(alpha) Tx(a) Rz(theta) Tz(d); or standard:
      links:                        #   Rz(theta) Tz(d) Tx(a) Rx(alpha)
        - {a: 0, alpha: 0, d: 0.333, joint: q1}          # revolute: theta + q1
        - {a: 0, alpha: -pi/2, d: 0, theta: 0, joint: q2, type: revolute}
        - {a: 0, alpha: 0, d: 0.1, joint: s3, type: prismatic}   # prismatic: d + s3
      tool: {d: 0.107}              # optional fixed transform after the last link
      position: [px, py, pz]        # task coordinates holding the tool position (2 or 3)
      orientation: [ox, oy, oz]     # optional: task coordinates of the orientation error;
                                    #   null leaves a component out ([null, null, yaw])
      reference: home               # the reference orientation: a configuration, or 3x3 rows

The orientation coordinates are vee(R_e - R_e^T) / 2 with R_e = R_ref^T R(q):
the rotation axis times sin(angle) of the tool's rotation relative to the
reference. They are smooth everywhere and a one-to-one chart for rotations of
less than 90 degrees from the reference, so tasks keep within that cone.
The closure is F = x - forward(q), so J_x = I and J_q = d forward / dq.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy

from aej.provenance import included_path

from . import urdf
from .expressions import ExpressionError, parse_expression

if TYPE_CHECKING:
    from collections.abc import Mapping

    from aej.schema import Field

LINK_KEYS = ("a", "alpha", "d", "theta", "joint", "type")
CHAIN_KEYS_REQUIRED = ("position",)
CHAIN_KEYS_OPTIONAL = ("links", "convention", "tool", "orientation", "reference", "urdf", "base",
                       "tip")


def _rot_x(angle):
    c, s = sympy.cos(angle), sympy.sin(angle)
    return sympy.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _rot_z(angle):
    c, s = sympy.cos(angle), sympy.sin(angle)
    return sympy.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _translate(x=0, y=0, z=0):
    return sympy.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def link_transform(a: sympy.Expr, alpha: sympy.Expr, d: sympy.Expr, theta: sympy.Expr,
                   convention: str) -> sympy.Matrix:
    """The homogeneous transform of one DH row."""
    if convention == "modified":
        return _rot_x(alpha) * _translate(x=a) * _rot_z(theta) * _translate(z=d)
    return _rot_z(theta) * _translate(z=d) * _translate(x=a) * _rot_x(alpha)


def _from_urdf(field, joints, q_syms, robot_file):
    """Transforms and limits of the URDF chain from ``base`` to ``tip``."""
    for key in ("links", "convention", "tool"):
        if field[key].present:
            raise field[key].error("a chain from a URDF takes its links from it; remove "
                                   f"'{key}'")
    for key in ("base", "tip"):
        if not field[key].present:
            raise field.error(f"a chain from a URDF needs '{key}' (a link name)")
    path = included_path(robot_file, field["urdf"].string(max_length=4096))
    chain, _ = urdf.chain_joints(path, field["base"].string(), field["tip"].string())
    moving = [j.name for j in chain if j.kind in urdf.MOVING]
    if moving != list(joints):
        raise field["urdf"].error(f"the robot's joints must be the URDF chain's moving joints, "
                                  f"in order: {', '.join(moving)}")
    limits = {j.name: j.limits for j in chain if j.limits}
    return urdf.transforms(chain, q_syms), limits


def read_chain(field: Field, joints: list[str], numbers: Mapping[str, float],
               robot_file: str = ".") -> tuple:
    """(transforms, position names, orientation names, reference, joint symbols, limits)."""
    field.mapping(CHAIN_KEYS_REQUIRED, CHAIN_KEYS_OPTIONAL)
    q_syms = {j: sympy.Symbol(j, real=True) for j in joints}
    if field["urdf"].present:
        transforms, limits = _from_urdf(field, joints, q_syms, robot_file)
        return (transforms,) + _task_names(field) + (q_syms, limits)
    if not field["links"].present:
        raise field.error("a chain needs 'links' (a DH table) or 'urdf' (a URDF file)")
    convention = field["convention"].default("standard").string(("standard", "modified"))
    used = []
    transforms = []

    def value(item, default=0):
        if not item.present:
            return sympy.Integer(default)
        try:
            return parse_expression(item.value, numbers)
        except ExpressionError as exc:
            raise item.error(f"{exc} (DH values may use numbers, parameters and pi)") from None

    for link in field["links"].elements(1, 64):
        link.mapping((), LINK_KEYS)
        a, alpha, d, theta = (value(link[k]) for k in ("a", "alpha", "d", "theta"))
        if link["joint"].present:
            name = link["joint"].name()
            if name not in joints:
                raise link["joint"].error(f"'{name}' is not a joint; joints: {', '.join(joints)}")
            if name in used:
                raise link["joint"].error(f"joint '{name}' drives two links")
            used.append(name)
            kind = link["type"].default("revolute").string(("revolute", "prismatic"))
            if kind == "revolute":
                theta = theta + q_syms[name]
            else:
                d = d + q_syms[name]
        elif link["type"].present:
            raise link["type"].error("a link without a joint is fixed; 'type' needs 'joint'")
        transforms.append(link_transform(a, alpha, d, theta, convention))
    missing = [j for j in joints if j not in used]
    if missing:
        raise field["links"].error(f"joints driving no link: {', '.join(missing)}")
    if field["tool"].present:
        tool = field["tool"].mapping((), ("a", "alpha", "d", "theta"))
        transforms.append(link_transform(*(value(tool[k]) for k in ("a", "alpha", "d", "theta")),
                                         convention))
    return (transforms,) + _task_names(field) + (q_syms, {})


def _task_names(field):
    """(position names, orientation names, reference) of a chain."""
    position = [item.name() for item in field["position"].elements(2, 3)]
    orientation = ([None if item.value is None else item.name()
                    for item in field["orientation"].elements(3, 3)]
                   if field["orientation"].present else [])
    if orientation and all(name is None for name in orientation):
        raise field["orientation"].error("name at least one of the three orientation "
                                         "coordinates (null leaves one out)")
    reference = None
    if orientation:
        ref = field["reference"]
        if not ref.present:
            raise field.error("'orientation' needs 'reference' (a configuration name or 3x3 rows)")
        if isinstance(ref.value, str):
            reference = ref.name()
        else:
            rows = [[v.number() for v in row.elements(3, 3)] for row in ref.elements(3, 3)]
            reference = sympy.Matrix(rows)
    elif field["reference"].present:
        raise field["reference"].error("'reference' is for 'orientation'")
    return position, orientation, reference


def expand(transforms: list[sympy.Matrix], position: list[str], orientation: list[str],
           reference_rotation: sympy.Matrix | None, origins: bool = False,
           definitions: list | None = None) -> dict:
    """Forward map entries {task name: expression} of the chain (and, with ``origins``,
    the position of every frame's origin, base first).

    With a ``definitions`` list, every entry of each frame's transform that is not a
    number becomes a new symbol, defined (appended to the list, in order) by its short
    expression in the previous frame's symbols: the chain's expressions then grow
    linearly with its length instead of nesting every product in the next."""
    T = sympy.eye(4)
    frames = [sympy.zeros(3, 1)]
    for k, link in enumerate(transforms, 1):
        T = T * link
        if definitions is not None:
            T = T.copy()
            for i in range(3):
                for j in range(4):
                    if not T[i, j].is_number and not T[i, j].is_Symbol:
                        symbol = sympy.Symbol(f"_c{k}_{i}{j}", real=True)
                        definitions.append((symbol, T[i, j]))
                        T[i, j] = symbol
        frames.append(T[:3, 3])
    out = {name: T[i, 3] for i, name in enumerate(position)}
    if orientation:
        R_e = reference_rotation.T * T[:3, :3]
        skew = (R_e - R_e.T) / 2
        for name, value in zip(orientation, (skew[2, 1], skew[0, 2], skew[1, 0])):
            if name is not None:
                out[name] = value
    if origins:
        dims = len(position)
        return out, [[f[i] for i in range(dims)] for f in frames]
    return out


def rotation_at(transforms: list[sympy.Matrix], q_syms: Mapping[str, sympy.Symbol],
                configuration: Mapping[str, float]) -> sympy.Matrix:
    """The numeric rotation of the chain at a named configuration (for the reference)."""
    T = sympy.eye(4)
    for link in transforms:
        T = T * link
    values = {q_syms[j]: sympy.Float(v) for j, v in configuration.items()}
    return T[:3, :3].subs(values).evalf(30).applyfunc(lambda e: sympy.Float(e, 17))
