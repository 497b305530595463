/* The exact reference against closed forms (a first-order lag driven by each
 * kind of signal) and the aircraft against a 50-digit mpmath solution
 * (tests/data/num_aircraft_ref.py and its output). */
#include <float.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "testutil.h"

#include "decosim/analysis.h"
#include "decosim/dense.h"

static const double PI = 3.14159265358979323846;

/* x' = -a x + b u, y = c x + d u, one input driven by sig. */
typedef struct lag {
  deco_ctx *ctx;
  deco_system *sys;
  deco_env *env;
} lag;

static lag lag_new(double a, double b, double c, double d, deco_signal *sig) {
  lag l;
  l.ctx = deco_ctx_alloc();
  double A = -a;
  deco_coo cA, cB, cC, cD;
  assert_int_equal(deco_coo_from_dense(l.ctx, &cA, 1, 1, &A), DECO_OK);
  assert_int_equal(deco_coo_from_dense(l.ctx, &cB, 1, 1, &b), DECO_OK);
  assert_int_equal(deco_coo_from_dense(l.ctx, &cC, 1, 1, &c), DECO_OK);
  assert_int_equal(deco_coo_from_dense(l.ctx, &cD, 1, 1, &d), DECO_OK);
  l.sys = deco_system_from_coo(l.ctx, &cA, &cB, &cC, &cD, NULL);
  assert_non_null(l.sys);
  deco_coo_clear(&cA);
  deco_coo_clear(&cB);
  deco_coo_clear(&cC);
  deco_coo_clear(&cD);
  l.env = deco_env_alloc(l.ctx, 1);
  assert_non_null(sig);
  assert_int_equal(deco_env_set(l.ctx, l.env, 0, sig), DECO_OK);
  return l;
}

static void lag_free(lag *l) {
  deco_env_free(l->env);
  deco_system_free(l->sys);
  deco_ctx_free(l->ctx);
}

typedef double (*closed_form)(double t);

/* Runs the reference on (t_end, dt_out) and compares every sample. */
static void check(lag *l, double t_end, double dt_out, closed_form y, double tol) {
  size_t count = deco_grid_count(t_end, dt_out);
  double *Y = calloc(count, sizeof *Y), x_end;
  int rc = deco_exact_reference(l->ctx, l->sys, l->env, t_end, dt_out, Y, &x_end);
  if (rc != DECO_OK)
    print_error("%s\n", deco_ctx_message(l->ctx));
  assert_int_equal(rc, DECO_OK);
  for (size_t k = 0; k < count; k++) {
    double t = deco_grid_time(k, count, t_end, dt_out);
    if (!(fabs(Y[k] - y(t)) <= tol)) {
      print_error("t = %.17g: y = %.17g, closed form %.17g\n", t, Y[k], y(t));
      fail();
    }
  }
  free(Y);
}

static double lag_step(double t) {
  return -expm1(-t);
}

static void test_step(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_step(tmp, 1.0, 0.0));
  check(&l, 5.0, 0.1, lag_step, 1e-15);
  check(&l, 5.0, 0.07, lag_step, 1e-15); /* t_end not a multiple of dt_out */
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* Step at 0.35, between grid points: y = 1 - e^{-(t - 0.35)} after. */
static double lag_delayed(double t) {
  return t < 0.35 ? 0.0 : -expm1(-(t - 0.35));
}
/* Step at 0.3, which the grid time 3 * 0.1 = 0.30000000000000004 passes. */
static double lag_delayed3(double t) {
  return t < 0.3 ? 0.0 : -expm1(-(t - 0.3));
}

static void test_delayed_step(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_step(tmp, 1.0, 0.35));
  check(&l, 3.0, 0.1, lag_delayed, 1e-15);
  lag_free(&l);
  l = lag_new(1, 1, 1, 0, deco_signal_step(tmp, 1.0, 0.3));
  check(&l, 3.0, 0.1, lag_delayed3, 1e-15);
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* Feed-through: y = x + u with a step at 0.5, which is a grid time; the
 * sample at 0.5 takes u from the right. */
