/* Realisation of transfer functions as state-space blocks.
 *
 * Today: the controllable canonical (companion) form (Kailath 1980, "Linear
 * Systems", section 2.1; the form MATLAB's tf2ss gives up to the order of
 * the states).  For
 *   G(s) = d + (b0 + b1 s + ... + b_{n-1} s^(n-1)) / (a0 + a1 s + ... + s^n)
 * the states x1..xn follow
 *   x_i' = x_{i+1} (i < n),  x_n' = -a0 x1 - ... - a_{n-1} xn + u,
 *   y = b0 x1 + ... + b_{n-1} xn + d u.
 * Exact zeros among the coefficients are left out of the sparse matrices.
 * This is the one function that chooses the realisation: a cascade or
 * balanced form would replace it without touching assembly. */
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

int deco_realize_tf(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out) {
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
