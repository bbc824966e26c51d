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

Cyclicity online as the Python Tracker keeps it: a period found in the targets (or given,
``period``) gives adaptive the period lock (``aej.methods.lock``, join: its closing and
locked points in C); a step whose target, starting posture and coefficients equal an
earlier step's returns that step's answer. A posture outside the joint limits is refused
(the step returns 1, its reason in ``reason``, the state unchanged), where the Python Tracker
first looks for one inside them near it. With a tick ``dt``, a step faster than a joint's
velocity limit is solved again without a self-motion (plain RMC, the coefficients held), and
refused where that too is too fast, as in Python.
"""

from string import Template

TRACKER_H = Template(r"""/* aej: one target at a time for ${robot} (the Python aej.Tracker's step, in C).
 *
 *   aej_tracker t;
 *   aej_tracker_init(&t, AEJ_ADAPTIVE, q0);      (or AEJ_FIXED)
 *   if (aej_tracker_step(&t, target, q)) fprintf(stderr, "%s\n", t.reason);
 *
 * The struct holds the state and every work buffer: no call allocates (it is large, the
 * memory of recent steps: make it static). A refused step (1) leaves the state as it was.
 * Settings: ${settings}.
 *
 * Cyclicity: where the target of a step equals that of the step P before (P within
 * AEJ_TRACKER_MEMORY; or t.period = P set after init, where P is known), adaptive gets the
 * Python Tracker's period lock: it joins the run's record where the run has come back to
 * itself, else closes onto it over the next period, and from then on each posture repeats
 * the one a period earlier. A step whose target, starting posture and coefficients equal an
 * earlier step's returns that step's answer.
 */
#ifndef AEJ_${upper}_TRACKER_H
#define AEJ_${upper}_TRACKER_H
#include "aej_${robot}.h"
#include "aej_${robot}_solver.h"

enum { AEJ_FIXED = 0, AEJ_ADAPTIVE = 1 };
#define AEJ_REASON_SIZE 256
#define AEJ_CANDIDATES ${candidate_count}   /* the coefficient box's candidates */

#ifndef AEJ_TRACKER_MEMORY
#define AEJ_TRACKER_MEMORY 4096   /* steps kept: the longest period found (-D to change) */
#endif
#define AEJ_TRACKER_SLOTS (4 * AEJ_TRACKER_MEMORY)

/* One step kept: its target, the posture and coefficients it started from, its answer. */
typedef struct {
  casadi_real target[AEJ_M], key[AEJ_M], q_in[AEJ_N], f_in[AEJ_P1], q[AEJ_N], f[AEJ_P1],
      x[AEJ_M];
  int iterations;
} aej_tracker_step_record;

/* adaptive's period lock (aej.methods.lock, join), as the Python Tracker gives it one. */
typedef struct {
  long period, deadline, blend_start, blend, abandoned_at;   /* -1: none */
  int blending, restarts;
  double join_within;
} aej_tracker_lock;

typedef struct {
  casadi_real q[AEJ_N], f[AEJ_P1], x[AEJ_M];   /* the posture, coefficients, task position */
  long k;                                      /* steps taken since init or reset */
  int method;
  long period;          /* the targets' period in steps where known (0: found in them) */
  double dt;            /* the tick in seconds (0: none): a step faster than a joint's
                           velocity limit is solved again without a self-motion, else refused */
  long slowed;          /* steps solved again without a self-motion, for the speeds */
  int iterations;                              /* RMC iterations of the last step */
  long repeated;                               /* steps answered from the memory */
  char reason[AEJ_REASON_SIZE];                /* why the last step was refused */
  int locked;                                  /* whether lock holds a period lock */
  aej_tracker_lock lock;
  aej_tracker_step_record memory[AEJ_TRACKER_MEMORY];
  long seen[AEJ_TRACKER_SLOTS];     /* a target's last step, by its rounded value (-1: none) */
  long rebuilt;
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
#define HAS_LOCK ${has_lock}          /* the period lock's kernels are exported */
#define TARGET_TOLERANCE 1e-12        /* targets this close count as equal */
#define REPEAT_TOLERANCE 1e-9         /* a repeated step's posture and coefficients */
#define MAX_RESTARTS 4
#define PI 3.141592653589793

typedef int (*point_function)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*,
                              int);

