"""The C sources of the exported Tracker (``aej.export`` fills them in for a robot).

``aej_<robot>_tracker.h`` / ``.c``: ``aej_tracker_init``, ``aej_tracker_step`` and
``aej_tracker_reset`` over a caller's ``aej_tracker`` struct, which holds the state and every
work buffer: a step allocates nothing. A step is the Python ``aej.Tracker``'s step of the
same method, one target at a time:

- ``adaptive`` (its steered method): at the first step, the coefficients start from the
  box's best at the start posture (the global pass: the near-best candidates, the nearest
  the fixed coefficients); every step calls the steered point from the previous posture and
  coefficients; a point the call leaves short goes on from its iterate with the coefficients
  and the level its start fixed held, within ``max_iterations``; a point not reached, or
  whose step moves a joint by more than its whole range, falls back to the step split into
  2, 4, ... ``max_substeps`` sub-steps, then to plain RMC with the previous and the fixed
  coefficients;
- ``fixed``: the fixed coefficients' point and its continuation.

A posture outside the joint limits is refused (the step returns 1, its reason in
``reason``, the state unchanged), where the Python Tracker first looks for one inside them
near it. Not in C: the period lock that keeps adaptive cyclic online, and the memory of
earlier answers.
"""

from string import Template

TRACKER_H = Template(r"""/* aej: one target at a time for ${robot} (the Python aej.Tracker's step, in C).
 *
 *   aej_tracker t;
 *   aej_tracker_init(&t, AEJ_ADAPTIVE, q0);      (or AEJ_FIXED)
 *   if (aej_tracker_step(&t, target, q)) fprintf(stderr, "%s\n", t.reason);
 *
 * The struct holds the state and every work buffer: no call allocates. A refused step (1)
 * leaves the state as it was. Settings: ${settings}.
 */
#ifndef AEJ_${upper}_TRACKER_H
#define AEJ_${upper}_TRACKER_H
#include "aej_${robot}.h"
#include "aej_${robot}_solver.h"

enum { AEJ_FIXED = 0, AEJ_ADAPTIVE = 1 };
#define AEJ_REASON_SIZE 256
#define AEJ_CANDIDATES ${candidate_count}   /* the coefficient box's candidates */

typedef struct {
  casadi_real q[AEJ_N], f[AEJ_P1], x[AEJ_M];   /* the posture, coefficients, task position */
  long k;                                      /* steps taken since init or reset */
  int method;
  int iterations;                              /* RMC iterations of the last step */
  char reason[AEJ_REASON_SIZE];                /* why the last step was refused */
  casadi_real candidate_ci[AEJ_CANDIDATES];
  casadi_real w[AEJ_TRACKER_SZ_W];
  casadi_int iw[AEJ_TRACKER_SZ_IW + 1];
} aej_tracker;

/* 0, or 2 for an unknown method. */
int aej_tracker_init(aej_tracker* t, int method, const casadi_real* q0);
/* Start again from the posture q (the coefficients back at their fixed values). */
void aej_tracker_reset(aej_tracker* t, const casadi_real* q);
/* The joints that reach target (AEJ_M numbers) from the current posture, into q_out (AEJ_N):
 * 0, or 1 where the target is not reached (t->reason says why; nothing changes). */
int aej_tracker_step(aej_tracker* t, const casadi_real* target, casadi_real* q_out);
#endif
""")

