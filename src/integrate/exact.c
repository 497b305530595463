/* The exact stepper: the model augmented with its signals' exosystems is one
 * homogeneous linear system z' = M z, z = [x; w] (analysis.h), so a step of
 * size h is z := e^{M h} z, exact up to round-off for every built-in signal
 * between breakpoints.  e^{M h} comes from deco_exact_expm (Higham 2005
 * scaling and squaring) and is cached by step size like the implicit
 * factorisations (hcache.c).  At every reset (the start and each breakpoint)
 * the exosystem part w is set anew from the signal piece that starts there;
 * x carries over.  Between breakpoints w is also re-evaluated in closed form
 * at the start of every step (deco_exact_exo_at, no exponential): the same
 * value up to rounding, but it keeps the signal part (a sine's rotation) from
 * drifting over many thousands of products, as in the exact reference.
 * In single precision (real.h) e^{M h} and w are computed in double and
 * rounded to float, and the product with z is a float one.
 *
 * Under coupling = jacobi (a system block diagonal by subsystem, its
 * subsystems reading each other only through held states that the step
 * keeps) each subsystem has its exponential: the whole one would have the
 * same entries in exact arithmetic, but its scaling and squaring depends
 * on the norm of the whole matrix, so a subsystem's bits would depend on
 * the others. */
#include "integrate/stepper_impl.h"

#include <string.h>
#include "decosim/analysis.h"

/* One exponential: of the whole system, or under jacobi of one subsystem
 * (its states [lo, lo + n) of the slice, as a system of its own: sub). */
typedef struct exact_piece {
  deco_system *sub; /* jacobi: the subsystem (owned); NULL: the whole system */
  deco_exact *ex;
  size_t lo, n; /* model states */
  int dim;      /* n + exosystem states */
  double *E;    /* nslots dim-by-dim exponentials */
  deco_real *Er;        /* the exponentials in the kernel's type (E itself in double) */
  deco_real *z, *znew;  /* [x; w] before and after a step */
} exact_piece;

typedef struct exact_state {
  exact_piece *pc;
  int npc;
  deco_hcache cache;
  double *w; /* the exosystem state (double), the same for every piece */
  int nexo;
} exact_state;

static void piece_free(exact_piece *q) {
  deco_exact_free(q->ex);
  if (q->Er != (deco_real *)(void *)q->E) deco_free(q->Er);
  deco_free(q->E);
  deco_free(q->z);
  deco_free(q->znew);
  deco_system_free(q->sub);
}

static void exact_free(void *p) {
  exact_state *st = p;
  if (!st) return;
  for (int i = 0; st->pc && i < st->npc; i++) piece_free(&st->pc[i]);
  deco_free(st->pc);
  deco_free(st->w);
  deco_free(st);
}

/* The piece's exponential over sys (the whole system or its subsystem). */
static int piece_alloc(deco_ctx *ctx, exact_piece *q, const deco_system *sys,
                       const deco_env *env, int nslots) {
  q->ex = deco_exact_alloc(ctx, sys, env);
  if (!q->ex) return deco_ctx_status(ctx) != DECO_OK ? deco_ctx_status(ctx) : DECO_ENOMEM;
  q->dim = deco_exact_dim(q->ex);
  size_t d = (size_t)q->dim;
  q->E = deco_alloc(ctx, (size_t)nslots * d * d, sizeof(double));
#ifdef DECO_SINGLE
  q->Er = deco_alloc(ctx, (size_t)nslots * d * d, sizeof(deco_real));
#else
  q->Er = q->E;
#endif
  q->z = deco_alloc(ctx, d, sizeof(deco_real));
  q->znew = deco_alloc(ctx, d, sizeof(deco_real));
  return q->E && q->Er && q->z && q->znew ? DECO_OK : DECO_ENOMEM;
}

