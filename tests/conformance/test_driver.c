/* Conformance tests of the driver: the output grid and the step adjustment,
 * breakpoints and the side of the samples' inputs, adaptive dopri5 against a
 * closed form, divergence naming the block, interruption, argument checks,
 * the implicit methods above the dense limit, derivative counts (FSAL, one derivative per
 * multistep step), and that no stepper allocates inside the step loop. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "testutil.h"
#include "decosim/core.h"
#include "decosim/dense.h"
#include "decosim/integrate.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "testrhs.h"

typedef struct problem {
  deco_ctx *ctx;
  deco_system *sys;
  deco_env *env;
  csr_rhs rhs;
} problem;

/* x' = A x + B u, A n-by-n row-major (n <= 4), one input driven by sig. */
static void problem_make(problem *p, int n, const double *A_rm, const double *B,
                         const double *x0, deco_signal *sig) {
  double A[16], C[4];
  assert_true(n <= 4);
  for (int i = 0; i < n; i++) {
    C[i] = i == 0 ? 1.0 : 0.0;
    for (int j = 0; j < n; j++) A[i + j * n] = A_rm[i * n + j];
  }
  deco_coo a, b, c;
  memset(&a, 0, sizeof a);
  memset(&b, 0, sizeof b);
  memset(&c, 0, sizeof c);
  assert_int_equal(deco_coo_from_dense(p->ctx, &a, n, n, A), DECO_OK);
  assert_int_equal(deco_coo_from_dense(p->ctx, &b, n, 1, B), DECO_OK);
  assert_int_equal(deco_coo_from_dense(p->ctx, &c, 1, n, C), DECO_OK);
  p->sys = deco_system_from_coo(p->ctx, &a, &b, &c, NULL, x0);
  assert_non_null(p->sys);
  deco_coo_clear(&a);
  deco_coo_clear(&b);
  deco_coo_clear(&c);
  assert_non_null(sig);
  p->env = deco_env_alloc(p->ctx, 1);
  assert_non_null(p->env);
  assert_int_equal(deco_env_set(p->ctx, p->env, 0, sig), DECO_OK);
  csr_rhs_init(&p->rhs, p->sys);
}

static void problem_init(problem *p) {
  memset(p, 0, sizeof *p);
  p->ctx = deco_ctx_alloc();
  assert_non_null(p->ctx);
}

static void problem_free(problem *p) {
  deco_env_free(p->env);
  deco_system_free(p->sys);
  deco_ctx_free(p->ctx);
}

/* x' = -x + u */
static const double lag_A[1] = {-1.0};
static const double lag_B[1] = {1.0};

/* The damped oscillator of test_steppers.c: x1' = x2, x2' = -4 x1 - 0.4 x2 + u,
 * x(0) = (0.5, -0.2), u a unit step at 0 (closed form below). */
static const double osc_A[4] = {0.0, 1.0, -4.0, -0.4};
static const double osc_B[2] = {0.0, 1.0};
static const double osc_x0[2] = {0.5, -0.2};

static void osc_free(const double e[2], double s, double out[2]) {
  double sigma = 0.2, w2 = 4.0, wd = sqrt(w2 - sigma * sigma), d = exp(-sigma * s);
  out[0] = d * (e[0] * cos(wd * s) + (e[1] + sigma * e[0]) / wd * sin(wd * s));
  out[1] = d * (e[1] * cos(wd * s) - (sigma * e[1] + w2 * e[0]) / wd * sin(wd * s));
}

static void osc_exact(double t, double t0, double x[2]) {
  if (t < t0) {
    osc_free(osc_x0, t, x);
    return;
  }
  double at0[2], e[2];
  osc_free(osc_x0, t0, at0);
  at0[0] -= 0.25;
  osc_free(at0, t - t0, e);
  x[0] = e[0] + 0.25;
  x[1] = e[1];
}

/* ---- A recording sample callback ---- */

#define MAXREC 4096
typedef struct record {
  size_t count;
  size_t k[MAXREC];
  double t[MAXREC], x0[MAXREC], u0[MAXREC];
  /* optional: the closed form and the largest error against it */
  void (*exact)(double t, double t0, double *x);
  double t0, maxerr, maxabs;
  size_t n;
  /* optional: stop or interrupt */
  size_t stop_at;
  int stop_status;
  volatile sig_atomic_t *flag;
  /* allocation counts at the first and last samples */
  deco_ctx *ctx;
  long allocs_first, allocs_last;
} record;