TRACKER_C = Template(r"""/* aej: the Tracker of ${robot}; see aej_${robot}_tracker.h. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "aej_${robot}_tracker.h"

#define PSI_FLOOR ${psi_floor}
#define RESIDUAL_BOUND ${residual_bound}
#define MAX_ITERATIONS ${max_iterations}
#define MAX_SUBSTEPS ${max_substeps}
#define NEAR_BEST ${near_best}
#define CANDIDATES AEJ_CANDIDATES
#define EXACT_FROM_PSI ${exact_from_psi}

typedef int (*point_function)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*,
                              int);

static const casadi_real CANDIDATE[CANDIDATES][AEJ_P1] = {${candidates}};
static const casadi_real SPAN[AEJ_P1] = {${spans}};
static const casadi_real F_FIXED[AEJ_P1] = {${fixed_coefficients}};
static const casadi_real LOWER[AEJ_N] = {${lower}};
static const casadi_real UPPER[AEJ_N] = {${upper_limits}};
static const char* const JOINT[AEJ_N] = {${joints}};

/* A point function's outputs, in its order. */
typedef struct {
  casadi_real q[AEJ_N], f[AEJ_P1], x[AEJ_M], quality, iterations, converged, psi_min,
      residual, S[AEJ_K * AEJ_K], f_held[AEJ_P1], level[AEJ_R1];
} point;

static int call(aej_tracker* t, point_function fn, const casadi_real* const* given, int count,
                point* o) {
  const casadi_real* arg[AEJ_TRACKER_SZ_ARG] = {0};
  casadi_real* res[AEJ_TRACKER_SZ_RES] = {o->q, o->f, o->x, &o->quality, &o->iterations,
                                          &o->converged, &o->psi_min, &o->residual, o->S,
                                          o->f_held, o->level};
  for (int i = 0; i < count; ++i) arg[i] = given[i];
  return fn(arg, res, t->iw, t->w, 0);
}

static int finite(const casadi_real* v, int n) {
  for (int i = 0; i < n; ++i) if (!isfinite(v[i])) return 0;
  return 1;
}

/* Solved cleanly within budget iterations (aej.kernels.bundle.accepted). */
static int accepted(const point* o, double budget) {
  return o->converged > 0.5 && o->psi_min > PSI_FLOOR && o->residual <= RESIDUAL_BOUND
         && o->iterations <= budget;
}

/* Stopped short of convergence with nothing wrong on the way (bundle.healthy). */
static int healthy(const point* o) {
  return o->converged < 0.5 && o->psi_min > PSI_FLOOR && finite(o->q, AEJ_N)
         && isfinite(o->residual);
}

/* The point o gone on from its iterate by the held function, with the coefficients and the
 * level its start fixed, within budget iterations in all (aej.methods.batched.go_on). */
static int go_on(aej_tracker* t, point_function held, point* o, const casadi_real* anchor,
                 const casadi_real* target, int budget) {
  if (!healthy(o)) return 0;
  casadi_real q[AEJ_N], x[AEJ_M], f_held[AEJ_P1], level[AEJ_R1];
  memcpy(q, o->q, sizeof q); memcpy(x, o->x, sizeof x);
  memcpy(f_held, o->f_held, sizeof f_held); memcpy(level, o->level, sizeof level);
  int total = (int)o->iterations;
  point s;
  while (total < budget) {
    const casadi_real* given[6] = {q, f_held, x, level, anchor, target};
    if (call(t, held, given, 6, &s)) return 0;
    int taken = (int)s.iterations;
    total += taken;
    if (s.psi_min <= PSI_FLOOR || !finite(s.q, AEJ_N)) return 0;
    if (accepted(&s, HUGE_VAL) && total <= budget) {
      s.iterations = total;
      *o = s;
      return 1;
    }
    if (taken == 0) return 0;
    memcpy(q, s.q, sizeof q); memcpy(x, s.x, sizeof x);
  }
  return 0;
}

/* One call of a point function from (q, f_start), gone on where it stopped short. */
static int single(aej_tracker* t, point_function fn, point_function held,
                  const casadi_real* q, const casadi_real* x, const casadi_real* target,
                  const casadi_real* f_start, int budget, point* o) {
  const casadi_real* given[4] = {q, f_start, x, target};
  if (call(t, fn, given, 4, o)) return 0;
  if (accepted(o, budget)) return 1;
  return go_on(t, held, o, f_start, target, budget);
}

/* A step that moves a joint with limits by more than its whole range (a root outside them
 * reached from a near-singular posture): refused, as adaptive refuses it. */
static int jumped(aej_tracker* t, const casadi_real* q, const point* o) {
  for (int j = 0; j < AEJ_N; ++j) {
    double span = UPPER[j] - LOWER[j];
    if (isfinite(span) && fabs(o->q[j] - q[j]) > span) {
      snprintf(t->reason, AEJ_REASON_SIZE, "a solution moved %s by %.3g in one point, more "
               "than its whole range (%.3g); refused", JOINT[j], fabs(o->q[j] - q[j]), span);
      return 1;
    }
  }
  return 0;
}

/* The point in pieces sub-steps (adaptive's last fallback but one). */
static int substeps(aej_tracker* t, const casadi_real* q0, const casadi_real* x0,
                    const casadi_real* target, const casadi_real* f0, int pieces, point* o) {
  casadi_real q[AEJ_N], x[AEJ_M], f[AEJ_P1], waypoint[AEJ_M];
  memcpy(q, q0, sizeof q); memcpy(x, x0, sizeof x); memcpy(f, f0, sizeof f);
  int total = 0;
  for (int k = 1; k <= pieces; ++k) {
    for (int i = 0; i < AEJ_M; ++i)
      waypoint[i] = x0[i] + (target[i] - x0[i]) * (double)k / pieces;
    if (!single(t, ${steered}, ${steered_held}, q, x, waypoint, f, MAX_ITERATIONS - total, o))
      return 0;
    memcpy(q, o->q, sizeof q); memcpy(f, o->f, sizeof f); memcpy(x, o->x, sizeof x);
    total += (int)o->iterations;
  }
  o->iterations = total;
  return 1;
}

/* adaptive's fallbacks, in its order: the step split, then plain RMC with the previous and
 * the fixed coefficients; each answer that jumps is refused. */
static int fallbacks(aej_tracker* t, const casadi_real* target, point* o) {
  for (int pieces = 2; pieces <= MAX_SUBSTEPS; pieces *= 2) {
    if (substeps(t, t->q, t->x, target, t->f, pieces, o)) {
      if (!jumped(t, t->q, o)) return 1;
      break;
    }
  }
  const casadi_real* plain[2] = {t->f, F_FIXED};
  for (int i = 0; i < 2; ++i)
    if (single(t, ${fixed}, ${fixed_held}, t->q, t->x, target, plain[i], MAX_ITERATIONS, o)
        && !jumped(t, t->q, o))
      return 1;
  return 0;
}

/* The box's best coefficients at q (aej.methods.adaptive_common.global_pass, one start): the
 * candidates within NEAR_BEST of the best CI, the nearest the current coefficients. */
static void global_pass(aej_tracker* t, const casadi_real* guess, casadi_real* f_out) {
  casadi_real* psi = t->candidate_ci;
  casadi_real J_x[AEJ_M * AEJ_M], J_q[AEJ_M * AEJ_N], rows[AEJ_P + 1][AEJ_R1 * AEJ_N];
  const casadi_real* arg[AEJ_TRACKER_SZ_ARG] = {0};
  casadi_real* res[AEJ_TRACKER_SZ_RES] = {0};
  casadi_real x[AEJ_M];
  memcpy(x, guess, sizeof x);
  ${task_position}
  arg[0] = x; arg[1] = t->q; res[0] = J_x; res[1] = J_q;
  ${robot}_jacobians(arg, res, t->iw, t->w, 0);
  arg[0] = t->q;
  for (int i = 0; i <= AEJ_P; ++i) res[i] = rows[i];
  ${robot}_constraint_rows(arg, res, t->iw, t->w, 0);
  arg[0] = J_q;
  for (int i = 0; i <= AEJ_P; ++i) arg[1 + i] = rows[i];
  res[0] = psi;
  ${psi}(arg, res, t->iw, t->w, 0);
  double best = -HUGE_VAL;
  for (int c = 0; c < CANDIDATES; ++c) {
    if (EXACT_FROM_PSI) {           /* k = 2: the exact CI from psi */
      double p = psi[c] < 0 ? 0 : psi[c] > 1 ? 1 : psi[c];
      psi[c] = p / (1.0 + sqrt(1.0 - p * p));
    }
    if (psi[c] > best || isnan(psi[c])) best = psi[c];
  }
  int chosen = -1;
  double nearest = HUGE_VAL;
  for (int c = 0; c < CANDIDATES; ++c) {
    if (!(psi[c] >= best - NEAR_BEST)) continue;
    double sum = 0;
    for (int i = 0; i < AEJ_P; ++i) {
      double d = (CANDIDATE[c][i] - t->f[i]) / SPAN[i];
      sum += d * d;
    }
    if (sqrt(sum) < nearest) { nearest = sqrt(sum); chosen = c; }
  }
  if (chosen < 0) chosen = 0;
  memcpy(f_out, CANDIDATE[chosen], sizeof(casadi_real) * AEJ_P1);
}

static int outside(aej_tracker* t, const point* o) {
  for (int j = 0; j < AEJ_N; ++j) {
    if (o->q[j] < LOWER[j] || o->q[j] > UPPER[j]) {
      snprintf(t->reason, AEJ_REASON_SIZE, "%s = %.6g, %s its %s limit %g: refused (the C "
               "Tracker does not look for a posture inside the limits)", JOINT[j], o->q[j],
               o->q[j] < LOWER[j] ? "below" : "above", o->q[j] < LOWER[j] ? "lower" : "upper",
               o->q[j] < LOWER[j] ? LOWER[j] : UPPER[j]);
      return 1;
    }
  }
  return 0;
}

int aej_tracker_init(aej_tracker* t, int method, const casadi_real* q0) {
  if (method != AEJ_FIXED && method != AEJ_ADAPTIVE) return 2;
  t->method = method;
  aej_tracker_reset(t, q0);
  return 0;
}

void aej_tracker_reset(aej_tracker* t, const casadi_real* q) {
  memcpy(t->q, q, sizeof t->q);
  memcpy(t->f, F_FIXED, sizeof t->f);
  t->k = 0;
  t->iterations = 0;
  t->reason[0] = 0;
}

int aej_tracker_step(aej_tracker* t, const casadi_real* target, casadi_real* q_out) {
  point o;
  int solved;
  t->reason[0] = 0;
  if (t->k == 0) memcpy(t->x, target, sizeof t->x);   /* the kernels' x(q) from this guess */
  if (t->method == AEJ_FIXED) {
    solved = single(t, ${fixed}, ${fixed_held}, t->q, t->x, target, F_FIXED,
                    MAX_ITERATIONS, &o);
    if (!solved) snprintf(t->reason, AEJ_REASON_SIZE, "fixed: not reached");
  } else {
    casadi_real f_start[AEJ_P1];
    if (t->k == 0) global_pass(t, target, f_start);   /* the first point's start */
    else memcpy(f_start, t->f, sizeof f_start);
    solved = single(t, ${steered}, ${steered_held}, t->q, t->x, target, f_start,
                    MAX_ITERATIONS, &o) && !jumped(t, t->q, &o);
    if (!solved) solved = fallbacks(t, target, &o);
    if (!solved && !t->reason[0])
      snprintf(t->reason, AEJ_REASON_SIZE, "not reached with the adaptive kernel, plain RMC "
               "with the previous and the fixed coefficients, or up to %d sub-steps",
               MAX_SUBSTEPS);
  }
  if (!solved) return 1;
  if (!finite(o.q, AEJ_N) || !isfinite(o.residual)) {
    snprintf(t->reason, AEJ_REASON_SIZE, "a non-finite value was produced");
    return 1;
  }
  if (outside(t, &o)) return 1;
  memcpy(t->q, o.q, sizeof t->q); memcpy(t->f, o.f, sizeof t->f);
  memcpy(t->x, o.x, sizeof t->x);
  t->iterations = (int)o.iterations;
  t->k += 1;
  memcpy(q_out, t->q, sizeof t->q);
  return 0;
}
""")

