/* The matrix exponential by scaling and squaring with Pade approximants:
 * N. J. Higham, "The scaling and squaring method for the matrix exponential
 * revisited", SIAM J. Matrix Anal. Appl. 26(4):1179-1193, 2005, Algorithm 2.3.
 *
 * For ||A||_1 <= theta_m (m = 3, 5, 7, 9) the [m/m] Pade approximant r_m(A)
 * is accurate to unit round-off in exact arithmetic and is used unscaled;
 * otherwise A is scaled by 2^-s so that ||A/2^s||_1 <= theta_13, r_13 is
 * evaluated with the six-product scheme of the paper's (2.12), and the result
 * is squared s times.  Scaling by a power of two is exact (ldexp). */
#include "decosim/dense.h"

#include <cblas.h>
#include <math.h>
#include <string.h>

/* Products of the exponential: above this order OpenBLAS's dgemm, which is
 * tens of times faster than a plain loop (the exact reference of a 2000-state
 * model would take minutes otherwise); below it the plain loop of dense.c.
 * Both give the same bits on every run on one machine; the exponential is
 * computed once per step size, by one process, so every backend uses the same
 * matrix. */
#define BLAS_FROM 64

static void mm(int n, const double *a, const double *b, double *c) {
  if (n >= BLAS_FROM)
    cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, n, n, n, 1.0, a, n, b, n, 0.0, c, n);
  else
    deco_gemm(n, n, n, a, b, c);
}

/* Table 2.3 of Higham 2005: the largest ||A||_1 for which r_m has backward
 * error below 2^-53. */
static const double theta3 = 1.495585217958292e-2;
static const double theta5 = 2.539398330063230e-1;
static const double theta7 = 9.504178996162932e-1;
static const double theta9 = 2.097847961257068e0;
static const double theta13 = 5.371920351148152e0;

/* Coefficients b_0..b_m of the [m/m] Pade numerator (Higham 2005, (2.9)
 * scaled to integers, as in the paper's Algorithm 2.3 listing). */
static const double pade3[] = {120.0, 60.0, 12.0, 1.0};
static const double pade5[] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
static const double pade7[] = {17297280.0, 8648640.0, 1995840.0, 277200.0,
                               25200.0,    1512.0,    56.0,      1.0};
static const double pade9[] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
                               2162160.0,     110880.0,     3960.0,       90.0,        1.0};
static const double pade13[] = {64764752532480000.0,
                                32382376266240000.0,
                                7771770303897600.0,
                                1187353796428800.0,
                                129060195264000.0,
                                10559470521600.0,
                                670442572800.0,
                                33522128640.0,
                                1323241920.0,
                                40840800.0,
                                960960.0,
                                16380.0,
                                182.0,
                                1.0};

/* Work layout, eight n-by-n slots (see deco_expm_work_size). */
enum { W_A, W_A2, W_A4, W_A6, W_A8, W_T, W_U, W_V, W_SLOTS };

size_t deco_expm_work_size(int n) {
  return n > 0 ? (size_t)W_SLOTS * (size_t)n * (size_t)n : 0;
}

size_t deco_expm_iwork_size(int n) {
  return n > 0 ? (size_t)n : 0;
}

/* 1-norm: the largest column sum of |a|. */
static double norm1(int n, const double *a) {
  double best = 0.0;
  for (int j = 0; j < n; j++) {
    double sum = 0.0;
    for (int i = 0; i < n; i++)
      sum += fabs(a[i + (size_t)j * n]);
    if (sum > best || isnan(sum))
      best = sum;
  }
  return best;
}

/* x = sum_i c[i] p[i] + c0 I over np matrices (the Pade polynomial pieces). */
static void lincomb(int n, double *x, int np, const double *c, double *const *p, double c0) {
  size_t nn = (size_t)n * n;
  for (size_t e = 0; e < nn; e++) {
    double sum = 0.0;
    for (int i = 0; i < np; i++)
      sum += c[i] * p[i][e];
    x[e] = sum;
  }
  for (int i = 0; i < n; i++)
    x[i + (size_t)i * n] += c0;
}

/* U and V of the [m/m] approximant for m <= 9 (Higham 2005, (2.11)):
 * U = A sum_k b_{2k+1} A^{2k}, V = sum_k b_{2k} A^{2k}. */
static void pade_low(int n, int m, const double *b, double **w) {
  double *pw[4] = {w[W_A2], w[W_A4], w[W_A6], w[W_A8]};
  int half = m / 2; /* number of even powers A^2 .. A^{m-1} */
  mm(n, w[W_A], w[W_A], w[W_A2]);
  if (half >= 2)
    mm(n, w[W_A2], w[W_A2], w[W_A4]);
  if (half >= 3)
    mm(n, w[W_A4], w[W_A2], w[W_A6]);
  if (half >= 4)
    mm(n, w[W_A4], w[W_A4], w[W_A8]);
  double codd[4], ceven[4];
  for (int k = 1; k <= half; k++) {
    codd[k - 1] = b[2 * k + 1];
    ceven[k - 1] = b[2 * k];
  }
  lincomb(n, w[W_T], half, codd, pw, b[1]);
  mm(n, w[W_A], w[W_T], w[W_U]);
  lincomb(n, w[W_V], half, ceven, pw, b[0]);
}