static int on_sample(void *user, const deco_sample *smp) {
  size_t k = smp->k;
  double t = smp->t;
  const double *x = smp->x, *u = smp->u;
  record *r = user;
  if (r->count < MAXREC) {
    r->k[r->count] = k;
    r->t[r->count] = t;
    r->x0[r->count] = x[0];
    r->u0[r->count] = u[0];
  }
  r->count++;
  if (r->ctx) {
    if (k == 0) r->allocs_first = deco_ctx_alloc_count(r->ctx);
    r->allocs_last = deco_ctx_alloc_count(r->ctx);
  }
  if (r->exact) {
    double xe[4];
    r->exact(t, r->t0, xe);
    for (size_t i = 0; i < r->n; i++) {
      double e = fabs(x[i] - xe[i]);
      if (!(e <= r->maxerr)) r->maxerr = e;
      if (fabs(xe[i]) > r->maxabs) r->maxabs = fabs(xe[i]);
    }
  }
  if (r->stop_at && k == r->stop_at) {
    if (r->flag) *r->flag = 1;
    else return r->stop_status;
  }
  return DECO_OK;
}

static int drive(problem *p, const char *method, deco_drive_opts *o, record *rec,
                 deco_drive_stats *stats) {
  const deco_stepper_type *type = deco_stepper_type_lookup(method);
  assert_non_null(type);
  return deco_drive(p->ctx, type, p->sys, p->env, &p->rhs.rhs, o, on_sample, rec, stats);
}

static deco_drive_opts opts(double t_end, double dt_out, double h) {
  /* The spectrum's segment is the oscillator's (poles -0.2 +- 1.99i and the
   * signal's 0); only chebyshev reads it. */
  deco_drive_opts o = {.t_end = t_end, .dt_out = dt_out, .h = h, .rtol = 1e-6, .atol = 1e-9,
                       .spectrum_center = -0.1, .spectrum_halfwidth = 2.0};
  return o;
}

/* ---- The grid ---- */

static void test_grid(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_stats stats;
  deco_drive_opts o = opts(1.0, 0.3, 0.1);
  assert_int_equal(drive(&p, "euler", &o, &rec, &stats), DECO_OK);
  /* 0, 0.3, 0.6, 0.9 as products, and t_end last. */
  assert_int_equal(rec.count, 5);
  for (size_t k = 0; k < 4; k++) {
    assert_int_equal(rec.k[k], k);
    assert_true(rec.t[k] == (double)k * 0.3);
  }
  assert_true(rec.t[4] == 1.0);
  /* 0.3 / 0.1 is 2.9999999999999996: a multiple within the tolerance. */
  assert_int_equal(stats.h_adjusted, 0);
  assert_close(stats.h_used, 0.1, 1e-15, 0.0);
  assert_int_equal(stats.steps, 3 * 3 + 1);
  assert_int_equal(stats.rhs_evals, 10);
  assert_int_equal(stats.rejected, 0);
  /* Euler's x_k = 1 - 0.9^k at the samples (x(0) = 0, u = 1). */
  assert_close(rec.x0[1], 1.0 - pow(0.9, 3), 1e-14, 0.0);
  assert_close(rec.x0[4], 1.0 - pow(0.9, 10), 1e-14, 0.0);

  /* 25 / 0.01 gives 2501 samples, the last exactly at 25. */
  memset(&rec, 0, sizeof rec);
  o = opts(25.0, 0.01, 0.01);
  assert_int_equal(drive(&p, "rk4", &o, &rec, &stats), DECO_OK);
  assert_int_equal(rec.count, 2501);
  assert_true(rec.t[2500] == 25.0);
  assert_true(rec.t[1234] == 1234 * 0.01);
  assert_int_equal(stats.steps, 2500);
  problem_free(&p);
}

