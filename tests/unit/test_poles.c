/* Poles, zeros and stability (src/analysis/poles.c).  Reference values are
 * closed forms (factored polynomials, a 2-by-2 matrix) and, for the aircraft,
 * the 50-digit roots of its denominator D(s) from tests/data/num_stable_steps.py
 * (num_stable_steps.txt).  A fault-injection loop fails each allocation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/lang.h"
#include "testutil.h"
#include "testmodel.h"

static const char AIRCRAFT[] =
    "let D = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291\n"
    "input fuel = step(1)\n"
    "input elevator = step(1)\n"
    "block A11 = tf(5 (s^3 + 1.12 s^2 + 62.782 s + 25.32) / D, in = fuel)\n"
    "block A12 = tf((-0.11 (9.81 s + 620.973) - 0.42 (-9.81 s - 10.0062)) / D, in = elevator)\n"
    "block A21 = tf(5 (0.002 s^2 - 0.2518 s - 0.1) / D, in = fuel)\n"
    "block A22 = tf((-0.11 (-s^3 + 0.8862 s^2 + 0.012422 s - 2.4525)\n"
    "                - 0.42 (-s^2 - 0.4138 s - 0.02514)) / D, in = elevator)\n"
    "output dV_fuel = A11 [m/s]\n"
    "output dV_elevator = A12 [m/s]\n"
    "output dalpha_fuel = A21 [rad]\n"
    "output dalpha_elev = A22 [rad]\n"
    "simulate t_end = 25, h = 1e-3, method = rk4, dt_out = 0.01\n";

/* The roots of D(s), 50-digit mpmath (num_stable_steps.txt). */
static const deco_root AIRCRAFT_POLES[4] = {
    {-0.22919855370165345119, 0.11417559508951657675},
    {-0.22919855370165345119, -0.11417559508951657675},
    {-0.33770144629834654881, 7.8935598406129081247},
    {-0.33770144629834654881, -7.8935598406129081247},
};

static void test_eig_2x2(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* [[0 1]; [-2 -3]] has characteristic polynomial (s + 1)(s + 2). */
  double a[4] = {0.0, -2.0, 1.0, -3.0};
  deco_root ev[2];
  assert_int_equal(deco_analysis_eig(ctx, 2, a, ev), DECO_OK);
  assert_close(ev[0].re, -1.0, 1e-14, 1e-14);
  assert_close(ev[1].re, -2.0, 1e-14, 1e-14);
  assert_close(ev[0].im, 0.0, 0.0, 0.0);
  assert_close(a[1], -2.0, 0.0, 0.0); /* not modified */
  /* A rotation generator: +-2j, the positive imaginary part first. */
  double r[4] = {0.0, -2.0, 2.0, 0.0};
  assert_int_equal(deco_analysis_eig(ctx, 2, r, ev), DECO_OK);
  assert_close(ev[0].im, 2.0, 1e-14, 0.0);
  assert_close(ev[1].im, -2.0, 1e-14, 0.0);
  assert_close(ev[0].re, 0.0, 0.0, 1e-15);
  double bad[1] = {NAN};
  assert_int_equal(deco_analysis_eig(ctx, 1, bad, ev), DECO_EVALUE);
  assert_int_equal(deco_analysis_eig(ctx, DECO_DENSE_MAX + 1, a, ev), DECO_ELIMIT);
  deco_ctx_free(ctx);
}

static void test_roots(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_root r[4];
  /* s^2 + 2 s + 5 = (s + 1 - 2j)(s + 1 + 2j). */
  assert_int_equal(deco_analysis_roots(ctx, (double[]){5, 2, 1}, 2, r), 2);
  assert_close(r[0].re, -1.0, 1e-14, 0.0);
  assert_close(r[0].im, 2.0, 1e-14, 0.0);
  assert_close(r[1].im, -2.0, 1e-14, 0.0);
  /* s^3 + s^2 = s^2 (s + 1): two exact zeros, then -1; a leading zero
   * coefficient is dropped. */
  assert_int_equal(deco_analysis_roots(ctx, (double[]){0, 0, 1, 1, 0}, 4, r), 3);
  assert_close(r[0].re, 0.0, 0.0, 0.0);
  assert_close(r[1].re, 0.0, 0.0, 0.0);
  assert_close(r[2].re, -1.0, 1e-15, 0.0);
  /* (s - 1)(s + 2) s: the positive root sorts before the zero. */
  assert_int_equal(deco_analysis_roots(ctx, (double[]){0, -2, 1, 1}, 3, r), 3);
  assert_close(r[0].re, 1.0, 1e-14, 0.0);
  assert_close(r[1].re, 0.0, 0.0, 0.0);
  assert_close(r[2].re, -2.0, 1e-14, 0.0);
  assert_int_equal(deco_analysis_roots(ctx, (double[]){3}, 0, r), 0);
  assert_int_equal(deco_analysis_roots(ctx, (double[]){0, 0}, 1, r), DECO_EVALUE);
  deco_ctx_free(ctx);
}

