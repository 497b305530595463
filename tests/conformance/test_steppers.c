/* Conformance battery over every stepper, through one table: observed order
 * under halving h on closed-form problems (smooth, and across a delayed step
 * that splits a step of the coarsest h), the breakpoint side rule, and a stiff
 * case.  Reference values are closed forms written out below; decosim's own
 * output is never a reference. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "testutil.h"
#include "decosim/analysis.h"
#include "decosim/core.h"
#include "decosim/dense.h"
#include "decosim/integrate.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "testrhs.h"

/* ---- Problems: x' = A x + B u with one input ---- */

typedef struct problem {
  deco_ctx *ctx;
  deco_system *sys;
  deco_env *env;
  csr_rhs rhs;
} problem;

/* A is n-by-n row-major, B n entries; sig is taken over. */
static void problem_make(problem *p, int n, const double *A_rm, const double *B,
                         const double *x0, deco_signal *sig) {
  double A[16], C[16];
  assert_true(n <= 4);
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      A[i + j * n] = A_rm[i * n + j];
      C[i + j * n] = i == j ? 1.0 : 0.0;
    }
  deco_coo a, b, c;
  memset(&a, 0, sizeof a);
  memset(&b, 0, sizeof b);
  memset(&c, 0, sizeof c);
  assert_int_equal(deco_coo_from_dense(p->ctx, &a, n, n, A), DECO_OK);
  assert_int_equal(deco_coo_from_dense(p->ctx, &b, n, 1, B), DECO_OK);
  assert_int_equal(deco_coo_from_dense(p->ctx, &c, n, n, C), DECO_OK);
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

static void problem_free(problem *p) {
  deco_env_free(p->env);
  deco_system_free(p->sys);
}

/* ---- Closed forms ---- */

/* The damped oscillator x1' = x2, x2' = -w^2 x1 - 2 zeta w x2 + u, w = 2,
 * zeta = 0.1, x(0) = (0.5, -0.2), u a unit step at T0.  A deviation e from
 * the equilibrium evolves as
 *   e1(s) = exp(-sigma s) (e1 cos(wd s) + (e2 + sigma e1) / wd sin(wd s)),
 *   e2(s) = exp(-sigma s) (e2 cos(wd s) - (sigma e2 + w^2 e1) / wd sin(wd s)),
 * sigma = zeta w, wd = sqrt(w^2 - sigma^2); the equilibrium is 0 before T0 and
 * (1/w^2, 0) after it. */
#define OSC_W 2.0
#define OSC_SIGMA 0.2
static const double osc_A[4] = {0.0, 1.0, -OSC_W * OSC_W, -2.0 * OSC_SIGMA};
static const double osc_B[2] = {0.0, 1.0};
static const double osc_x0[2] = {0.5, -0.2};

static void osc_free(const double e[2], double s, double out[2]) {
  double wd = sqrt(OSC_W * OSC_W - OSC_SIGMA * OSC_SIGMA), d = exp(-OSC_SIGMA * s);
  double cs = cos(wd * s), sn = sin(wd * s);
  out[0] = d * (e[0] * cs + (e[1] + OSC_SIGMA * e[0]) / wd * sn);
  out[1] = d * (e[1] * cs - (OSC_SIGMA * e[1] + OSC_W * OSC_W * e[0]) / wd * sn);
}

static void osc_exact(double t, double t0, double x[2]) {
  double xss = 1.0 / (OSC_W * OSC_W);
  if (t < t0) {
    osc_free(osc_x0, t, x);
    return;
  }
  double at0[2], e[2];
  osc_free(osc_x0, t0, at0);
  at0[0] -= xss;
  osc_free(at0, t - t0, e);
  x[0] = e[0] + xss;
  x[1] = e[1];
}

/* x1' = -x1 + u, x2' = a (x1 - x2), a = 1e4, x(0) = 0, u a unit step at 0:
 * x1 = 1 - e^{-t}, x2 = 1 - (a e^{-t} - e^{-a t}) / (a - 1). */
#define STIFF_A 1e4
static const double stiff_A[4] = {-1.0, 0.0, STIFF_A, -STIFF_A};
static const double stiff_B[2] = {1.0, 0.0};