static double feed(double t) {
  return t < 0.5 ? 0.0 : 1.0 - expm1(-(t - 0.5));
}

static void test_feedthrough_right(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 1, deco_signal_step(tmp, 1.0, 0.5));
  check(&l, 2.0, 0.25, feed, 1e-15);
  size_t count = deco_grid_count(2.0, 0.25);
  double Y[9];
  assert_int_equal(count, 9);
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, 2.0, 0.25, Y, NULL), DECO_OK);
  assert_close(Y[1], 0.0, 0, 0);
  assert_close(Y[2], 1.0, 0, 0);
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* Ramp 2 (t - 0.5) for t >= 0.5 into 1/(s+1): y = 2 (tau - 1 + e^{-tau}). */
static double lag_ramp(double t) {
  double tau = t - 0.5;
  return tau <= 0 ? 0.0 : 2.0 * (tau + expm1(-tau));
}

static void test_ramp(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_ramp(tmp, 2.0, 0.5));
  check(&l, 10.0, 0.05, lag_ramp, 1e-14);
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* sin(w t) into 1/(s+1) from rest:
 * y = (sin wt - w cos wt + w e^{-t}) / (1 + w^2). */
static const double W = 2.0 * PI * 0.8;
static double lag_sine(double t) {
  return (sin(W * t) - W * cos(W * t) + W * exp(-t)) / (1.0 + W * W);
}

static void test_sine(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_sine(tmp, 1.0, 0.8, 0.0));
  check(&l, 50.0, 0.01, lag_sine, 1e-14); /* 5000 samples, 40 periods */
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* 3 on [1, 2) into 1/(s+1). */
static double lag_pulse(double t) {
  if (t < 1.0)
    return 0.0;
  if (t < 2.0)
    return -3.0 * expm1(-(t - 1.0));
  return -3.0 * expm1(-1.0) * exp(-(t - 2.0));
}

static void test_pulse(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_pulse(tmp, 3.0, 1.0, 1.0));
  check(&l, 6.0, 0.3, lag_pulse, 1e-15);  /* edges 1 and 2 fall between grid points */
  check(&l, 6.0, 0.25, lag_pulse, 1e-15); /* and on them */
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* Table (0, 0), (1, 1), (2.5, -2) into 1/(s+1): first-order hold. */
static double lag_table(double t) {
  double y1 = exp(-1.0); /* u = t on [0, 1]: y = t - 1 + e^{-t} */
  if (t <= 1.0)
    return t + expm1(-t);
  double s = -2.0, tau = t - 1.0; /* u = 1 + s (t - 1) on [1, 2.5] */
  double y25 = 1.0 + s * 1.5 - s + (y1 - 1.0 + s) * exp(-1.5);
  if (t <= 2.5)
    return 1.0 + s * tau - s + (y1 - 1.0 + s) * exp(-tau);
  return -2.0 + (y25 + 2.0) * exp(-(t - 2.5)); /* u = -2 after */
}

static void test_table(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  const double t[] = {0.0, 1.0, 2.5}, v[] = {0.0, 1.0, -2.0};
  lag l = lag_new(1, 1, 1, 0, deco_signal_table(tmp, t, v, 3));
  check(&l, 6.0, 0.1, lag_table, 1e-14);
  lag_free(&l);
  deco_ctx_free(tmp);
}