static void test_h_adjusted(void **state) {
  (void)state;
  static const struct {
    double h, h_used;
    int adjusted;
    long steps;
  } cases[] = {
      {0.03, 0.025, 1, 40}, {0.025, 0.025, 0, 40}, {0.1, 0.1, 0, 10}, {0.5, 0.1, 1, 10},
      {0.1 / 3.0 * (1.0 + 1e-11), 0.1 / 3.0, 0, 30},
  };
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    problem p;
    problem_init(&p);
    problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
    static record rec;
    memset(&rec, 0, sizeof rec);
    deco_drive_stats stats;
    deco_drive_opts o = opts(1.0, 0.1, cases[c].h);
    assert_int_equal(drive(&p, "heun", &o, &rec, &stats), DECO_OK);
    assert_int_equal(stats.h_adjusted, cases[c].adjusted);
    assert_close(stats.h_used, cases[c].h_used, 1e-15, 0.0);
    assert_int_equal(stats.steps, cases[c].steps);
    assert_int_equal(rec.count, 11);
    problem_free(&p);
  }
}

/* Breakpoints split steps; samples report u from the right (a sample at a
 * breakpoint sees the value after it). */
static void test_breakpoints_and_sample_side(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  /* x' = u, pulse of 1 on [0.25, 0.55) (breakpoints inside steps of 0.1),
   * then a separate run with a step at 0.4, an output time. */
  static const double zero[1] = {0.0};
  problem_make(&p, 1, zero, lag_B, NULL, deco_signal_pulse(p.ctx, 1.0, 0.25, 0.3));
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_stats stats;
  deco_drive_opts o = opts(1.0, 0.2, 0.1);
  assert_int_equal(drive(&p, "euler", &o, &rec, &stats), DECO_OK);
  assert_int_equal(stats.steps, 10 + 2);
  assert_int_equal(rec.count, 6);
  assert_close(rec.x0[5], 0.3, 1e-14, 1e-15);
  assert_close(rec.x0[2], 0.15, 1e-14, 1e-15);
  assert_close(rec.u0[2], 1.0, 0.0, 0.0);
  assert_close(rec.u0[3], 0.0, 0.0, 0.0);
  problem_free(&p);

  problem_init(&p);
  problem_make(&p, 1, zero, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.4));
  memset(&rec, 0, sizeof rec);
  assert_int_equal(drive(&p, "rk4", &o, &rec, &stats), DECO_OK);
  assert_true(rec.t[2] == 0.4);
  assert_close(rec.u0[1], 0.0, 0.0, 0.0);
  assert_close(rec.u0[2], 1.0, 0.0, 0.0);
  assert_close(rec.x0[2], 0.0, 0.0, 1e-15);
  assert_close(rec.x0[3], 0.2, 1e-14, 0.0);
  problem_free(&p);
}

/* ---- dopri5 adaptive ---- */

static void check_adaptive(double t0, double h0, int expect_rejections) {
  problem p;
  problem_init(&p);
  problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_step(p.ctx, 1.0, t0));
  static record rec;
  memset(&rec, 0, sizeof rec);
  rec.exact = osc_exact;
  rec.t0 = t0;
  rec.n = 2;
  deco_drive_stats stats;
  deco_drive_opts o = opts(10.0, 0.1, h0);
  o.rtol = 1e-8;
  o.atol = 1e-10;
  assert_int_equal(drive(&p, "dopri5", &o, &rec, &stats), DECO_OK);
  double tol = o.rtol * rec.maxabs + o.atol;
  print_message("dopri5 t0 %.2f: error %.3e (tol %.1e), %ld steps, %ld rejected, %ld evals\n", t0,
                rec.maxerr, tol, stats.steps, stats.rejected, stats.rhs_evals);
  assert_int_equal(rec.count, 101);
  assert_true(rec.t[100] == 10.0);
  assert_true(rec.maxerr <= 10.0 * tol);
  /* Far fewer steps than a fixed-step run of the same accuracy would take,
   * and more than a handful. */
  assert_true(stats.steps > 20 && stats.steps < 1000);
  if (expect_rejections) assert_true(stats.rejected >= 1);
  /* Each try takes six new derivatives (FSAL), plus the first of the run and
   * one after each breakpoint. */
  assert_int_equal(stats.rhs_evals, 6 * (stats.steps + stats.rejected) + 1 + (t0 > 0.0));
  problem_free(&p);
}

static void test_dopri5_adaptive(void **state) {
  (void)state;
  check_adaptive(0.0, 1.0, 1);  /* h = 1 is far too large: rejected */
  check_adaptive(0.35, 1e-3, 0); /* lands on the breakpoint */
}