static void stiff_exact(double t, double t0, double x[2]) {
  (void)t0;
  x[0] = 1.0 - exp(-t);
  x[1] = 1.0 - (STIFF_A * exp(-t) - exp(-STIFF_A * t)) / (STIFF_A - 1.0);
}

/* x' = u, u a unit step at T0, x(0) = 0: x = max(0, t - T0). */
static const double int_A[1] = {0.0};
static const double int_B[1] = {1.0};
static void int_exact(double t, double t0, double x[1]) { x[0] = t > t0 ? t - t0 : 0.0; }

/* The lag x' = -x + u, x(0) = 0, driven by each kind of signal.  On a piece
 * where u = v + m s (s the time since the piece began at state xb) the
 * solution is x = (v - m) + m s + (xb - v + m) e^{-s}; a sine
 * u = sin(w t + phi) gives x = xp(t) - xp(0) e^{-t} with
 * xp = (sin(w t + phi) - w cos(w t + phi)) / (1 + w^2). */
static const double lag_A[1] = {-1.0};
static const double lag_B[1] = {1.0};

/* Piecewise linear input through (pt, pv), constant outside (a ramp, a pulse
 * and a table are all of this form); x at t by propagating piece by piece. */
static double lag_pwl(const double *pt, const double *pv, int np, double t) {
  double x = 0.0, ta = 0.0;
  for (int i = 0; i <= np; i++) {
    double tb = i < np ? pt[i] : INFINITY;
    if (tb <= ta) continue;
    double v, m;
    if (i == 0 || i == np) {
      v = pv[i == 0 ? 0 : np - 1];
      m = 0.0;
    } else {
      m = (pv[i] - pv[i - 1]) / (pt[i] - pt[i - 1]);
      v = pv[i - 1] + m * (ta - pt[i - 1]);
    }
    double end = t < tb ? t : tb, s = end - ta;
    x = (v - m) + m * s + (x - v + m) * exp(-s);
    if (t <= tb) return x;
    ta = tb;
  }
  return x;
}

static const double table_t[4] = {0.0, 0.4, 1.2, 2.0};
static const double table_v[4] = {0.0, 1.0, -0.5, 0.5};

static void lag_ramp(double t, double t0, double x[1]) {
  double s = t - t0;
  x[0] = s > 0.0 ? s - 1.0 + exp(-s) : 0.0;
}
static void lag_table(double t, double t0, double x[1]) {
  (void)t0;
  x[0] = lag_pwl(table_t, table_v, 4, t);
}
static void lag_pulse(double t, double t0, double x[1]) {
  /* 1 on [t0, t0 + 0.4) */
  if (t <= t0) {
    x[0] = 0.0;
  } else if (t <= t0 + 0.4) {
    x[0] = 1.0 - exp(-(t - t0));
  } else {
    x[0] = (1.0 - exp(-0.4)) * exp(-(t - t0 - 0.4));
  }
}
#define SINE_W (2.0 * 3.14159265358979323846 * 0.5)
#define SINE_PHI 0.3
static double sine_xp(double t) {
  return (sin(SINE_W * t + SINE_PHI) - SINE_W * cos(SINE_W * t + SINE_PHI)) /
         (1.0 + SINE_W * SINE_W);
}
static void lag_sine(double t, double t0, double x[1]) {
  (void)t0;
  x[0] = sine_xp(t) - sine_xp(0.0) * exp(-t);
}

/* ---- Running and measuring ---- */

typedef struct measure {
  void (*exact)(double t, double t0, double *x);
  double t0;
  size_t n;
  double maxerr, maxabs;
} measure;

static int on_sample(void *user, const deco_sample *smp) {
  size_t k = smp->k;
  double t = smp->t;
  const double *x = smp->x, *u = smp->u;
  (void)k;
  (void)u;
  measure *m = user;
  double xe[4];
  m->exact(t, m->t0, xe);
  for (size_t i = 0; i < m->n; i++) {
    double e = fabs(x[i] - xe[i]);
    if (!(e <= m->maxerr)) m->maxerr = e;
    if (fabs(x[i]) > m->maxabs) m->maxabs = fabs(x[i]);
  }
  return DECO_OK;
}

