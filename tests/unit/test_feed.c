/* The sink thread (src/observe/feed.c) with recording sinks:
 * - every sample reaches every sink, in order, bit for bit, through a queue
 *   of 3 slots against a consumer slower than the producer (10^5 samples),
 *   and the producer's waiting is measured;
 * - a sink failing at sample 100 stops the producer within the queue's
 *   length, with the sink's message raised in the producer's context, and
 *   finish reports it;
 * - after a producer failure, finish(stopping) still writes every queued
 *   sample (what a partial file must hold), without pacing;
 * - under a pacer with skip, a late frame is withheld from the thinnable sink
 *   only, never from the lossless one; on a fake clock, frames are released
 *   on the sink thread at their deadlines. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "decosim/core.h"
#include "decosim/observe.h"
#include "observe/observe_impl.h"

#define MAXREC 100000

typedef struct rec {
  int p;
  size_t n;
  double t[MAXREC];
  double y0[MAXREC];
  size_t k[MAXREC];
  int exact[MAXREC];
  long fail_at;   /* write number that fails (-1: never) */
  long slow_ns;   /* sleep per write */
  int committed;
} rec;

static int rec_open(deco_ctx *ctx, void *self, const deco_sink_header *h) {
  (void)ctx;
  ((rec *)self)->p = h->noutputs;
  return DECO_OK;
}

static int rec_write_exact(deco_ctx *ctx, void *self, size_t k, double t, const double *y,
                           const double *yx) {
  rec *r = self;
  if ((long)r->n == r->fail_at)
    return DECO_RAISE(ctx, DECO_EIO, "cannot write 'fake.csv': No space left on device");
  if (r->slow_ns) {
    struct timespec ts = {0, r->slow_ns};
    nanosleep(&ts, NULL);
  }
  if (r->n < MAXREC) {
    r->k[r->n] = k;
    r->t[r->n] = t;
    r->y0[r->n] = y[0];
    r->exact[r->n] = yx != NULL && yx[0] == -y[0];
  }
  r->n++;
  return DECO_OK;
}

static int rec_write(deco_ctx *ctx, void *self, double t, const double *y) {
  return rec_write_exact(ctx, self, 0, t, y, NULL);
}

static int rec_commit(deco_ctx *ctx, void *self) {
  (void)ctx;
  ((rec *)self)->committed = 1;
  return DECO_OK;
}

static const char *rec_abort(void *self, int opened) {
  (void)self;
  (void)opened;
  return NULL;
}

static void rec_free(void *self) { (void)self; }

static const deco_sink_ops lossless_ops = {"rec",     DECO_SINK_LOSSLESS, rec_open,
                                           rec_write, rec_commit,         rec_abort,
                                           rec_free,  rec_write_exact};
static const deco_sink_ops thin_ops = {"thin",    DECO_SINK_THINNABLE, rec_open,
                                       rec_write, rec_commit,          rec_abort,
                                       rec_free,  rec_write_exact};

static rec *rec_new(void) {
  rec *r = calloc(1, sizeof *r);
  r->fail_at = -1;
  return r;
}

static deco_sink *open_sink(deco_ctx *ctx, const deco_sink_ops *ops, rec *r) {
  deco_sink *s = deco_sink_wrap(ctx, ops, r);
  assert_non_null(s);
  static const char *const names[] = {"a", "b"};
  static const char *const units[] = {"", ""};
  deco_sink_header h = {2, names, units, 0, 0.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(ctx, s, &h), DECO_OK);
  return s;
}

