/* The matrix exponential (Higham 2005 scaling and squaring) against closed
 * forms, against scipy/mpmath values committed with their script
 * (tests/data/num_expm_ref.py), and against the identity e^A e^A = e^{2A}. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "testutil.h"

#include "decosim/dense.h"

#define NMAX 8

typedef struct {
  deco_ctx *ctx;
  double work[8 * NMAX * NMAX];
  int iwork[NMAX];
} fixture;

static int setup(void **state) {
  fixture *f = calloc(1, sizeof *f);
  f->ctx = deco_ctx_alloc();
  assert_true(deco_expm_work_size(NMAX) <= sizeof f->work / sizeof f->work[0]);
  assert_true(deco_expm_iwork_size(NMAX) <= NMAX);
  *state = f;
  return 0;
}

static int teardown(void **state) {
  fixture *f = *state;
  deco_ctx_free(f->ctx);
  free(f);
  return 0;
}

static void expm_ok(fixture *f, int n, const double *a, double t, double *e) {
  long before = deco_ctx_alloc_count(f->ctx);
  assert_int_equal(deco_expm(f->ctx, n, a, t, e, f->work, f->iwork), DECO_OK);
  assert_int_equal(deco_ctx_alloc_count(f->ctx), before); /* never allocates */
}

static void test_zero_and_time_zero(void **state) {
  fixture *f = *state;
  double a[4] = {1, 2, 3, 4}, e[4];
  expm_ok(f, 2, a, 0.0, e);
  assert_close(e[0], 1, 0, 0);
  assert_close(e[1], 0, 0, 0);
  assert_close(e[2], 0, 0, 0);
  assert_close(e[3], 1, 0, 0);
  assert_int_equal(deco_expm(f->ctx, 0, NULL, 1.0, NULL, NULL, NULL), DECO_OK);
}

/* Diagonal entries chosen to land in every branch: below theta3, theta5,
 * theta7, theta9, theta13 and well above (scaled). */
static void test_diagonal(void **state) {
  fixture *f = *state;
  const double d[] = {0.01, -0.2, 0.9, -2.0, 5.0, -7.5, 30.0, -60.0};
  for (size_t k = 0; k < sizeof d / sizeof d[0]; k++) {
    double a[9] = {0}, e[9];
    a[0] = d[k];
    a[4] = d[k] / 2;
    a[8] = -d[k] / 3;
    expm_ok(f, 3, a, 1.0, e);
    /* exp(d) has condition |d|; each of the s squarings doubles the relative
     * error of r_13, so allow a few ulps times |d|. */
    double rtol = 4e-15 * fmax(1.0, fabs(d[k]));
    assert_close(e[0], exp(d[k]), rtol, 0);
    assert_close(e[4], exp(d[k] / 2), rtol, 0);
    assert_close(e[8], exp(-d[k] / 3), rtol, 0);
    for (int i = 0; i < 9; i++)
      if (i % 4)
        assert_close(e[i], 0.0, 0, 0);
  }
}

/* Jordan block J = lambda I + N with N nilpotent (N^4 = 0):
 * e^{tJ} = e^{lambda t} (I + tN + t^2 N^2 / 2 + t^3 N^3 / 6). */
static void test_jordan(void **state) {
  fixture *f = *state;
  const double lambdas[] = {0.0, -0.5, 1.5};
  const double times[] = {0.003, 0.7, 4.0};
  for (int l = 0; l < 3; l++)
    for (int k = 0; k < 3; k++) {
      double a[16] = {0}, e[16], t = times[k], lam = lambdas[l];
      for (int i = 0; i < 4; i++)
        a[i + 4 * i] = lam;
      for (int i = 0; i < 3; i++)
        a[i + 4 * (i + 1)] = 1.0; /* superdiagonal */
      expm_ok(f, 4, a, t, e);
      double c[4] = {1, t, t * t / 2, t * t * t / 6}, g = exp(lam * t);
      for (int j = 0; j < 4; j++)
        for (int i = 0; i < 4; i++) {
          double want = j >= i ? g * c[j - i] : 0.0;
          assert_close(e[i + 4 * j], want, 1e-14, 1e-15 * g);
        }
    }
}

/* [[0 w], [-w 0]]: e^{tA} = [[cos wt, sin wt], [-sin wt, cos wt]]. */
static void test_rotation(void **state) {
  fixture *f = *state;
  const double w = 2.0 * 3.14159265358979323846 * 1.5;
  const double times[] = {1e-3, 0.1, 1.0, 3.3};
  for (int k = 0; k < 4; k++) {
    double a[4] = {0, -w, w, 0}, e[4], t = times[k];
    expm_ok(f, 2, a, t, e);
    assert_close(e[0], cos(w * t), 0, 1e-14);
    assert_close(e[1], -sin(w * t), 0, 1e-14);
    assert_close(e[2], sin(w * t), 0, 1e-14);
    assert_close(e[3], cos(w * t), 0, 1e-14);
  }
}

/* [[-1 1], [0 -2]] (eigenvalues -1, -2):
 * e^{tA} = [[e^-t, e^-t - e^-2t], [0, e^-2t]]. */