/* The precision the runs below use (tests of single precision set it), and
 * whether they take free steps (the Hermite interpolant between steps). */
static int g_precision = DECO_PRECISION_DOUBLE;
static int g_free = 0;
/* chebyshev's segment (centre, imaginary half-width) for the problem at
 * hand, set with its closed-form poles. */
static double g_center = 0.0, g_halfwidth = 1.0;

/* The largest state error over the output grid of [0, t_end] with dt_out. */
static double run_error(problem *p, const char *method, double h, double t_end, double dt_out,
                        void (*exact)(double, double, double *), double t0, double *maxabs) {
  const deco_stepper_type *type = deco_stepper_type_lookup(method);
  assert_non_null(type);
  /* taylor's tolerance is its truncation: at 1e-16 it is exact up to
   * round-off, and it is held to that like exact. */
  double rtol = strcmp(method, "taylor") == 0 || strcmp(method, "chebyshev") == 0 ? 1e-16 : 1e-8;
  deco_drive_opts o = {.t_end = t_end,
                       .dt_out = dt_out,
                       .h = h,
                       .rtol = rtol,
                       .atol = 1e-10,
                       .fixed_step = 1,
                       .precision = g_precision,
                       .free_steps = g_free,
                       .spectrum_center = g_center,
                       .spectrum_halfwidth = g_halfwidth};
  if (strcmp(method, "chebyshev") == 0) {
    double spread = 0.0;
    assert_int_equal(deco_analysis_enclosure(p->ctx, p->sys, p->env, &o.spectrum_center,
                                             &o.spectrum_halfwidth, &spread),
                     DECO_OK);
  }
  measure m = {exact, t0, deco_system_nstates(p->sys), 0.0, 0.0};
  deco_drive_stats stats;
  int status = deco_drive(p->ctx, type, p->sys, p->env, &p->rhs.rhs, &o, on_sample, &m, &stats);
  if (status != DECO_OK) print_error("%s: %s\n", method, deco_ctx_message(p->ctx));
  assert_int_equal(status, DECO_OK);
  if (maxabs) *maxabs = m.maxabs;
  return m.maxerr;
}

/* Every stepper, its theoretical order (0: exact) and the coarsest step of its
 * order test, chosen so that the three errors are in the asymptotic range and
 * far above round-off. */
typedef struct method_case {
  const char *name;
  int order;
  double h;
} method_case;

static const method_case cases[] = {
    {"euler", 1, 0.004},    {"backward-euler", 1, 0.004}, {"trapezoid", 2, 0.02},
    {"heun", 2, 0.02},      {"rk4", 4, 0.2 / 3},              {"ab2", 2, 0.02},
    {"ab3", 3, 0.02},       {"dopri5", 5, 0.1},           {"exact", 0, 0.1},
    {"taylor", 0, 0.5},     {"chebyshev", 0, 2.0},
};
#define NCASES (sizeof cases / sizeof cases[0])

static void check_orders(double t0) {
  int ntypes = 0;
  const deco_stepper_type *const *types = deco_stepper_types(&ntypes);
  assert_int_equal(ntypes, (int)NCASES);
  for (int i = 0; i < ntypes; i++) assert_string_equal(deco_stepper_type_name(types[i]), cases[i].name);
  for (size_t c = 0; c < NCASES; c++) {
    problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
    problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_step(p.ctx, 1.0, t0));
    double e[3];
    for (int i = 0; i < 3; i++)
      e[i] = run_error(&p, cases[c].name, cases[c].h / (double)(1 << i), 4.0, 0.2, osc_exact,
                       t0, NULL);
    if (cases[c].order == 0) {
      for (int i = 0; i < 3; i++) assert_close(e[i], 0.0, 0.0, 1e-13);
    } else {
      double p1 = log2(e[0] / e[1]), p2 = log2(e[1] / e[2]);
      print_message("%-15s t0 %.2f errors %.3e %.3e %.3e  orders %.3f %.3f\n", cases[c].name, t0,
                    e[0], e[1], e[2], p1, p2);
      assert_close(p1, (double)cases[c].order, 0.0, 0.1);
      assert_close(p2, (double)cases[c].order, 0.0, 0.1);
    }
    problem_free(&p);
    deco_ctx_free(p.ctx);
  }
}

