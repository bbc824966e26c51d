"""Tasks: which robot, which path, from which posture, with which solver.

A task is read from a YAML file (``load_task``) or built in code (``Task``),
both through the same validation, so a mistake in either is reported the same
way (``SpecError``: file or task name, line where there is one, key, what is
allowed). A task file:

    robot: planar_4p              # a robot name or a robot YAML path (relative to this file);
                                  # a name's model: aej.projects.models_for
    path: {kind: raster, ...}     # see aej.paths
    initial: {d1: 1.065, d4: 0.0} # joints not given are solved from F(first target, q) = 0
    guess: {d3: 1.0, d6: 1.0}     # optional start for that solve (default: the robot's home)
    solver: {method: adaptive-grid, tolerance: 1.0e-10, max_iterations: 100}
    reference: {...}              # optional published figures printed beside ours
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import resources
from .conditioning import conditioning_index
from .errors import SpecError
from .methods import SolverSettings, method_names, option_sections
from .model import Model, load_model
from .options import option_keys, read_options
from .paths import MAX_POINTS, TaskPath, read_path
from .rmc import newton_on_closure
from .schema import Field
from .yamlio import Document, load_yaml, read_text

TASK_KEYS_REQUIRED = ("robot",)
TASK_KEYS_OPTIONAL = ("path", "description", "initial", "initial_search", "guess", "solver",
                      "reference", "pace")
PACE_KEYS = ("duration", "tip_speed")
INITIAL_SEARCH_KEYS = ("bounds", "grid", "refinements")
REFERENCE_METRICS = ("gci", "ci_min", "ci_max", "time_per_point_s")


def solver_keys() -> tuple[str, ...]:
    """Every key a task file's ``solver`` section may hold."""
    return ("method",) + option_keys(SolverSettings) + tuple(option_sections())


