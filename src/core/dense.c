/* Dense linear algebra: LU through LAPACK (dgetrf / dgetrs, Anderson et al.,
 * LAPACK Users' Guide, 3rd ed., SIAM 1999) and plain-loop products.
 *
 * The products are written as loops in one fixed order instead of calling
 * BLAS dgemm: a threaded or vectorised BLAS may change the order of the sums
 * from run to run, and the backends must agree to the bit (DESIGN section 6).
 * The j-p-i order walks every column-major array with unit stride. */
#include "decosim/dense.h"

#include <dlfcn.h>
#include <string.h>

#include <lapack.h>

int deco_lu_factor(deco_ctx *ctx, int n, double *a, int *ipiv) {
  if (n < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "lu factor: negative dimension %d", n);
  if (n == 0)
    return DECO_OK;
  lapack_int ln = n, lda = n, info = 0;
  LAPACK_dgetrf(&ln, &ln, a, &lda, ipiv, &info);
  if (info > 0)
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "lu factor: the %d-by-%d matrix is singular (pivot U(%d,%d) is exactly zero)",
                      n, n, (int)info, (int)info);
  if (info < 0)
    return DECO_RAISE(ctx, DECO_ELAPACK, "lu factor: dgetrf rejected argument %d", (int)-info);
  return DECO_OK;
}

void deco_lu_solve(int n, const double *lu, const int *ipiv, double *b, int nrhs) {
  if (n <= 0 || nrhs <= 0)
    return;
  lapack_int ln = n, lda = n, ldb = n, lnrhs = nrhs, info = 0;
  char trans = 'N';
  LAPACK_dgetrs(&trans, &ln, &lnrhs, lu, &lda, ipiv, b, &ldb, &info);
}

void deco_gemm(int m, int n, int k, const double *a, const double *b, double *c) {
  for (int j = 0; j < n; j++) {
    double *cj = c + (size_t)j * m;
    for (int i = 0; i < m; i++)
      cj[i] = 0.0;
    for (int p = 0; p < k; p++) {
      const double *ap = a + (size_t)p * m;
      double bpj = b[p + (size_t)j * k];
      for (int i = 0; i < m; i++)
        cj[i] += ap[i] * bpj;
    }
  }
}

void deco_gemv(int m, int n, const double *a, const double *x, double *y) {
  for (int i = 0; i < m; i++)
    y[i] = 0.0;
  for (int j = 0; j < n; j++) {
    const double *aj = a + (size_t)j * m;
    double xj = x[j];
    for (int i = 0; i < m; i++)
      y[i] += aj[i] * xj;
  }
}

void deco_blas_one_thread(void) {
  void (*set)(int) = NULL;
  void *sym = dlsym(RTLD_DEFAULT, "openblas_set_num_threads");
  memcpy(&set, &sym, sizeof set);
  if (set) set(1);
}
