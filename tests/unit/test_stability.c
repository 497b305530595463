/* Largest stable steps (src/integrate/stability.c) against closed forms and
 * against tests/data/num_stable_steps.py (50-digit mpmath, a different
 * algorithm: walking h up with the stability test written out by hand, then
 * bisecting; its output is num_stable_steps.txt, whose values are copied
 * here).  Closed forms: euler 2 |Re l| / |l|^2 for every pole; the real-axis
 * limits heun 2, ab2 1, ab3 6/11; rk4 on the imaginary axis 2 sqrt(2) / |l|
 * (|R(iy)|^2 = 1 - y^6/72 + y^8/576); A-stable methods have no limit. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <complex.h>
#include <string.h>

#include "decosim/integrate.h"
#include "decosim/lang.h"
#include "testutil.h"

/* num_stable_steps.txt */
#define RK4_REAL 2.7852935634052816235
#define DOPRI5_REAL 3.3065678926349465037
#define DOPRI5_IMAG 0.99718900863252991552
#define AB3_IMAG 0.72362722698663269435
#define EULER_AIRCRAFT 0.010819892512680998658
#define HEUN_AIRCRAFT 0.095386937234662921747
#define RK4_AIRCRAFT 0.36714867474315192997
#define DOPRI5_AIRCRAFT 0.29659567353830573825
#define AB2_AIRCRAFT 0.06523400441961775641
#define AB3_AIRCRAFT 0.089815110179766298918

