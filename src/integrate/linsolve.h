/* The linear-solver seam of the implicit steppers: factor I - c A for a few
 * values of c into numbered slots, and solve with a slot.  Two solvers fill
 * it: dense LU (LAPACK) and sparse LU (SuiteSparse KLU); implicit.c chooses
 * between them by the number of states.
 *
 * Precision.  This header and both solvers are compiled twice (real.h).  The
 * dense solver's single build factors and solves in float (sgetrf, sgetrs).
 * KLU has no float version, so the single build of deco_linsolve_klu factors
 * I - c A in double and solves by converting b to double and rounding the
 * solution back to float.  Above the dense limit a single run's round-off is
 * therefore that of its float derivatives and right-hand sides around a
 * solve accurate to double and rounded once: smaller than all-float kernels
 * would give, and what a precision study (the single run against the
 * double one) then reports.  A float LU would take a second sparse solver. */
#ifndef DECOSIM_LINSOLVE_H
#define DECOSIM_LINSOLVE_H

#include "integrate/real.h"

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"

typedef struct deco_linsolve_ops {
  const char *name;
  /* Set up the solver for the n-by-n matrix A (n >= 1; borrowed: it must
   * outlive the solver; CSR with sorted unique columns, as deco_system_A
   * gives it) with as many factorisation slots as the step-size cache's
   * memory budget holds: deco_hcache_slots of the bytes of one slot, which
   * is exact for dense LU and, for KLU, an estimate from klu_analyze's
   * count of the entries of L and U under its ordering.  *nslots gets that
   * number (2 .. DECO_HCACHE_MAX).  Allocates everything the solver will
   * use, except that KLU allocates each slot's numeric factorisation when
   * factor fills it.
   * Returns NULL on failure (DECO_ENOMEM, or DECO_EUNSUPPORTED when A has
   * more entries than KLU's int indices hold). */
  void *(*alloc)(deco_ctx *ctx, const deco_csr *A, int *nslots);
  void (*free)(void *self);
  /* Factor I - c A into slot (0 .. *nslots - 1), replacing what the slot
   * held; DECO_ELAPACK when singular (the slot then holds nothing usable),
   * DECO_ENOMEM when KLU runs out of memory, DECO_EUNSUPPORTED when its
   * factors overflow KLU's int indices.  Dense: does not allocate.
   * KLU: frees the slot's previous factorisation and allocates the new one
   * with the C library's malloc (through SuiteSparse_config, outside the
   * context's allocation count and failure injection). */
  int (*factor)(deco_ctx *ctx, void *self, int slot, double c);
  /* b := (I - c A)^{-1} b with the slot's factorisation (which must hold
   * one).  Does not allocate. */
  void (*solve)(void *self, int slot, deco_real *b);
} deco_linsolve_ops;

extern const deco_linsolve_ops deco_linsolve_dense;
extern const deco_linsolve_ops deco_linsolve_klu;

#endif
