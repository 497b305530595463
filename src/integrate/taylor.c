/* taylor: the Taylor series of the linear system with its signals'
 * exosystems, matrix-free, to the truncation tolerance - the method for
 * large sparse models, where e^{M h} cannot be formed (DESIGN section 5's
 * exact stepper stops at DECO_DENSE_MAX).
 *
 * Between breakpoints every built-in signal is u = c' w with w' = S w
 * (signal.h), so with x' = A x + B u the derivatives obey
 *   x^(j+1) = A x^(j) + B u^(j),   u^(j) = c' S^j w.
 * In scaled form, y_j = h^j x^(j) / j! and g_j = h^j u^(j) / j!:
 *   y_0 = x(t),  y_{j+1} = h / (j + 1) (A y_j + B g_j),
 *   g_j = c' om_j,  om_0 = w(t),  om_{j+1} = h / (j + 1) S om_j,
 * and x(t + theta h) = sum_j theta^j y_j.  Each term is one product with the
 * computing environment's rhs (A y + B g, with g in the place of u), so the
 * method never knows where it runs.  The series is cut after term J when
 * two consecutive terms are below tol times the sum (sup norms, and the
 * signal terms likewise), tol = max(rtol, the unit roundoff of the
 * precision): with rtol at or below the roundoff the step is exact up to
 * round-off, as the exact stepper is (Moler & Van Loan, "Nineteen dubious
 * ways to compute the exponential of a matrix, twenty-five years later",
 * SIAM Review 45 (2003), method 1, applied to the vector; Al-Mohy & Higham,
 * SIAM J. Sci. Comput. 33 (2011) for the same truncation test).
 *
 * The step is not limited by stability but by cancellation: the terms grow
 * to about e^{rho h} / sqrt(2 pi rho h) of the result (rho the spectral
 * radius) before they decay, so rho h of about 8 loses under 3 digits.  The
 * caller chooses h (the experiment takes 8 / rho from the extreme poles).
 * A series that has not converged after DECO_TAYLOR_MAX_TERMS terms stops
 * the run, saying so.
 *
 * Dense output is the series itself: the stepper keeps C y_j for every term
 * (the outputs' series: p numbers a term) and, when the driver asks for full
 * states between steps, the terms themselves.  Samples between the step ends
 * then cost O(p J) and the output grid does not limit the step. */
#include "integrate/series.h"

#include <math.h>
#include <string.h>

#define EXO_MAX DECO_EXO_MAX

typedef struct taylor_state {
  size_t n;
  int m, p;
  double tol;
  deco_csr C;
  const deco_env *env;
  int full;         /* keep the terms for full dense states */
  int nterms;       /* terms of the last step (y_0 .. y_{nterms-1}) */
  deco_real *y, *ynext, *acc, *g;
  deco_real *terms; /* DECO_TAYLOR_MAX_TERMS n-vectors, when full */
  double *cy;       /* DECO_TAYLOR_MAX_TERMS p-vectors: C y_j */
  deco_series_exo exo;
  double *om;       /* per input: EXO_MAX, the scaled signal derivative */
} taylor_state;

static void taylor_free(void *p) {
  taylor_state *st = p;
  if (!st) return;
  deco_free(st->y);
  deco_free(st->ynext);
  deco_free(st->acc);
  deco_free(st->g);
  deco_free(st->terms);
  deco_free(st->cy);
  deco_series_exo_clear(&st->exo);
  deco_free(st->om);
  deco_free(st);
}

static void *taylor_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                          const deco_stepper_setup *s) {
  (void)type;
  taylor_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->n = s->n;
  st->m = deco_system_ninputs(s->sys);
  st->p = deco_system_noutputs(s->sys);
  st->C = deco_system_C(s->sys);
  st->env = s->env;
  st->full = s->full_dense;
  st->tol = fmax(s->rtol, DECO_REAL_EPS);
  size_t n1 = s->n > 0 ? s->n : 1, m1 = st->m > 0 ? (size_t)st->m : 1;
  size_t p1 = st->p > 0 ? (size_t)st->p : 1;
  st->y = deco_alloc(ctx, n1, sizeof(deco_real));
  st->ynext = deco_alloc(ctx, n1, sizeof(deco_real));
  st->acc = deco_alloc(ctx, n1, sizeof(deco_real));
  st->g = deco_alloc(ctx, m1, sizeof(deco_real));
  st->cy = deco_alloc(ctx, (size_t)DECO_TAYLOR_MAX_TERMS * p1, sizeof(double));
  st->om = deco_alloc(ctx, m1 * EXO_MAX, sizeof(double));
  int ok = st->y && st->ynext && st->acc && st->g && st->cy && st->om;
  if (ok && st->full) {
    st->terms = deco_alloc(ctx, (size_t)DECO_TAYLOR_MAX_TERMS * n1, sizeof(deco_real));
    ok = st->terms != NULL;
  }
  if (ok) ok = deco_series_exo_init(ctx, &st->exo, s->sys, s->env, "taylor") == DECO_OK;
  if (!ok) {
    taylor_free(st);
    return NULL;
  }
  return st;
}