static void test_order_through_small_queue(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  rec *a = rec_new(), *b = rec_new();
  b->slow_ns = 1000; /* the consumer is the slow side: the producer waits */
  deco_sink *s[2] = {open_sink(ctx, &lossless_ops, a), open_sink(ctx, &lossless_ops, b)};
  deco_feed *f = deco_feed_alloc(ctx, s, 2, 2, 1, NULL, 3);
  assert_non_null(f);
  const size_t n = 5000;
  for (size_t k = 0; k < n; k++) {
    double y[2] = {sin((double)k), (double)k}, yx[2] = {-y[0], 0.0};
    assert_int_equal(deco_feed_put(ctx, f, k, 1e-3 * (double)k, y, (k & 1) ? yx : NULL),
                     DECO_OK);
  }
  assert_int_equal(deco_feed_finish(ctx, f, 0), DECO_OK);
  deco_feed_stats st;
  deco_feed_stats_get(f, &st);
  assert_int_equal(st.samples, n);
  assert_int_equal(st.capacity, 3);
  assert_true(st.wait_s > 0.0); /* a full queue of 3 against a sleeping consumer */
  for (int j = 0; j < 2; j++) {
    rec *r = j ? b : a;
    assert_int_equal(r->n, n);
    for (size_t k = 0; k < n; k++) {
      assert_true(r->t[k] == 1e-3 * (double)k);
      assert_true(r->y0[k] == sin((double)k));
      assert_int_equal(r->exact[k], (int)(k & 1));
    }
  }
  deco_feed_free(f);
  for (int j = 0; j < 2; j++) {
    assert_int_equal(deco_sink_commit(ctx, s[j]), DECO_OK);
    deco_sink_free(s[j]);
  }
  free(a);
  free(b);
  deco_ctx_free(ctx);
}

/* Fast producer against an unthrottled consumer over a large queue: the
 * order holds when neither side waits (the lock-free path). */
static void test_order_lock_free(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  rec *a = rec_new();
  deco_sink *s[1] = {open_sink(ctx, &lossless_ops, a)};
  deco_feed *f = deco_feed_alloc(ctx, s, 1, 2, 0, NULL, 0);
  assert_non_null(f);
  for (size_t k = 0; k < MAXREC; k++) {
    double y[2] = {(double)k * 0.5, 1.0};
    assert_int_equal(deco_feed_put(ctx, f, k, (double)k, y, NULL), DECO_OK);
  }
  assert_int_equal(deco_feed_finish(ctx, f, 0), DECO_OK);
  assert_int_equal(a->n, MAXREC);
  for (size_t k = 0; k < MAXREC; k++) assert_true(a->y0[k] == (double)k * 0.5);
  deco_feed_free(f);
  deco_sink_free(s[0]);
  free(a);
  deco_ctx_free(ctx);
}

static void test_sink_failure_stops_producer(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  rec *a = rec_new();
  a->fail_at = 100;
  deco_sink *s[1] = {open_sink(ctx, &lossless_ops, a)};
  const size_t cap = 8;
  deco_feed *f = deco_feed_alloc(ctx, s, 1, 2, 0, NULL, cap);
  assert_non_null(f);
  size_t k = 0;
  int rc = DECO_OK;
  for (; k < 100000 && rc == DECO_OK; k++) {
    double y[2] = {1.0, 2.0};
    rc = deco_feed_put(ctx, f, k, (double)k, y, NULL);
    /* Give the consumer time to reach the failure (it runs concurrently). */
    if (k >= 100 && k < 100 + 2 * cap) {
      struct timespec ts = {0, 200000};
      nanosleep(&ts, NULL);
    }
  }
  assert_int_equal(rc, DECO_EIO);
  assert_true(strstr(deco_ctx_message(ctx), "No space left on device") != NULL);
  /* Stopped at the first put after the failure was seen: at most a queue
   * and the one in hand past the failing sample. */
  assert_true(k <= 100 + 2 * cap + 2);
  deco_ctx_forget_error(ctx);
  assert_int_equal(deco_feed_finish(ctx, f, 0), DECO_EIO);
  assert_int_equal(a->n, 100);
  deco_feed_free(f);
  deco_sink_free(s[0]);
  free(a);
  deco_ctx_free(ctx);
}

/* A slow clock: every sleep lasts a long time, so the drain must not pace. */
typedef struct slow_clock {
  double now;
  atomic_int sleeps;
} slow_clock;

static double slow_now(void *self) { return ((slow_clock *)self)->now; }

static void slow_sleep(void *self, double t) {
  slow_clock *c = self;
  atomic_fetch_add(&c->sleeps, 1);
  if (t > c->now) c->now = t;
  struct timespec ts = {0, 20000000}; /* 20 ms a frame */
  nanosleep(&ts, NULL);
}