static double step_for(const char *method, const deco_root *p, size_t n) {
  deco_ctx *ctx = deco_ctx_alloc();
  const deco_stepper_type *t = deco_stepper_type_lookup(method);
  assert_non_null(t);
  double h = -1.0;
  int rc = deco_stepper_type_stable_step(ctx, t, p, n, &h);
  if (rc)
    print_error("%s: %s\n", method, deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  deco_ctx_free(ctx);
  return h;
}

static double one(const char *method, double re, double im) {
  deco_root p[2] = {{re, im}, {re, -im}};
  return step_for(method, p, im != 0.0 ? 2 : 1);
}

static void test_euler_closed_form(void **state) {
  (void)state;
  const deco_root poles[] = {{-1, 0},     {-3, 4},       {-0.01, 10}, {-1e4, 0},
                             {-2.5, 0.1}, {-1e-3, 1e-3}, {-50, 3000}, {-0.2292, 0.1142}};
  for (size_t i = 0; i < sizeof poles / sizeof poles[0]; i++) {
    double re = poles[i].re, im = poles[i].im;
    assert_close(one("euler", re, im), 2.0 * fabs(re) / (re * re + im * im), 1e-12, 0.0);
  }
  /* The minimum over the poles of a system. */
  deco_root sys[3] = {{-1, 0}, {-3, 4}, {-3, -4}};
  assert_close(step_for("euler", sys, 3), 6.0 / 25.0, 1e-12, 0.0);
}

static void test_real_axis(void **state) {
  (void)state;
  assert_close(one("euler", -1, 0), 2.0, 1e-12, 0.0);
  assert_close(one("heun", -1, 0), 2.0, 1e-12, 0.0);
  assert_close(one("rk4", -1, 0), RK4_REAL, 1e-12, 0.0);
  assert_close(one("dopri5", -1, 0), DOPRI5_REAL, 1e-12, 0.0);
  assert_close(one("ab2", -1, 0), 1.0, 1e-12, 0.0);
  assert_close(one("ab3", -1, 0), 6.0 / 11.0, 1e-12, 0.0);
  /* Scaling: the limit is x / |l|. */
  assert_close(one("rk4", -4, 0), RK4_REAL / 4.0, 1e-12, 0.0);
}

/* A stiff pole: the explicit methods need h of order 1 / 1e4. */
static void test_stiff_pole(void **state) {
  (void)state;
  deco_root p[2] = {{-1e4, 0}, {-1, 0}};
  assert_close(step_for("euler", p, 2), 2e-4, 1e-12, 0.0);
  assert_close(step_for("heun", p, 2), 2e-4, 1e-12, 0.0);
  assert_close(step_for("rk4", p, 2), RK4_REAL * 1e-4, 1e-12, 0.0);
  assert_close(step_for("ab2", p, 2), 1e-4, 1e-12, 0.0);
  assert_close(step_for("ab3", p, 2), 6.0 / 11.0 * 1e-4, 1e-12, 0.0);
  assert_true(isinf(step_for("backward-euler", p, 2)));
  assert_true(isinf(step_for("trapezoid", p, 2)));
  assert_true(isinf(step_for("exact", p, 2)));
}

/* Undamped poles: euler, heun and ab2 have no stable positive step. */
static void test_imaginary_axis(void **state) {
  (void)state;
  assert_close(one("euler", 0, 5), 0.0, 0.0, 0.0);
  assert_close(one("heun", 0, 5), 0.0, 0.0, 0.0);
  assert_close(one("ab2", 0, 5), 0.0, 0.0, 0.0);
  assert_close(one("rk4", 0, 5), 2.0 * sqrt(2.0) / 5.0, 1e-12, 0.0);
  assert_close(one("ab3", 0, 1), AB3_IMAG, 1e-10, 0.0);
  assert_close(one("dopri5", 0, 1), DOPRI5_IMAG, 1e-10, 0.0);
  /* Within the axis tolerance counts as on the axis (rk4 would otherwise
   * see |R| slightly above 1 for every small step). */
  assert_close(one("rk4", 1e-14, 1), 2.0 * sqrt(2.0), 1e-12, 0.0);
  assert_close(one("euler", -1e-14, 1), 0.0, 0.0, 0.0);
  /* Lightly damped but off the axis: euler's tiny closed form. */
  assert_close(one("euler", -1e-6, 1), 2e-6 / (1 + 1e-12), 1e-9, 0.0);
}

/* Poles at 0 and in the right half plane are left out; no pole, no limit. */
static void test_left_out(void **state) {
  (void)state;
  deco_root p[3] = {{0, 0}, {1, 0}, {-1, 0}};
  assert_close(step_for("euler", p, 3), 2.0, 1e-12, 0.0);
  assert_close(step_for("ab3", p, 3), 6.0 / 11.0, 1e-12, 0.0);
  assert_true(isinf(step_for("euler", p, 2)));
  assert_true(isinf(step_for("rk4", NULL, 0)));
}

static const char AIRCRAFT[] =
    "let D = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291\n"
    "input fuel = step(1)\n"
    "input elevator = step(1)\n"
    "block A11 = tf(5 (s^3 + 1.12 s^2 + 62.782 s + 25.32) / D, in = fuel)\n"
    "block A12 = tf((-0.11 (9.81 s + 620.973) - 0.42 (-9.81 s - 10.0062)) / D, in = elevator)\n"
    "block A21 = tf(5 (0.002 s^2 - 0.2518 s - 0.1) / D, in = fuel)\n"
    "block A22 = tf((-0.11 (-s^3 + 0.8862 s^2 + 0.012422 s - 2.4525)\n"
    "                - 0.42 (-s^2 - 0.4138 s - 0.02514)) / D, in = elevator)\n";

/* The aircraft's poles from its assembled A, through the whole chain. */
static void test_aircraft(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = NULL;
  deco_env *env = NULL;
  deco_settings set;
  assert_int_equal(deco_lang_load(ctx, "a.deco", AIRCRAFT, strlen(AIRCRAFT), NULL, &m, &env, &set),
                   DECO_OK);
  deco_system *sys = deco_system_assemble(ctx, m);
  assert_non_null(sys);
  deco_root p[16];
  assert_int_equal(deco_analysis_poles(ctx, sys, p), DECO_OK);
  assert_close(step_for("euler", p, 16), EULER_AIRCRAFT, 1e-9, 0.0);
  assert_close(step_for("heun", p, 16), HEUN_AIRCRAFT, 1e-9, 0.0);
  assert_close(step_for("rk4", p, 16), RK4_AIRCRAFT, 1e-9, 0.0);
  assert_close(step_for("dopri5", p, 16), DOPRI5_AIRCRAFT, 1e-9, 0.0);
  assert_close(step_for("ab2", p, 16), AB2_AIRCRAFT, 1e-9, 0.0);
  assert_close(step_for("ab3", p, 16), AB3_AIRCRAFT, 1e-9, 0.0);
  /* The brief's rounded values. */
  assert_close(step_for("euler", p, 16), 0.0108199, 0.0, 5e-8);
  assert_close(step_for("heun", p, 16), 0.09539, 0.0, 5e-6);
  assert_close(step_for("rk4", p, 16), 0.36715, 0.0, 5e-6);
  deco_system_free(sys);
  deco_env_free(env);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* The limit separates decay from growth: x' = l x with euler just below and
 * just above it (|1 + h l| on either side of 1). */
static void test_limit_is_sharp(void **state) {
  (void)state;
  double re = -0.3377, im = 7.8936;
  double h = one("euler", re, im);
  double below = hypot(1.0 + 0.999 * h * re, 0.999 * h * im);
  double above = hypot(1.0 + 1.001 * h * re, 1.001 * h * im);
  assert_true(below < 1.0);
  assert_true(above > 1.0);
}

/* ab2's characteristic polynomial zeta^2 - (1 + 3z/2) zeta + z/2 by the
 * quadratic formula: the largest root modulus. */
static double ab2_root(double complex z) {
  double complex b = 1.0 + 1.5 * z, c = 0.5 * z, d = csqrt(b * b - 4.0 * c);
  return fmax(cabs(0.5 * (b + d)), cabs(0.5 * (b - d)));
}

/* The ab2 limit separates the root condition from its failure, lightly
 * damped poles included (where the boundary locus meets the ray close to
 * the origin). */
static void test_ab2_sharp(void **state) {
  (void)state;
  const deco_root poles[] = {{-1, 0}, {-0.3377, 7.8936}, {-1e-3, 1}, {-0.05, 1}, {-2, 1}};
  for (size_t i = 0; i < sizeof poles / sizeof poles[0]; i++) {
    double complex l = poles[i].re + poles[i].im * I;
    double h = one("ab2", poles[i].re, poles[i].im);
    assert_true(h > 0.0 && isfinite(h));
    if (ab2_root(0.999 * h * l) > 1.0 || !(ab2_root(1.001 * h * l) > 1.0))
      print_error("pole %g%+gj: h = %.17g\n", poles[i].re, poles[i].im, h);
    assert_true(ab2_root(0.999 * h * l) <= 1.0);
    assert_true(ab2_root(1.001 * h * l) > 1.0);
    /* Stable all the way from 0 (the first interval). */
    for (int k = 1; k < 100; k++)
      assert_true(ab2_root(k / 100.0 * h * l) <= 1.0 + 1e-15);
  }
}

static void test_errors(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double h;
  deco_root p = {-1, 0};
  assert_int_equal(deco_stepper_type_stable_step(ctx, NULL, &p, 1, &h), DECO_EINVAL);
  assert_int_equal(deco_stepper_type_stable_step(ctx, deco_stepper_type_lookup("rk4"), NULL, 1, &h),
                   DECO_EINVAL);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_euler_closed_form),
      cmocka_unit_test(test_real_axis),
      cmocka_unit_test(test_stiff_pole),
      cmocka_unit_test(test_imaginary_axis),
      cmocka_unit_test(test_left_out),
      cmocka_unit_test(test_aircraft),
      cmocka_unit_test(test_limit_is_sharp),
      cmocka_unit_test(test_ab2_sharp),
      cmocka_unit_test(test_errors),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
