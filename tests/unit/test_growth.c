/* The growth factor of one step (deco_stepper_type_growth, in
 * src/integrate/stability.c) against closed forms: euler |1 + z|, heun
 * |1 + z + z^2/2|, rk4 |1 + z + z^2/2 + z^3/6 + z^4/24|, backward Euler
 * 1 / |1 - z|, the trapezoid |(1 + z/2) / (1 - z/2)|, exact e^{Re z}; the
 * ends of the real-axis intervals, where the growth is 1 (euler and heun -2,
 * rk4 -2.785293563405282 from tests/data/num_stable_steps.txt, ab2 -1, ab3
 * -6/11); the Adams-Bashforth roots against the quadratic formula; and the
 * largest stable step of deco_stepper_type_stable_step, at which the growth
 * of the limiting pole is 1 and just above which it exceeds 1. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <complex.h>
#include <math.h>

#include "decosim/integrate.h"
#include "testutil.h"

#define RK4_REAL 2.7852935634052816235

static double growth(const char *method, double re, double im) {
  deco_ctx *ctx = deco_ctx_alloc();
  const deco_stepper_type *t = deco_stepper_type_lookup(method);
  assert_non_null(t);
  deco_root z = {re, im};
  double g = -1.0;
  int rc = deco_stepper_type_growth(ctx, t, &z, 1, &g);
  if (rc)
    print_error("%s: %s\n", method, deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  deco_ctx_free(ctx);
  return g;
}

static const double pts[][2] = {{-1, 0},  {-2, 0},      {0.5, 0.5}, {-0.3, 2},
                                {-3, -1}, {-1e-3, 0.2}, {0, 2.5},   {-10, 10}};
#define NPTS (sizeof pts / sizeof pts[0])

static void test_closed_forms(void **state) {
  (void)state;
  for (size_t i = 0; i < NPTS; i++) {
    double complex z = pts[i][0] + pts[i][1] * I;
    double complex rk4 = 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
    assert_close(growth("euler", pts[i][0], pts[i][1]), cabs(1.0 + z), 1e-14, 0.0);
    assert_close(growth("heun", pts[i][0], pts[i][1]), cabs(1.0 + z + z * z / 2.0), 1e-14, 0.0);
    assert_close(growth("rk4", pts[i][0], pts[i][1]), cabs(rk4), 1e-13, 0.0);
    assert_close(growth("backward-euler", pts[i][0], pts[i][1]), 1.0 / cabs(1.0 - z), 1e-14, 0.0);
    assert_close(growth("trapezoid", pts[i][0], pts[i][1]), cabs((1.0 + z / 2.0) / (1.0 - z / 2.0)),
                 1e-14, 0.0);
    assert_close(growth("exact", pts[i][0], pts[i][1]), exp(pts[i][0]), 1e-15, 0.0);
    assert_close(growth("taylor", pts[i][0], pts[i][1]), exp(pts[i][0]), 1e-15, 0.0);
  }
}

/* ab2: zeta^2 - (1 + 3z/2) zeta + z/2 = 0; the larger root modulus by the
 * quadratic formula (both roots checked, since the principal one need not be
 * the larger). */
static void test_ab2_roots(void **state) {
  (void)state;
  for (size_t i = 0; i < NPTS; i++) {
    double complex z = pts[i][0] + pts[i][1] * I;
    double complex b = -(1.0 + 1.5 * z), c = 0.5 * z, d = csqrt(b * b - 4.0 * c);
    double want = fmax(cabs((-b + d) / 2.0), cabs((-b - d) / 2.0));
    assert_close(growth("ab2", pts[i][0], pts[i][1]), want, 1e-12, 0.0);
  }
}

