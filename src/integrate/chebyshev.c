/* chebyshev: the Chebyshev series of e^{h M} for a model whose spectrum is
 * oscillatory (the eigenvalues close to a segment parallel to the imaginary
 * axis), matrix-free like taylor and with the same dense output, in about
 * rho h products where taylor needs about e rho h.
 *
 * With z = [x; w] the model and its signals' exosystems (z' = M z, as for
 * taylor and exact) and W = (M - c I) / beta for a centre c (real) and a
 * half-width beta of the spectrum's imaginary extent, the Jacobi-Anger
 * expansion e^{i a t} = J_0(a) + 2 sum_k i^k J_k(a) T_k(t) gives, for the
 * real polynomials P_k(W) = i^k T_k(-i W) (P_0 = I, P_1 = W,
 * P_{k+1} = 2 W P_k + P_{k-1}),
 *   e^{h M} = e^{c h} (J_0(beta h) + 2 sum_{k >= 1} J_k(beta h) P_k(W)),
 * exact on the imaginary segment [c - i beta, c + i beta] and convergent,
 * after about beta h terms, in an ellipse around it (Tal-Ezer & Kosloff,
 * J. Chem. Phys. 81 (1984) 3967, the Chebyshev propagator; the real form of
 * P_k as here).  The same P_k z give the state at t + theta h with the
 * coefficients J_k(theta beta h) e^{c theta h}, so dense output costs a
 * Bessel sequence and O(p K) a sample (C P_k z is kept, p numbers a term).
 *
 * The series is cut at the first k > beta h where two consecutive terms
 * |a_k| |P_k z| are below tol times the sum (tol = max(rtol, the unit
 * roundoff)); a spectrum outside the ellipse only needs more terms (the
 * Bessel coefficients decay faster than any geometric growth of P_k), up
 * to DECO_CHEB_MAX_TERMS.  The centre and half-width come from the
 * experiment (the extreme poles, the exosystems' eigenvalues); h beta is
 * kept at most DECO_CHEB_MAX_ARG by the caller's step. */
#include "integrate/series.h"

#include <math.h>
#include <string.h>

#define EXO_MAX DECO_EXO_MAX

typedef struct cheb_state {
  size_t n;
  int m, p, kmax;
  double tol, c, beta;
  deco_csr C;
  const deco_env *env;
  int full;
  int nterms;               /* terms of the last step: P_0 .. P_{nterms-1} */
  double h;                 /* the last step's size */
  deco_real *pm, *pc, *pn;  /* P_{k-1}, P_k, P_{k+1} (x parts) */
  deco_real *t, *acc;
  deco_real *u;             /* m: c' w of the current P_k's exosystem part */
  double *wm, *wc, *wn;     /* the exosystem parts of P (m * EXO_MAX) */
  deco_series_exo exo;
  double *bes;              /* kmax + 1 Bessel values */
  double *cp;               /* kmax p-vectors: C P_k z */
  deco_real *terms;         /* kmax n-vectors, when full */
} cheb_state;

/* J_0(x) .. J_K(x) into j (x >= 0) by Miller's backward recurrence from
 * far above max(K, x), normalised by J_0 + 2 sum J_{2k} = 1, rescaled on
 * the way down so that nothing overflows (Abramowitz & Stegun 9.12;
 * Press et al., Numerical Recipes, 6.5). */
void deco_bessel_j_seq(double x, int K, double *j) {
  if (x == 0.0) {
    for (int k = 0; k <= K; k++) j[k] = k == 0 ? 1.0 : 0.0;
    return;
  }
  int top = (int)fmax((double)K, x) + 30 + (int)(10.0 * cbrt(x + 1.0));
  if (top % 2) top++;
  double jp = 0.0, jc = 1e-300, norm = 0.0;
  for (int k = 0; k <= K; k++) j[k] = 0.0;
  for (int k = top; k >= 1; k--) {
    double jm = 2.0 * (double)k / x * jc - jp; /* J_{k-1} */
    jp = jc;
    jc = jm;
    if (k - 1 <= K) j[k - 1] = jc;
    if ((k - 1) % 2 == 0) norm += (k - 1 == 0 ? 1.0 : 2.0) * jc;
    if (fabs(jc) > 1e250) {
      jc *= 1e-250;
      jp *= 1e-250;
      norm *= 1e-250;
      for (int q = k - 1; q <= K; q++) j[q] *= 1e-250;
    }
  }
  for (int k = 0; k <= K; k++) j[k] /= norm;
}

static void cheb_free(void *p) {
  cheb_state *st = p;
  if (!st) return;
  deco_free(st->pm);
  deco_free(st->pc);
  deco_free(st->pn);
  deco_free(st->t);
  deco_free(st->acc);
  deco_free(st->u);
  deco_free(st->wm);
  deco_free(st->wc);
  deco_free(st->wn);
  deco_series_exo_clear(&st->exo);
  deco_free(st->bes);
  deco_free(st->cp);
  deco_free(st->terms);
  deco_free(st);
}