/* Sixteen poles, each of the four roots of D four times (the blocks share
 * D and rational arithmetic never cancels). */
static void test_aircraft_poles(void **state) {
  (void)state;
  loaded l = load(AIRCRAFT);
  size_t n = deco_system_nstates(l.sys);
  assert_int_equal((int)n, 16);
  deco_root p[16];
  assert_int_equal(deco_analysis_poles(l.ctx, l.sys, p), DECO_OK);
  int count[4] = {0, 0, 0, 0};
  for (size_t i = 0; i < n; i++) {
    int hit = -1;
    for (int k = 0; k < 4; k++)
      if (fabs(p[i].re - AIRCRAFT_POLES[k].re) <= 1e-12 &&
          fabs(p[i].im - AIRCRAFT_POLES[k].im) <= 1e-12)
        hit = k;
    if (hit < 0)
      print_error("pole %.17g %+.17gj is not a root of D\n", p[i].re, p[i].im);
    assert_true(hit >= 0);
    count[hit]++;
  }
  for (int k = 0; k < 4; k++)
    assert_int_equal(count[k], 4);
  /* The canonical order: the slow pair first (larger real part). */
  assert_close(p[0].re, AIRCRAFT_POLES[0].re, 1e-12, 0.0);
  assert_true(p[0].im > 0.0 && p[1].im < 0.0);
  assert_int_equal(deco_analysis_stability(p, n), DECO_STABLE);
  /* Block A11: poles the roots of D, zeros those of s^3 + 1.12 s^2 +
   * 62.782 s + 25.32; each zero must make that cubic vanish. */
  deco_root z[4], bp[4];
  int nz = -1, np = -1;
  assert_int_equal(deco_analysis_block_roots(l.ctx, l.m, 0, z, &nz, bp, &np), DECO_OK);
  assert_int_equal(np, 4);
  assert_int_equal(nz, 3);
  for (int i = 0; i < np; i++) {
    assert_close(bp[i].re, AIRCRAFT_POLES[i].re, 1e-12, 0.0);
    assert_close(bp[i].im, AIRCRAFT_POLES[i].im, 1e-12, 0.0);
  }
  for (int i = 0; i < nz; i++) {
    double x = z[i].re, y = z[i].im;
    /* Real and imaginary parts of the cubic at x + iy. */
    double x2 = x * x - y * y, y2 = 2 * x * y;
    double x3 = x2 * x - y2 * y, y3 = x2 * y + y2 * x;
    double re = x3 + 1.12 * x2 + 62.782 * x + 25.32, im = y3 + 1.12 * y2 + 62.782 * y;
    assert_close(hypot(re, im), 0.0, 0.0, 1e-11);
  }
  done(&l);
}

static int stability_of(const char *text) {
  loaded l = load(text);
  size_t n = deco_system_nstates(l.sys);
  deco_root p[8];
  assert_true(n <= 8);
  assert_int_equal(deco_analysis_poles(l.ctx, l.sys, p), DECO_OK);
  int st = deco_analysis_stability(p, n);
  done(&l);
  return st;
}

static void test_stability_classes(void **state) {
  (void)state;
  assert_int_equal(stability_of("input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n"),
                   DECO_STABLE);
  assert_int_equal(stability_of("input u = step(1)\nblock G = tf(1 / (s^2 + s), in = u)\n"),
                   DECO_MARGINAL);
  assert_int_equal(stability_of("input u = step(1)\nblock G = tf(1 / (s^2 + 4), in = u)\n"),
                   DECO_MARGINAL);
  assert_int_equal(stability_of("input u = step(1)\nblock G = tf(1 / (s - 0.5), in = u)\n"),
                   DECO_UNSTABLE);
  /* A damping far below the tolerance is on the axis; one above it is not. */
  assert_int_equal(
      stability_of("input u = step(1)\nblock G = tf(1 / (s^2 + 1e-13 s + 1), in = u)\n"),
      DECO_MARGINAL);
  assert_int_equal(
      stability_of("input u = step(1)\nblock G = tf(1 / (s^2 + 1e-6 s + 1), in = u)\n"),
      DECO_STABLE);
  assert_string_equal(deco_analysis_stability_name(DECO_MARGINAL), "marginal");
}

