/* Dense LU behind the linear-solver seam: I - c A is built column-major from
 * the CSR matrix into the slot and factored in place with LAPACK's dgetrf
 * (deco_lu_factor), then solved with dgetrs (deco_lu_solve).  Everything is
 * allocated by alloc, so factoring a new step size inside the step loop only
 * overwrites a slot. */
#include "integrate/linsolve.h"

#include <string.h>
#include "decosim/dense.h"

typedef struct dense_ls {
  deco_csr A;
  int n, nslots;
  double *lu; /* nslots n-by-n matrices */
  int *ipiv;  /* nslots n-vectors */
} dense_ls;

static size_t dense_slot_bytes(size_t n) { return n * n * sizeof(double) + n * sizeof(int); }

static void dense_free(void *p) {
  dense_ls *ls = p;
  if (!ls) return;
  deco_free(ls->lu);
  deco_free(ls->ipiv);
  deco_free(ls);
}

static void *dense_alloc(deco_ctx *ctx, const deco_csr *A, int nslots) {
  dense_ls *ls = deco_alloc(ctx, 1, sizeof *ls);
  if (!ls) return NULL;
  size_t n = (size_t)A->rows;
  ls->A = *A;
  ls->n = A->rows;
  ls->nslots = nslots;
  ls->lu = deco_alloc(ctx, (size_t)nslots * n * n, sizeof(double));
  ls->ipiv = ls->lu ? deco_alloc(ctx, (size_t)nslots * n, sizeof(int)) : NULL;
  if (!ls->ipiv) {
    dense_free(ls);
    return NULL;
  }
  return ls;
}

static int dense_factor(deco_ctx *ctx, void *p, int slot, double c) {
  dense_ls *ls = p;
  size_t n = (size_t)ls->n;
  double *m = ls->lu + (size_t)slot * n * n;
  memset(m, 0, n * n * sizeof(double));
  for (size_t i = 0; i < n; i++) {
    for (size_t k = ls->A.rowptr[i]; k < ls->A.rowptr[i + 1]; k++)
      m[i + (size_t)ls->A.col[k] * n] = -c * ls->A.val[k];
    m[i + i * n] += 1.0;
  }
  return deco_lu_factor(ctx, ls->n, m, ls->ipiv + (size_t)slot * n);
}

static void dense_solve(void *p, int slot, double *b) {
  dense_ls *ls = p;
  size_t n = (size_t)ls->n;
  deco_lu_solve(ls->n, ls->lu + (size_t)slot * n * n, ls->ipiv + (size_t)slot * n, b, 1);
}

const deco_linsolve_ops deco_linsolve_dense = {
    "dense LU", 5000, dense_slot_bytes, dense_alloc, dense_free, dense_factor, dense_solve,
};