/* ---- divergence ---- */

/* Euler on x' = -100 x with h = 0.05: x_k = (-4)^k overflows after 512 steps
 * (t = 25.6); the first output time that sees it is 26. */
static void test_divergence(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  static const double A[1] = {-100.0};
  static const double x0[1] = {1.0};
  problem_make(&p, 1, A, lag_B, x0, deco_signal_step(p.ctx, 0.0, 0.0));
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_opts o = opts(40.0, 1.0, 0.05);
  int status = drive(&p, "euler", &o, &rec, NULL);
  assert_int_equal(status, DECO_EDIVERGE);
  assert_int_equal(deco_ctx_status(p.ctx), DECO_EDIVERGE);
  assert_string_equal(deco_ctx_message(p.ctx), "state of block sys is not finite at t = 26");
  assert_int_equal(rec.count, 26);
  problem_free(&p);
}

/* With several blocks the message names the one holding the first non-finite
 * state: G = 1/(s+1) stays bounded, H = 1/(s-100) overflows. */
static void test_divergence_names_block(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  deco_model *m = deco_model_alloc(p.ctx);
  assert_non_null(m);
  int in = deco_model_declare_input(p.ctx, m, "u", DECO_NOLOC);
  int g = deco_model_declare_block(p.ctx, m, "G", DECO_NOLOC);
  int hb = deco_model_declare_block(p.ctx, m, "H", DECO_NOLOC);
  assert_true(in >= 0 && g >= 0 && hb >= 0);
  deco_sigref ref = {DECO_SIG_INPUT, in, 0, DECO_NOLOC};
  static const double one[1] = {1.0}, dg[2] = {1.0, 1.0}, dh[2] = {-100.0, 1.0};
  assert_int_equal(deco_model_set_tf(p.ctx, m, g, DECO_NOLOC, one, 0, dg, 1, ref), DECO_OK);
  assert_int_equal(deco_model_set_tf(p.ctx, m, hb, DECO_NOLOC, one, 0, dh, 1, ref), DECO_OK);
  p.sys = deco_system_assemble(p.ctx, m);
  deco_model_free(m);
  assert_non_null(p.sys);
  p.env = deco_env_alloc(p.ctx, 1);
  assert_int_equal(deco_env_set(p.ctx, p.env, 0, deco_signal_step(p.ctx, 1.0, 0.0)), DECO_OK);
  csr_rhs_init(&p.rhs, p.sys);
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_opts o = opts(100.0, 1.0, 0.05);
  assert_int_equal(drive(&p, "rk4", &o, &rec, NULL), DECO_EDIVERGE);
  const char *msg = deco_ctx_message(p.ctx);
  assert_non_null(strstr(msg, "state of block H is not finite at t = "));
  problem_free(&p);
}

/* ---- stopping ---- */

static void test_interrupt_and_stop(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_watch w = {0, 0, 0, 0};
  deco_ctx_watch(p.ctx, &w);
  rec.stop_at = 3;
  rec.flag = &w.stop;
  deco_drive_opts o = opts(1.0, 0.1, 0.05);
  assert_int_equal(drive(&p, "trapezoid", &o, &rec, NULL), DECO_EINTERRUPT);
  assert_int_equal(rec.count, 4);

  deco_ctx_watch(p.ctx, NULL);
  memset(&rec, 0, sizeof rec);
  rec.stop_at = 5;
  rec.stop_status = DECO_EIO;
  o = opts(1.0, 0.1, 0.05);
  assert_int_equal(drive(&p, "dopri5", &o, &rec, NULL), DECO_EIO);
  assert_int_equal(rec.count, 6);
  problem_free(&p);
}

