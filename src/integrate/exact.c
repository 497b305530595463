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
 * rounded to float, and the product with z is a float one. */
#include "integrate/stepper_impl.h"

#include <string.h>
#include "decosim/analysis.h"

typedef struct exact_state {
  deco_exact *ex;
  deco_hcache cache;
  size_t n;   /* model states */
  int dim;    /* n + exosystem states */
  double *E;  /* nslots dim-by-dim exponentials */
  double *w;  /* the exosystem state (double) */
  deco_real *Er;        /* the exponentials in the kernel's type (E itself in double) */
  deco_real *z, *znew;  /* [x; w] before and after a step */
} exact_state;

static void exact_free(void *p) {
  exact_state *st = p;
  if (!st) return;
  deco_exact_free(st->ex);
  if (st->Er != (deco_real *)(void *)st->E) deco_free(st->Er);
  deco_free(st->E);
  deco_free(st->w);
  deco_free(st->z);
  deco_free(st->znew);
  deco_free(st);
}

static void *exact_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                         const deco_stepper_setup *s) {
  (void)type;
  exact_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->n = s->n;
  st->ex = deco_exact_alloc(ctx, s->sys, s->env);
  if (!st->ex) {
    exact_free(st);
    return NULL;
  }
  st->dim = deco_exact_dim(st->ex);
  size_t d = (size_t)st->dim;
  int nslots = deco_hcache_slots(d * d * sizeof(double));
  deco_hcache_init(&st->cache, nslots, s->h);
  st->E = deco_alloc(ctx, (size_t)nslots * d * d, sizeof(double));
#ifdef DECO_SINGLE
  st->Er = deco_alloc(ctx, (size_t)nslots * d * d, sizeof(deco_real));
#else
  st->Er = st->E;
#endif
  st->w = deco_alloc(ctx, d - s->n + 1, sizeof(double));
  st->z = deco_alloc(ctx, d, sizeof(deco_real));
  st->znew = deco_alloc(ctx, d, sizeof(deco_real));
  if (!st->E || !st->Er || !st->w || !st->z || !st->znew) {
    exact_free(st);
    return NULL;
  }
  return st;
}

static int exact_reset(deco_ctx *ctx, void *p, deco_field *f, double t, const deco_real *x) {
  (void)f;
  (void)x;
  exact_state *st = p;
  if ((size_t)st->dim == st->n) return DECO_OK;
  int status = deco_exact_exo_at(ctx, st->ex, t, st->w);
  for (size_t i = st->n; i < (size_t)st->dim; i++) st->z[i] = DECO_R(st->w[i - st->n]);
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
  size_t d = (size_t)st->dim;
  int status = exact_reset(ctx, p, f, t, x);
  if (status != DECO_OK) return status;
  int fresh = 0;
  int slot = deco_hcache_find(&st->cache, h, &fresh);
  double *E = st->E + (size_t)slot * d * d;
  if (fresh) {
    status = deco_exact_expm(ctx, st->ex, h, E);
    if (status != DECO_OK) {
      deco_hcache_drop(&st->cache, slot);
      return status;
    }
#ifdef DECO_SINGLE
    for (size_t i = 0; i < d * d; i++) st->Er[(size_t)slot * d * d + i] = DECO_R(E[i]);
#endif
  }
  memcpy(st->z, x, st->n * sizeof(deco_real));
  apply_E(st->dim, st->Er + (size_t)slot * d * d, st->z, st->znew);
  memcpy(x, st->znew, st->n * sizeof(deco_real));
  return DECO_OK;
}

const deco_stepper_type deco_stepper_exact = {
    "exact", 0, DECO_STEPPER_EXACT, NULL, 0.0, exact_alloc, exact_free, exact_reset,
    exact_step, NULL, NULL, NULL, NULL, NULL};