/* U and V of r_13 with six products (Higham 2005, (2.12)):
 * U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I],
 * V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I. */
static void pade_13(int n, const double *b, double **w) {
  double *pw[3] = {w[W_A2], w[W_A4], w[W_A6]};
  size_t nn = (size_t)n * n;
  mm(n, w[W_A], w[W_A], w[W_A2]);
  mm(n, w[W_A2], w[W_A2], w[W_A4]);
  mm(n, w[W_A4], w[W_A2], w[W_A6]);
  double c[3] = {b[9], b[11], b[13]};
  lincomb(n, w[W_T], 3, c, pw, 0.0);
  mm(n, w[W_A6], w[W_T], w[W_A8]);
  double c2[3] = {b[3], b[5], b[7]};
  lincomb(n, w[W_T], 3, c2, pw, b[1]);
  for (size_t e = 0; e < nn; e++)
    w[W_A8][e] += w[W_T][e];
  mm(n, w[W_A], w[W_A8], w[W_U]);
  double c3[3] = {b[8], b[10], b[12]};
  lincomb(n, w[W_T], 3, c3, pw, 0.0);
  mm(n, w[W_A6], w[W_T], w[W_V]);
  double c4[3] = {b[2], b[4], b[6]};
  lincomb(n, w[W_T], 3, c4, pw, b[0]);
  for (size_t e = 0; e < nn; e++)
    w[W_V][e] += w[W_T][e];
}

/* The number of halvings s >= 0 with ||A||/2^s <= theta13, i.e.
 * ceil(log2(norm / theta13)), computed exactly with frexp. */
static int scaling_power(double norm) {
  if (norm <= theta13)
    return 0;
  int e = 0;
  double f = frexp(norm / theta13, &e); /* norm/theta13 = f 2^e, f in [0.5, 1) */
  return f == 0.5 ? e - 1 : e;
}

/* Solve (V - U) r = (V + U) into e; the LU overwrites the A2 slot. */
static int pade_solve(deco_ctx *ctx, int n, double **w, double *e, int *iwork) {
  size_t nn = (size_t)n * n;
  double *p = w[W_A2];
  for (size_t i = 0; i < nn; i++) {
    p[i] = w[W_V][i] - w[W_U][i];
    e[i] = w[W_V][i] + w[W_U][i];
  }
  if (deco_lu_factor(ctx, n, p, iwork) != DECO_OK)
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "matrix exponential: the Pade denominator is singular (n = %d)", n);
  deco_lu_solve(n, p, iwork, e, n);
  return DECO_OK;
}

static int all_finite(size_t count, const double *x) {
  for (size_t i = 0; i < count; i++)
    if (!isfinite(x[i]))
      return 0;
  return 1;
}

int deco_expm(deco_ctx *ctx, int n, const double *a, double t, double *e, double *work,
              int *iwork) {
  if (n < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "matrix exponential: negative dimension %d", n);
  if (n == 0)
    return DECO_OK;
  size_t nn = (size_t)n * n;
  if (!isfinite(t) || !all_finite(nn, a))
    return DECO_RAISE(ctx, DECO_EVALUE,
                      "matrix exponential: the matrix or the time (%g) is not finite", t);
  double *w[W_SLOTS];
  for (int i = 0; i < W_SLOTS; i++)
    w[i] = work + (size_t)i * nn;
  for (size_t i = 0; i < nn; i++)
    w[W_A][i] = t * a[i];
  double norm = norm1(n, w[W_A]);
  if (!isfinite(norm))
    return DECO_RAISE(ctx, DECO_EVALUE, "matrix exponential: t A overflows (t = %g)", t);

  static const double thetas[4] = {theta3, theta5, theta7, theta9};
  static const double *const low[4] = {pade3, pade5, pade7, pade9};
  int s = 0;
  int m = 0;
  for (m = 0; m < 4; m++)
    if (norm <= thetas[m])
      break;
  if (m < 4) {
    pade_low(n, 2 * m + 3, low[m], w);
  } else {
    s = scaling_power(norm);
    for (size_t i = 0; i < nn; i++)
      w[W_A][i] = ldexp(w[W_A][i], -s);
    pade_13(n, pade13, w);
  }
  int rc = pade_solve(ctx, n, w, e, iwork);
  if (rc != DECO_OK)
    return rc;

  /* Squaring ping-pongs between e and the A slot, then copies back once. */
  double *cur = e, *other = w[W_A];
  for (int k = 0; k < s; k++) {
    mm(n, cur, cur, other);
    double *tmp = cur;
    cur = other;
    other = tmp;
  }
  if (cur != e)
    memcpy(e, cur, nn * sizeof *e);
  if (!all_finite(nn, e))
    return DECO_RAISE(ctx, DECO_EVALUE, "matrix exponential overflows: ||t A||_1 = %g is too large",
                      norm);
  return DECO_OK;
}