static void *cheb_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                        const deco_stepper_setup *s) {
  (void)type;
  if (!(s->halfwidth > 0.0) || !isfinite(s->halfwidth) || !isfinite(s->center)) {
    DECO_RAISE(ctx, DECO_EINVAL,
               "chebyshev needs the spectrum's centre and imaginary half-width (got %g, %g)",
               s->center, s->halfwidth);
    return NULL;
  }
  cheb_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->n = s->n;
  st->m = deco_system_ninputs(s->sys);
  st->p = deco_system_noutputs(s->sys);
  st->C = deco_system_C(s->sys);
  st->env = s->env;
  st->full = s->full_dense;
  st->tol = fmax(s->rtol, DECO_REAL_EPS);
  st->c = s->center;
  st->beta = s->halfwidth;
  st->kmax = DECO_CHEB_MAX_TERMS;
  size_t n1 = s->n > 0 ? s->n : 1, m1 = st->m > 0 ? (size_t)st->m : 1;
  size_t p1 = st->p > 0 ? (size_t)st->p : 1, K = (size_t)st->kmax + 1;
  int ok = (st->pm = deco_alloc(ctx, n1, sizeof(deco_real))) != NULL;
  ok = ok && (st->pc = deco_alloc(ctx, n1, sizeof(deco_real))) != NULL;
  ok = ok && (st->pn = deco_alloc(ctx, n1, sizeof(deco_real))) != NULL;
  ok = ok && (st->t = deco_alloc(ctx, n1, sizeof(deco_real))) != NULL;
  ok = ok && (st->acc = deco_alloc(ctx, n1, sizeof(deco_real))) != NULL;
  ok = ok && (st->u = deco_alloc(ctx, m1, sizeof(deco_real))) != NULL;
  ok = ok && (st->wm = deco_alloc(ctx, m1 * EXO_MAX, sizeof(double))) != NULL;
  ok = ok && (st->wc = deco_alloc(ctx, m1 * EXO_MAX, sizeof(double))) != NULL;
  ok = ok && (st->wn = deco_alloc(ctx, m1 * EXO_MAX, sizeof(double))) != NULL;
  ok = ok && (st->bes = deco_alloc(ctx, K, sizeof(double))) != NULL;
  ok = ok && (st->cp = deco_alloc(ctx, K * p1, sizeof(double))) != NULL;
  if (ok && st->full) ok = (st->terms = deco_alloc(ctx, K * n1, sizeof(deco_real))) != NULL;
  if (ok) ok = deco_series_exo_init(ctx, &st->exo, s->sys, s->env, "chebyshev") == DECO_OK;
  if (!ok) {
    cheb_free(st);
    return NULL;
  }
  return st;
}

static int cheb_reset(deco_ctx *ctx, void *p, deco_field *f, double t, const deco_real *x) {
  (void)ctx;
  (void)f;
  (void)t;
  (void)x;
  ((cheb_state *)p)->nterms = 0;
  return DECO_OK;
}

/* C P, and the term itself when full. */
static void record(cheb_state *st, deco_field *f, int k, const deco_real *v) {
  deco_field_outputs_of(f, &st->C, st->p, v, st->cp + (size_t)k * (size_t)st->p);
  if (st->full) deco_vec_copy(f, st->terms + (size_t)k * st->n, v);
}

/* u = c' w for the exosystem parts w (one value per input). */
static void exo_inputs(cheb_state *st, const double *w) {
  deco_series_exo_inputs(&st->exo, w, st->u);
}

/* pm, pc, pn := pc, pn, pm (and the exosystem parts alike). */
static void rotate(cheb_state *st) {
  deco_real *tmp = st->pm;
  st->pm = st->pc;
  st->pc = st->pn;
  st->pn = tmp;
  double *tw = st->wm;
  st->wm = st->wc;
  st->wc = st->wn;
  st->wn = tw;
}

/* out = a (S - c) w / beta + b wprev per input (a = 1, b = 0 for P_1). */
static void exo_step(const cheb_state *st, const double *w, const double *wprev, double a,
                     double b, double *out) {
  for (int i = 0; i < st->m; i++) {
    int k = st->exo.kdim[i];
    const double *S = st->exo.S + (size_t)i * EXO_MAX * EXO_MAX;
    for (int r = 0; r < k; r++) {
      double s = 0.0;
      for (int q = 0; q < k; q++) s += S[r + q * k] * w[i * EXO_MAX + q];
      s = (s - st->c * w[i * EXO_MAX + r]) / st->beta;
      out[i * EXO_MAX + r] = a * s + (wprev ? b * wprev[i * EXO_MAX + r] : 0.0);
    }
  }
}