def _real(value):
    """A real number as task files take one: not a boolean, a string or a complex value."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def targets_array(targets: ArrayLike, name: str) -> np.ndarray:
    """``targets`` as a float array (points, m), by the rule task files follow: real numbers
    only (booleans, strings, complex values and ragged rows are refused, numpy's integers
    and floats taken), finite, at most ``MAX_POINTS`` rows; SpecError otherwise."""
    what = f"{name}: targets must be a finite real array of shape (points, m)"
    if isinstance(targets, np.ndarray):
        array = targets                # its shape is checked before any copy
    else:
        try:
            array = np.array(targets, dtype=object)
        except (ValueError, TypeError):
            raise SpecError(f"{what}; its rows are not all of one length") from None
    if array.ndim != 2 or not array.shape[0] or not array.shape[1]:
        raise SpecError(f"{what}; got shape {array.shape} (ragged rows, or not 2-D)")
    if array.shape[0] > MAX_POINTS:
        raise SpecError(f"{name}: {array.shape[0]} targets; at most {MAX_POINTS}")
    if array.dtype.kind in "iuf":
        out = np.array(array, dtype=float)
    else:
        flat = array.ravel()
        bad = next((v for v in flat if not _real(v)), None)
        if bad is not None:
            raise SpecError(f"{what}; got {type(bad).__name__} {str(bad)[:20]!r}")
        out = np.array(flat, dtype=float).reshape(array.shape)
    if not np.all(np.isfinite(out)):
        raise SpecError(f"{what}; it holds a value that is not finite")
    return out


class Task:
    """A path to follow with a robot, from a start posture, with solver settings.

    Built in code:

    ```python
    task = aej.Task("planar_4p", path={"kind": "circle", "center": [0.5325, 0.8],
                    "radius": 0.5, "laps": 1, "points": 200},
                    initial={"d1": 1.065, "d4": 0.0}, solver={"method": "adaptive"})
    ```

    ``robot`` is a robot name, a robot YAML path or a loaded robot; the targets
    are a ``path`` description (as in a task file) or an array ``targets`` of
    shape (N, m); ``solver`` is a mapping as in a task file or a ``SolverSettings``.
    In the mapping a method's section may be its options class, checked as the
    file's mapping would be:

    ```python
    aej.Task("planar_4p", path=..., solver={"method": "adaptive",
             "adaptive": aej.AdaptiveOptions(steer_measure="eliminated", steer_speed=10)})
    ```

    Args:
        robot: a shipped robot's name, a robot YAML path, or an ``aej.Model``.
        path: a path description, as a task file's ``path:`` mapping.
        targets: an array (points, m) of task positions, instead of ``path``.
        initial: {joint: value or "auto"}: the given joints of the start posture; the
            others are solved at the first target, or searched where "auto".
        guess: {joint: value}: where the solve of the other joints starts.
        initial_search: the search of the "auto" joints (``bounds``, ``grid``,
            ``refinements``), as in a task file.
        solver: the solver settings (see above).
        name: the task's name, in messages and outputs.
        description: free text.
        reference: published figures to print beside the results, as in a task file.
        pace: how fast the path is followed, ``{"duration": seconds}`` (equal time between
            targets) or ``{"tip_speed": units per second}`` (along the task's position
            coordinates): the summary's joint speeds are those it needs.

    Raises:
        SpecError: with the one-line message a task file with the same mistake gets.
    """

    def __init__(self, robot: str | os.PathLike | Model, path: Mapping | None = None,
                 targets: ArrayLike | None = None, initial: Mapping | None = None,
                 guess: Mapping | None = None, initial_search: Mapping | None = None,
                 solver: Mapping | SolverSettings | None = None, name: str = "task",
                 description: str = "", reference: Mapping | None = None,
                 pace: Mapping | None = None) -> None:
        self._model = robot if isinstance(robot, Model) else None
        data = {"robot": robot.name if isinstance(robot, Model) else str(robot)}
        for key, value in (("path", path), ("initial", initial), ("guess", guess),
                           ("initial_search", initial_search), ("reference", reference),
                           ("pace", pace)):
            if value is not None:
                data[key] = value
        if description:
            data["description"] = description
        given_settings = None
        if isinstance(solver, SolverSettings):
            given_settings = solver
        elif solver is not None:
            data["solver"] = _plain_solver(solver, name)
        if (path is None) == (targets is None):
            raise SpecError(f"{name}: give either a path description or an array of targets")
        self._targets = None
        if targets is not None:
            self._targets = targets_array(targets, name)
        self.file = None
        self._read(Document(path=name, data=data), name, Path.cwd())
        if given_settings is not None:
            self.settings = given_settings

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> Task:
        """The task of a task file."""
        self = cls.__new__(cls)
        self._model, self._targets = None, None
        self.file = Path(path)
        document = load_yaml(path)
        self._read(document, Path(path).stem, Path(path).parent)
        return self

    def _read(self, document, name, base_dir):
        root = Field(document)
        if document.data is None:
            raise document.error((), "empty file; a task file needs keys robot and path")
        root.mapping(TASK_KEYS_REQUIRED, TASK_KEYS_OPTIONAL)
        if not root["path"].present and self._targets is None:
            raise root.error("missing key 'path'")
        self.document, self.name, self.base_dir = document, name, Path(base_dir)
        self.source = document.path
        robot = root["robot"].string(max_length=4096)
        if robot.endswith((".yaml", ".yml")) and not Path(robot).is_absolute():
            robot = str(Path(base_dir) / robot)
        elif not robot.endswith((".yaml", ".yml")):
            root["robot"].name()
        self.robot = robot
        self.description = root["description"].string() if root["description"].present else ""
        self.path_field = root["path"]
        self.initial_field = root["initial"]
        self.initial = {}
        if root["initial"].present:
            if not isinstance(root["initial"].value, dict):
                raise root["initial"].error(
                    f"expected a mapping of joint names to values, got "
                    f"{str(root['initial'].value)[:40]!r}; the joints not given are solved at "
                    f"the first target from the robot's 'home' (or from 'guess:'), and 'auto' "
                    f"ones are searched")
            for key, item in root["initial"].items():
                self.initial[key] = "auto" if item.value == "auto" else item.number()
        self.guess = ({key: item.number() for key, item in root["guess"].items()}
                      if root["guess"].present else {})
        self._read_solver(root["solver"].default({}))
        self._read_reference(root["reference"])
        self.pace = None
        if root["pace"].present:
            pace = root["pace"].mapping((), PACE_KEYS)
            given = [key for key in PACE_KEYS if pace[key].present]
            if len(given) != 1:
                raise root["pace"].error("give one of duration (seconds) or tip_speed (task "
                                         "units per second)")
            self.pace = {given[0]: pace[given[0]].number(exclusive_minimum=0.0)}
        self.initial_search_field = root["initial_search"]
        self.initial_search = {}
        if root["initial_search"].present:
            search = root["initial_search"].mapping((), INITIAL_SEARCH_KEYS)
            if search["bounds"].present:
                self.initial_search["bounds"] = {k: v.number_pair()
                                                 for k, v in search["bounds"].items()}
            self.initial_search["grid"] = search["grid"].default(5).integer(2, 101)
            self.initial_search["refinements"] = search["refinements"].default(2).integer(0, 10)

    def _read_solver(self, solver):
        solver.mapping((), solver_keys())
        self.methods = ["adaptive"]
        if solver["method"].present:
            self.methods = parse_methods(solver["method"].string(), solver["method"].error)
        sections = {key: read_options(cls, solver[key])
                    for key, cls in option_sections().items() if solver[key].present}
        self.settings = read_options(SolverSettings, solver, extra=("method",) + tuple(
            option_sections()), method_options=sections)

    def _read_reference(self, field):
        self.reference = {}
        if not field.present:
            return
        ref = field.mapping((), ("source", "methods"))
        self.reference["source"] = ref["source"].string() if ref["source"].present else "reference"
        self.reference["methods"] = {}
        if ref["methods"].present:
            for name, item in ref["methods"].items():
                if name not in method_names():
                    raise item.error(f"unknown method; methods: {', '.join(method_names())}")
                item.mapping((), REFERENCE_METRICS)
                self.reference["methods"][name] = {k: v.number() for k, v in item.items()}

    @property
    def searched_joints(self) -> list[str]:
        """The joints ``initial`` leaves to the start search ('auto'), in order."""
        return [j for j, v in self.initial.items() if v == "auto"]

    @property
    def held_joints(self) -> dict:
        """{joint: value} of the joints ``initial`` gives (not left to the search)."""
        return {j: v for j, v in self.initial.items() if v != "auto"}

    @property
    def ci_warning(self) -> float:
        return self.settings.ci_warning

    def model(self, generated: str | os.PathLike | None = None) -> Model:
        """The task's robot, loaded once."""
        if self._model is None:
            self._model = load_model(self.robot, generated, task_file=self.file)
        return self._model

    def path(self, model: Model | None = None) -> TaskPath:
        """The task's path (``TaskPath``) for the robot's task coordinates."""
        model = model or self.model()
        if self._targets is not None:
            if self._targets.shape[1] != model.m:
                raise SpecError(f"{self.name}: targets have {self._targets.shape[1]} columns; "
                                f"{model.name} has {model.m} task coordinates")
            return TaskPath(self._targets.copy(), "points")
        return read_path(self.path_field, list(model.task), self.base_dir)

    def with_settings(self, **changes) -> Task:
        """A copy of this task with solver settings changed."""
        copy = Task.__new__(Task)
        copy.__dict__.update(self.__dict__)
        copy.settings = dataclasses.replace(self.settings, **changes)
        return copy

    def with_initial(self, initial: Mapping[str, float]) -> Task:
        """A copy of this task starting from other given joints."""
        copy = Task.__new__(Task)
        copy.__dict__.update(self.__dict__)
        copy.initial = dict(initial)
        return copy


