/* The SLICOT wrappers (src/analysis/slicot.c): minimal realisations, hidden
 * modes, invariant and transmission zeros.  References are closed forms:
 * systems built in modal form with known uncontrollable and unobservable
 * modes and zeros, then hidden by a similarity T = H S (H a Householder
 * reflection, S a diagonal scaling, so T^-1 = S^-1 H exactly in exact
 * arithmetic and to a few ulps here).  A fault-injection loop fails each
 * allocation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <complex.h>
#include <string.h>

#include "decosim/analysis.h"
#include "testmodel.h"
#include "testutil.h"

#define NMAX 4

/* T = H S and its inverse for an n-state basis change, H = I - 2 v v' / v'v. */
static void similarity(int n, const double *v, const double *sc, double *T, double *Ti) {
  double vv = 0.0;
  for (int i = 0; i < n; i++)
    vv += v[i] * v[i];
  for (int j = 0; j < n; j++)
    for (int i = 0; i < n; i++) {
      double h = (i == j) - 2.0 * v[i] * v[j] / vv;
      T[j * n + i] = h * sc[j];  /* (H S)_ij = H_ij s_j */
      Ti[j * n + i] = h / sc[i]; /* (S^-1 H)_ij = H_ij / s_i */
    }
}

/* A = T A0 T^-1, B = T B0, C = C0 T^-1 (column-major, n states). */
static void transform(int n, int m, int p, const double *T, const double *Ti, const double *A0,
                      const double *B0, const double *C0, double *A, double *B, double *C) {
  double W[NMAX * NMAX];
  for (int j = 0; j < n; j++)
    for (int i = 0; i < n; i++) {
      double s = 0.0;
      for (int k = 0; k < n; k++)
        s += A0[k * n + i] * Ti[j * n + k];
      W[j * n + i] = s; /* A0 T^-1 */
    }
  for (int j = 0; j < n; j++)
    for (int i = 0; i < n; i++) {
      double s = 0.0;
      for (int k = 0; k < n; k++)
        s += T[k * n + i] * W[j * n + k];
      A[j * n + i] = s;
    }
  for (int j = 0; j < m; j++)
    for (int i = 0; i < n; i++) {
      double s = 0.0;
      for (int k = 0; k < n; k++)
        s += T[k * n + i] * B0[j * n + k];
      B[j * n + i] = s;
    }
  for (int j = 0; j < n; j++)
    for (int i = 0; i < p; i++) {
      double s = 0.0;
      for (int k = 0; k < n; k++)
        s += C0[k * p + i] * Ti[j * n + k];
      C[j * p + i] = s;
    }
}

/* G(s) = C (s I - A)^-1 B of a single-input single-output system of n <= NMAX
 * states, by Gaussian elimination with partial pivoting in complex. */
static double complex siso_eval(int n, const double *A, const double *B, const double *C,
                                double complex s) {
  double complex M[NMAX][NMAX + 1];
  for (int i = 0; i < n; i++) {
    for (int j = 0; j < n; j++)
      M[i][j] = (i == j ? s : 0.0) - A[j * n + i];
    M[i][n] = B[i];
  }
  for (int k = 0; k < n; k++) {
    int piv = k;
    for (int i = k + 1; i < n; i++)
      if (cabs(M[i][k]) > cabs(M[piv][k]))
        piv = i;
    for (int j = 0; j <= n; j++) {
      double complex t = M[k][j];
      M[k][j] = M[piv][j];
      M[piv][j] = t;
    }
    for (int i = k + 1; i < n; i++) {
      double complex f = M[i][k] / M[k][k];
      for (int j = k; j <= n; j++)
        M[i][j] -= f * M[k][j];
    }
  }
  double complex x[NMAX], g = 0.0;
  for (int i = n - 1; i >= 0; i--) {
    double complex r = M[i][n];
    for (int j = i + 1; j < n; j++)
      r -= M[i][j] * x[j];
    x[i] = r / M[i][i];
  }
  for (int i = 0; i < n; i++)
    g += C[i] * x[i];
  return g;
}

/* diag(-1, -2, -3) with B0 = [1; 0; 1] (-2 not reached) and C0 = [1 1 0]
 * (-3 not seen): G(s) = 1/(s + 1), hidden in a general basis. */
