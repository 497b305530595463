/* DC gains and steady states: G(0) = D - C A^{-1} B (the final-value
 * theorem for a step: lim_{t->inf} y = lim_{s->0} s G(s) / s = G(0), valid
 * when every pole that the response contains has a negative real part;
 * Franklin, Powell & Emami-Naeini, Feedback Control of Dynamic Systems,
 * 3.1), by a dense LU solve (LAPACK dgetrf/dgetrs) over the subsystem that
 * matters: the states the input reaches and the output sees (structure.c).
 * The poles of that subsystem say whether the limit exists. */
#include <float.h>
#include <lapack.h>
#include <math.h>

#include "analysis_impl.h"

const char *deco_analysis_dc_note_text(int note) {
  switch (note) {
  case DECO_DC_ZERO:
    return "0: the computed gain is below its round-off bound (64 eps ||C|| ||A^-1|| ||B||)";
  case DECO_DC_UNDAMPED:
    return "undamped poles on the imaginary axis: the response oscillates without settling";
  case DECO_DC_TOO_LARGE:
    return "the subsystem is too large for the dense analysis";
  case DECO_DC_POLE_AT_ZERO:
    return "no finite steady state: pole at 0";
  case DECO_DC_UNSTABLE:
    return "unstable";
  default:
    return NULL;
  }
}

/* The note from the subset's poles, and their extremes. */
static void classify(const deco_root *p, int k, deco_subset_gain *g) {
  double tol = deco_analysis_axis_tol(p, (size_t)k);
  g->note = DECO_DC_OK;
  for (int a = 0; a < k; a++) {
    double r = hypot(p[a].re, p[a].im);
    if (fabs(p[a].im) > g->max_im)
      g->max_im = fabs(p[a].im);
    if (r > g->max_abs)
      g->max_abs = r;
    int note = DECO_DC_OK;
    if (p[a].re > tol)
      note = DECO_DC_UNSTABLE;
    else if (r <= tol)
      note = DECO_DC_POLE_AT_ZERO;
    else if (fabs(p[a].re) <= tol)
      note = DECO_DC_UNDAMPED;
    if (note > g->note)
      g->note = note;
  }
}

/* x = A^{-1} b with A overwritten by its LU factors, and *inv1 the 1-norm
 * of A^{-1} from LAPACK's estimate (dgecon; work: 4k doubles, k ints); 0,
 * or 1 when A is exactly singular (not an error here: it is the note).
 * Cannot poll: a large one is bracketed as blocking. */
static int solve(deco_ctx *ctx, int k, double *A, int *ipiv, double *b, double *work,
                 lapack_int *iwork, double *inv1) {
  lapack_int n = k, lda = k, info = 0, one = 1;
  double anorm = 0.0, rcond = 0.0;
  for (int j = 0; j < k; j++) {
    double col = 0.0;
    for (int i = 0; i < k; i++) col += fabs(A[i + (size_t)j * k]);
    if (col > anorm) anorm = col;
  }
  int blocked = deco_block_large(ctx, k);
  LAPACK_dgetrf(&n, &n, A, &lda, ipiv, &info);
  if (info == 0) {
    char tr = 'N', norm = '1';
    LAPACK_dgetrs(&tr, &n, &one, A, &lda, ipiv, b, &lda, &info);
    lapack_int cinfo = 0;
    LAPACK_dgecon(&norm, &n, A, &lda, &anorm, &rcond, work, iwork, &cinfo);
  }
  deco_unblock(ctx, blocked);
  *inv1 = rcond > 0.0 && anorm > 0.0 ? 1.0 / (rcond * anorm) : INFINITY;
  return info != 0;
}

typedef struct gain_work {
  double *A, *B, *c, *d, *b, *work;
  deco_root *poles;
  int *ipiv;
  lapack_int *iwork;
} gain_work;

static void work_free(gain_work *w) {
  deco_free(w->A);
  deco_free(w->B);
  deco_free(w->c);
  deco_free(w->d);
  deco_free(w->b);
  deco_free(w->poles);
  deco_free(w->ipiv);
  deco_free(w->work);
  deco_free(w->iwork);
}

