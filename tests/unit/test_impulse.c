/* The impulse input: the signal (no value, no exosystem, a breakpoint at t0 > 0),
 * the state's jump (deco_env_jump) against a hand product with B, the refusal of
 * an impulse into a direct feed-through with its message, and the responses of a
 * first-order lag x' = -x + u, y = x driven by impulse(2, t0) against the closed
 * form y = 2 e^{-(t - t0)} (0 before t0, and 2 at t0 itself: the sample at t0 is
 * the state from the right): the exact reference, and every method in both
 * precisions through the driver, each within its own truncation error. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "testutil.h"

#include "decosim/analysis.h"
#include "decosim/dense.h"
#include "decosim/exec.h"
#include "decosim/integrate.h"
#include "decosim/signal.h"

/* ---- the signal ---- */

static void test_signal(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_signal *s = deco_signal_impulse(ctx, 2.5, 0.37);
  assert_non_null(s);
  const double *bp;
  assert_int_equal(deco_signal_breakpoints(s, &bp), 1);
  assert_true(bp[0] == 0.37);
  assert_int_equal(deco_signal_exo_dim(s), 0);
  for (double t = 0.0; t < 1.0; t += 0.01) {
    assert_true(deco_signal_value(s, t, DECO_SIDE_LEFT) == 0.0);
    assert_true(deco_signal_value(s, t, DECO_SIDE_RIGHT) == 0.0);
  }
  assert_true(deco_signal_value(s, 0.37, DECO_SIDE_RIGHT) == 0.0);
  double area = 0.0, t0 = 0.0;
  assert_int_equal(deco_signal_impulse_of(s, &area, &t0), 1);
  assert_true(area == 2.5 && t0 == 0.37);
  assert_int_equal(deco_signal_impulse_of(s, NULL, NULL), 1);
  deco_signal_free(s);
  /* At t = 0: no breakpoint (it acts on the initial state). */
  s = deco_signal_impulse(ctx, -1.0, 0.0);
  assert_non_null(s);
  assert_int_equal(deco_signal_breakpoints(s, NULL), 0);
  deco_signal_free(s);
  s = deco_signal_step(ctx, 1.0, 0.5);
  assert_int_equal(deco_signal_impulse_of(s, &area, &t0), 0);
  assert_int_equal(deco_signal_impulse_of(NULL, &area, &t0), 0);
  deco_signal_free(s);
  assert_null(deco_signal_impulse(ctx, 1.0, -0.5));
  assert_int_equal(deco_ctx_status(ctx), DECO_EVALUE);
  assert_non_null(strstr(deco_ctx_message(ctx), "t0 = -0.5 is negative"));
  deco_ctx_clear(ctx);
  assert_null(deco_signal_impulse(ctx, NAN, 1.0));
  assert_int_equal(deco_ctx_status(ctx), DECO_EVALUE);
  deco_ctx_clear(ctx);
  assert_null(deco_signal_impulse(ctx, 1.0, INFINITY));
  assert_int_equal(deco_ctx_status(ctx), DECO_EVALUE);
  deco_ctx_free(ctx);
}

/* ---- the jump ---- */

/* A system of n states, m inputs, p outputs from dense matrices (D may be
 * NULL). */
static deco_system *dense_system(deco_ctx *ctx, int n, int m, int p, const double *A,
                                 const double *B, const double *C, const double *D) {
  deco_coo cA, cB, cC, cD;
  assert_int_equal(deco_coo_from_dense(ctx, &cA, n, n, A), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &cB, n, m, B), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &cC, p, n, C), DECO_OK);
  if (D)
    assert_int_equal(deco_coo_from_dense(ctx, &cD, p, m, D), DECO_OK);
  deco_system *sys = deco_system_from_coo(ctx, &cA, &cB, &cC, D ? &cD : NULL, NULL);
  assert_non_null(sys);
  deco_coo_clear(&cA);
  deco_coo_clear(&cB);
  deco_coo_clear(&cC);
  if (D)
    deco_coo_clear(&cD);
  return sys;
}