/* The oscillator driven by a step at t = 0 (no breakpoint inside the run). */
static void test_order_smooth(void **state) {
  (void)state;
  check_orders(0.0);
}

/* The same with the step at t0 = 0.35, which splits a step of the coarsest h
 * of every method: without landing on it, or with the wrong side of the
 * signal in a stage, every method drops to order 1. */
static void test_order_delayed(void **state) {
  (void)state;
  for (size_t c = 0; c < NCASES; c++) {
    double r = 0.35 / cases[c].h;
    assert_true(fabs(r - nearbyint(r)) > 0.1);
  }
  check_orders(0.35);
}

/* Observed orders in single precision (DESIGN section 5: both precisions
 * from one source).  The steps are coarser than in double, so that the
 * truncation error at the finest step (about 1e-4 or more) stays far above
 * float's round-off (the unit roundoff is 6e-8, and a few hundred steps
 * accumulate 1e-6); the oscillator is sampled every 0.8 so that no step is
 * cut by the grid.  The finest error must also be clearly above double's
 * round-off but the run must really be float: each method's error at its
 * finest step is compared with the same run in double, and for a
 * high-order method (where truncation is smallest) the two must differ by
 * more than double's round-off could explain. */
typedef struct single_case {
  const char *name;
  int order;
  double h;   /* the coarsest step; dt_out / h is a power of 2 */
  double tol; /* on each observed order */
  int ratios; /* observed orders checked: 2, or 1 for dopri5 (below) */
} single_case;

static void test_order_single(void **state) {
  (void)state;
  /* dopri5's asymptotic range on this oscillator starts near h = 0.1, where
   * its error (1.7e-7) is already float's round-off: only the first halving
   * of its coarsest steps is above it, and that one is still pre-asymptotic
   * (5.4 in double as in single), hence the wider tolerance. */
  static const single_case sc[] = {
      {"euler", 1, 0.0125, 0.15, 2}, {"backward-euler", 1, 0.0125, 0.15, 2},
      {"trapezoid", 2, 0.1, 0.15, 2}, {"heun", 2, 0.1, 0.15, 2},
      {"rk4", 4, 0.2, 0.15, 2},       {"ab2", 2, 0.05, 0.15, 2},
      {"ab3", 3, 0.1, 0.15, 2},       {"dopri5", 5, 0.4, 0.5, 1},
  };
  for (size_t c = 0; c < sizeof sc / sizeof sc[0]; c++) {
    problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
    problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_step(p.ctx, 1.0, 0.0));
    double e[3], ed;
    g_precision = DECO_PRECISION_SINGLE;
    for (int i = 0; i < 3; i++)
      e[i] = run_error(&p, sc[c].name, sc[c].h / (double)(1 << i), 8.0, 0.8, osc_exact, 0.0,
                       NULL);
    g_precision = DECO_PRECISION_DOUBLE;
    ed = run_error(&p, sc[c].name, sc[c].h / 4.0, 8.0, 0.8, osc_exact, 0.0, NULL);
    double p1 = log2(e[0] / e[1]), p2 = log2(e[1] / e[2]);
    print_message("single %-15s errors %.3e %.3e %.3e (double %.3e)  orders %.3f %.3f\n",
                  sc[c].name, e[0], e[1], e[2], ed, p1, p2);
    assert_close(p1, (double)sc[c].order, 0.0, sc[c].tol);
    if (sc[c].ratios > 1) assert_close(p2, (double)sc[c].order, 0.0, sc[c].tol);
    /* Float arithmetic, not double rounded at the end: the finest run
     * differs from the same run in double by more than double's round-off. */
    assert_true(fabs(e[2] - ed) > 1e-9);
    problem_free(&p);
    deco_ctx_free(p.ctx);
  }
}

