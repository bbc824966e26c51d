"""Task files: which robot, which path, from which posture, with which solver.

    robot: planar_4p              # a robot name (generated/<name>.py) or a robot YAML path
    path: {kind: raster, ...}     # see aej.paths
    initial: {d1: 1.065, d4: 0.0} # joints not given are solved from F(first target, q) = 0
    guess: {d3: 1.0, d6: 1.0}     # optional start for that solve (default: the robot's home)
    solver: {method: adaptive-grid, tolerance: 1.0e-10, max_iterations: 100}
    reference: {...}              # optional published figures printed beside ours
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SpecError
from .methods import METHODS, SolverSettings
from .paths import read_path
from .schema import Field
from .yamlio import load_yaml

TASK_KEYS_REQUIRED = ("robot", "path")
TASK_KEYS_OPTIONAL = ("description", "initial", "initial_search", "guess", "solver", "reference")
SOLVER_KEYS = ("method", "tolerance", "max_iterations", "ci_warning", "compile", "grid_step",
               "adaptive", "damping", "adaptive_damping", "nullspace_gain", "nullspace_objective")
ADAPTIVE_KEYS = {  # key: (kind, minimum, maximum)
    "global_below": ("number", 0.0, 1.0), "cooldown": ("integer", 0, 10**6),
    "lookahead": ("integer", 0, 4096), "lookahead_candidates": ("integer", 1, 64),
    "near_best": ("number", 0.0, 1.0), "unroll": ("integer", 1, 64),
    "coefficient_steps": ("integer", 0, 16), "chunk": ("integer", 1, 4096),
    "max_substeps": ("integer", 1, 1024),
}
INITIAL_SEARCH_KEYS = ("bounds", "grid", "refinements")
REFERENCE_METRICS = ("gci", "ci_min", "ci_max", "time_per_point_s")


@dataclass
class TaskSpec:
    path: str
    name: str
    robot: str
    description: str
    path_field: Field
    initial: dict
    guess: dict
    methods: list
    settings: SolverSettings
    ci_warning: float
    reference: dict = field(default_factory=dict)
    initial_field: Field | None = None
    initial_search: dict = field(default_factory=dict)
    initial_search_field: Field | None = None
    laps: int | None = None   # whole laps of a closed path, for the cyclicity figures


def load_task(path) -> TaskSpec:
    """Read and validate a task file (the path itself is read once the robot is known)."""
    document = load_yaml(path)
    root = Field(document)
    if document.data is None:
        raise document.error((), "empty file; a task file needs keys robot and path")
    root.mapping(TASK_KEYS_REQUIRED, TASK_KEYS_OPTIONAL)
    robot = root["robot"].string(max_length=4096)
    if robot.endswith((".yaml", ".yml")) and not Path(robot).is_absolute():
        robot = str(Path(path).parent / robot)
    elif not robot.endswith((".yaml", ".yml")):
        root["robot"].name()
    description = root["description"].string() if root["description"].present else ""
    initial = {}
    if root["initial"].present:
        for key, item in root["initial"].items():
            initial[key] = "auto" if item.value == "auto" else item.number()
    guess = {key: item.number() for key, item in root["guess"].items()} if root["guess"].present else {}

    solver = root["solver"].default({}).mapping((), SOLVER_KEYS)
    methods = ["adaptive"]
    if solver["method"].present:
        methods = parse_methods(solver["method"].string(), solver["method"].error)
    adaptive = {}
    if solver["adaptive"].present:
        for key, item in solver["adaptive"].mapping((), tuple(ADAPTIVE_KEYS)).items():
            kind, low, high = ADAPTIVE_KEYS[key]
            adaptive[key] = (item.number(low, high) if kind == "number"
                             else item.integer(low, high))
    settings = SolverSettings(
        tolerance=solver["tolerance"].default(1e-10).number(exclusive_minimum=0.0),
        max_iterations=solver["max_iterations"].default(100).integer(1, 100_000),
        compile=solver["compile"].default(True).boolean(),
        grid_step=(solver["grid_step"].number(exclusive_minimum=0.0)
                   if solver["grid_step"].present else None),
        adaptive=adaptive,
        damping=solver["damping"].default(0.01).number(exclusive_minimum=0.0),
        adaptive_damping=solver["adaptive_damping"].default(False).boolean(),
        nullspace_gain=solver["nullspace_gain"].default(0.1).number(minimum=0.0),
        nullspace_objective=solver["nullspace_objective"].default("manipulability").string(
            ("manipulability", "ci")),
    )
    ci_warning = solver["ci_warning"].default(0.0).number(minimum=0.0, maximum=1.0)

    reference = {}
    if root["reference"].present:
        ref = root["reference"].mapping((), ("source", "methods"))
        reference["source"] = ref["source"].string() if ref["source"].present else "reference"
        reference["methods"] = {}
        if ref["methods"].present:
            for name, item in ref["methods"].items():
                if name not in METHODS:
                    raise item.error(f"unknown method; methods: {', '.join(METHODS)}")
                item.mapping((), REFERENCE_METRICS)
                reference["methods"][name] = {k: v.number() for k, v in item.items()}
    initial_search = {}
    if root["initial_search"].present:
        search = root["initial_search"].mapping((), INITIAL_SEARCH_KEYS)
        if search["bounds"].present:
            initial_search["bounds"] = {k: v.number_pair() for k, v in search["bounds"].items()}
        initial_search["grid"] = search["grid"].default(5).integer(2, 101)
        initial_search["refinements"] = search["refinements"].default(2).integer(0, 10)
    return TaskSpec(path=str(path), name=Path(path).stem, robot=robot, description=description,
                    path_field=root["path"], initial=initial, guess=guess, methods=methods,
                    settings=settings, ci_warning=ci_warning, reference=reference,
                    initial_field=root["initial"], initial_search=initial_search,
                    initial_search_field=root["initial_search"])


def parse_methods(text, error):
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise error("name at least one method")
    for name in names:
        if name not in METHODS:
            raise error(f"unknown method '{name}'; methods: {', '.join(METHODS)}")
    return names


def targets_of(task: TaskSpec, model):
    """The task's targets (N, m) for ``model``'s task coordinates."""
    targets = read_path(task.path_field, list(model.task), Path(task.path).parent)
    path = task.path_field.value
    task.laps = None
    if path.get("kind") == "circle" and float(path["laps"]) >= 2 and \
            float(path["laps"]).is_integer():
        task.laps = int(path["laps"])
    return targets


def auto_joints(task: TaskSpec, model):
    """The joints the task leaves to the start search, with their bounds."""
    names = [j for j, v in task.initial.items() if v == "auto"]
    bounds = {}
    given = task.initial_search.get("bounds", {})
    for name in given:
        if name not in names:
            raise task.initial_search_field["bounds"][name].error(
                f"'{name}' is not an 'auto' joint of initial; auto joints: {', '.join(names)}")
    for name in names:
        if name in given:
            bounds[name] = given[name]
        elif name in model.limits:
            bounds[name] = tuple(model.limits[name])
        else:
            raise task.initial_field[name].error(
                f"'auto' needs bounds: give initial_search.bounds.{name} or joint limits in the "
                f"robot file")
    return bounds


def initial_posture(task: TaskSpec, model, first_target, tolerance=1e-12, max_iterations=100,
                    assigned=None):
    """q0: the given joints, the others solved from F(first target, q) = 0 by Newton.

    ``assigned`` gives values for the 'auto' joints (the start search sets them).
    """
    where = task.initial_field
    assigned = assigned or {}
    for name in task.initial:
        if name not in model.joints:
            raise where[name].error(f"'{name}' is not a joint of {model.name}; "
                                    f"joints: {', '.join(model.joints)}")
        if task.initial[name] == "auto" and name not in assigned:
            raise where[name].error("'auto' joints are chosen by the start search")
    for name in task.guess:
        if name not in model.joints:
            raise SpecError(f"{task.path}: guess.{name}: not a joint of {model.name}")
    q = model.configurations.get("home", np.ones(model.n)).astype(float).copy()
    for i, j in enumerate(model.joints):
        if j in task.guess:
            q[i] = task.guess[j]
        if j in task.initial:
            q[i] = assigned.get(j, task.initial[j])
    free = [i for i, j in enumerate(model.joints) if j not in task.initial]
    target = np.asarray(first_target, dtype=float)
    residual = np.inf
    for _ in range(max_iterations):
        F = model.closure(target, q)
        residual = float(np.linalg.norm(F))
        if not np.isfinite(residual):
            break
        if residual <= tolerance:
            return q
        if not free:
            break
        _, J_q, _ = model.linearize(target, q)
        # F(x, q + dq) ~ F - J_q dq  (J_q = -dF/dq): least-norm step on the free joints.
        step, *_ = np.linalg.lstsq(J_q[:, free], F, rcond=None)
        q[free] += step
    given = ", ".join(f"{k}={assigned.get(k, v):g}" for k, v in task.initial.items()) or "none"
    raise where.error(
        f"initial posture ({given}) cannot satisfy the closure at the first target "
        f"{np.array2string(target, precision=6)} (|F| = {residual:.3g}); change the given "
        f"joints or the guess")


def check_eliminate(model, q0, x0, task):
    """Refuse an ``eliminate`` set whose constraint block H_a is singular at the start."""
    if not model.eliminate:
        return
    _, _, rows = model.linearize(x0, q0)
    H_a = model.constraint_jacobian(rows, model.fixed_coefficients())[:, list(model.eliminate)]
    sigma = np.linalg.svd(H_a, compute_uv=False)
    if np.all(np.isfinite(sigma)) and sigma[0] > 0 and sigma[-1] / sigma[0] > 1e-12:
        return
    from .model import PROJECT_ROOT

    source = PROJECT_ROOT / model.module.SOURCE
    where = str(model.module.SOURCE)
    if source.is_file():
        where = load_yaml(model.module.SOURCE, source.read_text(encoding="utf-8")).where(
            ("conditioning", "eliminate"))
    names = ", ".join(model.joints[i] for i in model.eliminate)
    posture = ", ".join(f"{j}={v:g}" for j, v in zip(model.joints, q0))
    raise SpecError(f"{where}: conditioning.eliminate: the constraint block of {names} is "
                    f"singular at the initial posture of {task.path} ({posture}); eliminate other "
                    f"joints or start elsewhere")