static void test_exo_at_and_expm(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(2, 1, 1, 0, deco_signal_pulse(tmp, 3.0, 1.0, 1.0));
  deco_exact *ex = deco_exact_alloc(l.ctx, l.sys, l.env);
  assert_non_null(ex);
  assert_int_equal(deco_exact_dim(ex), 2);
  double w;
  assert_int_equal(deco_exact_exo_at(l.ctx, ex, 0.5, &w), DECO_OK);
  assert_close(w, 0.0, 0, 0);
  assert_int_equal(deco_exact_exo_at(l.ctx, ex, 1.0, &w), DECO_OK);
  assert_close(w, 1.0, 0, 0);
  assert_int_equal(deco_exact_exo_at(l.ctx, ex, 2.0, &w), DECO_OK);
  assert_close(w, 0.0, 0, 0);
  /* M = [[-2, 3], [0, 0]]: e^{Mh} = [[e^{-2h}, 1.5 (1 - e^{-2h})], [0, 1]] */
  double E[4], h = 0.4;
  long before = deco_ctx_alloc_count(l.ctx);
  assert_int_equal(deco_exact_expm(l.ctx, ex, h, E), DECO_OK);
  assert_int_equal(deco_ctx_alloc_count(l.ctx), before);
  assert_close(E[0], exp(-2 * h), 1e-15, 0);
  assert_close(E[1], 0.0, 0, 0);
  assert_close(E[2], -1.5 * expm1(-2 * h), 1e-15, 0);
  assert_close(E[3], 1.0, 0, 0);
  deco_exact_free(ex);
  deco_exact_free(NULL);
  lag_free(&l);
  deco_ctx_free(tmp);
}

static void test_errors(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  lag l = lag_new(1, 1, 1, 0, deco_signal_step(tmp, 1.0, 0.0));
  double Y[4];
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, 0.0, 0.1, Y, NULL), DECO_EINVAL);
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, 1.0, NAN, Y, NULL), DECO_EINVAL);
  deco_env *empty = deco_env_alloc(l.ctx, 1);
  assert_null(deco_exact_alloc(l.ctx, l.sys, empty));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  deco_env_free(empty);
  lag_free(&l);
  /* Over DECO_DENSE_MAX states: refused before anything large is allocated. */
  deco_ctx *ctx = deco_ctx_alloc();
  deco_coo A, B, C;
  int n = DECO_DENSE_MAX;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)n), DECO_OK);
  for (int i = 0; i < n; i++) {
    A.row[i] = A.col[i] = i;
    A.val[i] = -1.0;
  }
  A.nnz = (size_t)n;
  double one = 1.0;
  assert_int_equal(deco_coo_init(ctx, &B, n, 1, 1), DECO_OK);
  B.row[0] = 0;
  B.col[0] = 0;
  B.val[0] = one;
  B.nnz = 1;
  assert_int_equal(deco_coo_init(ctx, &C, 1, n, 1), DECO_OK);
  C.row[0] = 0;
  C.col[0] = 0;
  C.val[0] = one;
  C.nnz = 1;
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(sys);
  deco_env *env = deco_env_alloc(ctx, 1);
  deco_env_set(ctx, env, 0, deco_signal_step(ctx, 1.0, 0.0));
  assert_null(deco_exact_alloc(ctx, sys, env));
  assert_int_equal(deco_ctx_status(ctx), DECO_ELIMIT);
  assert_string_equal(deco_ctx_message(ctx),
                      "the exact reference is dense and limited to 2000 states; this model has "
                      "2000 states plus 1 for its signals");
  assert_int_equal(deco_exact_reference(ctx, sys, env, 1.0, 0.1, Y, NULL), DECO_ELIMIT);
  deco_env_free(env);
  deco_system_free(sys);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_ctx_free(ctx);
  deco_ctx_free(tmp);
}

/* No inputs at all: x' = -x / 2, x(0) = 2, y = x; the environment may be NULL. */
static void test_autonomous(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double a = -0.5, c = 1.0, x0 = 2.0;
  deco_coo cA, cC;
  assert_int_equal(deco_coo_from_dense(ctx, &cA, 1, 1, &a), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &cC, 1, 1, &c), DECO_OK);
  deco_system *sys = deco_system_from_coo(ctx, &cA, NULL, &cC, NULL, &x0);
  assert_non_null(sys);
  double Y[11], x_end;
  assert_int_equal(deco_exact_reference(ctx, sys, NULL, 1.0, 0.1, Y, &x_end), DECO_OK);
  for (int k = 0; k <= 10; k++)
    assert_close(Y[k], 2.0 * exp(-0.05 * k), 1e-15, 0);
  assert_close(x_end, 2.0 * exp(-0.5), 1e-15, 0);
  deco_system_free(sys);
  deco_coo_clear(&cA);
  deco_coo_clear(&cC);
  deco_ctx_free(ctx);
}