static const casadi_real CANDIDATE[CANDIDATES][AEJ_P1] = {${candidates}};
static const casadi_real SPAN[AEJ_P1] = {${spans}};
static const casadi_real F_FIXED[AEJ_P1] = {${fixed_coefficients}};
static const casadi_real LOWER[AEJ_N] = {${lower}};
static const casadi_real UPPER[AEJ_N] = {${upper_limits}};
static const char* const JOINT[AEJ_N] = {${joints}};
static const casadi_real MAX_SPEED[AEJ_N] = {${max_speeds}};

/* A point function's outputs. */
typedef struct {
  casadi_real q[AEJ_N], f[AEJ_P1], x[AEJ_M], quality, iterations, converged, psi_min,
      residual, S[AEJ_K * AEJ_K], f_held[AEJ_P1], level[AEJ_R1];
} point;

/* The order of a function's outputs: a point's (and its held continuation's), the
 * closing's (no f_held), the locked schedule's (x before f, no f_held or level). */
enum { POINT, CLOSING, LEVELS };

static int call(aej_tracker* t, point_function fn, const casadi_real* const* given, int count,
                int layout, point* o) {
  const casadi_real* arg[AEJ_TRACKER_SZ_ARG] = {0};
  casadi_real* res[AEJ_TRACKER_SZ_RES] = {o->q, o->f, o->x, &o->quality, &o->iterations,
                                          &o->converged, &o->psi_min, &o->residual, o->S,
                                          o->f_held, o->level};
  if (layout == CLOSING) res[9] = o->level;
  if (layout == LEVELS) { res[1] = o->x; res[2] = o->f; res[9] = 0; res[10] = 0; }
  if (layout != POINT) res[10] = 0;
  for (int i = 0; i < count; ++i) arg[i] = given[i];
  return fn(arg, res, t->iw, t->w, 0);
}

static int finite(const casadi_real* v, int n) {
  for (int i = 0; i < n; ++i) if (!isfinite(v[i])) return 0;
  return 1;
}