static void test_drain_after_stop(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  rec *a = rec_new();
  deco_sink *s[1] = {open_sink(ctx, &lossless_ops, a)};
  slow_clock c = {0.0, 0};
  deco_clock clk = {slow_now, slow_sleep, &c};
  deco_pacer *p = deco_pacer_alloc(ctx, &clk, 1.0, 0);
  deco_feed *f = deco_feed_alloc(ctx, s, 1, 2, 0, p, 64);
  assert_non_null(f);
  for (size_t k = 0; k < 64; k++) {
    double y[2] = {(double)k, 0.0};
    assert_int_equal(deco_feed_put(ctx, f, k, 1.0 + (double)k, y, NULL), DECO_OK);
  }
  /* The producer failed here: what is queued is written, without waiting
   * for the frames' deadlines (64 x 20 ms otherwise). */
  assert_int_equal(deco_feed_finish(ctx, f, 1), DECO_OK);
  assert_int_equal(a->n, 64);
  for (size_t k = 0; k < 64; k++) assert_true(a->y0[k] == (double)k);
  assert_true(atomic_load(&c.sleeps) < 10);
  deco_feed_free(f);
  deco_pacer_free(p);
  deco_sink_free(s[0]);
  free(a);
  deco_ctx_free(ctx);
}

/* A fake clock whose sleep lands on the deadline, except that the frame at
 * t = late_t is released late_by after it. */
typedef struct fake {
  double now, late_t, late_by;
} fake;

static double fake_now(void *self) { return ((fake *)self)->now; }

static void fake_sleep(void *self, double t) {
  fake *f = self;
  if (t > f->now) f->now = t;
}

static void test_skip_withholds_from_thinnable_only(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  rec *a = rec_new(), *b = rec_new();
  deco_sink *s[2] = {open_sink(ctx, &lossless_ops, a), open_sink(ctx, &thin_ops, b)};
  fake fc = {100.0, 0.0, 0.0};
  deco_clock clk = {fake_now, fake_sleep, &fc};
  deco_pacer *p = deco_pacer_alloc(ctx, &clk, 1.0, 1);
  deco_feed *f = deco_feed_alloc(ctx, s, 2, 2, 0, p, 1);
  assert_non_null(f);
  for (size_t k = 0; k < 100; k++) {
    double y[2] = {(double)k, 0.0};
    if (k == 50) {
      /* Wait until the sink thread has released frame 49, then move the
       * clock 3.5 frames on: frames 50 to 52 are late (their deadlines
       * are past), 53 is on time again. */
      while (b->n < 50 || a->n < 50) {
        struct timespec ts = {0, 100000};
        nanosleep(&ts, NULL);
      }
      fc.now += 0.035;
    }
    assert_int_equal(deco_feed_put(ctx, f, k, 0.01 * (double)k, y, NULL), DECO_OK);
    /* One frame in flight at a time, so the clock moves between frames. */
    while (a->n < k + 1) {
      struct timespec ts = {0, 50000};
      nanosleep(&ts, NULL);
    }
  }
  assert_int_equal(deco_feed_finish(ctx, f, 0), DECO_OK);
  assert_int_equal(a->n, 100); /* files never lose a frame */
  assert_int_equal(b->n, 97); /* frames 50, 51 and 52 were late */
  /* The thinnable sink is told which samples it has: 0..49, then 53..99. */
  for (size_t i = 0; i < b->n; i++) {
    assert_true(b->k[i] == (i < 50 ? i : i + 3));
    assert_true(b->y0[i] == (double)b->k[i]);
  }
  for (size_t i = 0; i < a->n; i++) assert_true(a->k[i] == i);
  deco_realtime rt;
  deco_pacer_stats(p, &rt);
  assert_int_equal(rt.frames, 100);
  assert_true(rt.overruns >= 2); /* 50 and 51 left after the next deadline */
  deco_feed_free(f);
  deco_pacer_free(p);
  for (int j = 0; j < 2; j++) deco_sink_free(s[j]);
  free(a);
  free(b);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_order_through_small_queue),
      cmocka_unit_test(test_order_lock_free),
      cmocka_unit_test(test_sink_failure_stops_producer),
      cmocka_unit_test(test_drain_after_stop),
      cmocka_unit_test(test_skip_withholds_from_thinnable_only),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
