/* The frequency response of a pair (src/analysis/freq.c) against closed
 * forms: a first-order lag 1/(s+1) (G = 1/(1 + jw), bandwidth sqrt(10^0.3 -
 * 1) for the 3 dB drop), a second-order system (its phase continuous from 0
 * to -180 through the resonance), an integrator (phase -90 throughout, no
 * DC gain), a chain of ten lags 1/(s+1)^10 (the phase -10 atan w, unwrapped
 * down past -720), a two-input two-output state-space system (each pair's
 * closed form, one pair with no state at all), the margins of K / (s (s+1) (s+2)) (phase
 * crossover at w = sqrt(2) with GM = 6 / K; the gain crossover from the
 * cubic x^3 + 5 x^2 + 4 x - K^2 = 0 in x = w^2, solved here by Newton's
 * method in long double) and the state limit. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <complex.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/freq.h"
#include "decosim/lang.h"
#include "testmodel.h"
#include "testutil.h"

static const double PI = 3.14159265358979323846;

static deco_freq *pair_of(loaded *l, int in, int out) {
  deco_freq *f = deco_freq_alloc(l->ctx, l->sys, in, out);
  if (!f)
    print_error("%s\n", deco_ctx_message(l->ctx));
  assert_non_null(f);
  return f;
}

/* G(jw) of f against g, relative to |g|. */
static void assert_g(deco_freq *f, double w, double complex g, double rtol) {
  double re, im;
  deco_freq_eval(f, w, &re, &im);
  assert_close(re, creal(g), 0.0, rtol * cabs(g));
  assert_close(im, cimag(g), 0.0, rtol * cabs(g));
}

static void test_first_order(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n");
  deco_freq *f = pair_of(&l, 0, 0);
  assert_int_equal(deco_freq_nstates(f), 1);
  assert_int_equal(deco_freq_origin_order(f), 0);
  for (double w = 1e-3; w < 1e4; w *= 3.7)
    assert_g(f, w, 1.0 / (1.0 + w * I), 1e-14);
  double lo, hi;
  deco_freq_range(f, &lo, &hi); /* one pole at 1: two decades each side */
  assert_close(lo, 1e-2, 1e-15, 0.0);
  assert_close(hi, 1e2, 1e-15, 0.0);
  deco_freq_margins m;
  assert_int_equal(deco_freq_margins_find(l.ctx, f, 1e-4, 1e4, &m), DECO_OK);
  assert_close(m.dc_gain, 1.0, 1e-15, 0.0);
  assert_close(m.bandwidth, sqrt(pow(10.0, 0.3) - 1.0), 1e-13, 0.0);
  /* |G| < 1 for every w > 0 and the phase stays above -90: no crossover. */
  assert_int_equal(m.ngm, 0);
  assert_int_equal(m.npm, 0);
  assert_int_equal(m.gm_note, DECO_FREQ_NOTE_NO_PHASE_CROSSOVER);
  assert_int_equal(m.pm_note, DECO_FREQ_NOTE_NO_GAIN_CROSSOVER);
  assert_non_null(deco_freq_note_text(m.gm_note));
  deco_freq_margins_clear(&m);
  deco_freq_free(f);
  done(&l);
}

static void test_second_order(void **state) {
  (void)state;
  /* wn = 2, zeta = 0.05: a peak of 1 / (2 zeta) = 10 at w = 2. */
  loaded l = load("input u = step(1)\nblock G = tf(4 / (s^2 + 0.2 s + 4), in = u)\n");
  deco_freq *f = pair_of(&l, 0, 0);
  double *w = NULL, *db, *ph;
  size_t n = 0;
  assert_int_equal(deco_freq_grid(l.ctx, f, 1e-2, 1e2, 0, &w, &n), DECO_OK);
  assert_true(n > 400); /* 4 decades at 100, the peak's points, |p| */
  db = malloc(n * sizeof *db);
  ph = malloc(n * sizeof *ph);
  assert_int_equal(deco_freq_response(l.ctx, f, w, n, db, ph), DECO_OK);
  for (size_t i = 0; i < n; i++) {
    double complex g = 4.0 / (4.0 - w[i] * w[i] + 0.2 * w[i] * I);
    assert_g(f, w[i], g, 1e-13);
    assert_close(db[i], 20.0 * log10(cabs(g)), 0.0, 1e-12);
    /* Continuous from 0 down to -180: atan2 of the denominator's arguments. */
    assert_close(ph[i], -atan2(0.2 * w[i], 4.0 - w[i] * w[i]) * 180.0 / PI, 0.0, 1e-11);
  }
  deco_free(w);
  free(db);
  free(ph);
  deco_freq_free(f);
  done(&l);
}

