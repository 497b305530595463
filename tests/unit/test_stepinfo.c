/* Step information and DC gains (src/analysis/stepinfo.c, dcgain.c).
 * References: closed forms (a first-order lag: rise ln 9, settling ln 50; a
 * second-order system with zeta = 0.5: overshoot 100 e^{-pi zeta /
 * sqrt(1 - zeta^2)} = 16.303 %, peak time pi / (wn sqrt(1 - zeta^2)); the
 * aircraft's G(0) = b0 / a0 of each block) and independent root finding in
 * tests/data/num_stepinfo_ref.py (30-digit mpmath; num_stepinfo_ref.txt):
 * the so2, so3 cases, the aircraft's blocks A11 and A22, and the first
 * output of the 200-state chain of bench/gen_chain.py 50 (by its modal
 * decomposition). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <string.h>

#include "decosim/analysis.h"
#include "decosim/lang.h"
#include "testutil.h"
#include "testmodel.h"

static const double PI = 3.14159265358979323846;

/* Step info of the first output of a one-output model. */
static deco_step_info info_of(const char *text, double t_end) {
  loaded l = load(text);
  deco_step_info info[4];
  assert_true(deco_system_noutputs(l.sys) <= 4);
  int rc = deco_analysis_step_info(l.ctx, l.sys, l.env, t_end, info);
  if (rc)
    print_error("%s\n", deco_ctx_message(l.ctx));
  assert_int_equal(rc, DECO_OK);
  done(&l);
  return info[0];
}

static void test_first_order(void **state) {
  (void)state;
  deco_step_info s = info_of("input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n", 10.0);
  assert_int_equal(s.available, 1);
  assert_close(s.steady_state, 1.0, 1e-14, 0.0);
  assert_close(s.rise_time, log(9.0), 1e-10, 0.0);
  assert_close(s.settling_time, log(50.0), 1e-10, 0.0);
  assert_close(s.overshoot_pct, 0.0, 0.0, 0.0);
  /* Still approaching at t_end: the peak is y(t_end), reached at t_end. */
  assert_close(s.peak, -expm1(-10.0), 1e-12, 0.0);
  assert_close(s.peak_time, 10.0, 0.0, 0.0);
  /* Too short to reach 90 %: no rise time; still outside the band. */
  s = info_of("input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n", 2.0);
  assert_true(isnan(s.rise_time));
  assert_true(isnan(s.settling_time));
}

/* zeta = 0.5, wn = 2 (num_stepinfo_ref.txt, case so2). */
static void test_second_order(void **state) {
  (void)state;
  deco_step_info s =
      info_of("input u = step(1)\nblock G = tf(4 / (s^2 + 2 s + 4), in = u)\n", 10.0);
  double zeta = 0.5, wn = 2.0, r = sqrt(1.0 - zeta * zeta);
  assert_close(s.steady_state, 1.0, 1e-14, 0.0);
  assert_close(s.overshoot_pct, 100.0 * exp(-PI * zeta / r), 1e-9, 0.0);
  assert_close(s.overshoot_pct, 16.303, 0.0, 5e-4);
  assert_close(s.peak_time, PI / (wn * r), 1e-12, 0.0);
  assert_close(s.peak, 1.0 + exp(-PI * zeta / r), 1e-12, 0.0);
  assert_close(s.rise_time, 0.81878647366417375222, 1e-10, 0.0);
  assert_close(s.settling_time, 4.0381744869639986691, 1e-10, 0.0);
}

/* A delayed negative step into a third-order system with a zero
 * (num_stepinfo_ref.txt, case so3): the peak is the most negative value. */
static void test_third_order_delayed(void **state) {
  (void)state;
  deco_step_info s = info_of(
      "input u = step(-2, 1)\nblock G = tf((2 s + 3) / (s^3 + 2 s^2 + 4 s + 3), in = u)\n", 15.0);
  assert_close(s.steady_state, -2.0, 1e-14, 0.0);
  assert_close(s.rise_time, 0.93620593492731439905, 1e-10, 0.0);
  assert_close(s.settling_time, 7.5059794645374489942, 1e-10, 0.0);
  assert_close(s.peak_time, 3.097383963572511994, 1e-12, 0.0);
  assert_close(s.peak, -2.452166366319859402, 1e-12, 0.0);
  assert_close(s.overshoot_pct, 22.608318315992970098, 1e-10, 0.0);
}