static void three_state(double *A, double *B, double *C) {
  const double A0[9] = {-1, 0, 0, 0, -2, 0, 0, 0, -3};
  const double B0[3] = {1, 0, 1}, C0[3] = {1, 1, 0};
  const double v[3] = {0.3, -0.7, 0.55}, sc[3] = {1.0, 2.5, 0.4};
  double T[9], Ti[9];
  similarity(3, v, sc, T, Ti);
  transform(3, 1, 1, T, Ti, A0, B0, C0, A, B, C);
}

static const double complex POINTS[5] = {0.0, 0.5, 2.0, 1.0 + 1.0 * I, -0.25 + 3.0 * I};

static void test_minreal_three_states(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double A[9], B[3], C[3], A1[9], B1[3], C1[3];
  three_state(A, B, C);
  memcpy(A1, A, sizeof A);
  memcpy(B1, B, sizeof B);
  memcpy(C1, C, sizeof C);
  int nr = -1;
  assert_int_equal(deco_ss_minreal(ctx, 3, 1, 1, A1, B1, C1, 0.0, &nr), DECO_OK);
  assert_int_equal(nr, 1);
  assert_close(A1[0], -1.0, 1e-12, 1e-12);
  for (int k = 0; k < 5; k++) {
    double complex s = POINTS[k], ref = 1.0 / (s + 1.0);
    double complex full = siso_eval(3, A, B, C, s), red = siso_eval(1, A1, B1, C1, s);
    /* The transformed system itself is 1/(s + 1), and so is its reduction. */
    assert_close(creal(full), creal(ref), 1e-12, 1e-12);
    assert_close(cimag(full), cimag(ref), 1e-12, 1e-12);
    assert_close(creal(red), creal(ref), 1e-12, 1e-12);
    assert_close(cimag(red), cimag(ref), 1e-12, 1e-12);
  }
  deco_ctx_free(ctx);
}

static void test_hidden_modes_three_states(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double A[9], B[3], C[3];
  three_state(A, B, C);
  deco_root unc[3], unobs[3];
  int nu = -1, no = -1;
  assert_int_equal(deco_ss_hidden_modes(ctx, 3, 1, 1, A, B, C, 0.0, unc, &nu, unobs, &no), DECO_OK);
  assert_int_equal(nu, 1);
  assert_int_equal(no, 1);
  assert_close(unc[0].re, -2.0, 1e-12, 1e-12);
  assert_close(unc[0].im, 0.0, 0.0, 1e-12);
  assert_close(unobs[0].re, -3.0, 1e-12, 1e-12);
  /* No inputs: every mode is uncontrollable; no outputs: unobservable. */
  assert_int_equal(deco_ss_hidden_modes(ctx, 3, 0, 1, A, NULL, C, 0.0, unc, &nu, unobs, &no),
                   DECO_OK);
  assert_int_equal(nu, 3);
  assert_close(unc[0].re, -1.0, 1e-12, 1e-12);
  assert_close(unc[2].re, -3.0, 1e-12, 1e-12);
  assert_int_equal(deco_ss_hidden_modes(ctx, 3, 1, 0, A, B, NULL, 0.0, unc, &nu, unobs, &no),
                   DECO_OK);
  assert_int_equal(no, 3);
  deco_ctx_free(ctx);
}

/* (s + 3)/((s + 1)(s + 2)): companion form A0 = [0 1; -2 -3], B0 = [0; 1],
 * C0 = [3 1], in a non-canonical basis: the transmission zero is -3. */
