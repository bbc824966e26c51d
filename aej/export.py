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
- ``example.c``: a program that follows the targets of a CSV file from a start
  posture with either solver and prints the postures as CSV; ``Makefile``.

Fallbacks and the period lock stay in Python: the exported ``adaptive`` step is
the kernel ``adaptive`` runs between them.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca

from .atomic import write_text
from .errors import SpecError
from .kernels.point import PSI_FLOOR, RESIDUAL_BOUND, held_point
from .kernels.settings import Coefficients, Iterations
from .kernels.symbolic import conditioning_size
from .methods.adaptive import AdaptiveOptions, adaptive_point
from .methods.base import SolverSettings
from .methods.fixed import fixed_point

if TYPE_CHECKING:
    from .model import Model


def point_solvers(model: Model, tolerance: float = 1e-10,
                  hold: str = "position") -> tuple[ca.Function, ca.Function]:
    """The fixed and adaptive per-point solvers that ``export_c`` writes: the kernels the
    ``fixed`` and ``adaptive`` methods run, at their default options."""
    return (fixed_point(model, tolerance, hold),
            adaptive_point(model, tolerance, AdaptiveOptions(), hold))


def held_solvers(model: Model, tolerance: float = 1e-10,
                 hold: str = "position") -> tuple[ca.Function, ca.Function]:
    """The functions that go on with a fixed and an adaptive point from its iterate, with the
    coefficients and the level its start fixed held (``aej.kernels.point.held_point``)."""
    o = AdaptiveOptions()
    rmc = Iterations(tolerance, o.unroll)
    return (held_point(model, rmc, hold, name=f"{model.name}_fixed_held_point"),
            held_point(model, rmc, hold,
                       Coefficients(newton_limit=o.newton_limit, final_steps=o.final_steps),
                       name=f"{model.name}_steered_held_point"))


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


EXAMPLE = r"""/* Follow the targets of a CSV file with aej's exported point solver for {robot}.
 *
 *   cc -O2 -std=c99 -o example example.c aej_{robot}.c -lm
 *   ./example fixed|adaptive targets.csv q_1 ... q_{n} [f_1 ... f_{p}] > postures.csv
 *
 * targets.csv holds {m} numbers a line (a header line that is not numbers is skipped).
 * Each target is solved from the posture reached at the one before; a point the solver
 * does not finish within its {unroll} iterations goes on from where it stopped with the
 * held solver (the coefficients and the constraint level its start fixed, held), up to
 * MAX_ITERATIONS iterations in all; a point is accepted, as in aej, when it converged
 * with |F(target, q)| <= {residual_bound} and psi above {psi_floor} on the way, else the
 * program stops there (exit 1). Output: index, then the {n} joints, the {p} coefficients,
 * the iterations. All buffers are static: no allocation while solving.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "aej_{robot}.h"
#include "aej_{robot}_solver.h"

#define MAX_ITERATIONS {max_iterations}

typedef int (*point_function)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);

#define MAX2(a, b) ((a) > (b) ? (a) : (b))
static casadi_real w_fixed[MAX2({fixed_upper}_SZ_W, {fixed_held_upper}_SZ_W)],
    w_adaptive[MAX2({adaptive_upper}_SZ_W, {adaptive_held_upper}_SZ_W)];
static casadi_int iw_fixed[MAX2({fixed_upper}_SZ_IW, {fixed_held_upper}_SZ_IW) + 1],
    iw_adaptive[MAX2({adaptive_upper}_SZ_IW, {adaptive_held_upper}_SZ_IW) + 1];

int main(int argc, char** argv) {{
  if (argc < 3 + AEJ_N) {{
    fprintf(stderr, "usage: %s fixed|adaptive targets.csv q_1 ... q_%d [f_1 ... f_%d]\n",
            argv[0], AEJ_N, AEJ_P);
    return 2;
  }}
  int adaptive = strcmp(argv[1], "adaptive") == 0;
  point_function point = adaptive ? {adaptive_name} : {fixed_name};
  point_function held = adaptive ? {adaptive_held_name} : {fixed_held_name};
  casadi_real* w = adaptive ? w_adaptive : w_fixed;
  casadi_int* iw = adaptive ? iw_adaptive : iw_fixed;
  casadi_real q[AEJ_N], f[AEJ_P], x[AEJ_M], target[AEJ_M], f_start[AEJ_P];
  casadi_real q_next[AEJ_N], f_next[AEJ_P], x_next[AEJ_M], ci[1], iterations[1], converged[1],
      psi_min[1], residual[1], S[AEJ_K * AEJ_K], f_held[AEJ_P], level[AEJ_R],
      f_held_next[AEJ_P], level_next[AEJ_R];
  static const casadi_real f_fixed[AEJ_P] = AEJ_FIXED_COEFFICIENTS;
  for (int j = 0; j < AEJ_N; ++j) q[j] = atof(argv[3 + j]);
  for (int j = 0; j < AEJ_P; ++j) f[j] = argc > 3 + AEJ_N + j ? atof(argv[3 + AEJ_N + j]) : f_fixed[j];
  FILE* in = fopen(argv[2], "r");
  if (!in) {{ fprintf(stderr, "cannot read %s\n", argv[2]); return 2; }}
  char line[4096];
  int first = 1, started = 0, index = 0;
  while (fgets(line, sizeof line, in)) {{
    char* cursor = line;
    int count = 0;
    for (; count < AEJ_M; ++count) {{
      char* end;
      target[count] = strtod(cursor, &end);
      if (end == cursor) break;
      cursor = end;
      while (*cursor == ',' || *cursor == ' ') ++cursor;
    }}
    if (count < AEJ_M) {{ if (first) {{ first = 0; continue; }} break; }}
    first = 0;
    if (!started) {{ for (int j = 0; j < AEJ_M; ++j) x[j] = target[j]; started = 1; }}
    int total = 0;
    memcpy(f_start, f, sizeof f);
    for (int call = 0;; ++call) {{
      /* The first call solves the point from its start; a point not finished goes on from
       * the iterate with the coefficients and the level its start fixed held. */
      const casadi_real* arg[{arg_size}] = {{q, f, x, target}};
      const casadi_real* held_arg[{arg_size}] = {{q, f_held, x, level, f_start, target}};
      casadi_real* res[{res_size}] = {{q_next, f_next, x_next, ci, iterations, converged,
                                       psi_min, residual, S, f_held_next, level_next}};
      int failed = call == 0 ? point(arg, res, iw, w, 0) : held(held_arg, res, iw, w, 0);
      if (failed) {{ fprintf(stderr, "point %d: evaluation failed\n", index); return 1; }}
      total += (int)iterations[0];
      memcpy(q, q_next, sizeof q); memcpy(f, f_next, sizeof f); memcpy(x, x_next, sizeof x);
      memcpy(f_held, f_held_next, sizeof f_held); memcpy(level, level_next, sizeof level);
      if (converged[0] > 0.5) {{
        if (!(residual[0] <= {residual_bound}) || !(psi_min[0] > {psi_floor})) {{
          fprintf(stderr, "point %d: not reached (|F| = %g, psi_min = %g)\n", index, residual[0],
                  psi_min[0]);
          return 1;
        }}
        break;
      }}
      if (total >= MAX_ITERATIONS || iterations[0] == 0) {{
        fprintf(stderr, "point %d: not reached in %d iterations\n", index, total);
        return 1;
      }}
    }}
    printf("%d", index);
    for (int j = 0; j < AEJ_N; ++j) printf(",%.17g", q[j]);
    for (int j = 0; j < AEJ_P; ++j) printf(",%.17g", f[j]);
    printf(",%d\n", total);
    ++index;
  }}
  fclose(in);
  return 0;
}}
"""