/* Every allocation of deco_exact_alloc and deco_exact_reference may fail;
 * nothing leaks (ASan) and the status is DECO_ENOMEM. */
static void test_alloc_failures(void **state) {
  (void)state;
  deco_ctx *tmp = deco_ctx_alloc();
  const double t[] = {0.0, 1.0}, v[] = {0.0, 1.0};
  lag l = lag_new(1, 1, 1, 0, deco_signal_table(tmp, t, v, 2));
  double Y[21];
  int ok = 0;
  for (long k = 1; k < 30 && !ok; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    deco_exact *ex = deco_exact_alloc(l.ctx, l.sys, l.env);
    if (!ex)
      assert_int_equal(deco_ctx_status(l.ctx), DECO_ENOMEM);
    deco_exact_free(ex);
    deco_ctx_fail_after(l.ctx, k);
    int rc = deco_exact_reference(l.ctx, l.sys, l.env, 2.0, 0.1, Y, NULL);
    if (rc == DECO_OK)
      ok = 1;
    else
      assert_int_equal(rc, DECO_ENOMEM);
  }
  deco_ctx_fail_after(l.ctx, 0);
  assert_true(ok);
  /* u = t on [0, 1] gives y(1) = e^-1; then u = 1: y(2) = 1 + (e^-1 - 1) e^-1 */
  assert_close(Y[20], 1.0 + (exp(-1.0) - 1.0) * exp(-1.0), 0, 1e-15);
  lag_free(&l);
  deco_ctx_free(tmp);
}

/* A system above DECO_EXACT_EXT_MAX (double exponentials): 257 decoupled
 * lags x_i' = -a_i x_i + u, a_i = 0.1 + 0.01 i, u a step at 0.5 (on the grid, so one exponential):
 * x_i = (1 - e^{-a_i (t - 0.5)}) / a_i. */
static void test_large_system(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const int n = 257;
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &B, n, 1, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &C, 3, n, 3), DECO_OK);
  for (int i = 0; i < n; i++) {
    A.row[i] = A.col[i] = B.row[i] = i;
    B.col[i] = 0;
    A.val[i] = -(0.1 + 0.01 * i);
    B.val[i] = 1.0;
  }
  A.nnz = B.nnz = (size_t)n;
  const int pick[3] = {0, 150, 256};
  for (int j = 0; j < 3; j++) {
    C.row[j] = j;
    C.col[j] = pick[j];
    C.val[j] = 1.0;
  }
  C.nnz = 3;
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(sys);
  deco_env *env = deco_env_alloc(ctx, 1);
  assert_int_equal(deco_env_set(ctx, env, 0, deco_signal_step(ctx, 1.0, 0.5)), DECO_OK);
  deco_exact *ex = deco_exact_alloc(ctx, sys, env);
  assert_true(deco_exact_dim(ex) > 256);
  deco_exact_free(ex);
  size_t count = deco_grid_count(2.0, 0.1);
  double Y[21 * 3], x_end[257];
  assert_int_equal(deco_exact_reference(ctx, sys, env, 2.0, 0.1, Y, x_end), DECO_OK);
  for (size_t k = 0; k < count; k++) {
    double t = deco_grid_time(k, count, 2.0, 0.1);
    for (int j = 0; j < 3; j++) {
      double a = 0.1 + 0.01 * pick[j];
      double want = t < 0.5 ? 0.0 : -expm1(-a * (t - 0.5)) / a;
      assert_close(Y[3 * k + j], want, 0, 1e-14); /* double exponentials: a few ulps */
    }
  }
  assert_close(x_end[7], -expm1(-0.17 * 1.5) / 0.17, 0, 1e-14);
  deco_env_free(env);
  deco_system_free(sys);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_ctx_free(ctx);
}

/* ---- the aircraft (DESIGN.md section 3): four companion blocks of
 * D(s) = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291, numerators
 * b0..b3 below; A11 and A21 driven by fuel, A12 and A22 by elevator, both
 * unit steps. */
