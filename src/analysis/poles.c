/* Poles, zeros and stability.  Eigenvalues come from LAPACK dgeev (Hessenberg
 * QR with balancing: Anderson et al., LAPACK Users' Guide, 3rd ed., SIAM 1999;
 * the algorithm is Golub & Van Loan, Matrix Computations, 4th ed., 7.5), and
 * the roots of a polynomial are the eigenvalues of its companion matrix, as
 * MATLAB's roots (Edelman & Murakami, "Polynomial roots from companion matrix
 * eigenvalues", Math. Comp. 64, 1995: backward stable after balancing). */
#include <lapack.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis_impl.h"

/* One real eigenvalue or one conjugate pair, the unit the order sorts. */
typedef struct ev_unit {
  double re, im; /* im >= 0 */
  int pair;
} ev_unit;

static int unit_cmp(const void *pa, const void *pb) {
  const ev_unit *a = pa, *b = pb;
  if (a->re != b->re)
    return a->re > b->re ? -1 : 1;
  if (a->im != b->im)
    return a->im < b->im ? -1 : 1;
  return 0;
}

/* Writes wr + i wi (n entries, pairs adjacent as dgeev returns them) into ev
 * in the canonical order; units is scratch of n entries. */
static void sort_eigenvalues(int n, const double *wr, const double *wi, ev_unit *units,
                             deco_root *ev) {
  int nu = 0;
  for (int i = 0; i < n; i++) {
    int pair = wi[i] != 0.0 && i + 1 < n;
    units[nu].re = wr[i];
    units[nu].im = fabs(wi[i]);
    units[nu].pair = pair;
    nu++;
    if (pair)
      i++;
  }
  qsort(units, (size_t)nu, sizeof *units, unit_cmp);
  int k = 0;
  for (int u = 0; u < nu; u++) {
    ev[k].re = units[u].re;
    ev[k++].im = units[u].im;
    if (units[u].pair) {
      ev[k].re = units[u].re;
      ev[k++].im = -units[u].im;
    }
  }
}

/* dgeev on a (overwritten), eigenvalues only, with a workspace query. */
static int run_dgeev(deco_ctx *ctx, int n, double *a, double *wr, double *wi) {
  lapack_int ln = n, lda = n, ld1 = 1, lwork = -1, info = 0;
  char no = 'N';
  double query = 0.0, dummy = 0.0;
  LAPACK_dgeev(&no, &no, &ln, a, &lda, wr, wi, &dummy, &ld1, &dummy, &ld1, &query, &lwork, &info);
  if (info != 0)
    return DECO_RAISE(ctx, DECO_ELAPACK, "eigenvalues: dgeev workspace query failed (info %d)",
                      (int)info);
  lwork = (lapack_int)query;
  if (lwork < 4 * n)
    lwork = 4 * n;
  double *work = deco_alloc(ctx, (size_t)lwork, sizeof *work);
  if (!work)
    return DECO_ENOMEM;
  LAPACK_dgeev(&no, &no, &ln, a, &lda, wr, wi, &dummy, &ld1, &dummy, &ld1, work, &lwork, &info);
  deco_free(work);
  if (info > 0)
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "eigenvalues: the QR algorithm did not converge (dgeev info %d, n = %d)",
                      (int)info, n);
  if (info < 0)
    return DECO_RAISE(ctx, DECO_ELAPACK, "eigenvalues: dgeev rejected argument %d", (int)-info);
  return DECO_OK;
}

int deco_analysis_eig(deco_ctx *ctx, int n, const double *a, deco_root *ev) {
  if (n < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "eigenvalues: negative dimension %d", n);
  if (n > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "eigenvalues are computed densely up to %d states; this matrix has %d",
                      DECO_DENSE_MAX, n);
  if (n == 0)
    return DECO_OK;
  size_t nn = (size_t)n * (size_t)n;
  for (size_t e = 0; e < nn; e++)
    if (!isfinite(a[e]))
      return DECO_RAISE(ctx, DECO_EVALUE, "eigenvalues: entry (%zu, %zu) is not finite",
                        e % (size_t)n + 1, e / (size_t)n + 1);
  double *copy = deco_alloc(ctx, nn + 2 * (size_t)n, sizeof *copy);
  ev_unit *units = copy ? deco_alloc(ctx, (size_t)n, sizeof *units) : NULL;
  if (!units) {
    deco_free(copy);
    return DECO_ENOMEM;
  }
  memcpy(copy, a, nn * sizeof *copy);
  double *wr = copy + nn, *wi = wr + n;
  int rc = run_dgeev(ctx, n, copy, wr, wi);
  if (rc == DECO_OK)
    sort_eigenvalues(n, wr, wi, units, ev);
  deco_free(units);
  deco_free(copy);
  return rc;
}

