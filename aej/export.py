"""A robot's model and point solvers as a self-contained C99 library.

``export_c(model, directory)`` writes, with CasADi's C code generation:

- ``aej_<robot>.c`` / ``.h``: the model's functions (closure, Jacobians,
  constraints, forward map where there is one) and two point solvers, each a
  whole point of resolved-motion iterations in one call:
  ``<robot>_fixed_<hold>_point`` (fixed coefficients) and
  ``<robot>_steered_point`` (``adaptive``'s per-point step: the coefficients
  maximized at the posture, the self-motion step, RMC at position level, the
  polish at the posture reached);
- ``aej_<robot>_solver.h``: the sizes (joints, task coordinates, coefficients)
  and, for every function, its inputs, outputs and the work-buffer sizes the
  caller provides: the calls allocate nothing;
- ``aej_<robot>_tracker.c`` / ``.h``: the Tracker, one target at a time
  (``aej_tracker_init``, ``aej_tracker_step``, ``aej_tracker_reset``; ``aej.c_tracker``
  says what a step does and what stays in Python);
- ``example.c``: a loop of Tracker steps over the targets of a CSV file, printing the
  postures as CSV and the steps' times; ``Makefile``.

The solvers are built with a task's solver settings where one is given (its tolerance,
``max_iterations`` and ``solver.adaptive``), else the package's; each kernel is the form
``aej.solve`` compiles (``shared_form``), so the C steps run the same operations.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca

from .atomic import write_text
from .errors import SpecError
from . import c_tracker
from .kernels.cache import shared_form
from .kernels.point import PSI_FLOOR, RESIDUAL_BOUND, held_point
from .kernels.settings import Iterations
from .kernels.symbolic import conditioning_size, task_position_sx
from .methods.adaptive import AdaptiveOptions
from .methods.adaptive_options import global_candidates, steering, steers
from .methods.base import SolverSettings
from .methods.fixed import fixed_point

if TYPE_CHECKING:
    from .model import Model


def _options(settings: SolverSettings) -> AdaptiveOptions:
    from .methods.adaptive import Adaptive
    return settings.options_for(Adaptive)


def point_solvers(model: Model,
                  settings: SolverSettings | None = None) -> tuple[ca.Function, ca.Function]:
    """The fixed and adaptive per-point solvers that ``export_c`` writes: the kernels the
    ``fixed`` and ``adaptive`` (steered) methods run with ``settings`` (default: the
    package's)."""
    settings = settings or SolverSettings()
    return (fixed_point(model, settings.tolerance, "position"),
            _adaptive_functions(model, settings).point)


def held_solvers(model: Model,
                 settings: SolverSettings | None = None) -> tuple[ca.Function, ca.Function]:
    """The functions that go on with a fixed and an adaptive point from its iterate, with the
    coefficients and the level its start fixed held, as the methods' own continuations
    (``aej.kernels.point.held_point``, ``AdaptiveCommon.held_function``)."""
    from .methods.adaptive_steered import SteeredAdaptive

    settings = settings or SolverSettings()
    o = _options(settings)
    return (held_point(model, Iterations(settings.tolerance, o.unroll), "position",
                       name=f"{model.name}_fixed_held_point"),
            SteeredAdaptive.held_function(model, settings, o,
                                          name=f"{model.name}_steered_held_point"))


def baseline_solvers(model: Model, settings: SolverSettings | None = None) -> list:
    """The classic solvers' point functions (pinv, dls, nullspace) that ``export_c`` writes:
    the kernels the methods run with ``settings``."""
    from .methods.baselines import Dls, Nullspace, Pinv

    settings = settings or SolverSettings()
    return [cls.kernel_functions(model, settings)[0] for cls in (Pinv, Dls, Nullspace)]


def tracker_functions(model: Model, settings: SolverSettings | None = None) -> list:
    """What the C Tracker calls besides the model's functions and the point solvers: the task
    position from a guess, psi of every candidate of the coefficient box (the first step's
    global pass), and the period lock's closing and locked points (None where
    ``solver.adaptive.lock`` is off): the functions ``adaptive`` itself builds."""
    settings = settings or SolverSettings()
    q, x_guess = ca.SX.sym("q", model.n), ca.SX.sym("x_guess", model.m)
    position = ca.Function(f"{model.name}_task_position", [q, x_guess],
                           [task_position_sx(model, q, x_guess)], ["q", "x_guess"], ["x"])
    kernels = _adaptive_functions(model, settings)
    return [position, kernels.psi, kernels.closing, kernels.levels]


def _adaptive_functions(model, settings):
    """The steered method's kernel functions (``AdaptiveCommon.functions``), built once per
    model and settings."""
    from .methods.adaptive_steered import SteeredAdaptive

    return SteeredAdaptive.functions(model, settings, _options(settings))


def _describe(function):
    lines = [f"/* {function.name()}: int {function.name()}(const casadi_real** arg, "
             f"casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"]
    for i in range(function.n_in()):
        rows, cols = function.size_in(i)
        lines.append(f" *   arg[{i}] {function.name_in(i)}: {rows} x {cols}")
    for i in range(function.n_out()):
        rows, cols = function.size_out(i)
        lines.append(f" *   res[{i}] {function.name_out(i)}: {rows} x {cols}")
    lines.append(" */")
    upper = function.name().upper()
    lines += [f"#define {upper}_SZ_ARG {function.sz_arg()}",
              f"#define {upper}_SZ_RES {function.sz_res()}",
              f"#define {upper}_SZ_IW {function.sz_iw()}",
              f"#define {upper}_SZ_W {function.sz_w()}"]
    return "\n".join(lines)


def export_c(model: Model, directory: str | os.PathLike,
             settings: SolverSettings | None = None, force: bool = False) -> list[str]:
    """Write the C library, its documented header, the Tracker, an example program and a
    Makefile into ``directory``, the solvers built with ``settings`` (a task's; default: the
    package's); a file already there is refused (``SpecError``) unless ``force``. Every file
    is written whole under its name (``aej.atomic``): a link of that name is replaced, never
    followed."""
    settings = settings or SolverSettings()
    o = _options(settings)
    if not steers(o, settings.hold or "position"):
        raise SpecError("--emit c: the C Tracker has adaptive's steered method; "
                        "solver.adaptive.steer: false (the search) is not exported")
    directory = Path(directory)
    name = f"aej_{model.name}"
    names = [f"{name}.c", f"{name}.h", f"{name}_solver.h", f"{name}_tracker.c",
             f"{name}_tracker.h", "example.c", "Makefile"]
    existing = [n for n in names if os.path.lexists(directory / n)]
    if existing and not force:
        raise SpecError(f"--out {directory}: {', '.join(existing)} already there; aej-gen "
                        f"does not overwrite files (--force to replace them)")
    directory.mkdir(parents=True, exist_ok=True)
    fixed, adaptive = (shared_form(fn) for fn in point_solvers(model, settings))
    fixed_held, adaptive_held = (shared_form(fn) for fn in held_solvers(model, settings))
    position, psi, blend, levels = (shared_form(fn) if fn is not None else None
                                    for fn in tracker_functions(model, settings))
    functions = [model.functions[key] for key in ("closure", "jacobians", "constraints",
                                                   "constraint_rows", "forward")
                 if key in model.functions]
    baselines = [shared_form(fn) for fn in baseline_solvers(model, settings)]
    solvers = [fixed, adaptive, fixed_held, adaptive_held, *baselines]
    functions += solvers + [fn for fn in (position, psi, blend, levels) if fn is not None]
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_real": "double"})
    for function in functions:
        generator.add(function)
    # CasADi writes its files with a plain open: into a private folder of our own, then
    # each copied through the safe writer.
    with tempfile.TemporaryDirectory(prefix="aej-c-") as private:
        generator.generate(private + os.sep)
        for generated in (f"{name}.c", f"{name}.h"):
            write_text(directory / generated, (Path(private) / generated).read_text())
    write_text(directory / f"{name}_solver.h", _solver_header(model, functions))
    fields = _tracker_fields(model, settings, o, fixed, adaptive, fixed_held, adaptive_held,
                             baselines, position, psi, blend, levels)
    write_text(directory / f"{name}_tracker.h", c_tracker.TRACKER_H.substitute(fields))
    write_text(directory / f"{name}_tracker.c", c_tracker.TRACKER_C.substitute(fields))
    write_text(directory / "example.c", c_tracker.EXAMPLE.substitute(fields))
    # -ffp-contract=off: no fused multiply-add, the arithmetic of aej's own kernels.
    write_text(directory / "Makefile",
               f"CFLAGS ?= -O2\n"
               f"SOURCES = example.c {name}.c {name}_tracker.c\n"
               f"example: $(SOURCES) {name}.h {name}_solver.h {name}_tracker.h\n"
               f"\t$(CC) $(CFLAGS) -ffp-contract=off -std=c99 -o example $(SOURCES) -lm\n")
    return names


def _solver_header(model, functions):
    k = conditioning_size(model)
    fixed_coefficients = ", ".join(repr(float(c.fixed)) for c in model.coefficients)
    header = [f"/* aej: sizes and work buffers of the exported solvers of the robot {model.name}.",
              " * Every call takes its work buffers from the caller (sizes below): no allocation.",
              " */", f"#ifndef AEJ_{model.name.upper()}_SOLVER_H",
              f"#define AEJ_{model.name.upper()}_SOLVER_H",
              f"#define AEJ_N {model.n}   /* joints: {', '.join(model.joints)} */",
              f"#define AEJ_M {model.m}   /* task coordinates: {', '.join(model.task)} */",
              f"#define AEJ_R {model.r}   /* constraints */",
              f"#define AEJ_P {model.p}   /* coefficients: "
              f"{', '.join(c.name for c in model.coefficients)} */",
              f"#define AEJ_K {k}   /* the conditioning matrix is K x K */",
              "#define AEJ_P1 (AEJ_P > 0 ? AEJ_P : 1)   /* array sizes */",
              "#define AEJ_R1 (AEJ_R > 0 ? AEJ_R : 1)",
              f"#define AEJ_FIXED_COEFFICIENTS {{{fixed_coefficients}}}",
              "/* The Tracker's work buffers: the largest any function it calls needs. */"]
    header += [f"#define AEJ_TRACKER_SZ_{what.upper()} "
               f"{max(getattr(fn, f'sz_{what}')() for fn in functions)}"
               for what in ("arg", "res", "iw", "w")]
    header.append("")
    header += [_describe(function) + "\n" for function in functions]
    header.append("#endif")
    return "\n".join(header) + "\n"


def _c_list(values):
    return ", ".join(repr(float(v)).replace("inf", "HUGE_VAL") for v in values)


def _tracker_fields(model, settings, options, fixed, adaptive, fixed_held, adaptive_held,
                    baselines, position, psi, blend, levels):
    """The values ``aej.c_tracker``'s templates are filled in with."""
    candidates = global_candidates(model, options)
    spans = [c.high - c.low for c in model.coefficients] or [1.0]
    steer = steering(model, options)
    described = (f"tolerance {settings.tolerance:g}, max_iterations {settings.max_iterations}, "
                 f"adaptive's self-motion up {steer.measure}"
                 f"{' and the task Jacobian' if steer.task and steer.measure != 'task' else ''}"
                 f"{f' (its weight {steer.task_weight:g})' if steer.task_weight != 1 else ''}"
                 f" at speed {steer.speed:g}, near-limit margin {options.steer_limit_margin:g}")
    return {
        "robot": model.name, "upper": model.name.upper(), "n": model.n, "m": model.m,
        "p": model.p, "settings": described.replace("*/", "* /").replace('"', "'"),
        "psi_floor": repr(PSI_FLOOR), "residual_bound": repr(RESIDUAL_BOUND),
        "max_iterations": settings.max_iterations, "max_substeps": options.max_substeps,
        "near_best": repr(float(options.near_best)), "candidate_count": len(candidates),
        "exact_from_psi": int(conditioning_size(model) == 2),
        "candidates": ", ".join("{" + _c_list(row) + "}" for row in candidates),
        "spans": _c_list(spans),
        "fixed_coefficients": _c_list(model.fixed_coefficients() if model.p else [0.0]),
        "lower": _c_list(model.lower_limits), "upper_limits": _c_list(model.upper_limits),
        "max_speeds": _c_list(model.max_speeds),
        "joints": ", ".join(f'"{j}"' for j in model.joints),
        "fixed": fixed.name(), "fixed_held": fixed_held.name(), "steered": adaptive.name(),
        "steered_held": adaptive_held.name(), "psi": psi.name(),
        **{rule: fn.name() for rule, fn in zip(("pinv", "dls", "nullspace"), baselines)},
        "has_lock": int(blend is not None and levels is not None),
        "blend": blend.name() if blend is not None else "0",
        "levels": levels.name() if levels is not None else "0",
        "task_position": position.name(),
    }