static void test_integrator(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(1 / s, in = u)\n");
  deco_freq *f = pair_of(&l, 0, 0);
  assert_int_equal(deco_freq_origin_order(f), -1);
  double w[3] = {1e-3, 1.0, 1e3}, db[3], ph[3];
  assert_int_equal(deco_freq_response(l.ctx, f, w, 3, db, ph), DECO_OK);
  for (int i = 0; i < 3; i++) {
    assert_g(f, w[i], -I / w[i], 1e-15);
    assert_close(db[i], -20.0 * log10(w[i]), 0.0, 1e-12);
    assert_close(ph[i], -90.0, 0.0, 1e-12);
  }
  deco_freq_margins m;
  assert_int_equal(deco_freq_margins_find(l.ctx, f, 1e-3, 1e3, &m), DECO_OK);
  assert_true(isnan(m.dc_gain) && isnan(m.bandwidth));
  assert_int_equal(m.dc_note, DECO_FREQ_NOTE_POLE_AT_ZERO);
  assert_int_equal(m.bw_note, DECO_FREQ_NOTE_POLE_AT_ZERO);
  /* |G| = 1 at w = 1, where the phase is -90: PM 90. */
  assert_int_equal(m.npm, 1);
  assert_close(m.pm[0].w, 1.0, 1e-14, 0.0);
  assert_close(m.pm[0].deg, 90.0, 1e-13, 0.0);
  deco_freq_margins_clear(&m);
  deco_freq_free(f);
  done(&l);
}

/* A chain of n lags 1/(s+1), built as matrices (x1' = -x1 + u, x_k' = -x_k
 * + x_(k-1), y = x_n): G = 1/(s+1)^n exactly, without the roots of an
 * expanded (s+1)^n, which are known only to eps^(1/n). */
static deco_system *lag_chain(deco_ctx *ctx, int n) {
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)(2 * n)), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &B, n, 1, 1), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &C, 1, n, 1), DECO_OK);
  for (int i = 0; i < n; i++) {
    A.row[A.nnz] = A.col[A.nnz] = i;
    A.val[A.nnz++] = -1.0;
    if (i > 0) {
      A.row[A.nnz] = i;
      A.col[A.nnz] = i - 1;
      A.val[A.nnz++] = 1.0;
    }
  }
  B.row[0] = B.col[0] = C.row[0] = 0;
  C.col[0] = n - 1;
  B.val[0] = C.val[0] = 1.0;
  B.nnz = C.nnz = 1;
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(sys);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  return sys;
}

static void test_unwrap(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys = lag_chain(ctx, 10);
  deco_freq *f = deco_freq_alloc(ctx, sys, 0, 0);
  assert_non_null(f);
  /* A coarse grid (two points a decade): the path between them unwraps. */
  double w[13], db[13], ph[13];
  for (int i = 0; i < 13; i++)
    w[i] = pow(10.0, -2.0 + 0.5 * i);
  assert_int_equal(deco_freq_response(ctx, f, w, 13, db, ph), DECO_OK);
  for (int i = 0; i < 13; i++) {
    assert_close(ph[i], -10.0 * atan(w[i]) * 180.0 / PI, 1e-12, 0.0);
    assert_close(db[i], -200.0 * log10(hypot(1.0, w[i])), 1e-12, 1e-12);
  }
  assert_true(ph[12] < -890.0); /* past two whole turns */
  deco_freq_free(f);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

static void test_mimo(void **state) {
  (void)state;
  /* A = diag(-1, -2), B = I, C = [1 1; 0 1], D = [0 0.5; 0 0]:
   * G11 = 1/(s+1), G12 = 1/(s+2) + 0.5, G21 = 0, G22 = 1/(s+2). */
  deco_ctx *ctx = deco_ctx_alloc();
  deco_coo A, B, C, D;
  double a[4] = {-1, 0, 0, -2}, b[4] = {1, 0, 0, 1}, c[4] = {1, 0, 1, 1}, d[4] = {0, 0, 0.5, 0};
  assert_int_equal(deco_coo_from_dense(ctx, &A, 2, 2, a), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &B, 2, 2, b), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &C, 2, 2, c), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &D, 2, 2, d), DECO_OK);
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, &D, NULL);
  assert_non_null(sys);
  loaded l;
  memset(&l, 0, sizeof l);
  l.ctx = ctx;
  l.sys = sys;
  for (double w = 0.01; w < 100.0; w *= 2.9) {
    double complex s = w * I;
    deco_freq *f = pair_of(&l, 0, 0);
    assert_g(f, w, 1.0 / (s + 1.0), 1e-15);
    deco_freq_free(f);
    f = pair_of(&l, 1, 0);
    assert_g(f, w, 1.0 / (s + 2.0) + 0.5, 1e-15);
    deco_freq_free(f);
    f = pair_of(&l, 1, 1);
    assert_g(f, w, 1.0 / (s + 2.0), 1e-15);
    deco_freq_free(f);
  }
  /* u1 reaches state 1 only, y2 reads state 2 only: no state, G = 0. */
  deco_freq *f = pair_of(&l, 0, 1);
  assert_int_equal(deco_freq_nstates(f), 0);
  double re, im;
  deco_freq_eval(f, 1.0, &re, &im);
  assert_true(re == 0.0 && im == 0.0);
  deco_freq_free(f);
  assert_null(deco_freq_alloc(ctx, sys, 2, 0));
  assert_int_equal(deco_ctx_status(ctx), DECO_EINVAL);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_coo_clear(&D);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* The gain crossover of K / (s (s+1) (s+2)): x = w^2 solves
 * x (x + 1) (x + 4) = K^2. */
