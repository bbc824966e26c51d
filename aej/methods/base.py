"""What every method shares: its settings, the result of a point, and the base class.

A method is driven point by point by ``aej.driver.follow``: ``begin`` once with
all targets, then ``solve_points(q, x, k, f_previous)`` for the point ``k``
(returning one or more ``PointResult``; a point that cannot be solved raises
``PointFailure``), and ``report`` for its own figures in the summary. ``Method``
declares which hooks are required; ``ChoosingMethod`` is the base of the methods
that choose coefficients at a posture and then run plain RMC.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import weakref
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

if TYPE_CHECKING:
    from ..model import Model
    from ..paths import TaskPath

from ..conditioning import ci_of
from ..limits import MODES as LIMIT_MODES
from ..options import option
from ..rmc import resolve


@dataclass
class SolverSettings:
    """Settings shared by the methods (a task file's ``solver`` section)."""

    tolerance: float = option(1e-10, "RMC stops a point when max|dq| <= tolerance (at least "
                                     "1e-15: a step below that is rounding for joints of unit "
                                     "size, and would never be seen)", minimum=1e-15)
    max_iterations: int = option(100, "RMC iterations a point may take", minimum=1,
                                 maximum=100_000)
    compile: bool = option(True, "build native kernels with the C compiler (else interpreted "
                                 "CasADi, same results)")
    compile_wait: bool = option(False, "build the kernels the cache lacks before the first "
                                       "point, at -Og (else the points run interpreted, same "
                                       "results, each kernel compiled from the call after its "
                                       "build, at -O0 first where the builds are long)")
    ci_warning: float = option(0.0, "warn about points whose CI is below this (0: off)",
                               minimum=0.0, maximum=1.0)
    grid_step: float | None = option(None, "grid methods: one grid step for every coefficient "
                                           "(default: each coefficient's own step)",
                                     kind="number", exclusive_minimum=0.0)
    damping: float = option(0.01, "dls: lambda (with adaptive_damping, its largest value)",
                            exclusive_minimum=0.0)
    adaptive_damping: bool = option(False, "dls: damp only as sigma_min falls below damping")
    nullspace_gain: float = option(0.1, "nullspace: step along the projected gradient",
                                   minimum=0.0)
    nullspace_objective: str = option("manipulability", "nullspace: the secondary objective",
                                      choices=("manipulability", "ci"))
    hold: str | None = option(None, "extended-Jacobian methods: how the constraints are held, "
                                    "the lower rows of each RMC step: position (c - h_f(q), c "
                                    "= h_f at the previous point: held exactly) or velocity (0: "
                                    "held to first order, the paper's Eq. 4); default: "
                                    "velocity for adaptive-grid and adaptive-grid-rmc, "
                                    "position for the others; 'closure', its earlier name, is "
                                    "accepted", kind="choice", choices=("position", "velocity"),
                              aliases=("closure",))
    limits: str = option("bounds", "how the joint limits are held: bounds (no point is "
                                   "returned outside them: a posture a method returns outside "
                                   "is solved again inside them, or the run stops before the "
                                   "point, naming the joint and its limit; aej.limits) or "
                                   "report (only counted in the summary)",
                         choices=LIMIT_MODES)
    method_options: dict = field(default_factory=dict)   # solver.<key> sections, by key

    def options_for(self, cls: type) -> object:
        """This method's options: the task's ``solver.<key>`` section, else the defaults."""
        return self.method_options.get(cls.options_key) or cls.Options()


@dataclass
class PointResult:
    """One solved point, as a method returns it to the driver."""

    q: np.ndarray             # (n,) the posture reached
    x: np.ndarray             # (m,) the task position there
    f: np.ndarray             # (p,) the coefficients used (any array for methods without)
    ci: float                 # the CI of the method's own matrix (``Method.ci_matrix``)
    iterations: int           # RMC iterations, sub-steps counted
    residual: float | None = None   # |F(target, q)| where the method computed it


_FUNCTIONS = weakref.WeakKeyDictionary()    # model -> {key: CasADi function}
_BY_SOURCE = OrderedDict()     # a loaded model's source key -> {key: CasADi function}
CACHED_SOURCES = 16            # the models' sources whose functions are cached, latest used


def cached_function(model: Model, key: tuple, build: Callable[[], object]) -> object:
    """``build()``'s function, built once per ``model`` and ``key`` (a tuple naming the
    function and every setting it depends on).

    A model loaded from its generated module (``aej.model.load_model``) is known by that
    module's text (``source_key``; its header carries the robot file's digest), which is all
    its functions are made of: the same robot loaded again, as each ``aej.Task`` naming it
    does, finds the functions (and their compiled or shared forms) already built. Where a
    test or a script changes how kernels are built (a module constant, say),
    ``forget_cached_functions`` clears them."""
    source = getattr(model, "source_key", None)
    if source is None:
        functions = _FUNCTIONS.setdefault(model, {})
    else:
        functions = _BY_SOURCE.setdefault(source, {})
        _BY_SOURCE.move_to_end(source)
        while len(_BY_SOURCE) > CACHED_SOURCES:
            _BY_SOURCE.popitem(last=False)
    if key not in functions:
        functions[key] = build()
    return functions[key]


def forget_cached_functions() -> None:
    """Every cached function is built again at its next use."""
    _FUNCTIONS.clear()
    _BY_SOURCE.clear()


class Method(ABC):
    """The base of every method, driven point by point by ``aej.driver.follow``.

    Required: ``solve_points``. Optional hooks, with what the base does: ``check_task``
    (accepts every task), ``begin`` (keeps the targets and the path), ``ci_matrix`` (``S``
    or ``J_eq``), ``report`` (nothing), ``finish`` (no failure). Class attributes:
    ``uses_coefficients`` (False for methods without constraint rows, whose
    ``coefficients`` are then not reported), ``default_hold`` (``position``, ``velocity``,
    or None for methods without constraint rows), ``levels`` (the kernels of a period
    lock's schedule, None for a method without one), and, for a method with options of its
    own, ``options_key`` and ``Options`` (a dataclass of ``aej.options.option`` fields read
    from the task file's ``solver.<options_key>``). Register the class with
    ``@aej.register("name")``.
    """

    name = ""
    uses_coefficients = True
    default_hold = "position"   # None for methods without constraint rows
    start_is_free = False          # set where the task searched its start ('auto' joints)
    levels = None                  # a period lock's kernels, where the method has one
    run = None                     # what a run carries from point to point, where a method
                                   # keeps it apart (``begin`` starts it), with its ``lock``

    def __init__(self, model: Model, settings: SolverSettings):
        self.model = model
        self.settings = settings
        self.hold = self.hold_for(settings)

    @classmethod
    def hold_for(cls, settings: SolverSettings) -> str | None:
        """The hold this method runs at with ``settings``: the task's, else the method's
        ``default_hold`` (None for a method without constraint rows)."""
        return (settings.hold or cls.default_hold) if cls.default_hold else None

    @classmethod
    def kernel_functions(cls, model: Model, settings: SolverSettings) -> list:
        """The CasADi functions this method compiles for ``model`` with ``settings`` (none by
        default), built once and kept with the model: ``aej-run`` starts building those of
        every method of a run side by side before the first (``aej.kernels.compile.prebuild``),
        and the method's kernels then take each library as it is built."""
        return []

    @classmethod
    def check_task(cls, task: object, path: TaskPath) -> None:
        """Refuse (``SpecError``) settings this method cannot run on this path, before any
        method of the run starts."""

    @property
    def ci_matrix(self) -> str:
        """The matrix whose CI this method reports (see "Methods" in the docs)."""
        return "S" if self.model.eliminate else "J_eq"

    def begin(self, targets: np.ndarray, q0: np.ndarray | None = None,
              path: TaskPath | None = None) -> None:
        """Called once before the first point with every target, the start and the path."""
        self.targets = np.asarray(targets, dtype=float)
        self.path = path

    @abstractmethod
    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        """Solve point ``k`` from the posture ``q`` (task position ``x``, the previous
        point's coefficients ``f_previous``), and possibly points after it: a list of
        results, one per point solved, in order. A point that cannot be solved raises
        ``aej.PointFailure``; what was solved before it is kept."""

    def report(self) -> dict:
        """Method-specific figures for the summary."""
        return {}

    def finish(self) -> str | None:
        """After the last point: why the run, all points solved, still failed (or None)."""
        return None

    def moved(self, k: int, point: PointResult) -> None:
        """The driver replaced the method's point ``k`` by ``point`` (moved inside the joint
        limits, ``aej.limits``): the method's state follows it. The base keeps none."""

    variant = None      # what a variant made by ``widened`` changed, in words

    def widened(self, failure: dict) -> Method | None:
        """A variant of this method to follow the path again after a run that stopped with
        ``failure`` (the run's failure record), its ``variant`` saying what it changed, or
        None: the base has none."""
        return None

    def ci_at(self, q: np.ndarray, x: np.ndarray, f: np.ndarray) -> float:
        """The CI of this method's own matrix (``ci_matrix``) at posture ``q`` with the
        coefficients ``f``: the driver's figure for a point it moved inside the limits."""
        _, J_q, rows = self.model.linearize(x, q)
        return float(ci_of(self.model, J_q, rows, f))

    def resolve_point(self, q: np.ndarray, x: np.ndarray, target: np.ndarray, f: np.ndarray,
                      choose: Callable | None = None) -> PointResult:
        """Plain RMC to ``target`` with the coefficients ``f`` (or ``choose``'s, per iteration):
        the point reached, its coefficients and CI."""
        model = self.model
        reached = resolve(model, q, target, f, self.settings.tolerance,
                          self.settings.max_iterations, x, choose=choose, hold=self.hold)
        x_new = model.task_position(reached.q, x)
        _, J_q, rows = model.linearize(x_new, reached.q)
        return PointResult(reached.q, x_new, reached.f,
                           float(ci_of(model, J_q, rows, reached.f)), reached.iterations)


class ChoosingMethod(Method):
    """A method that chooses coefficients at the current posture (``choose``, required),
    then resolves to the target by plain RMC (``aej.rmc.resolve``)."""

    @abstractmethod
    def choose(self, q: np.ndarray, x: np.ndarray, J_q: np.ndarray, rows: np.ndarray,
               f_previous: np.ndarray) -> np.ndarray:
        """The coefficients for a step from ``q`` (``rows``: the constraint rows' pieces)."""

    def solve_points(self, q: np.ndarray, x: np.ndarray, k: int,
                     f_previous: np.ndarray) -> list[PointResult]:
        """Point ``k`` alone, by ``solve_point``."""
        return [self.solve_point(q, x, self.targets[k], f_previous)]

    def solve_point(self, q: np.ndarray, x: np.ndarray, target: np.ndarray,
                    f_previous: np.ndarray) -> PointResult:
        """Plain RMC with the coefficients ``choose`` gives at ``q``."""
        _, J_q, rows = self.model.linearize(x, q)
        return self.resolve_point(q, x, target, self.choose(q, x, J_q, rows, f_previous))