static const double DEN[4] = {4.09291, 28.6585, 62.7975, 1.1338};
static const double CAIR[4][4] = {{126.6, 313.91, 5.6, 5.0},
                                  {-64.104426, 3.0411, 0.0, 0.0},
                                  {-0.5, -1.259, 0.01, 0.0},
                                  {0.2803338, 0.17242958, 0.322518, 0.11}};

static deco_system *aircraft(deco_ctx *ctx) {
  double A[16 * 16] = {0}, B[16 * 2] = {0}, C[4 * 16] = {0};
  for (int b = 0; b < 4; b++) {
    int o = 4 * b;
    for (int i = 0; i < 3; i++)
      A[(o + i) + 16 * (o + i + 1)] = 1.0;
    for (int j = 0; j < 4; j++) {
      A[(o + 3) + 16 * (o + j)] = -DEN[j];
      C[b + 4 * (o + j)] = CAIR[b][j];
    }
    B[(o + 3) + 16 * (b % 2)] = 1.0; /* A11, A21: fuel (0); A12, A22: elevator (1) */
  }
  deco_coo cA, cB, cC;
  assert_int_equal(deco_coo_from_dense(ctx, &cA, 16, 16, A), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &cB, 16, 2, B), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &cC, 4, 16, C), DECO_OK);
  deco_system *sys = deco_system_from_coo(ctx, &cA, &cB, &cC, NULL, NULL);
  deco_coo_clear(&cA);
  deco_coo_clear(&cB);
  deco_coo_clear(&cC);
  return sys;
}

static void test_aircraft(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys = aircraft(ctx);
  assert_non_null(sys);
  deco_env *env = deco_env_alloc(ctx, 2);
  assert_int_equal(deco_env_set(ctx, env, 0, deco_signal_step(ctx, 1.0, 0.0)), DECO_OK);
  assert_int_equal(deco_env_set(ctx, env, 1, deco_signal_step(ctx, 1.0, 0.0)), DECO_OK);
  size_t count = deco_grid_count(25.0, 0.01);
  assert_int_equal(count, 2501);
  double *Y = calloc(count * 4, sizeof *Y);
  assert_int_equal(deco_exact_reference(ctx, sys, env, 25.0, 0.01, Y, NULL), DECO_OK);

  FILE *fp = fopen(DECO_TEST_DATA "/num_aircraft_ref.csv", "r");
  assert_non_null(fp);
  char header[128];
  assert_non_null(fgets(header, sizeof header, fp));
  double ref[251][5], peak[4] = {0};
  for (int k = 0; k < 251; k++) {
    assert_int_equal(fscanf(fp, "%lf,%lf,%lf,%lf,%lf", &ref[k][0], &ref[k][1], &ref[k][2],
                            &ref[k][3], &ref[k][4]),
                     5);
    for (int j = 0; j < 4; j++)
      peak[j] = fmax(peak[j], fabs(ref[k][j + 1]));
  }
  fclose(fp);
  double worst[4] = {0};
  for (int k = 0; k < 251; k++)
    for (int j = 0; j < 4; j++)
      worst[j] = fmax(worst[j], fabs(Y[10 * k * 4 + j] - ref[k][j + 1]) / peak[j]);
  print_message("aircraft max rel error (to peak): %.2e %.2e %.2e %.2e\n", worst[0], worst[1],
                worst[2], worst[3]);
  /* 1e-12 always; with a long double wider than double the output step is
   * computed and applied in extended precision and the error is round-off. */
  double tol = LDBL_MANT_DIG > DBL_MANT_DIG ? 1e-15 : 1e-12;
  for (int j = 0; j < 4; j++)
    assert_true(worst[j] < tol);
  free(Y);
  deco_env_free(env);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_step),
      cmocka_unit_test(test_delayed_step),
      cmocka_unit_test(test_feedthrough_right),
      cmocka_unit_test(test_ramp),
      cmocka_unit_test(test_sine),
      cmocka_unit_test(test_pulse),
      cmocka_unit_test(test_table),
      cmocka_unit_test(test_exo_at_and_expm),
      cmocka_unit_test(test_errors),
      cmocka_unit_test(test_autonomous),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_large_system),
      cmocka_unit_test(test_aircraft),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