static void test_jump(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* Column-major: B = [1 0 5; 2 3 0; 0 0 7], input 2 a step. */
  const double A[9] = {-1, 0, 0, 0, -2, 0, 0, 0, -3};
  const double B[9] = {1, 2, 0, 0, 3, 0, 5, 0, 7};
  const double C[3] = {1, 1, 1};
  deco_system *sys = dense_system(ctx, 3, 3, 1, A, B, C, NULL);
  deco_env *env = deco_env_alloc(ctx, 3);
  assert_int_equal(deco_env_set(ctx, env, 0, deco_signal_impulse(ctx, 2.0, 0.5)), DECO_OK);
  assert_int_equal(deco_env_set(ctx, env, 1, deco_signal_impulse(ctx, -1.0, 0.5)), DECO_OK);
  assert_int_equal(deco_env_set(ctx, env, 2, deco_signal_step(ctx, 4.0, 0.5)), DECO_OK);
  assert_int_equal(deco_env_jumps_at(env, 0.5), 2);
  assert_int_equal(deco_env_jumps_at(env, 0.4), 0);
  assert_int_equal(deco_env_exo_dim(env), 1);
  double dx[3] = {9, 9, 9};
  assert_int_equal(deco_env_jump(env, sys, 0.5, 0, 3, dx), 2);
  assert_true(dx[0] == 2.0 && dx[1] == 4.0 - 3.0 && dx[2] == 0.0);
  /* A worker's slice: rows [1, 3). */
  dx[0] = dx[1] = 9;
  assert_int_equal(deco_env_jump(env, sys, 0.5, 1, 2, dx), 2);
  assert_true(dx[0] == 1.0 && dx[1] == 0.0);
  /* No impulse at t: zeros. */
  dx[0] = dx[1] = dx[2] = 9;
  assert_int_equal(deco_env_jump(env, sys, 0.25, 0, 3, dx), 0);
  assert_true(dx[0] == 0.0 && dx[1] == 0.0 && dx[2] == 0.0);
  /* No feed-through: accepted, and no warning before t_end. */
  assert_int_equal(deco_env_check_impulses(ctx, env, sys, 2.0), DECO_OK);
  assert_int_equal(deco_ctx_nwarnings(ctx), 0);
  /* At t_end: in the last sample, no warning; after it: a warning that it
   * has no effect. */
  assert_int_equal(deco_env_check_impulses(ctx, env, sys, 0.5), DECO_OK);
  assert_int_equal(deco_ctx_nwarnings(ctx), 0);
  assert_int_equal(deco_env_check_impulses(ctx, env, sys, 0.4), DECO_OK);
  assert_int_equal(deco_ctx_nwarnings(ctx), 2);
  assert_string_equal(deco_ctx_warning_message(ctx, 0),
                      "impulse input 1 at t0 = 0.5 comes after t_end = 0.4: it has no effect "
                      "on this run");
  deco_env_free(env);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

static void test_feedthrough(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const double A[1] = {-1}, B[2] = {1, 1}, C[2] = {1, 1}, D[4] = {0, 0, 0, 2};
  /* Two outputs; D(1, 1) = 2 (input 2 into output 2). */
  deco_system *sys = dense_system(ctx, 1, 2, 2, A, B, C, D);
  deco_env *env = deco_env_alloc(ctx, 2);
  assert_int_equal(deco_env_set(ctx, env, 0, deco_signal_impulse(ctx, 1.0, 0.0)), DECO_OK);
  assert_int_equal(deco_env_set(ctx, env, 1, deco_signal_step(ctx, 1.0, 0.0)), DECO_OK);
  assert_int_equal(deco_env_check_impulses(ctx, env, sys, 1.0), DECO_OK);
  /* The step into D is fine; an impulse there is not. */
  assert_int_equal(deco_env_set(ctx, env, 1, deco_signal_impulse(ctx, 3.0, 0.2)), DECO_OK);
  deco_loc at = {"m.deco", 4, 11};
  assert_int_equal(deco_env_name(ctx, env, 1, "r", at), DECO_OK);
  assert_int_equal(deco_env_check_impulses(ctx, env, sys, 1.0), DECO_EMODEL);
  assert_string_equal(deco_ctx_message(ctx),
                      "impulse r reaches output y2 through a direct feed-through (D = 2): its "
                      "response would contain a Dirac delta");
  deco_loc got = deco_ctx_loc(ctx);
  assert_int_equal(got.line, 4);
  assert_int_equal(got.col, 11);
  deco_env_free(env);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* ---- responses of the lag ---- */

typedef struct lag {
  deco_ctx *ctx;
  deco_system *sys;
  deco_env *env;
  double t0, amp;
} lag;

static lag lag_new(double amp, double t0) {
  lag l;
  l.ctx = deco_ctx_alloc();
  const double A = -1.0, B = 1.0, C = 1.0;
  l.sys = dense_system(l.ctx, 1, 1, 1, &A, &B, &C, NULL);
  l.env = deco_env_alloc(l.ctx, 1);
  assert_int_equal(deco_env_set(l.ctx, l.env, 0, deco_signal_impulse(l.ctx, amp, t0)), DECO_OK);
  l.t0 = t0;
  l.amp = amp;
  return l;
}

static void lag_free(lag *l) {
  deco_env_free(l->env);
  deco_system_free(l->sys);
  deco_ctx_free(l->ctx);
}

/* The closed form, from the right at t0. */
static double lag_y(const lag *l, double t) {
  return t < l->t0 ? 0.0 : l->amp * exp(-(t - l->t0));
}

static void check_reference(double t0, double dt_out) {
  lag l = lag_new(2.0, t0);
  const double t_end = 2.0;
  size_t count = deco_grid_count(t_end, dt_out);
  double *Y = calloc(count, sizeof *Y), x_end = 0.0;
  assert_non_null(Y);
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, t_end, dt_out, Y, &x_end), DECO_OK);
  for (size_t k = 0; k < count; k++) {
    double t = deco_grid_time(k, count, t_end, dt_out);
    assert_close(Y[k], lag_y(&l, t), 1e-14, 0.0);
  }
  assert_close(x_end, lag_y(&l, t_end), 1e-14, 0.0);
  free(Y);
  lag_free(&l);
}

