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
 * breakpoints reuse or overwrite the slots.
 *
 * Under coupling = jacobi the system is block diagonal by subsystem
 * (model.h, deco_system_jacobi) and each subsystem's block is factored on
 * its own, dense or KLU by its own size: one LU of the whole would pivot
 * and sum through the same entries, but a dense LU's blocked kernels and
 * KLU's orderings depend on the whole matrix, so the bits of a subsystem
 * would depend on which others share its worker. */
#include "integrate/stepper_impl.h"

#include <string.h>
#include "integrate/linsolve.h"

/* One factored matrix: the whole slice, or under jacobi one subsystem's
 * diagonal block (its states [lo, lo + n) of the slice). */
typedef struct implicit_block {
  const deco_linsolve_ops *ops;
  void *ls;
  deco_system *sub; /* jacobi: the block as a system (owns the CSR the solver borrows) */
  size_t lo, n;
} implicit_block;

typedef struct implicit_state {
  implicit_block *blk;
  int nblk;
  const deco_field *layout; /* jacobi: the blocks' threads */
  deco_hcache cache;
  double theta;
  size_t n;
  deco_real *f0; /* A x0 + B u(t0+) */
  deco_real *bu; /* B u(t1-) */
} implicit_state;

static void implicit_free(void *p) {
  implicit_state *st = p;
  if (!st) return;
  for (int i = 0; st->blk && i < st->nblk; i++) {
    if (st->blk[i].ls) st->blk[i].ops->free(st->blk[i].ls);
    deco_system_free(st->blk[i].sub);
  }
  deco_free(st->blk);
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
 * float kernels of sgetrf and sgetrs (linsolve.h).  Under jacobi the rule
 * is applied to each subsystem. */
#define DENSE_MAX 2000

/* Block i's solver over its matrix A (borrowed), its slots into *nslots
 * (the fewest of all blocks: one cache serves them all). */
static int block_alloc(deco_ctx *ctx, implicit_block *b, const deco_csr *A, int *nslots) {
  b->ops = b->n <= DENSE_MAX ? &deco_linsolve_dense : &deco_linsolve_klu;
  int k = 2;
  b->ls = b->ops->alloc(ctx, A, &k);
  if (!b->ls) return deco_ctx_status(ctx) != DECO_OK ? deco_ctx_status(ctx) : DECO_ENOMEM;
  if (*nslots == 0 || k < *nslots) *nslots = k;
  return DECO_OK;
}

static void *implicit_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                            const deco_stepper_setup *s) {
  implicit_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->theta = type->param;
  st->n = s->n;
  st->nblk = s->jacobi ? s->layout->nsub : 1;
  st->layout = s->jacobi ? s->layout : NULL;
  st->blk = deco_alloc(ctx, (size_t)st->nblk, sizeof *st->blk);
  st->f0 = deco_alloc(ctx, s->n, sizeof(deco_real));
  st->bu = deco_alloc(ctx, s->n, sizeof(deco_real));
  int nslots = 0, rc = st->blk && st->f0 && st->bu ? DECO_OK : DECO_ENOMEM;
  if (rc == DECO_OK && !s->jacobi) {
    deco_csr A = deco_system_A(s->sys);
    st->blk[0].n = s->n;
    rc = block_alloc(ctx, &st->blk[0], &A, &nslots);
  }
  for (int i = 0; rc == DECO_OK && s->jacobi && i < st->nblk; i++) {
    implicit_block *b = &st->blk[i];
    b->lo = s->layout->sfirst[i];
    b->n = s->layout->sfirst[i + 1] - b->lo;
    b->sub = deco_system_block(ctx, s->sys, s->first + b->lo, s->first + b->lo + b->n);
    if (!b->sub) rc = deco_ctx_status(ctx);
    deco_csr A = b->sub ? deco_system_A(b->sub) : (deco_csr){0, 0, NULL, NULL, NULL};
    if (rc == DECO_OK) rc = block_alloc(ctx, b, &A, &nslots);
  }
  if (rc != DECO_OK) {
    implicit_free(st);
    return NULL;
  }
  deco_hcache_init(&st->cache, nslots, s->h);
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

/* Every block's factorisation of I - c A into slot. */
static int factor_all(deco_ctx *ctx, implicit_state *st, int slot, double c) {
  for (int i = 0; i < st->nblk; i++) {
    implicit_block *b = &st->blk[i];
    int status = b->ops->factor(ctx, b->ls, slot, c);
    if (status != DECO_OK) return status;
  }
  return DECO_OK;
}

static int implicit_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                         deco_real *x) {
  implicit_state *st = p;
  int fresh = 0;
  int slot = deco_hcache_find(&st->cache, h, &fresh);
  if (fresh) {
    int status = factor_all(ctx, st, slot, st->theta * h);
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
  if (!st->layout) {
    st->blk[0].ops->solve(st->blk[0].ls, slot, x);
    return DECO_OK;
  }
  /* Jacobi: each subsystem's solve on the thread that owns its states. */
  const implicit_block *blk = st->blk;
  const int nblk = st->nblk;
  DECO_PAR(st->layout, w, lo, hi, {
    for (int i = 0; i < nblk; i++)
      if (blk[i].lo >= lo && blk[i].lo < hi) blk[i].ops->solve(blk[i].ls, slot, x + blk[i].lo);
  });
  return DECO_OK;
}

const deco_stepper_type deco_stepper_backward_euler = {
    "backward-euler", 1, DECO_STEPPER_IMPLICIT, NULL, 1.0, implicit_alloc, implicit_free,
    implicit_reset, implicit_step, NULL, NULL, NULL, NULL, NULL};
const deco_stepper_type deco_stepper_trapezoid = {
    "trapezoid", 2, DECO_STEPPER_IMPLICIT, NULL, 0.5, implicit_alloc, implicit_free,
    implicit_reset, implicit_step, NULL, NULL, NULL, NULL, NULL};