static int work_alloc(deco_ctx *ctx, gain_work *w, size_t k, size_t m) {
  w->A = deco_alloc(ctx, k * k, sizeof *w->A);
  w->B = deco_alloc(ctx, k * m + 1, sizeof *w->B);
  w->c = deco_alloc(ctx, k, sizeof *w->c);
  w->d = deco_alloc(ctx, m + 1, sizeof *w->d);
  w->b = deco_alloc(ctx, k, sizeof *w->b);
  w->poles = deco_alloc(ctx, k, sizeof *w->poles);
  w->ipiv = deco_alloc(ctx, k, sizeof *w->ipiv);
  w->work = deco_alloc(ctx, 4 * k, sizeof *w->work);
  w->iwork = deco_alloc(ctx, k, sizeof *w->iwork);
  if (!w->A || !w->B || !w->c || !w->d || !w->b || !w->poles || !w->ipiv || !w->work ||
      !w->iwork)
    return DECO_ENOMEM;
  return DECO_OK;
}

int deco_subset_gain_eval(deco_ctx *ctx, const deco_reach *r, int i, const double *u,
                          deco_subset_gain *g) {
  int k = r->count, m = deco_system_ninputs(r->sys);
  g->value = NAN;
  g->note = DECO_DC_OK;
  g->max_im = g->max_abs = 0.0;
  if (k > DECO_DENSE_MAX) {
    g->note = DECO_DC_TOO_LARGE;
    return DECO_OK;
  }
  gain_work w = {0};
  int rc = work_alloc(ctx, &w, (size_t)(k > 0 ? k : 1), (size_t)(m > 0 ? m : 0));
  if (rc == DECO_OK) {
    deco_reach_dense(r, i, w.A, w.B, w.c, w.d);
    /* deco_analysis_eig brackets its own large eigenvalue solves. */
    rc = k > 0 ? deco_analysis_eig(ctx, k, w.A, w.poles) : DECO_OK;
  }
  if (rc == DECO_OK) {
    classify(w.poles, k, g);
    for (int a = 0; a < k; a++) {
      double acc = 0.0;
      for (int j = 0; j < m; j++)
        acc += w.B[a + (size_t)j * k] * u[j];
      w.b[a] = acc;
    }
    double bnorm = 0.0, inv1 = 0.0;
    for (int a = 0; a < k; a++)
      bnorm += fabs(w.b[a]);
    int singular = g->note < DECO_DC_POLE_AT_ZERO && k > 0
                       ? solve(ctx, k, w.A, w.ipiv, w.b, w.work, w.iwork, &inv1)
                       : 0;
    if (singular && g->note < DECO_DC_POLE_AT_ZERO)
      g->note = DECO_DC_POLE_AT_ZERO;
    if (g->note < DECO_DC_TOO_LARGE) {
      double y = 0.0, du = 0.0, cnorm = 0.0;
      for (int j = 0; j < m; j++)
        du += w.d[j] * u[j];
      y = du;
      for (int a = 0; a < k; a++) {
        y -= w.c[a] * w.b[a];
        cnorm += fabs(w.c[a]);
      }
      /* What the solve leaves of an exact 0 (analysis.h, DECO_DC_ZERO). */
      double bound = 64.0 * DBL_EPSILON * (cnorm * inv1 * bnorm + fabs(du));
      if (y != 0.0 && fabs(y) <= bound && g->note == DECO_DC_OK) {
        y = 0.0;
        g->note = DECO_DC_ZERO;
      }
      g->value = y;
    }
  }
  work_free(&w);
  return rc;
}

int deco_analysis_dc_gain(deco_ctx *ctx, const deco_system *sys, double *G, int *note) {
  int p = deco_system_noutputs(sys), m = deco_system_ninputs(sys);
  if (p == 0 || m == 0)
    return DECO_OK;
  deco_reach r;
  if (deco_reach_init(ctx, &r, sys) != DECO_OK)
    return DECO_ENOMEM;
  double *u = deco_alloc(ctx, (size_t)m, sizeof *u);
  int rc = u ? DECO_OK : DECO_ENOMEM, phase = deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  for (int i = 0; rc == DECO_OK && i < p; i++)
    for (int j = 0; rc == DECO_OK && j < m; j++) {
      /* One pair can take a dense eigenvalue solve of its subsystem. */
      if ((rc = deco_ctx_poll(ctx)) != DECO_OK)
        break;
      deco_reach_reset(&r);
      deco_reach_from_input(&r, j);
      deco_reach_to_output(&r, i);
      deco_reach_subset(&r);
      for (int q = 0; q < m; q++)
        u[q] = q == j ? 1.0 : 0.0;
      deco_subset_gain g;
      rc = deco_subset_gain_eval(ctx, &r, i, u, &g);
      G[(size_t)i * m + j] = g.value;
      note[(size_t)i * m + j] = g.note;
    }
  if (rc == DECO_OK)
    deco_ctx_set_phase(ctx, phase);
  deco_free(u);
  deco_reach_clear(&r);
  return rc;
}
