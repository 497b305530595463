/* Real-time pacing (src/observe/pace.c) on a fake clock, whose sleeps land
 * exactly on their deadline unless a test makes a frame slow: no drift over
 * 10^4 frames (every release exactly on start + t / factor, the product, not
 * a sum of periods), one injected slow frame counted as exactly one
 * overrun, the lateness quantiles of known delays; and on the real clock,
 * no frame released before its deadline. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "decosim/core.h"
#include "decosim/observe.h"

typedef struct fake {
  double now;
  double extra; /* added to the next wake-up (a late release) */
} fake;

static double fake_now(void *self) { return ((fake *)self)->now; }

static void fake_sleep(void *self, double t) {
  fake *f = self;
  if (t > f->now) f->now = t;
  f->now += f->extra;
  f->extra = 0.0;
}

static void test_no_drift(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  fake f = {1000.0, 0.0};
  deco_clock clk = {fake_now, fake_sleep, &f};
  deco_pacer *p = deco_pacer_alloc(ctx, &clk, 2.0, 0);
  assert_non_null(p);
  for (int k = 0; k < 10000; k++) {
    double t = 0.01 * k;
    assert_int_equal(deco_pacer_frame(p, t), 0);
    /* The release is the deadline itself, bit for bit. */
    assert_true(f.now == 1000.0 + t / 2.0);
  }
  deco_realtime rt;
  deco_pacer_stats(p, &rt);
  assert_int_equal(rt.frames, 10000);
  assert_int_equal(rt.overruns, 0);
  assert_true(rt.lateness_max_us == 0.0);
  deco_pacer_free(p);
  deco_ctx_free(ctx);
}

static void test_one_overrun(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  fake f = {0.0, 0.0};
  deco_clock clk = {fake_now, fake_sleep, &f};
  deco_pacer *p = deco_pacer_alloc(ctx, &clk, 1.0, 0);
  const double P = 0.01;
  int late = 0;
  for (int k = 0; k < 100; k++) {
    /* Frame 6's computation takes 2.5 periods: it leaves after frame 7's
     * deadline (an overrun); frame 7, late too, leaves before frame 8's. */
    if (k == 6) f.now += 2.5 * P;
    late += deco_pacer_frame(p, P * k);
  }
  deco_realtime rt;
  deco_pacer_stats(p, &rt);
  assert_int_equal(rt.overruns, 1);
  assert_int_equal(late, 2); /* frames 6 and 7 found their deadline passed */
  assert_true(fabs(rt.lateness_max_us - 1.5 * P * 1e6) < 1e-6);
  deco_pacer_free(p);
  deco_ctx_free(ctx);
}

static void test_quantiles(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  fake f = {0.0, 0.0};
  deco_clock clk = {fake_now, fake_sleep, &f};
  deco_pacer *p = deco_pacer_alloc(ctx, &clk, 1.0, 1);
  /* 100 frames a second apart: 98 released 100 us late, one 5 ms, one 20 ms. */
  for (int k = 0; k < 100; k++) {
    f.extra = k == 50 ? 5e-3 : k == 70 ? 20e-3 : 100e-6;
    deco_pacer_frame(p, (double)k);
  }
  deco_realtime rt;
  deco_pacer_stats(p, &rt);
  assert_int_equal(rt.frames, 100);
  assert_int_equal(rt.overruns, 0);
  assert_true(rt.skip == 1);
  assert_true(rt.lateness_p50_us >= 100.0 && rt.lateness_p50_us <= 101.0 + 1e-9);
  assert_true(rt.lateness_p99_us >= 5000.0 && rt.lateness_p99_us <= 5050.0 + 1e-9);
  assert_true(fabs(rt.lateness_max_us - 20000.0) < 1e-6);
  deco_pacer_free(p);
  deco_ctx_free(ctx);
}

/* The real clock: never before the deadline. */
static void test_real_clock(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const deco_clock *clk = deco_clock_monotonic();
  deco_pacer *p = deco_pacer_alloc(ctx, clk, 1.0, 0);
  for (int k = 0; k < 50; k++) {
    double t = 2e-3 * k;
    deco_pacer_frame(p, t);
    assert_true(clk->now(clk->self) >= deco_pacer_deadline(p, t));
  }
  deco_pacer_free(p);
  assert_null(deco_pacer_alloc(ctx, clk, 0.0, 0));
  assert_int_equal(deco_ctx_status(ctx), DECO_EINVAL);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_no_drift),
      cmocka_unit_test(test_one_overrun),
      cmocka_unit_test(test_quantiles),
      cmocka_unit_test(test_real_clock),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