static double largest_difference(const casadi_real* a, const casadi_real* b, int n) {
  double d = 0;
  for (int i = 0; i < n; ++i) if (fabs(a[i] - b[i]) > d) d = fabs(a[i] - b[i]);
  return d;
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

/* The point o gone on from its iterate with what its start fixed held, within budget
 * iterations in all (aej.methods.batched.go_on): by a held point function (layout POINT:
 * the coefficients f_hold and the level, anchor the f the point started from) or by the
 * locked schedule's function at w = 1 (LEVELS: Newton from the iterate itself). */
static int go_on(aej_tracker* t, point_function fn, int layout, point* o,
                 const casadi_real* f_hold, const casadi_real* level_hold,
                 const casadi_real* anchor, const casadi_real* target, int budget) {
  if (!healthy(o)) return 0;
  casadi_real q[AEJ_N], x[AEJ_M], f[AEJ_P1], level[AEJ_R1];
  const casadi_real one = 1.0;
  memcpy(q, o->q, sizeof q); memcpy(x, o->x, sizeof x);
  memcpy(f, f_hold, sizeof f); memcpy(level, level_hold, sizeof level);
  int total = (int)o->iterations;
  point s;
  while (total < budget) {
    const casadi_real* held[6] = {q, f, x, level, anchor, target};
    const casadi_real* levels[7] = {q, x, f, level, &one, q, target};
    if (layout == LEVELS ? call(t, fn, levels, 7, LEVELS, &s) : call(t, fn, held, 6, POINT, &s))
      return 0;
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
  if (call(t, fn, given, 4, POINT, o)) return 0;
  if (accepted(o, budget)) return 1;
  casadi_real f_held[AEJ_P1], level[AEJ_R1];
  memcpy(f_held, o->f_held, sizeof f_held); memcpy(level, o->level, sizeof level);
  return go_on(t, held, POINT, o, f_held, level, f_start, target, budget);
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

/* adaptive's point with no lock on it (aej.methods.adaptive_common._free): from the box's
 * best at the first point, else from the previous coefficients; then the fallbacks. */
static int free_point(aej_tracker* t, const casadi_real* target, point* o) {
  casadi_real f_start[AEJ_P1];
  if (t->k == 0) global_pass(t, target, f_start);
  else memcpy(f_start, t->f, sizeof f_start);
  if (single(t, ${steered}, ${steered_held}, t->q, t->x, target, f_start, MAX_ITERATIONS, o)
      && !jumped(t, t->q, o))
    return 1;
  if (fallbacks(t, target, o)) return 1;
  if (!t->reason[0])
    snprintf(t->reason, AEJ_REASON_SIZE, "not reached with the adaptive kernel, plain RMC "
             "with the previous and the fixed coefficients, or up to %d sub-steps",
             MAX_SUBSTEPS);
  return 0;
}

/* ---- the memory of recent steps (aej.tracker: its ring, _period_of, _repeated) ---- */

static aej_tracker_step_record* record(aej_tracker* t, long j) {
  return &t->memory[j % AEJ_TRACKER_MEMORY];
}

static void rounded(const casadi_real* target, casadi_real* key) {
  for (int i = 0; i < AEJ_M; ++i) key[i] = nearbyint(target[i] / TARGET_TOLERANCE);
}

static unsigned long long slot_of(const casadi_real* key) {
  unsigned long long h = 1469598103934665603ULL;        /* FNV-1a over the key's bytes */
  const unsigned char* b = (const unsigned char*)key;
  for (size_t i = 0; i < sizeof(casadi_real) * AEJ_M; ++i) { h ^= b[i]; h *= 1099511628211ULL; }
  return h % AEJ_TRACKER_SLOTS;
}

/* The last step before now whose target rounds to key, while the memory still holds it;
 * -1 where there is none. */
static long last_seen(aej_tracker* t, const casadi_real* key, long now) {
  unsigned long long i = slot_of(key);
  for (long probes = 0; probes < AEJ_TRACKER_SLOTS; ++probes) {
    long j = t->seen[i];
    if (j < 0) return -1;
    if (now - j < AEJ_TRACKER_MEMORY && j < now
        && !memcmp(record(t, j)->key, key, sizeof(casadi_real) * AEJ_M))
      return j;
    i = (i + 1) % AEJ_TRACKER_SLOTS;
  }
  return -1;
}

static void insert(aej_tracker* t, const casadi_real* key, long k) {
  unsigned long long i = slot_of(key);
  for (long probes = 0; probes < AEJ_TRACKER_SLOTS; ++probes) {
    long j = t->seen[i];
    if (j < 0 || (k - j < AEJ_TRACKER_MEMORY && j < k
                  && !memcmp(record(t, j)->key, key, sizeof(casadi_real) * AEJ_M))) {
      t->seen[i] = k;
      return;
    }
    i = (i + 1) % AEJ_TRACKER_SLOTS;
  }
}

/* Step k kept: its key in the table, which is rebuilt from the memory every
 * AEJ_TRACKER_MEMORY steps (entries older than the memory are dropped then). */
static void remember(aej_tracker* t, long k) {
  if (k - t->rebuilt >= AEJ_TRACKER_MEMORY) {
    memset(t->seen, 0xff, sizeof t->seen);
    for (long j = k - AEJ_TRACKER_MEMORY + 1; j < k; ++j)
      if (j >= 0) insert(t, record(t, j)->key, j);
    t->rebuilt = k;
  }
  insert(t, record(t, k)->key, k);
}

/* Whether target is that of period steps before. */
static int repeats(aej_tracker* t, long period, const casadi_real* target) {
  if (period > AEJ_TRACKER_MEMORY || t->k - period < 0) return 0;
  return largest_difference(record(t, t->k - period)->target, target, AEJ_M)
         <= TARGET_TOLERANCE;
}

/* ---- the period lock (aej.methods.lock, join; as aej.Tracker gives one) ---- */

static double weight(const aej_tracker_lock* lock, long k) {
  double s = (double)(k - lock->blend_start + 1) / lock->blend;
  if (s > 1.0) s = 1.0;
  return 0.5 * (1.0 - cos(PI * s));
}

static int scheduled(const aej_tracker* t, long k) {
  return t->locked && t->lock.abandoned_at < 0 && t->lock.blend_start >= 0
         && k >= t->lock.blend_start;
}

static void seek(aej_tracker_lock* lock, long deadline) {
  lock->blend_start = -1; lock->blend = 1; lock->blending = 0;
  lock->deadline = deadline;
}

/* A lock of period steps, seeded with the last period steps (Tracker._new_lock). */
static void new_lock(aej_tracker* t, long period) {
  aej_tracker_lock* lock = &t->lock;
  t->locked = 1;
  lock->period = period;
  lock->restarts = 0;
  lock->abandoned_at = -1;
  long k = t->k, points = k + 2 * period;
  long deadline = period + period < points - 2 * period ? period + period
                                                         : points - 2 * period;
  seek(lock, deadline > period ? deadline : period);
  lock->join_within = 0;
  for (long j = k - period + 1; j < k; ++j)
    if (j - 1 >= 0) {
      double d = largest_difference(record(t, j)->q, record(t, j - 1)->q, AEJ_N);
      if (d > lock->join_within) lock->join_within = d;
    }
}

/* Point k (f, q) observed: where the run has come back to itself within join_within of the
 * posture a period earlier, locked from the next point; not back by the deadline: closed
 * onto its record over the next period. */
static void observe(aej_tracker* t, long k, const casadi_real* q) {
  aej_tracker_lock* lock = &t->lock;
  long P = lock->period, first = t->k - t->k;     /* the memory holds every point kept */
  (void)first;
  if (k >= 1 && k <= P && k - 1 >= 0) {
    double d = largest_difference(q, record(t, k - 1)->q, AEJ_N);
    if (d > lock->join_within) lock->join_within = d;
  }
  long old = k - P;
  if (lock->blend_start < 0 && old >= 0) {
    if (largest_difference(q, record(t, old)->q, AEJ_N) <= lock->join_within) {
      lock->blend_start = k + 1;
    } else if (k + 1 >= lock->deadline) {
      lock->blend_start = k + 1; lock->blending = 1; lock->blend = P; lock->deadline = -1;
    }
  }
}

static void restart(aej_tracker* t, long k) {
  aej_tracker_lock* lock = &t->lock;
  if (lock->restarts >= MAX_RESTARTS) lock->abandoned_at = k;
  lock->restarts += 1;
  seek(lock, k + 1 + lock->period);
}

#if HAS_LOCK
/* A point of the closing onto the record (blend_point), gone on to its level where it
 * stops short (levels_point at w = 1). */
static int closing_point(aej_tracker* t, const casadi_real* target, point* o) {
  const aej_tracker_step_record* r = record(t, t->k - t->lock.period);
  casadi_real w = weight(&t->lock, t->k);
  const casadi_real* given[7] = {t->q, t->f, t->x, r->f, r->q, &w, target};
  if (call(t, ${blend}, given, 7, CLOSING, o)) return 0;
  if (accepted(o, MAX_ITERATIONS)) return 1;
  casadi_real f[AEJ_P1], level[AEJ_R1];
  memcpy(f, o->f, sizeof f); memcpy(level, o->level, sizeof level);
  return go_on(t, ${levels}, LEVELS, o, f, level, 0, target, MAX_ITERATIONS);
}

/* A locked point: the record's coefficients and the levels of its posture at this target,
 * Newton from that posture (levels_point at w = 1). */
static int locked_point(aej_tracker* t, const casadi_real* target, point* o) {
  const aej_tracker_step_record* r = record(t, t->k - t->lock.period);
  casadi_real c[AEJ_R1], h[AEJ_R1], level[AEJ_R1], f[AEJ_P1];
  casadi_real w = weight(&t->lock, t->k);
  memcpy(f, r->f, sizeof f);
  const casadi_real* arg[AEJ_TRACKER_SZ_ARG] = {r->q, f};
  casadi_real* res[AEJ_TRACKER_SZ_RES] = {c};
  ${robot}_constraints(arg, res, t->iw, t->w, 0);
  const casadi_real* given[7] = {t->q, t->x, f, c, &w, r->q, target};
  if (call(t, ${levels}, given, 7, LEVELS, o)) return 0;
  if (accepted(o, MAX_ITERATIONS)) return 1;
  arg[0] = t->q; res[0] = h;
  ${robot}_constraints(arg, res, t->iw, t->w, 0);
  for (int i = 0; i < AEJ_R; ++i) level[i] = (1 - w) * h[i] + w * c[i];
  return go_on(t, ${levels}, LEVELS, o, f, level, 0, target, MAX_ITERATIONS);
}
#endif

/* adaptive's point k (solve_points): on the lock's schedule where it holds, else free. */
static int adaptive_point(aej_tracker* t, const casadi_real* target, point* o) {
  int solved = 0;
#if HAS_LOCK
  if (scheduled(t, t->k)) {
    const aej_tracker_lock* lock = &t->lock;
    solved = lock->blending && weight(lock, t->k) < 1.0 ? closing_point(t, target, o)
                                                          : locked_point(t, target, o);
    if (!solved) restart(t, t->k);       /* solved free; the lock looked for again */
  }
#endif
  if (!solved) solved = free_point(t, target, o);
  if (solved && t->locked) observe(t, t->k, o->q);
  return solved;
}

/* Give adaptive a period lock where the targets repeat, or drop it where they stop
 * repeating with its period (Tracker._follow_period); 1 where the lock changed. */
static int follow_period(aej_tracker* t, long gap, const casadi_real* target) {
  if (!HAS_LOCK || t->method != AEJ_ADAPTIVE) return 0;
  if (t->locked) {
    if (t->k >= t->lock.period && !repeats(t, t->lock.period, target)) {
      t->locked = 0;                          /* the targets left the period */
      return 1;
    }
    return 0;
  }
  long want = t->period > 0 ? t->period : gap;
  if (want <= 0 || (t->period > 0 && t->k > 0 && gap != want)) return 0;
  new_lock(t, want);
  return 1;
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

/* Why moving to q within one tick passes a joint's velocity limit (into t->reason), or 0. */
static int too_fast(aej_tracker* t, const casadi_real* q) {
  if (!(t->dt > 0)) return 0;
  int worst = -1;
  double ratio = 0;
  for (int j = 0; j < AEJ_N; ++j) {
    double speed = fabs(q[j] - t->q[j]) / t->dt;
    if (speed > MAX_SPEED[j] && (worst < 0 || speed / MAX_SPEED[j] > ratio)) {
      worst = j;
      ratio = speed / MAX_SPEED[j];
    }
  }
  if (worst < 0) return 0;
  snprintf(t->reason, AEJ_REASON_SIZE, "too fast for one tick of %g s: %s would move at %.4g "
           "per second, above its velocity limit %g", t->dt, JOINT[worst],
           fabs(q[worst] - t->q[worst]) / t->dt, MAX_SPEED[worst]);
  return 1;
}

/* The step's answer where it keeps within the velocity limits over dt; else the step solved
 * again without a self-motion (plain RMC, the coefficients held), where that keeps within
 * them and the limits; else refused (Tracker._within_speed). */
static int within_speed(aej_tracker* t, const casadi_real* target, point* o) {
  if (!too_fast(t, o->q)) return 1;
  char why[AEJ_REASON_SIZE];
  memcpy(why, t->reason, sizeof why);
  point held;
  if (single(t, ${fixed}, ${fixed_held}, t->q, t->x, target, t->f, MAX_ITERATIONS, &held)
      && finite(held.q, AEJ_N) && !too_fast(t, held.q) && !outside(t, &held)) {
    *o = held;
    if (t->locked) observe(t, t->k, o->q);
    t->slowed += 1;
    return 1;
  }
  memcpy(t->reason, why, sizeof why);
  return 0;
}

int aej_tracker_init(aej_tracker* t, int method, const casadi_real* q0) {
  if (method != AEJ_FIXED && method != AEJ_ADAPTIVE) return 2;
  t->method = method;
  t->period = 0;
  t->dt = 0;
  aej_tracker_reset(t, q0);
  return 0;
}

void aej_tracker_reset(aej_tracker* t, const casadi_real* q) {
  memcpy(t->q, q, sizeof t->q);
  memcpy(t->f, F_FIXED, sizeof t->f);
  t->k = 0;
  t->iterations = 0;
  t->repeated = 0;
  t->slowed = 0;
  t->reason[0] = 0;
  t->locked = 0;
  t->rebuilt = 0;
  memset(t->seen, 0xff, sizeof t->seen);
}

int aej_tracker_step(aej_tracker* t, const casadi_real* target, casadi_real* q_out) {
  point o;
  int solved = 0;
  casadi_real key[AEJ_M];
  t->reason[0] = 0;
  if (t->k == 0) memcpy(t->x, target, sizeof t->x);   /* the kernels' x(q) from this guess */
  rounded(target, key);
  long earlier = last_seen(t, key, t->k);
  long gap = earlier >= 0 && repeats(t, t->k - earlier, target) ? t->k - earlier : 0;
  int locked_before = t->locked;
  aej_tracker_lock lock_before = t->lock;
  int changed = follow_period(t, gap, target);
  if (earlier >= 0) {                       /* this target from this posture: its answer */
    const aej_tracker_step_record* r = record(t, earlier);
    if (largest_difference(r->target, target, AEJ_M) <= TARGET_TOLERANCE
        && largest_difference(r->q_in, t->q, AEJ_N) <= REPEAT_TOLERANCE
        && largest_difference(r->f_in, t->f, AEJ_P) <= REPEAT_TOLERANCE) {
      memcpy(o.q, r->q, sizeof o.q); memcpy(o.f, r->f, sizeof o.f);
      memcpy(o.x, r->x, sizeof o.x);
      o.iterations = r->iterations;
      o.residual = 0;
      if (t->locked) observe(t, t->k, o.q);
      t->repeated += 1;
      solved = 2;
    }
  }
  if (!solved) {
    if (t->method == AEJ_FIXED) {
      solved = single(t, ${fixed}, ${fixed_held}, t->q, t->x, target, F_FIXED,
                      MAX_ITERATIONS, &o);
      if (!solved) snprintf(t->reason, AEJ_REASON_SIZE, "fixed: not reached");
    } else {
      solved = adaptive_point(t, target, &o);
    }
    if (solved && (!finite(o.q, AEJ_N) || !isfinite(o.residual))) {
      snprintf(t->reason, AEJ_REASON_SIZE, "a non-finite value was produced");
      solved = 0;
    }
    if (solved && outside(t, &o)) solved = 0;
  }
  if (solved && !within_speed(t, target, &o)) solved = 0;
  if (!solved) {
    if (changed) { t->locked = locked_before; t->lock = lock_before; }
    return 1;
  }
  aej_tracker_step_record* r = record(t, t->k);
  memcpy(r->target, target, sizeof r->target); memcpy(r->key, key, sizeof r->key);
  memcpy(r->q_in, t->q, sizeof r->q_in); memcpy(r->f_in, t->f, sizeof r->f_in);
  memcpy(r->q, o.q, sizeof r->q); memcpy(r->f, o.f, sizeof r->f); memcpy(r->x, o.x, sizeof r->x);
  r->iterations = (int)o.iterations;
  remember(t, t->k);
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
 *   make && ./example fixed|adaptive targets.csv q_1 ... q_${n} [period=P] [dt=S] > postures.csv
 *
 * period=P: the targets' period in steps where it is known (default: found in the targets);
 * dt=S: the tick in seconds, for the joints' velocity limits (default: none).
 * targets.csv holds ${m} numbers a line (a header line that is not numbers is skipped). Each
 * line is one step from the posture the step before reached (aej_tracker_step); the program
 * stops at the first target a step refuses (exit 1, the reason on stderr). Output: index,
 * then the ${n} joints, the ${p} coefficients, the iterations; and on stderr the steps'
 * count (answered from the memory, slowed for the speeds), median, p99 and largest time in
 * microseconds. No allocation while stepping.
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
    fprintf(stderr, "usage: %s fixed|adaptive targets.csv q_1 ... q_%d [period=P] [dt=S]\n",
            argv[0], AEJ_N);
    return 2;
  }
  static aej_tracker tracker;
  casadi_real q[AEJ_N], target[AEJ_M];
  for (int j = 0; j < AEJ_N; ++j) q[j] = atof(argv[3 + j]);
  if (aej_tracker_init(&tracker, strcmp(argv[1], "adaptive") == 0 ? AEJ_ADAPTIVE : AEJ_FIXED,
                       q)) return 2;
  for (int i = 3 + AEJ_N; i < argc; ++i) {
    if (strncmp(argv[i], "period=", 7) == 0) tracker.period = atol(argv[i] + 7);
    else if (strncmp(argv[i], "dt=", 3) == 0) tracker.dt = atof(argv[i] + 3);
    else { fprintf(stderr, "%s: period=P or dt=S\n", argv[i]); return 2; }
  }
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
    fprintf(stderr, "%d steps (%ld from the memory, %ld slowed): median %.2f us, p99 %.2f us, "
            "max %.2f us\n", index, tracker.repeated, tracker.slowed, elapsed[index / 2],
            elapsed[(int)(0.99 * (index - 1))], elapsed[index - 1]);
  }
  return status;
}
""")