static void *exact_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                         const deco_stepper_setup *s) {
  (void)type;
  exact_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->npc = s->jacobi ? s->layout->nsub : 1;
  st->pc = deco_alloc(ctx, (size_t)st->npc, sizeof *st->pc);
  int rc = st->pc ? DECO_OK : DECO_ENOMEM;
  /* The slots: as many as the budget holds for the largest piece. */
  size_t dmax = 0, nexo = s->sys && deco_system_ninputs(s->sys) > 0 ? (size_t)deco_env_exo_dim(s->env) : 0;
  for (int i = 0; rc == DECO_OK && i < st->npc; i++) {
    size_t n = s->jacobi ? s->layout->sfirst[i + 1] - s->layout->sfirst[i] : s->n;
    if (n + nexo > dmax) dmax = n + nexo;
  }
  int nslots = deco_hcache_slots(dmax * dmax * sizeof(double));
  deco_hcache_init(&st->cache, nslots, s->h);
  st->nexo = (int)nexo;
  for (int i = 0; rc == DECO_OK && i < st->npc; i++) {
    exact_piece *q = &st->pc[i];
    if (s->jacobi) {
      q->lo = s->layout->sfirst[i];
      q->n = s->layout->sfirst[i + 1] - q->lo;
      q->sub = deco_system_block(ctx, s->sys, s->first + q->lo, s->first + q->lo + q->n);
      if (!q->sub) rc = deco_ctx_status(ctx);
    } else {
      q->n = s->n;
    }
    if (rc == DECO_OK) rc = piece_alloc(ctx, q, q->sub ? q->sub : s->sys, s->env, nslots);
  }
  if (rc == DECO_OK && !(st->w = deco_alloc(ctx, nexo + 1, sizeof(double)))) rc = DECO_ENOMEM;
  if (rc != DECO_OK) {
    exact_free(st);
    return NULL;
  }
  return st;
}

static int exact_reset(deco_ctx *ctx, void *p, deco_field *f, double t, const deco_real *x) {
  (void)f;
  (void)x;
  exact_state *st = p;
  if (st->nexo == 0) return DECO_OK;
  int status = deco_exact_exo_at(ctx, st->pc[0].ex, t, st->w);
  for (int i = 0; i < st->npc; i++) {
    exact_piece *q = &st->pc[i];
    for (size_t j = q->n; j < (size_t)q->dim; j++) q->z[j] = DECO_R(st->w[j - q->n]);
  }
  return status;
}

/* y = E z for the dim-by-dim column-major E: deco_gemv's loop order, in the
 * kernel's type. */
static void apply_E(int dim, const deco_real *E, const deco_real *z, deco_real *y) {
  size_t d = (size_t)dim;
  for (size_t i = 0; i < d; i++) y[i] = 0;
  for (size_t j = 0; j < d; j++) {
    const deco_real *ej = E + j * d, zj = z[j];
    for (size_t i = 0; i < d; i++) y[i] += ej[i] * zj;
  }
}

static int exact_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                      deco_real *x) {
  exact_state *st = p;
  int status = exact_reset(ctx, p, f, t, x);
  if (status != DECO_OK) return status;
  int fresh = 0;
  int slot = deco_hcache_find(&st->cache, h, &fresh);
  for (int i = 0; fresh && i < st->npc; i++) {
    exact_piece *q = &st->pc[i];
    size_t d = (size_t)q->dim;
    double *E = q->E + (size_t)slot * d * d;
    status = deco_exact_expm(ctx, q->ex, h, E);
    if (status != DECO_OK) {
      deco_hcache_drop(&st->cache, slot);
      return status;
    }
#ifdef DECO_SINGLE
    for (size_t k = 0; k < d * d; k++) q->Er[(size_t)slot * d * d + k] = DECO_R(E[k]);
#endif
  }
  for (int i = 0; i < st->npc; i++) {
    exact_piece *q = &st->pc[i];
    size_t d = (size_t)q->dim;
    memcpy(q->z, x + q->lo, q->n * sizeof(deco_real));
    apply_E(q->dim, q->Er + (size_t)slot * d * d, q->z, q->znew);
    memcpy(x + q->lo, q->znew, q->n * sizeof(deco_real));
  }
  return DECO_OK;
}

const deco_stepper_type deco_stepper_exact = {
    "exact", 0, DECO_STEPPER_EXACT, NULL, 0.0, exact_alloc, exact_free, exact_reset,
    exact_step, NULL, NULL, NULL, NULL, NULL};
