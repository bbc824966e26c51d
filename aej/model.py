"""Loading a generated robot model and evaluating it numerically.

``load_model`` finds ``generated/<robot>.py``, checks from its text, before
running any of it, that aej-gen wrote it as it is (its own digest) from the
robot file as it is now (the file's digest), builds its CasADi functions, and
wraps them as a ``Model`` with numpy methods for the quantities
of the method: F(x, q), J_x, J_q, the constraint rows A_0 + sum_j f_j A_j, and
the task position x(q).
"""

from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from . import projects, resources
from .conditioning import conditioning_index_of_gram
from .errors import PointFailure, SpecError, StaleModelError
from .files import read_regular
from .kernels.buffer import Kernel
from .provenance import read_header, robot_digest
from .robot import Coefficient
from .schema import Field
from .yamlio import load_yaml

TASK_BLOCK = 1024        # points per call of the task Jacobian, at most
SMALLEST_TASK_BLOCK = 16  # ... and at least: a power of two from here up, the least that
                          # holds the points (a short run pays for its own points only)


def _wide_ci(J):
    """sigma_min / sigma_max of each (m x n, m <= n) matrix of a batch (from J J^T); 0 where
    not finite."""
    finite = np.all(np.isfinite(J), axis=(-2, -1))
    J = np.where(finite[..., None, None], J, 0.0)     # a zero matrix: CI 0
    return conditioning_index_of_gram(J @ np.swapaxes(J, -1, -2))