def _plain_solver(solver, name):
    """A solver mapping with its method sections' options objects (``AdaptiveOptions``, ...)
    turned into the mappings a task file would hold, so that both are checked alike."""
    if not isinstance(solver, dict):
        return solver
    sections = option_sections()
    plain = {}
    for key, value in solver.items():
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            if key not in sections or not isinstance(value, sections[key]):
                expected = sections[key].__name__ if key in sections else "a mapping"
                raise SpecError(f"{name}: solver.{key}: a {type(value).__name__}; give {expected} or a "
                                f"mapping")
            value = dataclasses.asdict(value)
        plain[key] = value
    return plain


def load_task(path: str | os.PathLike) -> Task:
    """Read and validate a task file (its path is read once the robot is known).

    Raises:
        SpecError: one line naming the file, line, key and what is allowed.
    """
    return Task.from_file(path)


def parse_methods(text: str, error: Callable[[str], Exception]) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise error("name at least one method")
    for name in names:
        if name not in method_names():
            raise error(f"unknown method '{name}'; methods: {', '.join(method_names())}")
    return names


def auto_joints(task: Task, model: Model) -> dict[str, tuple[float, float]]:
    """The joints the task leaves to the start search, with their bounds."""
    names = task.searched_joints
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


def initial_posture(task: Task, model: Model, first_target: np.ndarray, tolerance: float = 1e-12,
                    max_iterations: int = 100,
                    assigned: Mapping[str, float] | None = None) -> np.ndarray:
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
            raise SpecError(f"{task.source}: guess.{name}: not a joint of {model.name}")
    q = model.configurations.get("home", np.ones(model.n)).astype(float).copy()
    for i, j in enumerate(model.joints):
        if j in task.guess:
            q[i] = task.guess[j]
        if j in task.initial:
            q[i] = assigned.get(j, task.initial[j])
    free = [i for i, j in enumerate(model.joints) if j not in task.initial]
    target = np.asarray(first_target, dtype=float)
    # Within the joint limits where that can be had (a joint a step would carry past its
    # limit is held there); else as near the guess as Newton goes, limits or not.
    q_within, residual, held, _ = newton_on_closure(model, target, q.copy(), free, tolerance,
                                                    max_iterations, within_limits=True)
    if residual <= tolerance:
        return q_within
    reached = q_within
    if held:    # else that was the plain solve already
        reached, residual, _, _ = newton_on_closure(model, target, q, free, tolerance,
                                                    max_iterations)
        if residual <= tolerance:
            return reached
    given = ", ".join(f"{k}={assigned.get(k, v):g}" for k, v in task.initial.items()) or "none"
    # More given joints than the redundancy leaves m closure equations in fewer unknowns.
    why = (f"; {len(task.initial)} joints are given, but {model.m} closure equations leave "
           f"n - m = {model.r} free: give at most {model.r}" if len(free) < model.m
           else _singular_free_joints(model, target, reached, free))
    raise where.error(
        f"initial posture ({given}) cannot satisfy the closure at the first target "
        f"{np.array2string(target, precision=6)} (|F| = {residual:.3g}); change the given "
        f"joints or the guess{why}")


