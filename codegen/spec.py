"""Robot files: read, validate, and turn into typed objects with sympy formulas.

A robot file describes a mechanism as data (see the docs, reference/robot-file.md). Sizes
are derived from the formulas, never trusted from the file: m is the number of
task coordinates and closure equations, n the number of joints, r = n - m the
number of constraint functions. Every mistake raises a ``SpecError`` naming
file, line, key path, the bad value and what is allowed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import sympy

from aej.robot import Coefficient
from aej.schema import Field
from aej.provenance import source_digest
from aej.yamlio import load_yaml, read_text

from .chain import expand, read_chain, rotation_at
from .expressions import ExpressionError, parse_expression

TOP_KEYS_REQUIRED = ("name", "joints", "task", "constraints", "coefficients")
TOP_KEYS_OPTIONAL = ("description", "parameters", "closure", "forward", "chain", "conditioning",
                     "configurations", "limits", "velocity_limits",
                     "acceleration_limits", "workspace", "drawing")
MAX_DRAWING_POINTS = 64
COEFFICIENT_KEYS = ("range", "step", "fixed")


@dataclass
class RobotSpec:
    """A validated robot file, with its formulas as sympy expressions."""

    name: str
    path: str
    source_sha256: str
    description: str
    joints: tuple
    task: tuple
    coefficients: tuple
    parameters: dict
    closure: list
    forward: dict | None
    constraints: list
    eliminate: tuple
    configurations: dict
    limits: dict
    workspace: dict
    symbols: dict = field(repr=False)
    drawing: tuple | None = None   # (point names, [expressions per point], links)
    # (symbol, expression) in order: intermediate quantities the other expressions refer to
    # (a chain's frames, forward entries used by later ones), each in earlier ones only.
    definitions: list = field(default_factory=list)
    # A chain's orientation task coordinates (the others are lengths); () for other robots.
    orientation: tuple = ()
    # Each joint's speed limit (rad/s or m/s), where the robot file gives one.
    velocity_limits: dict = field(default_factory=dict)
    # Each joint's acceleration limit (rad/s^2 or m/s^2), where the robot file gives one.
    acceleration_limits: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def m(self) -> int:
        return len(self.task)

    @property
    def r(self) -> int:
        return self.n - self.m


def load_spec(path: str | os.PathLike, text: str | None = None) -> RobotSpec:
    """Read and validate the robot file at ``path``."""
    path = os.fspath(path)
    if text is None:
        text = read_text(path, "robot file")
    document = load_yaml(path, text)
    raw = text.encode("utf-8")
    root = Field(document)
    if document.data is None:
        raise document.error((), "empty file; a robot file is a mapping with keys "
                                 + ", ".join(TOP_KEYS_REQUIRED))
    root.mapping(TOP_KEYS_REQUIRED, TOP_KEYS_OPTIONAL)

    name = root["name"].name()
    description = root["description"].string() if root["description"].present else ""
    parameters, joints, task, coefficients = _declarations(root, document)
    n, m = len(joints), len(task)
    r = n - m

    numbers = {k: sympy.Float(v) for k, v in parameters.items()}
    q_syms = {j: sympy.Symbol(j, real=True) for j in joints}
    x_syms = {t: sympy.Symbol(t, real=True) for t in task}
    f_syms = {c.name: sympy.Symbol(c.name, real=True) for c in coefficients}

    # Configurations first: a chain's reference orientation may name one.
    configurations = _configurations(root, document, joints)

    drawing, chain_limits, definitions, orientation = None, {}, [], ()
    if root["chain"].present:
        closure, forward, drawing, chain_limits, orientation = _chain(
            root, joints, task, numbers, x_syms, configurations, path, definitions)
    elif not root["closure"].present:
        raise root.error("missing key 'closure' (or 'chain' for a serial chain)")
    if not root["chain"].present:
        closure, forward = _closure(root, m, {**numbers, **q_syms, **x_syms}), None
    if root["forward"].present:
        forward = _forward(root, document, task, {**numbers, **q_syms}, definitions)

    constraints = _constraints(root, n, m, {**numbers, **q_syms, **f_syms}, coefficients,
                               f_syms)

    eliminate = _eliminated(root, joints, r)

    if root["drawing"].present:
        if root["chain"].present:
            raise root["drawing"].error("a chain is drawn from its frames; remove 'drawing'")
        drawing = _drawing(root["drawing"], {**numbers, **q_syms, **x_syms}, _formula)

    limits = {**chain_limits, **_joint_ranges(root["limits"], joints, document)}
    workspace = _joint_ranges(root["workspace"], joints, document)
    velocity_limits = _joint_rates(root["velocity_limits"], joints, document)
    acceleration_limits = _joint_rates(root["acceleration_limits"], joints, document)

    return RobotSpec(
        name=name, path=path, source_sha256=source_digest(raw, path, document),
        description=description,
        joints=joints, task=task, coefficients=tuple(coefficients), parameters=parameters,
        closure=closure, forward=forward, constraints=constraints, eliminate=eliminate,
        configurations=configurations, limits=limits, workspace=workspace, drawing=drawing,
        definitions=definitions, orientation=orientation, velocity_limits=velocity_limits,
        acceleration_limits=acceleration_limits,
        symbols={"q": [q_syms[j] for j in joints], "x": [x_syms[t] for t in task],
                 "f": [f_syms[c.name] for c in coefficients]},
    )


def _declarations(root, document) -> tuple:
    """(parameters, joints, task coordinates, coefficients): every name the file declares,
    each declared once across the four, with a redundant robot's n > m."""
    declared = {}  # name -> what it was declared as

    def declare(item_field, kind):
        value = item_field.name()
        if value in declared:
            raise item_field.error(f"name '{value}' is already declared as {declared[value]}")
        declared[value] = kind
        return value

    parameters = {}
    if root["parameters"].present:
        for key, item in root["parameters"].items():
            declare(Field(document, item.keys, key), "a parameter")
            parameters[key] = item.number()
    joints = tuple(declare(item, "a joint") for item in root["joints"].elements(1, 64))
    task = tuple(declare(item, "a task coordinate") for item in root["task"].elements(1, 64))
    n, m = len(joints), len(task)
    if n <= m:
        raise root["joints"].error(f"a redundant robot needs more joints than task coordinates; "
                                   f"got {n} joints for {m} task coordinates")
    coefficients = []
    for key, item in root["coefficients"].items():
        declare(Field(document, item.keys, key), "a coefficient")
        coefficients.append(_coefficient(key, item))
    if not coefficients:
        raise root["coefficients"].error("at least one adaptive coefficient is needed")
    return parameters, joints, task, coefficients