static double gain_crossover(double K) {
  long double x = 1.0L;
  for (int i = 0; i < 100; i++)
    x -= (x * x * x + 5 * x * x + 4 * x - (long double)K * K) / (3 * x * x + 10 * x + 4);
  return (double)sqrtl(x);
}

static void test_margins(void **state) {
  (void)state;
  static const double Ks[] = {2.0, 12.0};
  for (size_t t = 0; t < 2; t++) {
    double K = Ks[t];
    char text[160];
    snprintf(text, sizeof text,
             "input u = step(1)\nblock G = tf(%g / (s (s + 1) (s + 2)), "
             "in = u)\n",
             K);
    loaded l = load(text);
    deco_freq *f = pair_of(&l, 0, 0);
    deco_freq_margins m;
    assert_int_equal(deco_freq_margins_find(l.ctx, f, 1e-4, 1e4, &m), DECO_OK);
    assert_int_equal(m.ngm, 1);
    assert_close(m.gm[0].w, sqrt(2.0), 1e-14, 0.0);
    assert_close(m.gm[0].factor, 6.0 / K, 1e-13, 0.0);
    assert_close(m.gm[0].db, 20.0 * log10(6.0 / K), 0.0, 1e-12);
    double wc = gain_crossover(K);
    assert_int_equal(m.npm, 1);
    assert_close(m.pm[0].w, wc, 1e-14, 0.0);
    /* 180 + arg G, arg G in (-180, 180]: unstable loops (K > 6) give more than 180. */
    double deg = 90.0 - (atan(wc) + atan(wc / 2.0)) * 180.0 / PI;
    assert_close(m.pm[0].deg, deg < 0.0 ? deg + 360.0 : deg, 1e-12, 0.0);
    assert_int_equal(m.dc_note, DECO_FREQ_NOTE_POLE_AT_ZERO);
    deco_freq_margins_clear(&m);
    deco_freq_free(f);
    done(&l);
  }
}

static void test_limit(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  int n = DECO_FREQ_MAX_STATES + 1;
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &B, n, 1, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &C, 1, n, (size_t)n), DECO_OK);
  for (int i = 0; i < n; i++) {
    A.row[i] = A.col[i] = B.row[i] = C.col[i] = i;
    B.col[i] = C.row[i] = 0;
    A.val[i] = -1.0 - i;
    B.val[i] = C.val[i] = 1.0;
  }
  A.nnz = B.nnz = C.nnz = (size_t)n;
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(sys);
  assert_null(deco_freq_alloc(ctx, sys, 0, 0));
  assert_int_equal(deco_ctx_status(ctx), DECO_ELIMIT);
  char want[64];
  snprintf(want, sizeof want, "keeps %d states", n);
  assert_non_null(strstr(deco_ctx_message(ctx), want));
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_first_order), cmocka_unit_test(test_second_order),
      cmocka_unit_test(test_integrator),  cmocka_unit_test(test_unwrap),
      cmocka_unit_test(test_mimo),        cmocka_unit_test(test_margins),
      cmocka_unit_test(test_limit),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