/* Where the definitions give null. */
static void test_nulls(void **state) {
  (void)state;
  deco_step_info s = info_of("input u = step(1)\nblock G = tf(1 / (s^2 + s), in = u)\n", 5.0);
  assert_int_equal(s.available, 1);
  assert_true(isnan(s.steady_state) && isnan(s.rise_time) && isnan(s.peak));
  s = info_of("input u = step(1)\nblock G = tf(1 / (s - 1), in = u)\n", 5.0);
  assert_true(s.available && isnan(s.steady_state) && isnan(s.settling_time));
  s = info_of("input u = sine(1, 1)\nblock G = tf(1 / (s + 1), in = u)\n", 5.0);
  assert_int_equal(s.available, 0);
  assert_non_null(strstr(s.why, "not a step"));
  s = info_of("input u = pulse(1, 1, 2)\nblock G = tf(1 / (s + 1), in = u)\n", 5.0);
  assert_int_equal(s.available, 0);
  /* An output that no input drives (only its initial state). */
  s = info_of("input u = step(1)\nblock G = ss(A = -1, B = 0, C = 1, x0 = 1, in = u)\n", 5.0);
  assert_int_equal(s.available, 0);
  /* A pure gain: y = 2 u, settled from t = 0. */
  s = info_of("input u = step(3)\nblock K = gain(2, in = u)\n", 5.0);
  assert_int_equal(s.available, 1);
  assert_close(s.steady_state, 6.0, 1e-15, 0.0);
  assert_close(s.settling_time, 0.0, 0.0, 0.0);
  assert_close(s.rise_time, 0.0, 0.0, 0.0);
}

/* An integrator in another block does not spoil this output's metrics. */
static void test_subsystems(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\ninput v = step(1)\n"
                  "block G = tf(1 / (s + 1), in = u)\n"
                  "block I = tf(1 / s, in = v)\n"
                  "output g = G\noutput i = I\n");
  deco_step_info info[2];
  assert_int_equal(deco_analysis_step_info(l.ctx, l.sys, l.env, 10.0, info), DECO_OK);
  assert_close(info[0].rise_time, log(9.0), 1e-10, 0.0);
  assert_true(info[1].available && isnan(info[1].steady_state));
  double G[4];
  int note[4];
  assert_int_equal(deco_analysis_dc_gain(l.ctx, l.sys, G, note), DECO_OK);
  assert_close(G[0], 1.0, 1e-15, 0.0);
  assert_close(G[1], 0.0, 0.0, 0.0);
  assert_close(G[2], 0.0, 0.0, 0.0);
  assert_true(isnan(G[3]));
  assert_int_equal(note[3], DECO_DC_POLE_AT_ZERO);
  assert_string_equal(deco_analysis_dc_note_text(note[3]), "no finite steady state: pole at 0");
  assert_int_equal(note[0], DECO_DC_OK);
  done(&l);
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

/* G(0) = b0 / a0 for each block; 0 from the input a block does not see. */
static void test_aircraft_dc_gains(void **state) {
  (void)state;
  loaded l = load(AIRCRAFT);
  double G[8];
  int note[8];
  assert_int_equal(deco_analysis_dc_gain(l.ctx, l.sys, G, note), DECO_OK);
  double a0 = 4.09291;
  double expect[4] = {5 * 25.32 / a0, (-0.11 * 620.973 - 0.42 * -10.0062) / a0, 5 * -0.1 / a0,
                      (-0.11 * -2.4525 - 0.42 * -0.02514) / a0};
  for (int i = 0; i < 4; i++) {
    int j = i % 2; /* A11, A21 see fuel; A12, A22 the elevator */
    assert_close(G[i * 2 + j], expect[i], 1e-13, 0.0);
    assert_close(G[i * 2 + 1 - j], 0.0, 0.0, 0.0);
    assert_int_equal(note[i * 2 + j], DECO_DC_OK);
  }
  deco_step_info info[4];
  assert_int_equal(deco_analysis_step_info(l.ctx, l.sys, l.env, 25.0, info), DECO_OK);
  for (int i = 0; i < 4; i++) {
    assert_int_equal(info[i].available, 1);
    assert_close(info[i].steady_state, expect[i], 1e-13, 0.0);
  }
  /* A11 and A22 against num_stepinfo_ref.txt (cases a11, a22). */
  assert_close(info[0].rise_time, 9.2463349026554347005, 1e-11, 0.0);
  assert_close(info[0].settling_time, 14.286251850568598149, 1e-11, 0.0);
  assert_close(info[0].peak_time, 22.475880768105122272, 1e-11, 0.0);
  assert_close(info[0].peak, 31.024304901700248888, 1e-13, 0.0);
  assert_close(info[0].overshoot_pct, 0.29991135483251633057, 1e-10, 0.0);
  assert_close(info[3].rise_time, 12.740510882487167029, 1e-11, 0.0);
  assert_close(info[3].settling_time, 17.759884315977487934, 1e-11, 0.0);
  assert_close(info[3].peak_time, 25.0, 0.0, 0.0); /* still approaching */
  assert_close(info[3].peak, 0.068581441279608246929, 1e-12, 0.0);
  assert_close(info[3].overshoot_pct, 0.12979770106972114544, 1e-9, 0.0);
  done(&l);
}