static int taylor_reset(deco_ctx *ctx, void *p, deco_field *f, double t, const deco_real *x) {
  (void)ctx;
  (void)f;
  (void)t;
  (void)x;
  taylor_state *st = p;
  st->nterms = 0;
  return DECO_OK;
}

/* cy_j = C y, and the term itself when full. */
static void record(taylor_state *st, deco_field *f, int j, const deco_real *y) {
  deco_field_outputs_of(f, &st->C, st->p, y, st->cy + (size_t)j * (size_t)st->p);
  if (st->full) deco_vec_copy(f, st->terms + (size_t)j * st->n, y);
}

/* g = c' om per input (this term's signal part), and the sup norm of it. */
static double signal_terms(taylor_state *st) {
  return deco_series_exo_inputs(&st->exo, st->om, st->g);
}

/* om := s S om per input. */
static void advance_signals(taylor_state *st, double s) {
  for (int i = 0; i < st->m; i++) {
    int k = st->exo.kdim[i];
    double next[EXO_MAX];
    const double *S = st->exo.S + (size_t)i * EXO_MAX * EXO_MAX;
    double *om = st->om + (size_t)i * EXO_MAX;
    for (int r = 0; r < k; r++) {
      double a = 0.0;
      for (int q = 0; q < k; q++) a += S[r + q * k] * om[q];
      next[r] = s * a;
    }
    memcpy(om, next, (size_t)k * sizeof(double));
  }
}

static int taylor_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                       deco_real *x) {
  taylor_state *st = p;
  deco_series_exo_at(&st->exo, st->env, t, st->om);
  deco_vec_copy(f, st->y, x);
  deco_vec_copy(f, st->acc, x);
  record(st, f, 0, x);
  double prev = (double)deco_vec_max_abs(f, x) + signal_terms(st);
  int j = 0;
  for (;;) {
    if (j + 1 >= DECO_TAYLOR_MAX_TERMS) {
      st->nterms = 0;
      return DECO_RAISE(ctx, DECO_EDIVERGE,
                        "taylor: the series of the step at t = %.9g with h = %g has not "
                        "converged in %d terms (h times the spectral radius is too large: take "
                        "a smaller step)",
                        t, h, DECO_TAYLOR_MAX_TERMS);
    }
    /* y_{j+1} = s (A y_j + B g_j), s = h / (j + 1), added to the sum. */
    const double s = h / (double)(j + 1);
    deco_real norms[2];
    deco_field_taylor_term(f, st->y, st->m > 0 ? st->g : NULL, DECO_R(s), st->ynext, st->acc,
                           norms);
    const deco_real ymax = norms[0];
    const double scale = (double)norms[1];
    j++;
    record(st, f, j, st->ynext);
    advance_signals(st, s);
    double cur = (double)ymax + signal_terms(st);
    deco_real *tmp = st->y;
    st->y = st->ynext;
    st->ynext = tmp;
    if (!isfinite(cur)) {
      st->nterms = 0;
      return DECO_RAISE(ctx, DECO_EDIVERGE,
                        "taylor: a term of the series at t = %.9g is not finite (h = %g)", t,
                        h);
    }
    /* Two consecutive terms below tol of the sum. */
    if (j >= 2 && cur + prev <= st->tol * scale) break;
    if (scale == 0.0 && cur == 0.0 && prev == 0.0) break;
    prev = cur;
  }
  st->nterms = j + 1;
  deco_vec_copy(f, x, st->acc);
  return DECO_OK;
}

static void taylor_dense(const void *p, deco_field *f, double theta, deco_real *xout) {
  const taylor_state *st = p;
  size_t n = st->n;
  if (!st->full || st->nterms == 0) return;
  const deco_real th = DECO_R(theta);
  const deco_real *terms = st->terms;
  const int nterms = st->nterms;
  DECO_PAR(f, w, lo, hi, {
    const deco_real *last = terms + (size_t)(nterms - 1) * n;
    for (size_t i = lo; i < hi; i++) xout[i] = last[i];
    for (int j = nterms - 2; j >= 0; j--) {
      const deco_real *yj = terms + (size_t)j * n;
      for (size_t i = lo; i < hi; i++) xout[i] = xout[i] * th + yj[i];
    }
  });
}

static void taylor_dense_outputs(const void *p, double theta, double *cx) {
  const taylor_state *st = p;
  size_t pp = (size_t)st->p;
  if (st->nterms == 0) return;
  const double *last = st->cy + (size_t)(st->nterms - 1) * pp;
  memcpy(cx, last, pp * sizeof(double));
  for (int j = st->nterms - 2; j >= 0; j--) {
    const double *cj = st->cy + (size_t)j * pp;
    for (size_t i = 0; i < pp; i++) cx[i] = cx[i] * theta + cj[i];
  }
}

const deco_stepper_type deco_stepper_taylor = {
    "taylor", 0, DECO_STEPPER_FREE | DECO_STEPPER_SERIES, NULL, 0.0, taylor_alloc, taylor_free, taylor_reset,
    taylor_step, NULL, NULL, taylor_dense, taylor_dense_outputs, NULL};