/* Free steps (deco_drive_opts.free_steps): steps of h > dt_out, not cut by
 * the output grid, landing on the breakpoint at 0.3 (between two samples of
 * the grid of 0.007; the stretches 0.3 and 3.6 are whole multiples of every
 * h, so that each halving halves every step), and most samples from the
 * cubic Hermite interpolant, whose
 * error is O(h^4): every method keeps its order up to 4, measured over all
 * samples against the closed form; dopri5 drops to the interpolant's 4. */
static void test_free_steps(void **state) {
  (void)state;
  static const single_case fc[] = {
      {"euler", 1, 0.01, 0.1, 2}, {"heun", 2, 0.075, 0.1, 2}, {"trapezoid", 2, 0.075, 0.1, 2},
      {"rk4", 4, 0.3, 0.15, 2},   {"ab3", 3, 0.02, 0.1, 2}, {"dopri5", 4, 0.3, 0.35, 2},
  };
  for (size_t c = 0; c < sizeof fc / sizeof fc[0]; c++) {
    problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
    problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_step(p.ctx, 1.0, 0.3));
    double e[3];
    g_free = 1;
    for (int i = 0; i < 3; i++)
      e[i] = run_error(&p, fc[c].name, fc[c].h / (double)(1 << i), 3.9, 0.007, osc_exact, 0.3,
                       NULL);
    g_free = 0;
    double p1 = log2(e[0] / e[1]), p2 = log2(e[1] / e[2]);
    print_message("free %-10s errors %.3e %.3e %.3e  orders %.3f %.3f\n", fc[c].name, e[0], e[1],
                  e[2], p1, p2);
    assert_close(p1, (double)fc[c].order, 0.0, fc[c].tol);
    assert_close(p2, (double)fc[c].order, 0.0, fc[c].tol);
    problem_free(&p);
    deco_ctx_free(p.ctx);
  }
}

/* exact in single: e^{M h} rounded to float, products in float; the error
 * is float round-off (above 1e-8, below 1e-5 of the state) and does not
 * depend on the step the way truncation would. */
static void test_exact_single(void **state) {
  (void)state;
  problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
  problem_make(&p, 2, osc_A, osc_B, osc_x0, deco_signal_step(p.ctx, 1.0, 0.35));
  g_precision = DECO_PRECISION_SINGLE;
  double e = run_error(&p, "exact", 0.1, 4.0, 0.2, osc_exact, 0.35, NULL);
  g_precision = DECO_PRECISION_DOUBLE;
  print_message("single exact error %.3e\n", e);
  assert_true(e > 1e-9 && e < 1e-5);
  problem_free(&p);
  deco_ctx_free(p.ctx);
}

/* x' = u with a step at 0.35: a piecewise constant derivative that every
 * method integrates exactly when it lands on the breakpoint and takes u from
 * the step's own side (a stage at the end of [0.3, 0.35] must see 0, one at
 * the start of [0.35, 0.4] must see 1).  Any mistake costs h * 1. */
static void test_breakpoint_side(void **state) {
  (void)state;
  for (size_t c = 0; c < NCASES; c++) {
    problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
    problem_make(&p, 1, int_A, int_B, NULL, deco_signal_step(p.ctx, 1.0, 0.35));
    double err = run_error(&p, cases[c].name, 0.1, 1.0, 0.2, int_exact, 0.35, NULL);
    if (err > 1e-14) print_error("%s: error %g\n", cases[c].name, err);
    assert_close(err, 0.0, 0.0, 1e-14);
    problem_free(&p);
    deco_ctx_free(p.ctx);
  }
}

/* Every kind of signal (ramp, sine, pulse, table) through the lag: the exact
 * stepper at round-off, and rk4 and dopri5 keep their orders (stage times
 * right for signals that vary inside a step).  The breakpoints (0.2, 0.4,
 * 0.6, 1.2, 2) lie on every step grid here, so that the error constant is the
 * same at every h; test_order_delayed covers breakpoints that split steps. */