static void test_unstable_and_undamped_gains(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(2 / (s - 1), in = u)\n"
                  "block H = tf(3 / (s^2 + 4), in = u)\noutput g = G\noutput h = H\n");
  double G[2];
  int note[2];
  assert_int_equal(deco_analysis_dc_gain(l.ctx, l.sys, G, note), DECO_OK);
  assert_true(isnan(G[0]));
  assert_int_equal(note[0], DECO_DC_UNSTABLE);
  assert_string_equal(deco_analysis_dc_note_text(note[0]), "unstable");
  assert_close(G[1], 0.75, 1e-15, 0.0); /* G(0) exists; the limit does not */
  assert_int_equal(note[1], DECO_DC_UNDAMPED);
  done(&l);
}

/* Breakpoints inside a grid interval (steps at times off the grid of
 * 2000 intervals): a jump through a level is the crossing, a corner is the
 * peak, in closed form. */
static void test_breakpoints_inside_brackets(void **state) {
  (void)state;
  /* y = 0 before t0, 2 - e^{-(t - t0)} after (a jump to 1 at t0). */
  double t0 = 1.00123;
  deco_step_info s = info_of("input u = step(1, 1.00123)\nblock G = tf((s + 2) / (s + 1), in = u)\n",
                             10.0);
  assert_close(s.steady_state, 2.0, 1e-15, 0.0);
  assert_close(s.rise_time, log(5.0), 1e-12, 0.0); /* 10 % at the jump (to 1), 90 % ln 5 later */
  assert_close(s.settling_time, t0 + log(25.0), 1e-12, 0.0);
  /* y = 1 - e^{-t} up to t0 = 2.00037, then 1/2 + (1/2 - e^{-t0}) e^{-(t - t0)}:
   * the peak is the corner at t0. */
  t0 = 2.00037;
  loaded l = load("input u = step(1)\ninput v = step(-0.5, 2.00037)\n"
                  "block G = tf(1 / (s + 1), in = u)\nblock H = tf(1 / (s + 1), in = v)\n"
                  "block y = sum(G + H)\n");
  deco_step_info info[3]; /* G, H, y */
  assert_int_equal(deco_analysis_step_info(l.ctx, l.sys, l.env, 10.0, info), DECO_OK);
  double top = -expm1(-t0);
  assert_close(info[2].steady_state, 0.5, 1e-15, 0.0);
  assert_close(info[2].peak_time, t0, 1e-15, 0.0);
  assert_close(info[2].peak, top, 1e-14, 0.0);
  assert_close(info[2].overshoot_pct, 100.0 * (top - 0.5) / 0.5, 1e-13, 0.0);
  assert_close(info[2].rise_time, log(0.95 / 0.55), 1e-12, 0.0);
  assert_close(info[2].settling_time, t0 + log((top - 0.5) / 0.01), 1e-12, 0.0);
  done(&l);
  /* Without states: y jumps from 0 to 6 at t0 and stays; every time is t0. */
  t0 = 0.50021;
  s = info_of("input u = step(3, 0.50021)\nblock K = gain(2, in = u)\n", 5.0);
  assert_close(s.steady_state, 6.0, 1e-15, 0.0);
  assert_close(s.rise_time, 0.0, 0.0, 1e-15);
  assert_close(s.settling_time, t0, 1e-15, 0.0);
  assert_close(s.peak_time, t0, 1e-15, 0.0);
  assert_close(s.peak, 6.0, 1e-15, 0.0);
}

/* The chain of bench/gen_chain.py with N blocks: x_b' = A0 x_b + EPS (x_{b-1}
 * + x_{b+1}) + e4 u, outputs x_1 of blocks 0, N/2 and N-1, u = step(1). */