static int cheb_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                     deco_real *x) {
  cheb_state *st = p;
  const double arg = st->beta * h;
  deco_series_exo_at(&st->exo, st->env, t, st->wc);
  /* The Bessel coefficients for the whole step, once. */
  deco_bessel_j_seq(arg, st->kmax, st->bes);
  const deco_real cb = DECO_R(st->c), ib = DECO_R(1.0 / st->beta);
  /* P_0 = z, P_1 = W z. */
  deco_vec_copy(f, st->pc, x);
  record(st, f, 0, st->pc);
  const deco_real a0 = DECO_R(st->bes[0]);
  deco_real *acc = st->acc, *pc = st->pc, *pn = st->pn, *tv = st->t;
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) acc[i] = a0 * x[i];
  });
  exo_inputs(st, st->wc);
  deco_field_apply(f, st->pc, st->m > 0 ? st->u : NULL, st->t);
  const deco_real a1 = DECO_R(2.0 * st->bes[1]);
  double prevterm = 0.0, cur = 0.0;
  deco_real amax = 0, pmax = 0;
  double *part = f->part;
  DECO_PAR(f, w, lo, hi, {
    deco_real pm_ = 0;
    for (size_t i = lo; i < hi; i++) {
      deco_real v = (tv[i] - cb * pc[i]) * ib;
      pn[i] = v;
      acc[i] = acc[i] + a1 * v;
      pm_ = DECO_ABSMAX(pm_, v);
    }
    part[w * DECO_PAR_SLOTS] = (double)pm_;
  });
  pmax = DECO_R(deco_field_part_max(f, 0));
  exo_step(st, st->wc, NULL, 1.0, 0.0, st->wn);
  rotate(st); /* pm = P_0, pc = P_1 */
  record(st, f, 1, st->pc);
  prevterm = fabs(st->bes[1]) * 2.0 * (double)pmax;
  int k = 1;
  for (;;) {
    if (k + 1 >= st->kmax) {
      st->nterms = 0;
      return DECO_RAISE(ctx, DECO_EDIVERGE,
                        "chebyshev: the series of the step at t = %.9g with h = %g has not "
                        "converged in %d terms (the spectrum is not inside its ellipse: take "
                        "taylor, or a smaller step)",
                        t, h, st->kmax);
    }
    /* P_{k+1} = 2 W P_k + P_{k-1}, W z = ((A x + B c'w) - c x) / beta. */
    exo_inputs(st, st->wc);
    const deco_real ak = DECO_R(2.0 * st->bes[k + 1]);
    deco_real norms[2];
    deco_field_cheb_term(f, st->pc, st->m > 0 ? st->u : NULL, st->pm, cb, ib, ak, st->pn,
                         st->acc, norms);
    pmax = norms[0];
    amax = norms[1];
    exo_step(st, st->wc, st->wm, 2.0, 1.0, st->wn);
    rotate(st);
    k++;
    record(st, f, k, st->pc);
    cur = 2.0 * fabs(st->bes[k]) * (double)pmax;
    if (!isfinite(cur) || !isfinite((double)amax)) {
      st->nterms = 0;
      return DECO_RAISE(ctx, DECO_EDIVERGE,
                        "chebyshev: a term of the series at t = %.9g is not finite (h = %g)",
                        t, h);
    }
    if ((double)k > arg && cur + prevterm <= st->tol * (double)amax) break;
    prevterm = cur;
  }
  st->nterms = k + 1;
  st->h = h;
  const deco_real e = DECO_R(exp(st->c * h));
  acc = st->acc;
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) x[i] = e * acc[i];
  });
  return DECO_OK;
}

/* The coefficients at theta: e^{c theta h} (J_0, 2 J_1, ...)(theta beta h). */
static void dense_coefficients(const cheb_state *st, double theta, double *co) {
  deco_bessel_j_seq(theta * st->beta * st->h, st->nterms - 1, co);
  double e = exp(st->c * theta * st->h);
  co[0] *= e;
  for (int k = 1; k < st->nterms; k++) co[k] *= 2.0 * e;
}

static void cheb_dense(const void *p, deco_field *f, double theta, deco_real *xout) {
  const cheb_state *st = p;
  if (!st->full || st->nterms == 0) return;
  double *co = st->bes; /* free after the step: the step's own are used */
  dense_coefficients(st, theta, co);
  const deco_real *terms = st->terms;
  const size_t n = st->n;
  const int nterms = st->nterms;
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) {
      double a = 0.0;
      for (int k = 0; k < nterms; k++) a += co[k] * (double)terms[(size_t)k * n + i];
      xout[i] = DECO_R(a);
    }
  });
}

static void cheb_dense_outputs(const void *p, double theta, double *cx) {
  const cheb_state *st = p;
  if (st->nterms == 0) return;
  double *co = st->bes;
  dense_coefficients(st, theta, co);
  for (int i = 0; i < st->p; i++) {
    double a = 0.0;
    for (int k = 0; k < st->nterms; k++) a += co[k] * st->cp[(size_t)k * (size_t)st->p + (size_t)i];
    cx[i] = a;
  }
}

const deco_stepper_type deco_stepper_chebyshev = {
    "chebyshev", 0, DECO_STEPPER_FREE | DECO_STEPPER_SERIES | DECO_STEPPER_SEGMENT, NULL, 0.0, cheb_alloc, cheb_free, cheb_reset, cheb_step,
    NULL, NULL, cheb_dense, cheb_dense_outputs, NULL};