static void test_real_boundaries(void **state) {
  (void)state;
  assert_close(growth("euler", -2.0, 0.0), 1.0, 1e-15, 0.0);
  assert_close(growth("heun", -2.0, 0.0), 1.0, 1e-15, 0.0);
  assert_close(growth("rk4", -RK4_REAL, 0.0), 1.0, 1e-14, 0.0);
  assert_close(growth("ab2", -1.0, 0.0), 1.0, 1e-12, 0.0);
  assert_close(growth("ab3", -6.0 / 11.0, 0.0), 1.0, 1e-12, 0.0);
  /* Inside just before, outside just after. */
  const char *m[] = {"euler", "heun", "rk4", "ab2", "ab3"};
  double x[] = {2.0, 2.0, RK4_REAL, 1.0, 6.0 / 11.0};
  for (int k = 0; k < 5; k++) {
    assert_true(growth(m[k], -0.99 * x[k], 0.0) < 1.0);
    assert_true(growth(m[k], -1.01 * x[k], 0.0) > 1.0);
    assert_true(growth(m[k], -0.5 * x[k], 0.0) < 1.0);
  }
  /* The A-stable methods on the imaginary axis: exactly 1 (trapezoid), below
   * (backward Euler); the exact propagator 1. */
  assert_close(growth("trapezoid", 0.0, 3.0), 1.0, 1e-15, 0.0);
  assert_true(growth("backward-euler", 0.0, 3.0) < 1.0);
  assert_close(growth("exact", 0.0, 3.0), 1.0, 0.0, 0.0);
  assert_true(isinf(growth("backward-euler", 1.0, 0.0)));
}

/* At the largest stable step of a pole pair, h lambda is on the boundary. */
static void test_stable_step_on_boundary(void **state) {
  (void)state;
  const char *methods[] = {"euler", "heun", "rk4", "ab2", "ab3", "dopri5"};
  const deco_root poles[] = {{-0.337701446, 7.89355984}, {-1.0, 0.0}, {-3.0, 4.0}};
  deco_ctx *ctx = deco_ctx_alloc();
  for (size_t m = 0; m < sizeof methods / sizeof *methods; m++) {
    const deco_stepper_type *t = deco_stepper_type_lookup(methods[m]);
    for (size_t i = 0; i < sizeof poles / sizeof *poles; i++) {
      deco_root pair[2] = {poles[i], {poles[i].re, -poles[i].im}};
      double h = 0.0;
      assert_int_equal(deco_stepper_type_stable_step(ctx, t, pair, poles[i].im ? 2 : 1, &h),
                       DECO_OK);
      deco_root z[2] = {{h * poles[i].re, h * poles[i].im},
                        {1.001 * h * poles[i].re, 1.001 * h * poles[i].im}};
      double g[2];
      assert_int_equal(deco_stepper_type_growth(ctx, t, z, 2, g), DECO_OK);
      assert_close(g[0], 1.0, 1e-9, 0.0);
      assert_true(g[1] > 1.0);
    }
  }
  deco_ctx_free(ctx);
}

static void test_errors(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double g = 0.0;
  deco_root z = {NAN, 0.0};
  assert_int_equal(deco_stepper_type_growth(ctx, NULL, &z, 1, &g), DECO_EINVAL);
  assert_int_equal(deco_stepper_type_growth(ctx, deco_stepper_type_lookup("rk4"), NULL, 1, &g),
                   DECO_EINVAL);
  assert_int_equal(deco_stepper_type_growth(ctx, deco_stepper_type_lookup("rk4"), &z, 1, &g),
                   DECO_OK);
  assert_true(isnan(g));
  /* Every type of the registry has a known region. */
  int n = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  deco_root one = {-0.1, 0.1};
  for (int i = 0; i < n; i++) {
    assert_int_equal(deco_stepper_type_growth(ctx, all[i], &one, 1, &g), DECO_OK);
    assert_true(g < 1.0);
  }
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_closed_forms),    cmocka_unit_test(test_ab2_roots),
      cmocka_unit_test(test_real_boundaries), cmocka_unit_test(test_stable_step_on_boundary),
      cmocka_unit_test(test_errors),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