class Model:
    """Numeric model of one robot, built from its generated module."""

    def __init__(self, module: types.ModuleType, path: str | None = None):
        meta = module.METADATA
        self.module = module
        self.path = path
        self.source_key = None     # set by load_model: what the model was loaded from
        self.name = meta["name"]
        self.joints = tuple(meta["joints"])
        self.task = tuple(meta["task"])
        self.coefficients = tuple(
            Coefficient(c["name"], c["range"][0], c["range"][1], c["step"], c["fixed"])
            for c in meta["coefficients"])
        self.eliminate = tuple(self.joints.index(j) for j in meta["eliminate"])
        self.keep = tuple(i for i in range(len(self.joints)) if i not in self.eliminate)
        self.configurations = {k: np.array([v[j] for j in self.joints])
                               for k, v in meta["configurations"].items()}
        self.limits = dict(meta["limits"])
        # per joint, -inf and inf where a joint has no limit
        self.lower_limits = np.array([self.limits.get(j, (-np.inf, np.inf))[0]
                                      for j in self.joints], dtype=float)
        self.upper_limits = np.array([self.limits.get(j, (-np.inf, np.inf))[1]
                                      for j in self.joints], dtype=float)
        # each joint's speed limit, inf where the robot file states none
        self.velocity_limits = dict(meta.get("velocity_limits", {}))
        self.max_speeds = np.array([self.velocity_limits.get(j, np.inf) for j in self.joints],
                                   dtype=float)
        # each joint's acceleration limit, inf where the robot file states none
        self.acceleration_limits = dict(meta.get("acceleration_limits", {}))
        self.max_accelerations = np.array([self.acceleration_limits.get(j, np.inf)
                                           for j in self.joints], dtype=float)
        # joint ranges for workspace plots: the robot's own, else its limits
        self.workspace = {**self.limits, **meta.get("workspace", {})}
        self.has_forward = bool(meta["has_forward"])
        self.functions = module.build()
        self.n, self.m = len(self.joints), len(self.task)
        self.r, self.p = self.n - self.m, len(self.coefficients)
        self._forward = Kernel(self.functions["forward"]) if self.has_forward else None
        # A pose task: the orientation coordinates, and the length its translational rows
        # are divided by (``_task_length``), in the closure itself, so that every matrix
        # built from it (J_q, S, J_eq) compares like with like.
        self.orientation = tuple(self.task.index(t) for t in meta.get("orientation", ()))
        self.task_length = self._task_length()
        if self.orientation:
            self._scale_closure()
        self._closure = Kernel(self.functions["closure"])
        self._rows = Kernel(self.functions["constraint_rows"])
        self._constraints = Kernel(self.functions["constraints"])
        self._jacobians = Kernel(self.functions["jacobians"])
        self.drawing = meta.get("drawing")   # {"points": names, "links": [[i, j], ...]} or None
        self._drawing = Kernel(self.functions["drawing"]) if "drawing" in self.functions else None
        self._linearization = Kernel(self._linearization_function())
        self._task_jacobians = {}          # block size -> Kernel

    # -- composed CasADi functions ------------------------------------------
    def _linearization_function(self):
        """(x, q) -> J_x, J_q, A_0..A_p in one evaluation."""
        x, q = ca.SX.sym("x", self.m), ca.SX.sym("q", self.n)
        J_x, J_q = self.functions["jacobians"](x, q)
        rows = self.functions["constraint_rows"](q)
        rows = list(rows) if isinstance(rows, (list, tuple)) else [rows]
        names = ["J_x", "J_q"] + [f"A_{k}" for k in range(len(rows))]
        return ca.Function(f"{self.name}_linearization", [x, q], [J_x, J_q] + rows,
                           ["x", "q"], names)

    def _task_length(self):
        """The base-to-tip distance at ``home`` for a pose task (1 otherwise, or where it is
        not known or is 0): the translational rows of the task Jacobian are divided by it."""
        if not self.orientation or not self.has_forward or "home" not in self.configurations:
            return 1.0
        x = self._forward(self.configurations["home"])[0]
        position = [i for i in range(self.m) if i not in self.orientation]
        length = float(np.linalg.norm(x[position]))
        return length if np.isfinite(length) and length > 1e-9 else 1.0

    @property
    def row_scale(self) -> np.ndarray:
        """The closure's row factors: 1 / task_length for the translational rows of a pose
        task, 1 for the others (the generated closure's rows times these are the model's)."""
        return np.array([1.0 if i in self.orientation else 1.0 / self.task_length
                         for i in range(self.m)])

    def task_jacobian_sx(self, x: ca.SX, q: ca.SX) -> ca.SX:
        """The task Jacobian J_x^-1 J_q at symbols (or expressions) x, q, a pose task's
        translational rows divided by ``task_length``: the one expression every user of the
        common measure takes (``task_ci``, the steering measure, ``optimal``)."""
        J_x, J_q = self.functions["jacobians"](x, q)
        J = ca.solve(J_x, J_q)
        return ca.diag(ca.DM(self.row_scale)) @ J if self.orientation else J

    def _scale_closure(self):
        """F(x, q) -> D F(x, q), D = diag(``_row_scale``), and its Jacobians with it: the same
        roots and RMC steps (D multiplies both sides of J_eq dq = [J_x e; lower]), and
        dimensionless rows."""
        x, q = ca.SX.sym("x", self.m), ca.SX.sym("q", self.n)
        D = ca.diag(ca.DM(self.row_scale))
        closure, jacobians = self.functions["closure"], self.functions["jacobians"]
        J_x, J_q = jacobians(x, q)
        self.functions["closure"] = ca.Function(
            closure.name(), [x, q], [D @ closure(x, q)], closure.name_in(), closure.name_out())
        self.functions["jacobians"] = ca.Function(
            jacobians.name(), [x, q], [D @ J_x, D @ J_q], jacobians.name_in(),
            jacobians.name_out())

    def _task_jacobian_function(self, count):
        """(x, q), ``count`` points as columns -> the task Jacobian J_x^-1 J_q of each, its
        translational rows divided by ``task_length`` for a pose task (m x n count)."""
        x, q = ca.SX.sym("x", self.m), ca.SX.sym("q", self.n)
        single = ca.Function(f"{self.name}_task_jacobian", [x, q], [self.task_jacobian_sx(x, q)],
                             ["x", "q"], ["J"])
        return single.map(count)

    # -- numeric evaluation ----------------------------------------------------
    def _task_jacobian_blocks(self, x, q):
        """(slice, the task Jacobians of those points (size, m, n)) block by block."""
        count = SMALLEST_TASK_BLOCK
        while count < min(len(q), TASK_BLOCK):
            count *= 2
        if count not in self._task_jacobians:
            self._task_jacobians[count] = Kernel(self._task_jacobian_function(count))
        kernel = self._task_jacobians[count]
        xs, qs = np.empty((self.m, count)), np.empty((self.n, count))
        for start in range(0, len(q), count):
            block = slice(start, min(start + count, len(q)))
            size = block.stop - block.start
            xs[:, :size], qs[:, :size] = x[block].T, q[block].T
            xs[:, size:], qs[:, size:] = xs[:, :1], qs[:, :1]
            J = kernel(xs, qs)[0]                       # m x (n count), column-major blocks
            yield block, J.reshape(self.m, count, self.n)[:, :size].transpose(1, 0, 2)

    def task_jacobian(self, x: ArrayLike, q: ArrayLike) -> np.ndarray:
        """The robot's own task Jacobian at each posture: dx/dq = J_x^-1 J_q (m x n), for a pose
        task with its translational rows divided by ``task_length``. ``x`` (N, m) and ``q``
        (N, n), or one point each; returns (N, m, n) or (m, n)."""
        x, q = np.asarray(x, dtype=float), np.asarray(q, dtype=float)
        single = q.ndim == 1
        x, q = np.atleast_2d(x), np.atleast_2d(q)
        out = np.empty((len(q), self.m, self.n))
        for block, J in self._task_jacobian_blocks(x, q):
            out[block] = J
        return out[0] if single else out

    def task_ci(self, x: ArrayLike, q: ArrayLike) -> np.ndarray | float:
        """The CI of the robot's own task Jacobian (``task_jacobian``) at each posture: the
        measure every method is compared on, whatever matrix it inverts itself. Computed
        block by block: its memory is the points', not their Jacobians'."""
        x, q = np.asarray(x, dtype=float), np.asarray(q, dtype=float)
        single = q.ndim == 1
        x, q = np.atleast_2d(x), np.atleast_2d(q)
        out = np.empty(len(q))
        for block, J in self._task_jacobian_blocks(x, q):
            out[block] = _wide_ci(J)
        return out[0] if single else out

    def fixed_coefficients(self) -> np.ndarray:
        """The coefficients' ``fixed`` values (p,), in the robot file's order."""
        return np.array([c.fixed for c in self.coefficients])

    def outside_limits(self, q: ArrayLike) -> list[str]:
        """The joints of posture ``q`` outside their limits, in joint order."""
        return [j for j, v, low, high in zip(self.joints, q, self.lower_limits, self.upper_limits)
                if not low <= v <= high]

    def closure(self, x: ArrayLike, q: ArrayLike) -> np.ndarray:
        """F(x, q), a fresh array."""
        return self._closure(x, q)[0].copy()

    def draw(self, q: ArrayLike, x: ArrayLike) -> np.ndarray | None:
        """The points of the mechanism to draw at posture q (columns: 2-D or 3-D points)."""
        if self._drawing is None:
            return None
        return self._drawing(x, q)[0].copy()

    def constraints(self, q: ArrayLike, f: ArrayLike) -> np.ndarray:
        """h_f(q), a fresh array."""
        return self._constraints(q, f)[0].copy()

    def linearize(self, x: ArrayLike, q: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """J_x, J_q and the stacked constraint rows A (p+1, r, n), fresh arrays."""
        out = self._linearization(x, q)
        # (A one-column output comes back flat: J_x of a single task coordinate, say.)
        rows = np.stack([np.atleast_2d(a) for a in out[2:]]).reshape(self.p + 1, self.r, self.n)
        return out[0].reshape(self.m, self.m).copy(), out[1].reshape(self.m, self.n).copy(), rows

    def constraint_jacobian(self, rows: np.ndarray, f: ArrayLike) -> np.ndarray:
        """dh/dq = A_0 + sum_j f_j A_j for one coefficient vector (r, n)."""
        return rows[0] + np.tensordot(f, rows[1:], axes=1)

    def task_position(self, q: ArrayLike, x_guess: ArrayLike | None = None, tolerance: float = 1e-13,
                      max_iterations: int = 50) -> np.ndarray:
        """x(q): the forward map where the robot has one, else Newton on F(x, q) = 0 for x."""
        if self._forward is not None:
            return self._forward(q)[0].copy()
        if x_guess is None:
            raise PointFailure(f"{self.name}: no forward map and no previous task position to "
                             f"start Newton from")
        x = np.array(x_guess, dtype=float)
        for _ in range(max_iterations):
            F = self._closure(x, q)[0]
            J_x = self._jacobians(x, q)[0].reshape(self.m, self.m)
            try:
                dx = np.linalg.solve(J_x, -F)
            except np.linalg.LinAlgError:
                raise PointFailure(f"{self.name}: J_x is singular while solving F(x, q) = 0 "
                                 f"for x") from None
            x += dx
            if not np.all(np.isfinite(x)):
                break
            if np.max(np.abs(dx)) <= tolerance * (1.0 + np.max(np.abs(x))):
                return x
        raise PointFailure(f"{self.name}: F(x, q) = 0 could not be solved for x at "
                         f"q = {np.array2string(np.asarray(q), precision=6)}")


MAX_MODULE_BYTES = 64 << 20


def _robot_name_of(yaml_path):
    document = load_yaml(yaml_path)
    root = Field(document)
    if not isinstance(document.data, dict):
        raise document.error((), "a robot file is a mapping")
    return root["name"].name()


def module_of(text: str, name: str, filename: str) -> types.ModuleType:
    """The generated model module of robot ``name`` whose text is ``text``, run as it is:
    only aej-gen's own output, checked by the caller (``load_model`` checks its header)."""
    module = types.ModuleType(f"aej_generated_{name}")
    module.__file__ = str(filename)
    exec(compile(text, str(filename), "exec"), module.__dict__)  # aej-gen's output, checked
    return module


def _source_of(module_path, source):
    """The robot file a module's header names: absolute, or relative to the project that holds
    the module's folder (``<project>/generated/<name>.py``)."""
    source = Path(source)
    return source if source.is_absolute() else module_path.parent.parent / source


def _not_generated(name, yaml_path, folders, generated_dir, task_file):
    """Why a robot has no model, where it was looked for, and the command that makes it."""
    if yaml_path is not None:
        source = yaml_path
    else:
        near = [projects.project_of(task_file) / "robots" / f"{name}.yaml"] if task_file else []
        near.append(Path.cwd() / "robots" / f"{name}.yaml")
        source = next((p for p in near if p.is_file()), f"robots/{name}.yaml")
    out = f" --out {generated_dir}" if generated_dir else ""
    known = sorted({p.stem for folder in folders for p in folder.glob("*.py")
                    if p.stem != "__init__"})
    hint = f"; known robots: {', '.join(known)}" if known else ""
    looked = ", ".join(str(folder) for folder in folders)
    return (f"robot '{name}': no generated model {name}.py (looked in {looked}); run "
            f"`aej-gen {source}{out}`{hint}")


def load_model(robot: str | os.PathLike, generated_dir: str | os.PathLike | None = None,
               check_source: bool = True, task_file: str | os.PathLike | None = None) -> Model:
    """Load the model of ``robot``: a robot name, or the path of its YAML file.

    A robot file's model is looked for in ``generated_dir`` where given, else in its project's
    ``generated/`` (``aej.projects``), then among the shipped models; a name's in
    ``generated_dir``, else the project of ``task_file`` (the task that names it), the current
    folder's ``generated/`` and the shipped models."""
    robot = str(robot)
    yaml_path = None
    if robot.endswith((".yaml", ".yml")):
        yaml_path = Path(robot).expanduser()
        if not yaml_path.is_file():
            where = " (a task's robot path is relative to the task file)" if task_file else ""
            raise SpecError(f"{robot}: no such robot file{where}")
        name = _robot_name_of(yaml_path)
        folders = ([Path(generated_dir).expanduser()] if generated_dir else
                   [projects.models_dir(yaml_path), resources.generated_dir()])
    else:
        name = robot
        folders = projects.models_for(task_file, generated_dir)
    module_path = next((folder / f"{name}.py" for folder in folders
                        if (folder / f"{name}.py").is_file()), None)
    if module_path is None:
        raise SpecError(_not_generated(name, yaml_path, folders, generated_dir, task_file))
    # The module's text is read once, checked, and run from that same text: nothing of a
    # module that is not aej-gen's, or that was changed since, ever runs.
    raw = read_regular(module_path, MAX_MODULE_BYTES, "generated model")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError(f"{module_path.name}: not a model aej-gen wrote (not UTF-8 text); "
                        f"regenerate it with aej-gen") from None
    header = read_header(text, module_path.name)
    if check_source:
        source = yaml_path or _source_of(module_path, header.source)
        if not Path(source).is_file():
            raise StaleModelError(f"{module_path.name} was generated from {header.source}, "
                                  f"which is missing; regenerate from the robot file with aej-gen")
        if robot_digest(source) != header.source_sha256:
            raise StaleModelError(f"{module_path.name} is stale: {source} changed since it was "
                                  f"generated; run `aej-gen {source}`")
    try:
        model = Model(module_of(text, name, module_path), module_path)
    except Exception as exc:  # noqa: BLE001 - an aej-gen module of another version, say
        raise SpecError(f"{module_path.name}: cannot load the generated model "
                        f"({type(exc).__name__}); regenerate it with aej-gen") from None
    # What the model is made of: the module's text (its header names the robot file's
    # digest, checked above where asked).
    model.source_key = hashlib.sha256(raw).hexdigest()
    return model