/* A biproper tf and a zpk block: zeros from d a(s) + b(s). */
static void test_block_roots(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\n"
                  "block F = tf((s + 2) / (s + 1), in = u)\n"
                  "block Z = zpk(zeros = [-3], poles = [-1+2j, -1-2j, -5], gain = 4, in = u)\n"
                  "block K = gain(2, in = u)\n"
                  "block N = tf(0 / (s + 1), in = u)\n");
  deco_root z[3], p[3];
  int nz, np;
  assert_int_equal(deco_analysis_block_roots(l.ctx, l.m, 0, z, &nz, p, &np), DECO_OK);
  assert_int_equal(nz, 1);
  assert_int_equal(np, 1);
  assert_close(z[0].re, -2.0, 1e-15, 0.0);
  assert_close(p[0].re, -1.0, 1e-15, 0.0);
  assert_int_equal(deco_analysis_block_roots(l.ctx, l.m, 1, z, &nz, p, &np), DECO_OK);
  assert_int_equal(nz, 1);
  assert_int_equal(np, 3);
  assert_close(z[0].re, -3.0, 1e-14, 0.0);
  assert_close(p[0].re, -1.0, 1e-14, 0.0);
  assert_close(p[0].im, 2.0, 1e-14, 0.0);
  assert_close(p[2].re, -5.0, 1e-14, 0.0);
  assert_int_equal(deco_analysis_block_roots(l.ctx, l.m, 2, z, &nz, p, &np), DECO_EINVAL);
  assert_int_equal(deco_analysis_block_roots(l.ctx, l.m, 3, z, &nz, p, &np), DECO_OK);
  assert_int_equal(nz, 0);
  assert_int_equal(np, 1);
  done(&l);
}

/* 2001 decoupled states: refused before anything large is allocated. */
static void test_dense_limit(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_coo A;
  int n = DECO_DENSE_MAX + 1;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)n), DECO_OK);
  for (int i = 0; i < n; i++) {
    A.row[i] = A.col[i] = i;
    A.val[i] = -1.0 - i;
  }
  A.nnz = (size_t)n;
  deco_system *sys = deco_system_from_coo(ctx, &A, NULL, NULL, NULL, NULL);
  assert_non_null(sys);
  deco_root *p = calloc((size_t)n, sizeof *p);
  long before = deco_ctx_alloc_count(ctx);
  assert_int_equal(deco_analysis_poles(ctx, sys, p), DECO_ELIMIT);
  assert_int_equal((int)(deco_ctx_alloc_count(ctx) - before), 0);
  assert_non_null(strstr(deco_ctx_message(ctx), "2000"));
  free(p);
  deco_system_free(sys);
  deco_coo_clear(&A);
  deco_ctx_free(ctx);
}

/* Every allocation of the pole and block analyses fails in turn: ENOMEM,
 * nothing leaked (the ASan build checks), then success. */
static void test_alloc_failures(void **state) {
  (void)state;
  loaded l = load(AIRCRAFT);
  deco_root p[16], z[4];
  int nz, np, done_poles = 0, done_blocks = 0;
  for (long k = 1; k < 100 && !(done_poles && done_blocks); k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    int a = deco_analysis_poles(l.ctx, l.sys, p);
    deco_ctx_fail_after(l.ctx, 0);
    deco_ctx_fail_after(l.ctx, k);
    int b = deco_analysis_block_roots(l.ctx, l.m, 1, z, &nz, p, &np);
    deco_ctx_fail_after(l.ctx, 0);
    assert_true(a == DECO_OK || a == DECO_ENOMEM);
    assert_true(b == DECO_OK || b == DECO_ENOMEM);
    done_poles |= a == DECO_OK;
    done_blocks |= b == DECO_OK;
  }
  assert_true(done_poles && done_blocks);
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_eig_2x2),        cmocka_unit_test(test_roots),
      cmocka_unit_test(test_aircraft_poles), cmocka_unit_test(test_stability_classes),
      cmocka_unit_test(test_block_roots),    cmocka_unit_test(test_dense_limit),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