static void test_distinct_real(void **state) {
  fixture *f = *state;
  const double times[] = {0.01, 1.0, 10.0};
  for (int k = 0; k < 3; k++) {
    double a[4] = {-1, 0, 1, -2}, e[4], t = times[k];
    expm_ok(f, 2, a, t, e);
    double rtol = 4e-15 * fmax(1.0, 2 * t); /* condition of e^{-2t} is 2t */
    assert_close(e[0], exp(-t), rtol, 0);
    assert_close(e[1], 0.0, 0, 0);
    assert_close(e[2], -exp(-t) * expm1(-t), rtol, 0); /* e^-t - e^-2t without cancellation */
    assert_close(e[3], exp(-2 * t), rtol, 0);
  }
}

/* t = 100 on a stable, lightly damped oscillator [[-s w], [-w -s]]:
 * e^{tA} = e^{-st} [[cos wt, sin wt], [-sin wt, cos wt]]; ||tA|| = 501, so
 * the result comes from 7 squarings. */
static void test_large_norm(void **state) {
  fixture *f = *state;
  const double s = 0.05, w = 5.0, t = 100.0;
  double a[4] = {-s, -w, w, -s}, e[4];
  expm_ok(f, 2, a, t, e);
  double g = exp(-s * t);
  assert_close(e[0], g * cos(w * t), 0, 1e-12 * g);
  assert_close(e[1], -g * sin(w * t), 0, 1e-12 * g);
  assert_close(e[2], g * sin(w * t), 0, 1e-12 * g);
  assert_close(e[3], g * cos(w * t), 0, 1e-12 * g);
  /* and a stiff stable diagonal-plus-coupling case: [[-1 1], [0 -2]], t = 100 */
  double b[4] = {-1, 0, 1, -2};
  expm_ok(f, 2, b, t, e);
  assert_close(e[0], exp(-t), 1e-12, 0);
  assert_close(e[2], exp(-t) - exp(-2 * t), 1e-12, 0);
  assert_close(e[3], exp(-2 * t), 1e-12, 0);
}

/* Reads the committed scipy/mpmath values and compares every entry. */
static void test_scipy_reference(void **state) {
  fixture *f = *state;
  FILE *fp = fopen(DECO_TEST_DATA "/num_expm_ref.txt", "r");
  assert_non_null(fp);
  char name[64];
  int cases = 0;
  while (fscanf(fp, " case %63s", name) == 1) {
    double a[36], ref[36], at[36], e[36];
    for (int i = 0; i < 36; i++)
      assert_int_equal(fscanf(fp, "%lf", &a[i]), 1);
    for (int i = 0; i < 36; i++)
      assert_int_equal(fscanf(fp, "%lf", &ref[i]), 1);
    for (int i = 0; i < 6; i++) /* the file is row-major */
      for (int j = 0; j < 6; j++)
        at[i + 6 * j] = a[6 * i + j];
    expm_ok(f, 6, at, 1.0, e);
    double peak = 0;
    for (int i = 0; i < 36; i++)
      peak = fmax(peak, fabs(ref[i]));
    for (int i = 0; i < 6; i++)
      for (int j = 0; j < 6; j++)
        assert_close(e[i + 6 * j], ref[6 * i + j], 0, 1e-14 * peak);
    cases++;
  }
  fclose(fp);
  assert_int_equal(cases, 3);
}

/* e^{A} e^{A} = e^{2A} for a random non-normal 6x6 at several scales. */
static void test_semigroup(void **state) {
  fixture *f = *state;
  unsigned long seed = 12345;
  double a[36];
  for (int i = 0; i < 36; i++) {
    seed = seed * 6364136223846793005UL + 1442695040888963407UL;
    a[i] = (double)(seed >> 11) / 9007199254740992.0 - 0.5;
  }
  const double scales[] = {0.01, 0.3, 1.0, 4.0};
  for (int k = 0; k < 4; k++) {
    double e1[36], e2[36], p[36];
    expm_ok(f, 6, a, scales[k], e1);
    expm_ok(f, 6, a, 2 * scales[k], e2);
    deco_gemm(6, 6, 6, e1, e1, p);
    double peak = 0;
    for (int i = 0; i < 36; i++)
      peak = fmax(peak, fabs(e2[i]));
    for (int i = 0; i < 36; i++)
      assert_close(p[i], e2[i], 0, 1e-13 * peak);
  }
}

static void test_non_finite(void **state) {
  fixture *f = *state;
  double a[4] = {1, NAN, 0, 1}, e[4];
  assert_int_equal(deco_expm(f->ctx, 2, a, 1.0, e, f->work, f->iwork), DECO_EVALUE);
  double b[4] = {1, 0, 0, 1};
  assert_int_equal(deco_expm(f->ctx, 2, b, INFINITY, e, f->work, f->iwork), DECO_EVALUE);
  /* e^{1000} overflows a double */
  assert_int_equal(deco_expm(f->ctx, 2, b, 1000.0, e, f->work, f->iwork), DECO_EVALUE);
  assert_non_null(strstr(deco_ctx_message(f->ctx), "overflow"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_zero_and_time_zero, setup, teardown),
      cmocka_unit_test_setup_teardown(test_diagonal, setup, teardown),
      cmocka_unit_test_setup_teardown(test_jordan, setup, teardown),
      cmocka_unit_test_setup_teardown(test_rotation, setup, teardown),
      cmocka_unit_test_setup_teardown(test_distinct_real, setup, teardown),
      cmocka_unit_test_setup_teardown(test_large_norm, setup, teardown),
      cmocka_unit_test_setup_teardown(test_scipy_reference, setup, teardown),
      cmocka_unit_test_setup_teardown(test_semigroup, setup, teardown),
      cmocka_unit_test_setup_teardown(test_non_finite, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