static void test_siso_zero(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const double A0[4] = {0, -2, 1, -3}, B0[2] = {0, 1}, C0[2] = {3, 1};
  const double v[2] = {0.8, -0.35}, sc[2] = {3.0, 0.2};
  double T[4], Ti[4], A[4], B[2], C[2], D = 0.0;
  similarity(2, v, sc, T, Ti);
  transform(2, 1, 1, T, Ti, A0, B0, C0, A, B, C);
  deco_root z[2];
  int nz = -1;
  assert_int_equal(deco_ss_transmission_zeros(ctx, 2, 1, 1, A, B, C, &D, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 1);
  assert_close(z[0].re, -3.0, 1e-12, 1e-12);
  assert_close(z[0].im, 0.0, 0.0, 1e-12);
  /* With a feed-through D = 1: G = 1 + (s + 3)/(s^2 + 3 s + 2) =
   * (s^2 + 4 s + 5)/(...), zeros -2 +- 1j. */
  D = 1.0;
  assert_int_equal(deco_ss_transmission_zeros(ctx, 2, 1, 1, A, B, C, &D, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 2);
  assert_close(z[0].re, -2.0, 1e-12, 1e-12);
  assert_close(z[0].im, 1.0, 1e-12, 1e-12);
  assert_close(z[1].im, -1.0, 1e-12, 1e-12);
  deco_ctx_free(ctx);
}

/* G = [1/(s+1) 1/(s+2); 1/(s+1) 2/(s+1)], realised minimally with three
 * states: det G = (s + 3)/((s + 1)^2 (s + 2)), McMillan degree 3, so the one
 * transmission zero is -3. */
static void test_mimo_zero(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const double A0[9] = {-1, 0, 0, 0, -2, 0, 0, 0, -1};
  const double B0[6] = {1, 0, 0, 0, 1, 1}; /* columns [1 0 0]', [0 1 1]' */
  const double C0[6] = {1, 1, 1, 0, 0, 2}; /* rows [1 1 0], [1 0 2] */
  const double v[3] = {-0.4, 0.9, 0.25}, sc[3] = {0.5, 1.5, 4.0};
  double T[9], Ti[9], A[9], B[6], C[6], D[4] = {0, 0, 0, 0};
  similarity(3, v, sc, T, Ti);
  transform(3, 2, 2, T, Ti, A0, B0, C0, A, B, C);
  deco_root z[3];
  int nz = -1;
  assert_int_equal(deco_ss_invariant_zeros(ctx, 3, 2, 2, A, B, C, D, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 1);
  assert_close(z[0].re, -3.0, 1e-12, 1e-12);
  assert_int_equal(deco_ss_transmission_zeros(ctx, 3, 2, 2, A, B, C, D, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 1);
  assert_close(z[0].re, -3.0, 1e-12, 1e-12);
  /* The three-state system with its hidden modes: as invariant zeros they
   * come back (-2 and -3 decouple), as transmission zeros they do not. */
  double a[9], b[3], c[3], d = 0.0;
  three_state(a, b, c);
  assert_int_equal(deco_ss_invariant_zeros(ctx, 3, 1, 1, a, b, c, &d, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 2);
  assert_close(z[0].re, -2.0, 1e-12, 1e-12);
  assert_close(z[1].re, -3.0, 1e-12, 1e-12);
  assert_int_equal(deco_ss_transmission_zeros(ctx, 3, 1, 1, a, b, c, &d, 0.0, z, &nz), DECO_OK);
  assert_int_equal(nz, 0);
  deco_ctx_free(ctx);
}

static void test_bad_sizes(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double a[1] = {-1}, b[1] = {1}, c[1] = {1};
  int nr = 0;
  assert_int_equal(deco_ss_minreal(ctx, -1, 1, 1, a, b, c, 0.0, &nr), DECO_EINVAL);
  assert_int_equal(deco_ss_minreal(ctx, 1, 1, 1, NULL, b, c, 0.0, &nr), DECO_EINVAL);
  assert_int_equal(deco_ss_minreal(ctx, DECO_DENSE_MAX + 1, 1, 1, a, b, c, 0.0, &nr), DECO_ELIMIT);
  assert_int_equal(deco_ss_minreal(ctx, 0, 1, 1, a, b, c, 0.0, &nr), DECO_OK);
  assert_int_equal(nr, 0);
  deco_ctx_free(ctx);
}

/* Every allocation fails in turn: DECO_ENOMEM and nothing leaked (the
 * sanitizer build checks), then success. */
static void test_alloc_failures(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double A[9], B[3], C[3], d = 0.0;
  three_state(A, B, C);
  deco_root u[3], o[3];
  int nu, no, nz, done = 0;
  for (long k = 1; k < 50 && !done; k++) {
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, k);
    int a = deco_ss_hidden_modes(ctx, 3, 1, 1, A, B, C, 0.0, u, &nu, o, &no);
    deco_ctx_fail_after(ctx, 0);
    deco_ctx_fail_after(ctx, k);
    int b = deco_ss_transmission_zeros(ctx, 3, 1, 1, A, B, C, &d, 0.0, u, &nz);
    deco_ctx_fail_after(ctx, 0);
    assert_true(a == DECO_OK || a == DECO_ENOMEM);
    assert_true(b == DECO_OK || b == DECO_ENOMEM);
    done = a == DECO_OK && b == DECO_OK;
  }
  assert_true(done);
  deco_ctx_free(ctx);
}

/* examples/cancel.deco's loop: T = L / (1 + L) as written keeps s^2 (s + 1),
 * so 6 states, 3 unobservable (0, 0, -1), a minimal order of 3 whose poles
 * are the roots of s^3 + s^2 + 2 s + 1 (mpmath: -0.56984029099805326591,
 * -0.21507985450097336704 +- 1.3071412786820454805j). */
static const char CANCEL[] = "let C = 2 + 1/s\n"
                             "let P = 1/(s (s + 1))\n"
                             "let L = C P\n"
                             "input r = step(1)\n"
                             "block T = tf(L / (1 + L), in = r)\n"
                             "output y = T\n";

static void test_system_hidden(void **state) {
  (void)state;
  loaded l = load(CANCEL);
  deco_root u[6], o[6], mp[6], bu[6], bo[6];
  int nu, no, nr, nbu, nbo;
  assert_int_equal(deco_analysis_hidden(l.ctx, l.sys, u, &nu, o, &no, mp, &nr, NULL, NULL),
                   DECO_OK);
  assert_int_equal(nr, 3);
  assert_int_equal(no, 3);
  assert_close(mp[0].re, -0.21507985450097336704, 1e-12, 1e-12);
  assert_close(mp[0].im, 1.3071412786820454805, 1e-12, 1e-12);
  assert_close(mp[2].re, -0.56984029099805326591, 1e-10, 1e-10);
  assert_int_equal(deco_analysis_stability(mp, 3), DECO_STABLE);
  /* The block alone, in its companion form: the same three, unobservable. */
  assert_int_equal(deco_analysis_block_hidden(l.ctx, l.m, 0, bu, &nbu, bo, &nbo), DECO_OK);
  assert_int_equal(nbu, 0);
  assert_int_equal(nbo, 3);
  assert_close(bo[2].re, -1.0, 1e-6, 1e-6);
  assert_close(bo[0].re, 0.0, 0.0, 1e-6);
  for (long k = 1; k < 60; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    int a = deco_analysis_hidden(l.ctx, l.sys, u, &nu, o, &no, mp, &nr, NULL, NULL);
    deco_ctx_fail_after(l.ctx, 0);
    assert_true(a == DECO_OK || a == DECO_ENOMEM);
    if (a == DECO_OK)
      break;
  }
  done(&l);
}

/* The PID loop of examples/pid_error.deco: e is the integrator's input. */
static const char PID[] = "input r = step(1)\n"
                          "block e = sum(r - plant)\n"
                          "block C = tf(2 + 1/s + 0.5 s/(0.05 s + 1), in = e)\n"
                          "block plant = tf(1.5/(4 s + 1), in = C)\n"
                          "output y = plant\n"
                          "output e = e\n";

static void test_structural_zero(void **state) {
  (void)state;
  loaded l = load(PID);
  double G[2];
  int note[2];
  char why[2 * DECO_DC_WHY_LEN];
  assert_int_equal(deco_analysis_dc_gain(l.ctx, l.sys, G, note), DECO_OK);
  assert_int_equal(deco_analysis_dc_structural(l.ctx, l.m, l.sys, G, note, why), DECO_OK);
  assert_int_equal(note[1], DECO_DC_STRUCTURAL);
  assert_true(G[1] == 0.0);
  assert_string_equal(why + DECO_DC_WHY_LEN,
                      "0 exactly: the input of integrator C at steady state");
  assert_int_equal(note[0], DECO_DC_OK);
  assert_string_equal(why, "");
  assert_close(G[0], 1.0, 1e-12, 0.0);
  /* Step information per pair: y from r settles at 1. */
  deco_step_info si[2];
  assert_int_equal(deco_analysis_step_info_pairs(l.ctx, l.sys, 20.0, si), DECO_OK);
  assert_true(si[0].available && si[1].available);
  assert_close(si[0].steady_state, 1.0, 1e-12, 0.0);
  for (long k = 1; k < 200; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    int a = deco_analysis_dc_structural(l.ctx, l.m, l.sys, G, note, why);
    deco_ctx_fail_after(l.ctx, 0);
    deco_ctx_fail_after(l.ctx, k);
    int b = deco_analysis_step_info_pairs(l.ctx, l.sys, 20.0, si);
    deco_ctx_fail_after(l.ctx, 0);
    assert_true(a == DECO_OK || a == DECO_ENOMEM);
    assert_true(b == DECO_OK || b == DECO_ENOMEM);
    if (a == DECO_OK && b == DECO_OK)
      break;
  }
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_minreal_three_states),
      cmocka_unit_test(test_hidden_modes_three_states),
      cmocka_unit_test(test_siso_zero),
      cmocka_unit_test(test_mimo_zero),
      cmocka_unit_test(test_bad_sizes),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_system_hidden),
      cmocka_unit_test(test_structural_zero),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