def export_c(model: Model, directory: str | os.PathLike, tolerance: float = 1e-10,
             force: bool = False) -> list[str]:
    """Write the C library, its documented header, an example program and a Makefile into
    ``directory``; a file already there is refused (``SpecError``) unless ``force``. Every
    file is written whole under its name (``aej.atomic``): a link of that name is replaced,
    never followed."""
    directory = Path(directory)
    name = f"aej_{model.name}"
    names = [f"{name}.c", f"{name}.h", f"{name}_solver.h", "example.c", "Makefile"]
    existing = [n for n in names if os.path.lexists(directory / n)]
    if existing and not force:
        raise SpecError(f"--out {directory}: {', '.join(existing)} already there; aej-gen "
                        f"does not overwrite files (--force to replace them)")
    directory.mkdir(parents=True, exist_ok=True)
    fixed, adaptive = point_solvers(model, tolerance)
    fixed_held, adaptive_held = held_solvers(model, tolerance)
    functions = [model.functions[key] for key in ("closure", "jacobians", "constraints",
                                                   "forward") if key in model.functions]
    functions += [fixed, adaptive, fixed_held, adaptive_held]
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_real": "double"})
    for function in functions:
        generator.add(function)
    # CasADi writes its files with a plain open: into a private folder of our own, then
    # each copied through the safe writer.
    with tempfile.TemporaryDirectory(prefix="aej-c-") as private:
        generator.generate(private + os.sep)
        for generated in (f"{name}.c", f"{name}.h"):
            write_text(directory / generated, (Path(private) / generated).read_text())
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
              f"#define AEJ_FIXED_COEFFICIENTS {{{fixed_coefficients}}}", ""]
    header += [_describe(function) + "\n" for function in functions]
    header.append("#endif")
    write_text(directory / f"{name}_solver.h", "\n".join(header) + "\n")
    solvers = (fixed, adaptive, fixed_held, adaptive_held)
    write_text(directory / "example.c", EXAMPLE.format(
        robot=model.name, n=model.n, m=model.m, p=model.p, unroll=AdaptiveOptions().unroll,
        residual_bound=f"{RESIDUAL_BOUND:g}", psi_floor=f"{PSI_FLOOR:g}",
        max_iterations=SolverSettings().max_iterations,
        fixed_name=fixed.name(), adaptive_name=adaptive.name(),
        fixed_held_name=fixed_held.name(), adaptive_held_name=adaptive_held.name(),
        fixed_upper=fixed.name().upper(), adaptive_upper=adaptive.name().upper(),
        fixed_held_upper=fixed_held.name().upper(),
        adaptive_held_upper=adaptive_held.name().upper(),
        arg_size=max(s.sz_arg() for s in solvers),
        res_size=max(s.sz_res() for s in solvers)))
    write_text(directory / "Makefile",
               f"CFLAGS ?= -O2\n"
               f"example: example.c {name}.c {name}.h {name}_solver.h\n"
               f"\t$(CC) $(CFLAGS) -std=c99 -o example example.c {name}.c -lm\n")
    return names