int deco_analysis_poles(deco_ctx *ctx, const deco_system *sys, deco_root *poles) {
  size_t n = deco_system_nstates(sys);
  if (n > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "the poles are computed densely up to %d states; this model has %zu",
                      DECO_DENSE_MAX, n);
  if (n == 0)
    return DECO_OK;
  double *a = deco_alloc(ctx, n * n, sizeof *a);
  if (!a)
    return DECO_ENOMEM;
  deco_csr A = deco_system_A(sys);
  for (int r = 0; r < A.rows; r++)
    for (size_t p = A.rowptr[r]; p < A.rowptr[r + 1]; p++)
      a[(size_t)r + (size_t)A.col[p] * n] += A.val[p];
  int rc = deco_analysis_eig(ctx, (int)n, a, poles);
  deco_free(a);
  return rc;
}

/* The companion matrix of the monic polynomial c[0..m] / c[m]: ones on the
 * subdiagonal and -c[i] / c[m] in the last column (column-major, m-by-m). */
static void companion(int m, const double *c, double *a) {
  for (int i = 0; i + 1 < m; i++)
    a[(size_t)(i + 1) + (size_t)i * m] = 1.0;
  for (int i = 0; i < m; i++)
    a[(size_t)i + (size_t)(m - 1) * m] = -c[i] / c[m];
}

int deco_analysis_roots(deco_ctx *ctx, const double *c, int deg, deco_root *roots) {
  if (deg < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "roots: negative degree %d", deg);
  for (int i = 0; i <= deg; i++)
    if (!isfinite(c[i]))
      return DECO_RAISE(ctx, DECO_EVALUE, "roots: coefficient %d is not finite", i);
  while (deg >= 0 && c[deg] == 0.0)
    deg--;
  if (deg < 0)
    return DECO_RAISE(ctx, DECO_EVALUE, "roots: the polynomial is identically 0");
  int z = 0;
  while (z < deg && c[z] == 0.0)
    z++;
  for (int i = 0; i < z; i++)
    roots[i].re = roots[i].im = 0.0;
  int m = deg - z;
  if (m == 0)
    return deg;
  if (m > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT, "roots: degree %d is above the dense limit %d", m,
                      DECO_DENSE_MAX);
  double *a = deco_alloc(ctx, (size_t)m * (size_t)m, sizeof *a);
  if (!a)
    return DECO_ENOMEM;
  companion(m, c + z, a);
  int rc = deco_analysis_eig(ctx, m, a, roots + z);
  deco_free(a);
  if (rc != DECO_OK)
    return rc;
  /* The exact zeros belong in the canonical order too: place them among the
   * others by real part (0 sorts before negative real parts). */
  if (z > 0) {
    deco_root *tmp = deco_alloc(ctx, (size_t)deg, sizeof *tmp);
    if (!tmp)
      return DECO_ENOMEM;
    int k = 0, i = z;
    while (i < deg && roots[i].re > 0.0)
      tmp[k++] = roots[i++];
    for (int j = 0; j < z; j++)
      tmp[k++] = roots[j];
    while (i < deg)
      tmp[k++] = roots[i++];
    memcpy(roots, tmp, (size_t)deg * sizeof *tmp);
    deco_free(tmp);
  }
  return deg;
}

double deco_analysis_axis_tol(const deco_root *poles, size_t n) {
  double rho = 1.0;
  for (size_t i = 0; i < n; i++) {
    double r = hypot(poles[i].re, poles[i].im);
    if (r > rho)
      rho = r;
  }
  return DECO_AXIS_RTOL * rho;
}

int deco_analysis_stability(const deco_root *poles, size_t n) {
  double tol = deco_analysis_axis_tol(poles, n);
  int st = DECO_STABLE;
  for (size_t i = 0; i < n; i++) {
    if (poles[i].re > tol)
      return DECO_UNSTABLE;
    if (fabs(poles[i].re) <= tol)
      st = DECO_MARGINAL;
  }
  return st;
}

const char *deco_analysis_stability_name(int stability) {
  switch (stability) {
  case DECO_STABLE:
    return "stable";
  case DECO_MARGINAL:
    return "marginal";
  case DECO_UNSTABLE:
    return "unstable";
  default:
    return "unknown";
  }
}

int deco_analysis_block_roots(deco_ctx *ctx, const deco_model *m, int b, deco_root *zeros, int *nz,
                              deco_root *poles, int *np) {
  const double *a = NULL, *bn = NULL;
  double d = 0.0;
  int n = deco_model_block_tf(m, b, &a, &bn, &d);
  if (n < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "block %d is not a tf or zpk block", b);
  *nz = *np = 0;
  if (n == 0)
    return DECO_OK;
  /* Numerator d a(s) + b(s) and denominator a(s) + s^n, ascending. */
  double *num = deco_alloc(ctx, 2 * ((size_t)n + 1), sizeof *num);
  if (!num)
    return DECO_ENOMEM;
  double *den = num + n + 1;
  int any = 0;
  for (int i = 0; i < n; i++) {
    num[i] = d * a[i] + bn[i];
    den[i] = a[i];
    any |= num[i] != 0.0;
  }
  num[n] = d;
  den[n] = 1.0;
  any |= d != 0.0;
  int rc = deco_analysis_roots(ctx, den, n, poles);
  if (rc >= 0)
    *np = rc;
  if (rc >= 0 && any) {
    rc = deco_analysis_roots(ctx, num, n, zeros);
    if (rc >= 0)
      *nz = rc;
  }
  deco_free(num);
  return rc < 0 ? rc : DECO_OK;
}