static void test_bad_arguments(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
  static record rec;
  deco_drive_opts bad[] = {opts(0.0, 0.1, 0.1), opts(1.0, NAN, 0.1), opts(1.0, 0.1, 0.0),
                           opts(INFINITY, 0.1, 0.1), opts(1.0, 0.1, -1.0)};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    memset(&rec, 0, sizeof rec);
    assert_int_equal(drive(&p, "rk4", &bad[i], &rec, NULL), DECO_EINVAL);
    assert_int_equal(rec.count, 0);
  }
  deco_drive_opts o = opts(1.0, 0.1, 0.1);
  o.rtol = 0.0;
  o.atol = 0.0;
  assert_int_equal(drive(&p, "dopri5", &o, &rec, NULL), DECO_EINVAL);
  o.fixed_step = 1; /* tolerances do not matter at a fixed step */
  assert_int_equal(drive(&p, "dopri5", &o, &rec, NULL), DECO_OK);
  deco_rhs wrong = p.rhs.rhs;
  wrong.n = 2;
  o = opts(1.0, 0.1, 0.1);
  assert_int_equal(deco_drive(p.ctx, deco_stepper_type_lookup("rk4"), p.sys, p.env, &wrong, &o,
                              on_sample, &rec, NULL),
                   DECO_EINVAL);
  assert_int_equal(deco_drive(p.ctx, deco_stepper_type_lookup("rk4"), p.sys, NULL, &p.rhs.rhs,
                              &o, on_sample, &rec, NULL),
                   DECO_EINVAL);
  problem_free(&p);
}

/* Above the dense limit the implicit methods factor with KLU: 5001 lags
 * x' = -x + 1 from 0, whose backward-Euler values at h = 0.5 are
 * 1 - (2/3)^k. */
static void test_implicit_limit(void **state) {
  (void)state;
  problem p;
  problem_init(&p);
  int n = 5001;
  deco_coo a, b;
  memset(&a, 0, sizeof a);
  memset(&b, 0, sizeof b);
  assert_int_equal(deco_coo_init(p.ctx, &a, n, n, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(p.ctx, &b, n, 1, (size_t)n), DECO_OK);
  for (int i = 0; i < n; i++) {
    a.row[i] = a.col[i] = b.row[i] = i;
    b.col[i] = 0;
    a.val[i] = -1.0;
    b.val[i] = 1.0;
  }
  a.nnz = b.nnz = (size_t)n;
  p.sys = deco_system_from_coo(p.ctx, &a, &b, NULL, NULL, NULL);
  deco_coo_clear(&a);
  deco_coo_clear(&b);
  assert_non_null(p.sys);
  p.env = deco_env_alloc(p.ctx, 1);
  assert_int_equal(deco_env_set(p.ctx, p.env, 0, deco_signal_step(p.ctx, 1.0, 0.0)), DECO_OK);
  csr_rhs_init(&p.rhs, p.sys);
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_opts o = opts(1.0, 0.5, 0.5);
  assert_int_equal(drive(&p, "backward-euler", &o, &rec, NULL), DECO_OK);
  assert_int_equal(rec.count, 3);
  assert_close(rec.x0[1], 1.0 / 3.0, 1e-15, 0.0);
  assert_close(rec.x0[2], 5.0 / 9.0, 1e-15, 0.0);
  /* The explicit methods take it too. */
  memset(&rec, 0, sizeof rec);
  assert_int_equal(drive(&p, "euler", &o, &rec, NULL), DECO_OK);
  assert_int_equal(rec.count, 3);
  problem_free(&p);
}

/* ---- derivative counts ---- */

static void test_rhs_evals(void **state) {
  (void)state;
  static const struct {
    const char *name;
    long evals;
  } cases[] = {
      {"euler", 10},  {"heun", 20},  {"rk4", 40},
      {"dopri5", 61}, /* 7, then 6 per step (first same as last) */
      {"ab2", 13},    /* one rk4 start, then one derivative per step */
      {"ab3", 16},    /* two rk4 starts */
      {"backward-euler", 10}, /* the forcing alone */
      {"trapezoid", 20},
  };
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    problem p;
    problem_init(&p);
    problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
    static record rec;
    memset(&rec, 0, sizeof rec);
    deco_drive_stats stats;
    deco_drive_opts o = opts(1.0, 0.5, 0.1);
    o.fixed_step = 1;
    assert_int_equal(drive(&p, cases[c].name, &o, &rec, &stats), DECO_OK);
    if (stats.rhs_evals != cases[c].evals)
      print_error("%s: %ld evaluations\n", cases[c].name, stats.rhs_evals);
    assert_int_equal(stats.rhs_evals, cases[c].evals);
    assert_int_equal(stats.steps, 10);
    problem_free(&p);
  }
  /* A breakpoint at 0.35 splits a step and restarts ab2: steps 0.3-0.35
   * (rk4, new size), 0.35-0.4 (rk4, after the breakpoint), 0.4-0.5 (rk4, size
   * changed back), then one derivative per step. */
  problem p;
  problem_init(&p);
  problem_make(&p, 1, lag_A, lag_B, NULL, deco_signal_step(p.ctx, 1.0, 0.35));
  static record rec;
  memset(&rec, 0, sizeof rec);
  deco_drive_stats stats;
  deco_drive_opts o = opts(1.0, 0.5, 0.1);
  assert_int_equal(drive(&p, "ab2", &o, &rec, &stats), DECO_OK);
  assert_int_equal(stats.steps, 11);
  assert_int_equal(stats.rhs_evals, 4 + 1 + 1 + 4 + 4 + 4 + 1 + 1 + 1 + 1 + 1);
  problem_free(&p);
}