static void test_reference(void **state) {
  (void)state;
  check_reference(0.37, 0.1);  /* between grid points */
  check_reference(0.37, 0.01); /* on the grid (37 * 0.01 is 0.37) */
  check_reference(0.0, 0.1);   /* at the start: y(0) = C B amp */
  check_reference(2.0, 0.1);   /* at t_end: in the last sample */
}

typedef struct rec {
  const lag *l;
  double t_at;   /* a grid time to look at */
  double y_at;   /* y there */
  double maxerr; /* max |y - closed form| over the grid */
  size_t count;
} rec;

static int on_sample(void *user, const deco_sample *s) {
  rec *r = user;
  double e = fabs(s->y[0] - lag_y(r->l, s->t));
  if (!(e <= r->maxerr))
    r->maxerr = e;
  if (s->t == r->t_at)
    r->y_at = s->y[0];
  r->count++;
  return DECO_OK;
}

/* The bound on each method's error at h = 1e-3 over [0, 2] (amplitude 2):
 * the first-order methods about h/2 of the amplitude, the second-order ones
 * h^2/6 to h^2, ab3 and rk4 far below, the series and dopri5 at their
 * tolerance, exact at the round-off of 2000 products with e^{-h} (measured
 * 2.3e-14).  An error of the jump itself (a misplaced or missing one) would
 * be of the amplitude, or of h times it.  Single precision adds its round-off: up to ~4e-5 of the
 * amplitude for the implicit and series methods over 2000 steps, as for a
 * step input (measured with decosim run), so 1e-4 there. */
static double bound(const char *name, int single) {
  static const struct {
    const char *name;
    double tol;
  } tab[] = {{"euler", 2e-3},  {"backward-euler", 2e-3}, {"trapezoid", 1e-6},
             {"heun", 1e-6},   {"rk4", 1e-12},           {"ab2", 2e-6},
             {"ab3", 1e-8},    {"dopri5", 1e-7},         {"exact", 1e-13},
             {"taylor", 1e-8}, {"chebyshev", 1e-8}};
  for (size_t i = 0; i < sizeof tab / sizeof tab[0]; i++)
    if (strcmp(tab[i].name, name) == 0)
      return single ? fmax(tab[i].tol, 1e-4) : tab[i].tol;
  return 0.0;
}

static void drive_one(const deco_stepper_type *type, int precision, double t0, double dt_out) {
  lag l = lag_new(2.0, t0);
  deco_backend *be = deco_backend_alloc(l.ctx, deco_backend_type_lookup("serial"), l.sys, NULL);
  assert_non_null(be);
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = 2.0;
  o.dt_out = dt_out;
  o.h = 1e-3;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  o.precision = precision;
  o.spectrum_center = -1.0;
  o.spectrum_halfwidth = 1.0;
  rec r = {&l, 0.37, NAN, 0.0, 0};
  int rc = deco_drive(l.ctx, type, l.sys, l.env, deco_backend_rhs(be), &o, on_sample, &r, NULL);
  const char *name = deco_stepper_type_name(type);
  if (rc != DECO_OK)
    print_error("%s: %s\n", name, deco_ctx_message(l.ctx));
  assert_int_equal(rc, DECO_OK);
  assert_int_equal(r.count, deco_grid_count(2.0, dt_out));
  double tol = bound(name, precision == DECO_PRECISION_SINGLE);
  if (!(r.maxerr <= tol)) {
    print_error("%s %s t0 %g: max error %g above %g\n", name,
                precision == DECO_PRECISION_SINGLE ? "single" : "double", t0, r.maxerr, tol);
    fail();
  }
  /* On the grid, the sample at t0 is the state just after the jump: nothing
   * has moved it before, so it is the area exactly, in either precision. */
  if (t0 == 0.37 && deco_grid_time(37, r.count, 2.0, dt_out) == 0.37)
    assert_true(r.y_at == 2.0);
  deco_backend_free(be);
  lag_free(&l);
}

static void test_methods(void **state) {
  (void)state;
  int n = 0;
  const deco_stepper_type *const *types = deco_stepper_types(&n);
  assert_true(n >= 11);
  for (int i = 0; i < n; i++)
    for (int p = 0; p < 2; p++) {
      drive_one(types[i], p, 0.37, 0.01);
      drive_one(types[i], p, 0.37, 0.1);
      drive_one(types[i], p, 0.0, 0.1);
      drive_one(types[i], p, 2.0, 0.1);
    }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_signal),      cmocka_unit_test(test_jump),
      cmocka_unit_test(test_feedthrough), cmocka_unit_test(test_reference),
      cmocka_unit_test(test_methods),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