static void chain(deco_ctx *ctx, int N, deco_system **sys, deco_env **env) {
  static const double a_last[4] = {-4.09291, -28.6585, -62.7975, -1.1338}, eps = 0.05;
  int n = 4 * N;
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)(15 * N)), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &B, n, 1, (size_t)N), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &C, 3, n, 3), DECO_OK);
  for (int b = 0; b < N; b++)
    for (int r = 0; r < 4; r++) {
      int i = 4 * b + r;
      int cols[8], k = 0;
      double vals[8];
      if (b > 0) cols[k] = i - 4, vals[k++] = eps;
      if (r < 3) cols[k] = i + 1, vals[k++] = 1.0;
      else
        for (int c = 0; c < 4; c++) cols[k] = 4 * b + c, vals[k++] = a_last[c];
      if (b < N - 1) cols[k] = i + 4, vals[k++] = eps;
      for (int j = 0; j < k; j++) {
        A.row[A.nnz] = i;
        A.col[A.nnz] = cols[j];
        A.val[A.nnz++] = vals[j];
      }
      if (r == 3) {
        B.row[B.nnz] = i;
        B.col[B.nnz] = 0;
        B.val[B.nnz++] = 1.0;
      }
    }
  const int out[3] = {0, 4 * (N / 2), 4 * (N - 1)};
  for (int o = 0; o < 3; o++) {
    C.row[o] = o;
    C.col[o] = out[o];
    C.val[o] = 1.0;
  }
  C.nnz = 3;
  *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(*sys);
  *env = deco_env_alloc(ctx, 1);
  assert_int_equal(deco_env_set(ctx, *env, 0, deco_signal_step(ctx, 1.0, 0.0)), DECO_OK);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
}

/* The 200-state chain (N = 50), whose outputs see all 200 states: over
 * [0, 40] every metric (cases chain50), over [0, 10], the span of
 * bench/gen_chain.py, only the peak, still approaching (chain50_10).  The
 * metrics come from a double grid here (above 64 states) and the series
 * inside each bracket, not from an exponential per evaluation (which took
 * 139 s on this model). */
static void test_chain_200_states(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_system *sys;
  deco_env *env;
  chain(ctx, 50, &sys, &env);
  deco_step_info info[3];
  int rc = deco_analysis_step_info(ctx, sys, env, 40.0, info);
  if (rc) print_error("%s\n", deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  assert_int_equal(info[0].available, 1);
  assert_close(info[0].steady_state, 0.38662778131902605878, 1e-13, 0.0);
  assert_close(info[0].rise_time, 12.863861322530742237, 1e-11, 0.0);
  assert_close(info[0].settling_time, 19.53284272796820625, 1e-11, 0.0);
  assert_close(info[0].peak_time, 27.521693768325988418, 1e-11, 0.0);
  assert_close(info[0].peak, 0.39287707874982101811, 1e-13, 0.0);
  assert_close(info[0].overshoot_pct, 1.6163601615679937948, 1e-10, 0.0);
  /* The last block mirrors the first. */
  assert_close(info[2].peak, info[0].peak, 1e-13, 0.0);
  assert_close(info[2].settling_time, info[0].settling_time, 1e-11, 0.0);
  assert_int_equal(deco_analysis_step_info(ctx, sys, env, 10.0, info), DECO_OK);
  assert_true(isnan(info[0].rise_time) && isnan(info[0].settling_time));
  assert_close(info[0].peak_time, 10.0, 0.0, 0.0);
  assert_close(info[0].peak, 0.25579842657340400498, 1e-13, 0.0);
  assert_close(info[0].overshoot_pct, 0.0, 0.0, 0.0);
  deco_env_free(env);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

static void test_alloc_failures(void **state) {
  (void)state;
  loaded l = load(AIRCRAFT);
  deco_step_info info[4];
  double G[8];
  int note[8], ok = 0;
  for (long k = 1; k < 1500 && !ok; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    int a = deco_analysis_dc_gain(l.ctx, l.sys, G, note);
    int b = a == DECO_OK ? deco_analysis_step_info(l.ctx, l.sys, l.env, 5.0, info) : a;
    deco_ctx_fail_after(l.ctx, 0);
    assert_true(b == DECO_OK || b == DECO_ENOMEM);
    ok = b == DECO_OK;
  }
  assert_true(ok);
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_first_order),
      cmocka_unit_test(test_second_order),
      cmocka_unit_test(test_third_order_delayed),
      cmocka_unit_test(test_nulls),
      cmocka_unit_test(test_subsystems),
      cmocka_unit_test(test_aircraft_dc_gains),
      cmocka_unit_test(test_unstable_and_undamped_gains),
      cmocka_unit_test(test_breakpoints_inside_brackets),
      cmocka_unit_test(test_chain_200_states),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
