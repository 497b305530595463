/* Dense LU behind the linear-solver seam: I - c A is built column-major from
 * the CSR matrix into the slot and factored in place with LAPACK's dgetrf
 * (deco_lu_factor), then solved with dgetrs (deco_lu_solve); the single
 * build (real.h) rounds the entries of I - c A to float and uses sgetrf and
 * sgetrs.  Everything is allocated by alloc, so factoring a new step size
 * inside the step loop only overwrites a slot. */
#include "integrate/linsolve.h"
#include "integrate/stepper_impl.h"

#include <lapack.h>
#include <string.h>
#include "decosim/dense.h"

typedef struct dense_ls {
  deco_csr A;
  int n, nslots;
  deco_real *lu; /* nslots n-by-n matrices */
  int *ipiv;  /* nslots n-vectors */
} dense_ls;

static void dense_free(void *p) {
  dense_ls *ls = p;
  if (!ls) return;
  deco_free(ls->lu);
  deco_free(ls->ipiv);
  deco_free(ls);
}

static void *dense_alloc(deco_ctx *ctx, const deco_csr *A, int *nslots_out) {
  size_t n = (size_t)A->rows;
  int nslots = deco_hcache_slots(n * n * sizeof(deco_real) + n * sizeof(int));
  *nslots_out = nslots;
  dense_ls *ls = deco_alloc(ctx, 1, sizeof *ls);
  if (!ls) return NULL;
  ls->A = *A;
  ls->n = A->rows;
  ls->nslots = nslots;
  ls->lu = deco_alloc(ctx, (size_t)nslots * n * n, sizeof(deco_real));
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
  deco_real *m = ls->lu + (size_t)slot * n * n;
  memset(m, 0, n * n * sizeof(deco_real));
  for (size_t i = 0; i < n; i++) {
    double mii = 1.0;
    for (size_t k = ls->A.rowptr[i]; k < ls->A.rowptr[i + 1]; k++) {
      size_t j = (size_t)ls->A.col[k];
      if (j == i)
        mii += -c * ls->A.val[k];
      else
        m[i + j * n] = DECO_R(-c * ls->A.val[k]);
    }
    m[i + i * n] = DECO_R(mii);
  }
#ifdef DECO_SINGLE
  lapack_int nn = ls->n, info = 0;
  LAPACK_sgetrf(&nn, &nn, m, &nn, ls->ipiv + (size_t)slot * n, &info);
  if (info != 0)
    return DECO_RAISE(ctx, DECO_ELAPACK, "sgetrf: %s (info %d)",
                      info > 0 ? "the matrix is singular" : "bad argument", (int)info);
  return DECO_OK;
#else
  return deco_lu_factor(ctx, ls->n, m, ls->ipiv + (size_t)slot * n);
#endif
}

static void dense_solve(void *p, int slot, deco_real *b) {
  dense_ls *ls = p;
  size_t n = (size_t)ls->n;
#ifdef DECO_SINGLE
  lapack_int nn = ls->n, one = 1, info = 0;
  char trans = 'N';
  LAPACK_sgetrs(&trans, &nn, &one, ls->lu + (size_t)slot * n * n, &nn,
                ls->ipiv + (size_t)slot * n, b, &nn, &info);
#else
  deco_lu_solve(ls->n, ls->lu + (size_t)slot * n * n, ls->ipiv + (size_t)slot * n, b, 1);
#endif
}

const deco_linsolve_ops deco_linsolve_dense = {
    "dense LU", dense_alloc, dense_free, dense_factor, dense_solve,
};