EXAMPLE = Template(r"""/* Follow the targets of a CSV file with aej's Tracker for ${robot}: a loop of steps.
 *
 *   make && ./example fixed|adaptive targets.csv q_1 ... q_${n} > postures.csv
 *
 * targets.csv holds ${m} numbers a line (a header line that is not numbers is skipped). Each
 * line is one step from the posture the step before reached (aej_tracker_step); the program
 * stops at the first target a step refuses (exit 1, the reason on stderr). Output: index,
 * then the ${n} joints, the ${p} coefficients, the iterations; and on stderr the steps'
 * median, p99 and largest time in microseconds. No allocation while stepping.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "aej_${robot}_tracker.h"

#define MAX_STEPS 100000
static double elapsed[MAX_STEPS];

static int by_value(const void* a, const void* b) {
  double d = *(const double*)a - *(const double*)b;
  return (d > 0) - (d < 0);
}

int main(int argc, char** argv) {
  if (argc < 3 + AEJ_N) {
    fprintf(stderr, "usage: %s fixed|adaptive targets.csv q_1 ... q_%d\n", argv[0], AEJ_N);
    return 2;
  }
  static aej_tracker tracker;
  casadi_real q[AEJ_N], target[AEJ_M];
  for (int j = 0; j < AEJ_N; ++j) q[j] = atof(argv[3 + j]);
  if (aej_tracker_init(&tracker, strcmp(argv[1], "adaptive") == 0 ? AEJ_ADAPTIVE : AEJ_FIXED,
                       q)) return 2;
  FILE* in = fopen(argv[2], "r");
  if (!in) { fprintf(stderr, "cannot read %s\n", argv[2]); return 2; }
  char line[4096];
  int first = 1, index = 0, status = 0;
  while (fgets(line, sizeof line, in) && index < MAX_STEPS) {
    char* cursor = line;
    int count = 0;
    for (; count < AEJ_M; ++count) {
      char* end;
      target[count] = strtod(cursor, &end);
      if (end == cursor) break;
      cursor = end;
      while (*cursor == ',' || *cursor == ' ') ++cursor;
    }
    if (count < AEJ_M) { if (first) { first = 0; continue; } break; }
    first = 0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    int refused = aej_tracker_step(&tracker, target, q);
    clock_gettime(CLOCK_MONOTONIC, &b);
    if (refused) {
      fprintf(stderr, "point %d: %s\n", index, tracker.reason);
      status = 1;
      break;
    }
    elapsed[index] = (b.tv_sec - a.tv_sec) * 1e6 + (b.tv_nsec - a.tv_nsec) * 1e-3;
    printf("%d", index);
    for (int j = 0; j < AEJ_N; ++j) printf(",%.17g", q[j]);
    for (int j = 0; j < AEJ_P; ++j) printf(",%.17g", tracker.f[j]);
    printf(",%d\n", tracker.iterations);
    ++index;
  }
  fclose(in);
  if (index) {
    qsort(elapsed, index, sizeof elapsed[0], by_value);
    fprintf(stderr, "%d steps: median %.2f us, p99 %.2f us, max %.2f us\n", index,
            elapsed[index / 2], elapsed[(int)(0.99 * (index - 1))], elapsed[index - 1]);
  }
  return status;
}
""")
