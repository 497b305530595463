/* Extreme poles by ARPACK (src/analysis/arpack.c).
 *
 * The large case is a 3000-state system whose eigenvalues are known in
 * closed form: D block-diagonal with 100 real eigenvalues -0.2 - 0.019 j and
 * 1450 rotation blocks [[a, b], [-b, a]] (a = -1 - 0.001 k, b = 0.5 + 0.002 k,
 * eigenvalues a +- b i), made non-normal by the similarity A = S D S^-1 with
 * S = I + E, S^-1 = I - E: E has 0.5 from the first state of each
 * odd-numbered block to the first state of the block before, so E^2 = 0 and
 * E D E = 0 (E's rows are in odd blocks, its columns in even ones, and D
 * keeps blocks apart), and A = D + E D - D E exactly; 0.5 makes the products
 * exact, so A's entries carry at most one rounding each.  The largest
 * magnitudes are the last blocks' (|lambda_k|^2 = a^2 + b^2 grows with k),
 * the rightmost the first real ones.  The medium case (300 states, the
 * Arnoldi path) and the small one (the aircraft, the dense path) are checked
 * against deco_analysis_eig. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/lang.h"
#include "testutil.h"
#include "testmodel.h"

#define NREAL 100
#define NPAIR 1450
#define NBIG (NREAL + 2 * NPAIR)

static double real_ev(int j) {
  return -0.2 - 0.019 * j;
}

static deco_root pair_ev(int k) {
  deco_root r = {-1.0 - 0.001 * k, 0.5 + 0.002 * k};
  return r;
}

static int first_state(int b) {
  return b < NREAL ? b : NREAL + 2 * (b - NREAL);
}

static int block_size(int b) {
  return b < NREAL ? 1 : 2;
}

/* D's entry (r, c) of block b (0-based within the block). */
static double d_entry(int b, int r, int c, double first_real) {
  if (b < NREAL)
    return b == 0 ? first_real : real_ev(b);
  deco_root e = pair_ev(b - NREAL);
  return r == c ? e.re : r == 0 ? e.im : -e.im;
}

static void push(deco_coo *m, int r, int c, double v) {
  m->row[m->nnz] = r;
  m->col[m->nnz] = c;
  m->val[m->nnz++] = v;
}

/* The 3000-state system, with its rightmost real eigenvalue (block 0)
 * replaced by first_real. */
static deco_system *big_system(deco_ctx *ctx, double first_real) {
  deco_coo A;
  assert_int_equal(deco_coo_init(ctx, &A, NBIG, NBIG, 16 * (size_t)NBIG), DECO_OK);
  int nb = NREAL + NPAIR;
  for (int b = 0; b < nb; b++) {
    int f = first_state(b), s = block_size(b);
    for (int r = 0; r < s; r++)
      for (int c = 0; c < s; c++)
        push(&A, f + r, f + c, d_entry(b, r, c, first_real));
    if (b % 2 == 0)
      continue;
    /* E(i, j) = 0.5, i = f, j = the first state of block b - 1. */
    int pb = b - 1, j = first_state(pb), ps = block_size(pb);
    for (int k = 0; k < ps; k++) /* + (E D)(i, .) = 0.5 D(j, .) */
      push(&A, f, j + k, 0.5 * d_entry(pb, 0, k, first_real));
    for (int m = 0; m < s; m++) /* - (D E)(., j) = -0.5 D(., i) */
      push(&A, f + m, j, -0.5 * d_entry(b, m, 0, first_real));
  }
  deco_system *sys = deco_system_from_coo(ctx, &A, NULL, NULL, NULL, NULL);
  deco_coo_clear(&A);
  assert_non_null(sys);
  return sys;
}

static void assert_root(deco_root got, double re, double im, double scale, double rtol) {
  assert_close(got.re, re, 0.0, rtol * scale);
  assert_close(got.im, im, 0.0, rtol * scale);
}