def _formula(item, allowed, what):
    """The expression of ``item``, parsed through the whitelist over the names ``allowed``."""
    try:
        return parse_expression(item.value, allowed)
    except ExpressionError as exc:
        raise item.error(f"{exc} (in {what})") from None


def _configurations(root, document, joints) -> dict:
    """{name: {joint: value}} of the ``configurations`` section, every joint given."""
    configurations = {}
    if root["configurations"].present:
        for key, item in root["configurations"].items():
            Field(document, item.keys, key).name()
            item.mapping(joints)
            configurations[key] = {j: item[j].number() for j in joints}
    return configurations


def _closure(root, m, scope) -> list:
    """The m closure equations F(x, q) = 0 of the ``closure`` section."""
    _count_ok(root["closure"], m, "closure equations", f"one per task coordinate, m = {m}")
    return [_formula(item, scope, "a closure equation; names: joints, task, parameters")
            for item in root["closure"].elements(m, m)]


def _forward(root, document, task, scope, definitions) -> dict:
    """{task coordinate: symbol} of the ``forward`` section, each entry's expression added to
    ``definitions`` (a later entry refers to an earlier one through its symbol, not a copy)."""
    forward = {}
    for key, item in root["forward"].items():
        if key not in task:
            raise Field(document, item.keys).error(
                f"'{key}' is not a task coordinate; forward entries are: {', '.join(task)}")
        expr = _formula(item, scope, "a forward entry; names: joints, parameters, earlier entries")
        symbol = sympy.Symbol(f"_fw_{key}", real=True)
        definitions.append((symbol, expr))
        forward[key] = symbol
        scope = {**scope, key: symbol}
    missing = [t for t in task if t not in forward]
    if missing:
        raise root["forward"].error(f"missing entries for task coordinates: {', '.join(missing)}")
    return {t: forward[t] for t in task}


def _constraints(root, n, m, scope, coefficients, f_syms) -> list:
    """The r = n - m constraint functions, each affine in the coefficients, every
    coefficient in one of them at least."""
    r = n - m
    _count_ok(root["constraints"], r, "constraint functions", f"r = n - m = {n} - {m} = {r}")
    constraints = []
    for item in root["constraints"].elements(r, r):
        expr = _formula(item, scope, "a constraint; names: joints, coefficients, parameters")
        _check_affine(item, expr, list(f_syms.values()))
        constraints.append(expr)
    used = set().union(*(e.free_symbols for e in constraints))
    for c in coefficients:
        if f_syms[c.name] not in used:
            raise root["coefficients"][c.name].error(
                f"coefficient '{c.name}' appears in no constraint function")
    return constraints


def _eliminated(root, joints, r) -> tuple:
    """The r joints ``conditioning.eliminate`` names, or () where it names none."""
    if not root["conditioning"].present:
        return ()
    cond = root["conditioning"].mapping((), ("eliminate",))
    if not cond["eliminate"].present:
        return ()
    items = cond["eliminate"].elements()
    if len(items) != r:
        raise cond["eliminate"].error(f"name exactly r = {r} joints to eliminate, got {len(items)}")
    names = []
    for item in items:
        value = item.name()
        if value not in joints:
            raise item.error(f"'{value}' is not a joint; joints: {', '.join(joints)}")
        if value in names:
            raise item.error(f"joint '{value}' listed twice")
        names.append(value)
    return tuple(names)


