/* The implicit one-step methods, as the theta method for the linear system
 * x' = A x + B u(t) (Hairer & Wanner, Solving ODEs II, IV.3; Crank & Nicolson
 * 1947 for theta = 1/2):
 *
 *   (I - theta h A) x1 = x0 + (1 - theta) h (A x0 + B u(t0+)) + theta h B u(t1-)
 *
 * theta = 1 is backward Euler, theta = 1/2 the trapezoid rule.  Both are
 * A-stable; backward Euler is also L-stable.  The forcing at t1 comes from the
 * left, the term at t0 from the right (the signal on the open step).
 *
 * I - theta h A is factored once per distinct step size through the
 * linear-solver seam (linsolve.h: dense LU, or sparse LU with KLU for large
 * systems) and the factorisations are cached by step size (hcache.c), so a
 * run with a fixed step factors once, and the shortened steps near
 * breakpoints reuse or overwrite the slots. */
#include "integrate/stepper_impl.h"

#include <string.h>
#include "integrate/linsolve.h"

typedef struct implicit_state {
  const deco_linsolve_ops *ls_ops;
  void *ls;
  deco_hcache cache;
  double theta;
  size_t n;
  deco_real *f0; /* A x0 + B u(t0+) */
  deco_real *bu; /* B u(t1-) */
} implicit_state;

static void implicit_free(void *p) {
  implicit_state *st = p;
  if (!st) return;
  if (st->ls) st->ls_ops->free(st->ls);
  deco_free(st->f0);
  deco_free(st->bu);
  deco_free(st);
}

/* Dense LU up to DENSE_MAX states, KLU above.  The limit caps dense LU's
 * n^3 factorisation and n^2 memory; it is not where KLU starts to win on
 * every model, because KLU's cost follows the fill of the pattern and dense
 * LU's only n.  Measured on one core (Debian 12, OpenBLAS, SuiteSparse
 * 5.12), 10 000 backward-euler steps (h = 1e-3, t_end = 10) of the chain of
 * bench/gen_chain.py: 500 blocks, 2000 states, dense LU: 9.3 s (factor
 * 0.19 s, a solve 0.82 ms, a slot 32 MB); 501 blocks, 2004 states, KLU:
 * 0.34 s (factor 0.9 ms, a solve 29 us, fill 2.2).  On the chain KLU is
 * faster at every size measured, from 4 states up.  On a random pattern of
 * 2000 states with 21 entries a row KLU's fill is 61 and a solve is 4.5
 * times slower than dense LU's (3.6 ms); with 5 entries a row (fill 56) it
 * is 2.4 times faster.  Below the limit the single build also keeps the
 * float kernels of sgetrf and sgetrs (linsolve.h). */
#define DENSE_MAX 2000

static void *implicit_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                            const deco_stepper_setup *s) {
  const deco_linsolve_ops *ops = s->n <= DENSE_MAX ? &deco_linsolve_dense : &deco_linsolve_klu;
  deco_csr A = deco_system_A(s->sys);
  implicit_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->ls_ops = ops;
  st->theta = type->param;
  st->n = s->n;
  int nslots = 2;
  st->ls = ops->alloc(ctx, &A, &nslots);
  deco_hcache_init(&st->cache, nslots, s->h);
  st->f0 = deco_alloc(ctx, s->n, sizeof(deco_real));
  st->bu = deco_alloc(ctx, s->n, sizeof(deco_real));
  if (!st->ls || !st->f0 || !st->bu) {
    implicit_free(st);
    return NULL;
  }
  return st;
}

static int implicit_reset(deco_ctx *ctx, void *p, deco_field *f, double t,
                          const deco_real *x) {
  (void)ctx;
  (void)p;
  (void)f;
  (void)t;
  (void)x;
  return DECO_OK;
}

static int implicit_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                         deco_real *x) {
  implicit_state *st = p;
  int fresh = 0;
  int slot = deco_hcache_find(&st->cache, h, &fresh);
  if (fresh) {
    int status = st->ls_ops->factor(ctx, st->ls, slot, st->theta * h);
    if (status != DECO_OK) {
      deco_hcache_drop(&st->cache, slot);
      return status;
    }
  }
  const deco_real w0 = DECO_R((1.0 - st->theta) * h), w1 = DECO_R(st->theta * h);
  deco_field_forcing(f, t + h, st->bu);
  if (w0 != 0) {
    deco_field_eval(f, t, x, st->f0);
    for (size_t i = 0; i < st->n; i++) x[i] = x[i] + w0 * st->f0[i] + w1 * st->bu[i];
  } else {
    for (size_t i = 0; i < st->n; i++) x[i] = x[i] + w1 * st->bu[i];
  }
  st->ls_ops->solve(st->ls, slot, x);
  return DECO_OK;
}

const deco_stepper_type deco_stepper_backward_euler = {
    "backward-euler", 1, DECO_STEPPER_IMPLICIT, NULL, 1.0, implicit_alloc, implicit_free,
    implicit_reset, implicit_step, NULL, NULL, NULL, NULL, NULL};
const deco_stepper_type deco_stepper_trapezoid = {
    "trapezoid", 2, DECO_STEPPER_IMPLICIT, NULL, 0.5, implicit_alloc, implicit_free,
    implicit_reset, implicit_step, NULL, NULL, NULL, NULL, NULL};