static void test_closed_form(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys = big_system(ctx, real_ev(0));
  enum { NEV = 6 };
  deco_root out[2 * NEV + 2];
  size_t nout = 0;
  int complete = -1;
  int rc = deco_analysis_poles_extreme(ctx, sys, NEV, out, &nout, &complete);
  if (rc)
    print_error("%s\n", deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  assert_int_equal(complete, 1);
  /* Six rightmost (the reals -0.2 .. -0.295) and six of largest magnitude
   * (the pairs k = 1449, 1448, 1447), in the canonical order. */
  assert_int_equal((int)nout, 12);
  double rho = hypot(pair_ev(NPAIR - 1).re, pair_ev(NPAIR - 1).im);
  for (int j = 0; j < 6; j++)
    assert_root(out[j], real_ev(j), 0.0, fabs(real_ev(j)), 1e-8);
  for (int p = 0; p < 3; p++) {
    deco_root e = pair_ev(NPAIR - 3 + p);
    double m = hypot(e.re, e.im);
    assert_root(out[6 + 2 * p], e.re, e.im, m, 1e-8);
    assert_root(out[7 + 2 * p], e.re, -e.im, m, 1e-8);
  }
  assert_close(hypot(out[11].re, out[11].im), rho, 1e-8, 0.0);
  assert_int_equal(deco_analysis_stability(out, nout), DECO_STABLE);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* The spectral radius alone (the largest-magnitude run): the last pair's
 * |lambda| in closed form. */
static void test_spectral_radius(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys = big_system(ctx, real_ev(0));
  double rho = 0.0;
  int complete = -1;
  assert_int_equal(deco_analysis_spectral_radius(ctx, sys, &rho, &complete), DECO_OK);
  assert_int_equal(complete, 1);
  assert_close(rho, hypot(pair_ev(NPAIR - 1).re, pair_ev(NPAIR - 1).im), 1e-8, 0.0);
  assert_int_equal(deco_analysis_spectral_radius(ctx, sys, NULL, &complete), DECO_EINVAL);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* A pole at 0 (an integrator) and one at +0.05: the rightmost run works on
 * A + sigma I, so 0 converges like any other eigenvalue. */
static void test_marginal_and_unstable(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const double first[2] = {0.0, 0.05};
  const int want[2] = {DECO_MARGINAL, DECO_UNSTABLE};
  for (int t = 0; t < 2; t++) {
    deco_system *sys = big_system(ctx, first[t]);
    deco_root out[6];
    size_t nout = 0;
    int complete = -1;
    assert_int_equal(deco_analysis_poles_extreme(ctx, sys, 2, out, &nout, &complete), DECO_OK);
    assert_int_equal(complete, 1);
    assert_true(nout >= 4);
    assert_close(out[0].re, first[t], 0.0, 1e-9);
    assert_close(out[0].im, 0.0, 0.0, 0.0);
    assert_close(out[1].re, real_ev(1), 1e-8, 0.0);
    assert_int_equal(deco_analysis_stability(out, nout), want[t]);
    deco_system_free(sys);
  }
  deco_ctx_free(ctx);
}

/* Is r within tol of one of the n eigenvalues ev? */
static int among(deco_root r, const deco_root *ev, size_t n, double tol) {
  for (size_t i = 0; i < n; i++)
    if (hypot(r.re - ev[i].re, r.im - ev[i].im) <= tol)
      return 1;
  return 0;
}

/* Checks out (nout) against every eigenvalue ev (n): each is one of them,
 * the largest magnitude and the rightmost are there, and so are the nev
 * largest in magnitude as a count. */
static void check_against_dense(const deco_root *out, size_t nout, const deco_root *ev, size_t n,
                                int nev, double rtol) {
  double rho = 0.0, rmax = -INFINITY, got_rho = 0.0, got_rmax = -INFINITY;
  for (size_t i = 0; i < n; i++) {
    rho = fmax(rho, hypot(ev[i].re, ev[i].im));
    rmax = fmax(rmax, ev[i].re);
  }
  for (size_t i = 0; i < nout; i++) {
    if (!among(out[i], ev, n, rtol * rho))
      print_error("%.17g %+.17gj is not an eigenvalue\n", out[i].re, out[i].im);
    assert_true(among(out[i], ev, n, rtol * rho));
    got_rho = fmax(got_rho, hypot(out[i].re, out[i].im));
    got_rmax = fmax(got_rmax, out[i].re);
    if (i > 0) /* the canonical order */
      assert_true(out[i - 1].re > out[i].re ||
                  (out[i - 1].re == out[i].re && fabs(out[i - 1].im) <= fabs(out[i].im)));
  }
  assert_close(got_rho, rho, rtol, 0.0);
  assert_close(got_rmax, rmax, 0.0, rtol * rho);
  assert_true(nout >= (size_t)nev && nout <= 2 * (size_t)nev + 2);
}

/* 300 states (above 2 ncv, so the Arnoldi path): a deterministic random
 * sparse matrix, 8 entries a row uniform in [-1, 1] plus -1 on the
 * diagonal. */
static void test_medium_vs_dense(void **state) {
  (void)state;
  enum { N = 300, PER = 8, NEV = 5 };
  deco_ctx *ctx = deco_ctx_alloc();
  deco_coo A;
  assert_int_equal(deco_coo_init(ctx, &A, N, N, (size_t)N * (PER + 1)), DECO_OK);
  uint64_t s = 12345;
  for (int r = 0; r < N; r++) {
    push(&A, r, r, -1.0);
    for (int k = 0; k < PER; k++) {
      s = s * 6364136223846793005u + 1442695040888963407u;
      int c = (int)((s >> 33) % N);
      s = s * 6364136223846793005u + 1442695040888963407u;
      push(&A, r, c, (double)(s >> 11) * 0x1p-52 - 1.0);
    }
  }
  deco_system *sys = deco_system_from_coo(ctx, &A, NULL, NULL, NULL, NULL);
  assert_non_null(sys);
  deco_root *ev = calloc(N, sizeof *ev), out[2 * NEV + 2];
  assert_int_equal(deco_analysis_poles(ctx, sys, ev), DECO_OK);
  size_t nout = 0;
  int complete = -1;
  assert_int_equal(deco_analysis_poles_extreme(ctx, sys, NEV, out, &nout, &complete), DECO_OK);
  assert_int_equal(complete, 1);
  check_against_dense(out, nout, ev, N, NEV, 1e-8);
  free(ev);
  deco_system_free(sys);
  deco_coo_clear(&A);
  deco_ctx_free(ctx);
}

static const char AIRCRAFT[] =
    "let D = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291\n"
    "input fuel = step(1)\n"
    "block A11 = tf(5 (s^3 + 1.12 s^2 + 62.782 s + 25.32) / D, in = fuel)\n"
    "block A21 = tf(5 (0.002 s^2 - 0.2518 s - 0.1) / D, in = fuel)\n";

/* 8 states: the dense path, every value exact; with nev = 2 the fast pair
 * (largest magnitude) and the slow pair (rightmost), each pole once per
 * block it belongs to. */
static void test_small_dense_path(void **state) {
  (void)state;
  loaded l = load(AIRCRAFT);
  deco_root ev[8], out[6];
  assert_int_equal(deco_analysis_poles(l.ctx, l.sys, ev), DECO_OK);
  size_t nout = 0;
  int complete = -1;
  assert_int_equal(deco_analysis_poles_extreme(l.ctx, l.sys, 2, out, &nout, &complete), DECO_OK);
  assert_int_equal(complete, 1);
  assert_int_equal((int)nout, 4);
  /* ev is in the canonical order: the slow pairs first, the fast last. */
  assert_close(out[0].re, ev[0].re, 0.0, 0.0);
  assert_close(out[0].im, ev[0].im, 0.0, 0.0);
  assert_close(out[1].im, ev[1].im, 0.0, 0.0);
  assert_close(out[2].re, ev[4].re, 0.0, 0.0);
  assert_close(out[2].im, ev[4].im, 0.0, 0.0);
  assert_close(out[3].im, ev[5].im, 0.0, 0.0);
  /* nev beyond n: every pole, once. */
  deco_root all[2 * 20 + 2];
  assert_int_equal(deco_analysis_poles_extreme(l.ctx, l.sys, 20, all, &nout, &complete), DECO_OK);
  assert_int_equal((int)nout, 8);
  for (int i = 0; i < 8; i++) {
    assert_close(all[i].re, ev[i].re, 0.0, 0.0);
    assert_close(all[i].im, ev[i].im, 0.0, 0.0);
  }
  done(&l);
}

/* A diagonal 3000-state system: A = c I. */
static deco_system *scalar_system(deco_ctx *ctx, double c) {
  deco_coo A;
  assert_int_equal(deco_coo_init(ctx, &A, NBIG, NBIG, NBIG), DECO_OK);
  for (int i = 0; i < NBIG; i++)
    push(&A, i, i, c);
  deco_system *sys = deco_system_from_coo(ctx, &A, NULL, NULL, NULL, NULL);
  deco_coo_clear(&A);
  assert_non_null(sys);
  return sys;
}

/* A = 0 (integrators only): min(nev, n) poles at 0 without ARPACK, which
 * cannot start on it.  A = -I: every value found is -1 (the rightmost run
 * works on A + sigma I with sigma = 2, never the zero matrix). */
static void test_scalar_matrices(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_root out[10];
  size_t nout = 0;
  int complete = -1;
  deco_system *sys = scalar_system(ctx, 0.0);
  assert_int_equal(deco_analysis_poles_extreme(ctx, sys, 4, out, &nout, &complete), DECO_OK);
  assert_int_equal((int)nout, 4);
  assert_int_equal(complete, 1);
  for (size_t i = 0; i < nout; i++)
    assert_true(out[i].re == 0.0 && out[i].im == 0.0);
  assert_int_equal(deco_analysis_stability(out, nout), DECO_MARGINAL);
  deco_system_free(sys);
  sys = scalar_system(ctx, -1.0);
  int rc = deco_analysis_poles_extreme(ctx, sys, 4, out, &nout, &complete);
  if (rc)
    print_error("%s\n", deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  assert_true(nout >= 1);
  for (size_t i = 0; i < nout; i++) {
    assert_close(out[i].re, -1.0, 1e-12, 0.0);
    assert_close(out[i].im, 0.0, 0.0, 1e-12);
  }
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* Bad arguments; every allocation fails in turn: ENOMEM and nothing leaked
 * (the ASan build checks), then the same result as without faults. */
static void test_failures(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys = big_system(ctx, real_ev(0));
  deco_root out[6], ref[6];
  size_t nout = 0, nref = 0;
  int complete = 0;
  assert_int_equal(deco_analysis_poles_extreme(ctx, sys, 0, out, &nout, &complete), DECO_EINVAL);
  assert_int_equal(deco_analysis_poles_extreme(ctx, sys, 2, NULL, &nout, &complete), DECO_EINVAL);
  deco_ctx_clear(ctx);
  assert_int_equal(deco_analysis_poles_extreme(ctx, sys, 2, ref, &nref, &complete), DECO_OK);
  int ok = 0;
  long k;
  for (k = 1; k < 50 && !ok; k++) {
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, k);
    int rc = deco_analysis_poles_extreme(ctx, sys, 2, out, &nout, &complete);
    deco_ctx_fail_after(ctx, 0);
    if (rc == DECO_OK)
      ok = 1;
    else
      assert_int_equal(rc, DECO_ENOMEM);
  }
  assert_true(ok);
  assert_true(k > 2); /* at least one allocation failed on the way */
  /* Deterministic: the same start vector, the same values to the bit. */
  assert_int_equal((int)nout, (int)nref);
  assert_memory_equal(out, ref, nout * sizeof *out);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_closed_form),     cmocka_unit_test(test_spectral_radius),
      cmocka_unit_test(test_marginal_and_unstable),
      cmocka_unit_test(test_medium_vs_dense), cmocka_unit_test(test_small_dense_path),
      cmocka_unit_test(test_scalar_matrices), cmocka_unit_test(test_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