def _per_joint(section, joints, document, read) -> dict:
    """{joint: read(item)} of a section keyed by joint ({} where absent)."""
    values = {}
    if section.present:
        for key, item in section.items():
            if key not in joints:
                raise Field(document, item.keys).error(
                    f"'{key}' is not a joint; joints: {', '.join(joints)}")
            values[key] = read(item)
    return values


def _joint_ranges(section, joints, document) -> dict:
    """{joint: (low, high)} of a ``limits`` or ``workspace`` section ({} where absent)."""
    return _per_joint(section, joints, document, lambda item: item.number_pair())


def _joint_rates(section, joints, document) -> dict:
    """{joint: limit} of a ``velocity_limits`` or ``acceleration_limits`` section (each > 0)."""
    return _per_joint(section, joints, document,
                      lambda item: item.number(exclusive_minimum=0.0))


def _chain(root, joints, task, numbers, x_syms, configurations, robot_file, definitions):
    """Closure, forward map, drawing and joint limits of a ``chain`` (see codegen.chain)."""
    for key in ("closure", "forward"):
        if root[key].present:
            raise root[key].error("a robot with 'chain' gets its closure and forward map from it; "
                                  f"remove '{key}'")
    field = root["chain"]
    transforms, position, orientation, reference, q_syms, limits = read_chain(
        field, joints, numbers, robot_file)
    named = position + [name for name in orientation if name is not None]
    if sorted(named) != sorted(task) or len(set(named)) != len(named):
        raise field.error(f"position and orientation must name each task coordinate once; "
                          f"task: {', '.join(task)}; chain names: {', '.join(named)}")
    if isinstance(reference, str):
        if reference not in configurations:
            raise field["reference"].error(f"no configuration '{reference}'; configurations: "
                                           f"{', '.join(configurations) or '(none)'}")
        reference = rotation_at(transforms, q_syms, configurations[reference])
    entries, origins = expand(transforms, position, orientation, reference, origins=True,
                              definitions=definitions)
    forward = {t: entries[t] for t in task}
    closure = [x_syms[t] - forward[t] for t in task]
    names = ["base"] + [f"frame{k}" for k in range(1, len(origins))]
    drawing = (tuple(names), [list(o) for o in origins],
               [(k - 1, k) for k in range(1, len(origins))])
    return closure, forward, drawing, limits, tuple(n for n in orientation if n is not None)


def _drawing(field, scope, formula):
    """``drawing: {points: {name: [x, y(, z)], ...}, links: [[a, b], ...]}`` of a closed chain."""
    field.mapping(("points", "links"))
    names, points = [], []
    size = None
    for key, item in field["points"].items():
        Field(field.document, item.keys, key).name()
        coordinates = item.elements(2, 3)
        if size is not None and len(coordinates) != size:
            raise item.error(f"every point has {size} coordinates")
        size = len(coordinates)
        points.append([formula(c, scope, "a drawing point; names: joints, task, parameters")
                       for c in coordinates])
        names.append(key)
        if len(names) > MAX_DRAWING_POINTS:
            raise field["points"].error(f"at most {MAX_DRAWING_POINTS} points")
    if len(names) < 2:
        raise field["points"].error("name at least two points, joined by at least one link")
    links = []
    for item in field["links"].elements(1, 4 * MAX_DRAWING_POINTS):
        a, b = (end.string(tuple(names)) for end in item.elements(2, 2))
        links.append((names.index(a), names.index(b)))
    return tuple(names), points, links


def _count_ok(item, expected, what, why):
    if not isinstance(item.value, list):
        raise item.error(f"expected a list of {what}, got {str(item.value)[:60]!r}")
    if len(item.value) != expected:
        raise item.error(f"expected {expected} {what} ({why}), got {len(item.value)}")


def _coefficient(name, item):
    item.mapping(COEFFICIENT_KEYS)
    low, high = item["range"].number_pair()
    step = item["step"].number(exclusive_minimum=0.0)
    fixed = item["fixed"].number()
    if not low <= fixed <= high:
        raise item["fixed"].error(f"fixed value {fixed:g} is outside the range [{low:g}, {high:g}]")
    if (high - low) / step > 1e6:
        raise item["step"].error(f"step {step:g} makes more than a million grid values over "
                                 f"[{low:g}, {high:g}]")
    return Coefficient(name, low, high, step, fixed)


def _check_affine(item, expr, coefficient_symbols):
    """h_i(q) must be affine in the coefficients: dh/df_j may not depend on any f."""
    for f in coefficient_symbols:
        slope = sympy.diff(expr, f)
        if slope.free_symbols & set(coefficient_symbols):
            left = sorted(map(str, slope.free_symbols & set(coefficient_symbols)))
            raise item.error(f"constraint is not affine in the coefficients "
                             f"(d/d{f} still depends on {left})")
