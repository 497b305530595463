/* The linear-solver seam of the implicit steppers: factor I - c A for a few
 * values of c into numbered slots, and solve with a slot.  Dense LU is the only
 * implementation today; a sparse one (SuiteSparse KLU, with the decomposition
 * work) slots in as another ops table with the same entries. */
#ifndef DECOSIM_LINSOLVE_H
#define DECOSIM_LINSOLVE_H

#include "integrate/real.h"

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"

typedef struct deco_linsolve_ops {
  const char *name;
  /* Largest system this solver accepts. */
  size_t max_n;
  /* Bytes one factorisation slot takes for n states (for the cache budget). */
  size_t (*slot_bytes)(size_t n);
  /* Set up nslots slots for the n-by-n matrix A (borrowed: it must outlive
   * the solver).  Allocates everything the solver will use. */
  void *(*alloc)(deco_ctx *ctx, const deco_csr *A, int nslots);
  void (*free)(void *self);
  /* Factor I - c A into slot; DECO_ELAPACK when singular.  Does not allocate. */
  int (*factor)(deco_ctx *ctx, void *self, int slot, double c);
  /* b := (I - c A)^{-1} b with the slot's factorisation.  Does not allocate. */
  void (*solve)(void *self, int slot, deco_real *b);
} deco_linsolve_ops;

extern const deco_linsolve_ops deco_linsolve_dense;

#endif