/* ---- no allocation inside the step loop ---- */

/* Every stepper, with breakpoints off the step grid (pulse edges at 0.2537
 * and 0.6537), an adjusted step, and a sine, so that shortened steps of
 * several sizes are taken and the caches are exercised. */
static void test_no_alloc_in_loop(void **state) {
  (void)state;
  int ntypes = 0;
  const deco_stepper_type *const *types = deco_stepper_types(&ntypes);
  for (int i = 0; i < ntypes; i++) {
    problem p;
    problem_init(&p);
    problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_pulse(p.ctx, 1.0, 0.2537, 0.4));
    static record rec;
    memset(&rec, 0, sizeof rec);
    rec.ctx = p.ctx;
    deco_drive_stats stats;
    deco_drive_opts o = opts(3.0, 0.1, 0.03);
    int status = deco_drive(p.ctx, types[i], p.sys, p.env, &p.rhs.rhs, &o, on_sample, &rec,
                            &stats);
    if (status != DECO_OK) print_error("%s: %s\n", deco_stepper_type_name(types[i]),
                                       deco_ctx_message(p.ctx));
    assert_int_equal(status, DECO_OK);
    assert_int_equal(rec.count, 31);
    assert_true(rec.allocs_first > 0);
    if (rec.allocs_last != rec.allocs_first)
      print_error("%s allocates in its loop\n", deco_stepper_type_name(types[i]));
    assert_int_equal(rec.allocs_last, rec.allocs_first);
    problem_free(&p);
  }
}

/* Fail the n-th allocation of a run, for n = 1, 2, ... until the run
 * succeeds: every failure is DECO_ENOMEM with nothing sampled, and (under
 * ASan) nothing leaks. */
static void test_alloc_failures(void **state) {
  (void)state;
  int ntypes = 0;
  const deco_stepper_type *const *types = deco_stepper_types(&ntypes);
  for (int i = 0; i < ntypes; i++) {
    problem p;
    problem_init(&p);
    problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_pulse(p.ctx, 1.0, 0.25, 0.4));
    static record rec;
    deco_drive_opts o = opts(1.0, 0.1, 0.03);
    int status = DECO_ENOMEM;
    long n = 1;
    for (; status == DECO_ENOMEM && n < 100; n++) {
      memset(&rec, 0, sizeof rec);
      deco_ctx_clear(p.ctx);
      deco_ctx_fail_after(p.ctx, n);
      status = deco_drive(p.ctx, types[i], p.sys, p.env, &p.rhs.rhs, &o, on_sample, &rec, NULL);
      deco_ctx_fail_after(p.ctx, 0);
      if (status == DECO_ENOMEM) {
        assert_int_equal(deco_ctx_status(p.ctx), DECO_ENOMEM);
        assert_int_equal(rec.count, 0);
      }
    }
    assert_int_equal(status, DECO_OK);
    assert_true(n > 3);
    assert_int_equal(rec.count, 11);
    problem_free(&p);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_grid),
      cmocka_unit_test(test_h_adjusted),
      cmocka_unit_test(test_breakpoints_and_sample_side),
      cmocka_unit_test(test_dopri5_adaptive),
      cmocka_unit_test(test_divergence),
      cmocka_unit_test(test_divergence_names_block),
      cmocka_unit_test(test_interrupt_and_stop),
      cmocka_unit_test(test_bad_arguments),
      cmocka_unit_test(test_implicit_limit),
      cmocka_unit_test(test_rhs_evals),
      cmocka_unit_test(test_no_alloc_in_loop),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