def _singular_free_joints(model, target, q, free, limit=1e-8):
    """How close to a singularity of the joints it moves Newton stopped: a clause for the
    message, where their Jacobian is finite."""
    with np.errstate(all="ignore"):
        _, J_q, _ = model.linearize(target, q)
    if not np.all(np.isfinite(J_q[:, free])):
        return ""
    ratio = float(conditioning_index(J_q[:, free]))
    names = ", ".join(model.joints[i] for i in free)
    return (f"; where Newton stopped, the Jacobian of the joints solved for ({names}) has "
            f"sigma_min/sigma_max = {ratio:.2g}" + (" (a singularity)" if ratio < limit else ""))


def eliminated_block_singular(model: Model, q0: np.ndarray, x0: np.ndarray) -> bool:
    """Whether the constraint block H_a of the eliminated joints (at the fixed coefficients)
    is singular at the posture q0 (task position x0)."""
    if not model.eliminate:
        return False
    _, _, rows = model.linearize(x0, q0)
    H_a = model.constraint_jacobian(rows, model.fixed_coefficients())[:, list(model.eliminate)]
    return not conditioning_index(H_a) > 1e-12


def check_eliminate(model: Model, q0: np.ndarray, x0: np.ndarray, task: Task) -> None:
    """Refuse an ``eliminate`` set whose constraint block H_a is singular at the start."""
    if not eliminated_block_singular(model, q0, x0):
        return
    source = resources.data_root() / model.module.SOURCE
    where = str(model.module.SOURCE)
    if source.is_file():
        where = load_yaml(where, read_text(source, "robot file")).where(
            ("conditioning", "eliminate"))
    names = ", ".join(model.joints[i] for i in model.eliminate)
    posture = ", ".join(f"{j}={v:g}" for j, v in zip(model.joints, q0))
    raise SpecError(f"{where}: conditioning.eliminate: the constraint block of {names} is "
                    f"singular at the initial posture of {task.source} ({posture}); eliminate other "
                    f"joints or start elsewhere")
