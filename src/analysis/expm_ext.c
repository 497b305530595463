/* The matrix exponential in extended precision, for the one exponential that
 * the exact reference applies thousands of times (e^{M dt_out}).
 *
 * Method: truncated Taylor series with scaling and squaring (Moler & Van Loan,
 * "Nineteen dubious ways to compute the exponential of a matrix, twenty-five
 * years later", SIAM Review 45(1), 2003, methods 1 and 3).  With
 * ||X||_1 <= 1/2 the remainder after the degree-17 term is below
 * 0.5^18 / 18! ~ 6e-22 < 2^-64 relative to ||e^X|| >= e^{-1/2}, so in long
 * double (64-bit significand on x86-64) the result is accurate to about 2^-64
 * before the squarings.  Rounded to double this gives e^{M dt_out} to about
 * half an ulp instead of the few ulps of the double Pade approximant, and the
 * propagation over thousands of output steps (also in long double) no longer
 * accumulates those errors: on the aircraft the reference goes from ~6e-14 to
 * round-off of the outputs themselves (see test_exact.c).  Where long double
 * is just double the result is as good as a double Taylor evaluation. */
#include <math.h>

#include "analysis_impl.h"

#define TAYLOR_DEGREE 17

size_t deco_exact_expm_ext_work_size(int n) {
  return n > 0 ? 3u * (size_t)n * (size_t)n : 0;
}

/* c = a b, n-by-n column-major, in long double, j-p-i order. */
static void gemm_ld(int n, const long double *a, const long double *b, long double *c) {
  for (int j = 0; j < n; j++) {
    long double *cj = c + (size_t)j * n;
    for (int i = 0; i < n; i++)
      cj[i] = 0.0L;
    for (int p = 0; p < n; p++) {
      const long double *ap = a + (size_t)p * n;
      long double bpj = b[p + (size_t)j * n];
      for (int i = 0; i < n; i++)
        cj[i] += ap[i] * bpj;
    }
  }
}

static long double norm1_ld(int n, const long double *a) {
  long double best = 0.0L;
  for (int j = 0; j < n; j++) {
    long double sum = 0.0L;
    for (int i = 0; i < n; i++)
      sum += fabsl(a[i + (size_t)j * n]);
    if (sum > best)
      best = sum;
  }
  return best;
}

void deco_exact_expm_ext(int n, const double *M, double t, long double *E, long double *work) {
  if (n <= 0)
    return;
  size_t nn = (size_t)n * n;
  long double *X = work, *T = work + nn, *P = work + 2 * nn;
  for (size_t e = 0; e < nn; e++)
    X[e] = (long double)t * (long double)M[e];
  int s = 0;
  long double norm = norm1_ld(n, X);
  if (norm > 0.5L) {
    int ex = 0;
    long double f = frexpl(norm / 0.5L, &ex); /* norm / 0.5 = f 2^ex, f in [0.5, 1) */
    s = f == 0.5L ? ex - 1 : ex;
    for (size_t e = 0; e < nn; e++)
      X[e] = ldexpl(X[e], -s);
  }
  /* E = I + X + X^2/2! + ... + X^17/17!, term by term: T_k = T_{k-1} X / k. */
  for (size_t e = 0; e < nn; e++) {
    E[e] = X[e];
    T[e] = X[e];
  }
  for (int i = 0; i < n; i++)
    E[i + (size_t)i * n] += 1.0L;
  for (int k = 2; k <= TAYLOR_DEGREE; k++) {
    gemm_ld(n, T, X, P);
    for (size_t e = 0; e < nn; e++) {
      T[e] = P[e] / (long double)k;
      E[e] += T[e];
    }
  }
  for (int k = 0; k < s; k++) {
    gemm_ld(n, E, E, P);
    for (size_t e = 0; e < nn; e++)
      E[e] = P[e];
  }
}
