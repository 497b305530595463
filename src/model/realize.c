/* Realisation of transfer functions as state-space blocks, and the choice
 * between the two forms.
 *
 * The controllable canonical (companion) form (Kailath 1980, "Linear
 * Systems", section 2.1; the form MATLAB's tf2ss gives up to the order of
 * the states).  For
 *   G(s) = d + (b0 + b1 s + ... + b_{n-1} s^(n-1)) / (a0 + a1 s + ... + s^n)
 * the states x1..xn follow
 *   x_i' = x_{i+1} (i < n),  x_n' = -a0 x1 - ... - a_{n-1} xn + u,
 *   y = b0 x1 + ... + b_{n-1} xn + d u.
 * Exact zeros among the coefficients are left out of the sparse matrices.
 *
 * Why not the companion form for every order: its matrix has the expanded
 * coefficients in one row, which span many orders of magnitude as the order
 * grows (1 to 1.9e16 for a 20th-order Butterworth filter at 1 Hz),
 * so ||A|| exceeds the spectral radius by as much.  The explicit steppers
 * are not hurt by that (powers of two aside, their rounding is invariant
 * under diagonal scaling), but everything that works with the matrix as a
 * whole is: the matrix exponential of the exact reference and of `--method
 * exact` squares once per factor of two of ||A h|| (Higham 2005), and its
 * error grows with the excess.  Measured against mpmath references
 * (tests/unit/test_realize.c): `--method exact` misses the 20th-order
 * Butterworth filter of examples/butterworth20.deco by 1.1e-6 of the peak
 * and the resonator chain of examples/resonators.deco by 1.0e-6 in the
 * companion form, 1.7e-13 and 3.5e-13 as cascades (and a 6th-order
 * Butterworth filter at 100 Hz by 1.3e-7, against 1.8e-14).  rk4 gives
 * 1.6e-11 and 5.7e-12 in both forms, but the max_rel_error it reports is
 * measured against the exact reference, so the companion form reports 3e-6
 * and 1e-6.  The cascade's sections have entries of the
 * size of their poles.
 *
 * Why the companion form is kept at low order: for n <= 4 and a matrix
 * whose 1-norm is within 2^10 of the geometric mean of the pole magnitudes
 * (|a0|^(1/n), a lower bound of the spectral radius) the matrix exponential
 * takes at most ten squarings more than for a balanced matrix, and the
 * companion form reproduces the coefficients exactly, which no realisation
 * through computed roots can.  test_realize.c measures the aircraft against
 * its independent reference: rk4 5.8e-11 of the peak in both forms, the
 * exact method 9e-14 as companion and 3.6e-13 as cascade.
 * It is also the form the rest of the project's tests and documents assume
 * for the low-order models (the aircraft, feedback loops).  Above order 4,
 * or when the guard fails, the cascade (realize_cascade.c) is used. */
#include <math.h>

#include "model/model_impl.h"

void deco_lti_clear(deco_lti *s) {
  if (!s)
    return;
  deco_spm_clear(&s->A);
  deco_spm_clear(&s->B);
  deco_spm_clear(&s->C);
  deco_spm_clear(&s->D);
  s->n = s->nin = s->nout = 0;
}

static size_t count_nonzero(const double *v, int n) {
  size_t k = 0;
  for (int i = 0; i < n; i++)
    k += v[i] != 0.0;
  return k;
}

/* The companion matrix: ones on the superdiagonal, -a in the last row. */
static void fill_companion(deco_spm *A, const double *a, int n) {
  size_t q = 0;
  for (int i = 0; i < n - 1; i++) {
    A->rowptr[i] = q;
    A->col[q] = i + 1;
    A->val[q++] = 1.0;
  }
  A->rowptr[n - 1] = q;
  for (int k = 0; k < n; k++)
    if (a[k] != 0.0) {
      A->col[q] = k;
      A->val[q++] = -a[k];
    }
  A->rowptr[n] = q;
}

/* One row: the nonzeros of v (n entries). */
static void fill_row(deco_spm *m, const double *v, int n) {
  size_t q = 0;
  for (int k = 0; k < n; k++)
    if (v[k] != 0.0) {
      m->col[q] = k;
      m->val[q++] = v[k];
    }
  m->rowptr[0] = 0;
  m->rowptr[1] = q;
}

int deco_realize_companion(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out) {
  int n = tf->n;
  int st;
  out->n = n;
  out->nin = out->nout = 1;
  st = deco_spm_alloc(ctx, &out->A, n, n, n > 0 ? (size_t)(n - 1) + count_nonzero(tf->a, n) : 0);
  if (!st)
    st = deco_spm_alloc(ctx, &out->B, n, 1, n > 0 ? 1 : 0);
  if (!st)
    st = deco_spm_alloc(ctx, &out->C, 1, n, count_nonzero(tf->b, n));
  if (!st)
    st = deco_spm_alloc(ctx, &out->D, 1, 1, tf->d != 0.0);
  if (st) {
    deco_lti_clear(out);
    return st;
  }
  if (n > 0) {
    fill_companion(&out->A, tf->a, n);
    out->B.rowptr[n] = 1; /* rows 0..n-1 start at 0; the last row holds B's 1 */
    out->B.col[0] = 0;
    out->B.val[0] = 1.0;
  }
  fill_row(&out->C, tf->b, n);
  fill_row(&out->D, &tf->d, 1);
  return DECO_OK;
}

/* Companion largest order, and how far its 1-norm may exceed |a0|^(1/n). */
#define COMPANION_MAX_ORDER 4
#define COMPANION_MAX_EXCESS 1024.0

/* The guard of the file comment: n <= 4, a0 != 0 (no pole at 0, whose
 * cascade section is as simple) and ||A||_1 <= 2^10 |a0|^(1/n), where the
 * companion matrix's column j holds a_j and, for j > 0, a superdiagonal 1. */
static int companion_fits(const deco_tfcoef *tf) {
  int n = tf->n;
  if (n == 0)
    return 1;
  if (n > COMPANION_MAX_ORDER || tf->a[0] == 0.0)
    return 0;
  double norm = 0.0;
  for (int j = 0; j < n; j++)
    norm = fmax(norm, fabs(tf->a[j]) + (j > 0 ? 1.0 : 0.0));
  return norm <= COMPANION_MAX_EXCESS * pow(fabs(tf->a[0]), 1.0 / n);
}

int deco_realize_block(deco_ctx *ctx, const deco_tfcoef *tf, const deco_realize_info *info,
                       deco_lti *out) {
  if (companion_fits(tf))
    return deco_realize_companion(ctx, tf, out);
  return deco_realize_cascade(ctx, tf, info, out);
}

int deco_realize_tf(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out) {
  return deco_realize_block(ctx, tf, NULL, out);
}