static void test_signal_kinds(void **state) {
  (void)state;
  for (int kind = 0; kind < 4; kind++) {
    static void (*const exact[4])(double, double, double *) = {lag_ramp, lag_sine, lag_pulse,
                                                                 lag_table};
    static const char *const methods[5] = {"exact", "rk4", "dopri5", "taylor", "chebyshev"};
    static const double h0[5] = {0.1, 0.2 / 3.0, 0.1, 0.5, 2.0};
    for (int mth = 0; mth < 5; mth++) {
      problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
      deco_signal *sig = kind == 0   ? deco_signal_ramp(p.ctx, 1.0, 0.4)
                         : kind == 1 ? deco_signal_sine(p.ctx, 1.0, 0.5, SINE_PHI)
                         : kind == 2 ? deco_signal_pulse(p.ctx, 1.0, 0.2, 0.4)
                                     : deco_signal_table(p.ctx, table_t, table_v, 4);
      problem_make(&p, 1, lag_A, lag_B, NULL, sig);
      double e[3];
      for (int i = 0; i < 3; i++)
        e[i] = run_error(&p, methods[mth], h0[mth] / (double)(1 << i), 5.0, 0.2, exact[kind],
                         kind == 0 ? 0.4 : 0.2, NULL);
      if (mth == 0 || mth >= 3) {
        for (int i = 0; i < 3; i++) assert_close(e[i], 0.0, 0.0, 1e-13);
      } else {
        double order = mth == 1 ? 4.0 : 5.0;
        double p1 = log2(e[0] / e[1]), p2 = log2(e[1] / e[2]);
        print_message("signal %d %-6s errors %.3e %.3e %.3e  orders %.3f %.3f\n", kind,
                      methods[mth], e[0], e[1], e[2], p1, p2);
        /* On x' = -x the coarsest pair is still pre-asymptotic for dopri5
         * (p = 5 + O(h): 5.12 at h = 0.1, 5.06 at h = 0.05), so the finer
         * ratio is the one held to 0.1. */
        assert_close(p1, order, 0.0, 0.2);
        assert_close(p2, order, 0.0, 0.1);
      }
      problem_free(&p);
      deco_ctx_free(p.ctx);
    }
  }
}

/* Eigenvalues -1 and -1e4 at h = 0.01 (h lambda = -100): the A-stable methods
 * stay bounded and accurate, the exact stepper is exact.  Tolerances: backward
 * Euler's first-order error on the slow mode (h/2 max t e^{-t} ~ 2e-3); the
 * trapezoid rule is A- but not L-stable, so the fast transient (amplitude
 * 1/(a - 1) = 1e-4) decays only by |R(-100)| = 49/51 per step, which dominates
 * its error at the first samples; the exact stepper is limited by the
 * norm-relative accuracy of e^{M h} with |M h| ~ 100 (about 1e-14 per step on
 * the slow entries, accumulating to ~5e-13), not by truncation. */
static void test_stiff(void **state) {
  (void)state;
  static const struct {
    const char *name;
    double tol;
  } stiff[] = {{"backward-euler", 5e-3}, {"trapezoid", 2e-4}, {"exact", 1e-12}};
  for (size_t c = 0; c < 3; c++) {
    problem p = {deco_ctx_alloc(), NULL, NULL, {{0}, {0}, {0}}};
    problem_make(&p, 2, stiff_A, stiff_B, NULL, deco_signal_step(p.ctx, 1.0, 0.0));
    double maxabs = 0.0;
    double err = run_error(&p, stiff[c].name, 0.01, 5.0, 0.05, stiff_exact, 0.0, &maxabs);
    print_message("%-15s stiff error %.3e, max |x| %.6f\n", stiff[c].name, err, maxabs);
    assert_true(maxabs <= 1.0 + 1e-9);
    assert_close(err, 0.0, 0.0, stiff[c].tol);
    problem_free(&p);
    deco_ctx_free(p.ctx);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_order_smooth),
      cmocka_unit_test(test_order_delayed),
      cmocka_unit_test(test_order_single),
      cmocka_unit_test(test_exact_single),
      cmocka_unit_test(test_free_steps),
      cmocka_unit_test(test_breakpoint_side),
      cmocka_unit_test(test_signal_kinds),
      cmocka_unit_test(test_stiff),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
