/* Real-time pacing of output frames (observe.h, deco_pacer).
 *
 * Frame k (simulated time t_k) has the absolute deadline start + t_k /
 * factor, computed from t_k itself, never as the last deadline plus a
 * period: a sum of periods drifts by its rounding and by every late frame,
 * a product does not.  The wait is clock_nanosleep(CLOCK_MONOTONIC,
 * TIMER_ABSTIME) to that deadline, so a frame is never released before it,
 * and an early wake-up (a signal) sleeps again.
 *
 * An overrun is a frame released after the next frame's deadline: it is
 * counted when the next frame comes (its deadline is known then).  A late
 * frame is released at once (catchup: the frames after it keep their
 * deadlines, so the run gets back on time); skip differs only for the
 * consumers that may drop frames (the live view), never for files.
 *
 * Lateness (release - deadline) goes into a histogram of 1 % bins from 1 us
 * to 1000 s, so its quantiles cost O(1) memory whatever the frame count;
 * p50 and p99 are the upper edges of their bins (at most 1 % high), the
 * maximum is exact. */
#include "observe_impl.h"

#include <errno.h>
#include <math.h>
#include <string.h>
#include <time.h>

#define BIN_RATIO 1.01
#define BIN_LO_US 1.0
#define NBINS 2100 /* 1.01^2100 > 1e9: 1 us to 1000 s */

struct deco_pacer {
  const deco_clock *clk;
  double factor;
  int skip;
  double start;     /* the clock at the first frame */
  long frames, overruns;
  double last_release;
  int have_last;
  double max_us;
  long under;       /* frames released within BIN_LO_US of their deadline */
  long bins[NBINS];
};

static double mono_now(void *self) {
  (void)self;
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void mono_sleep_until(void *self, double t) {
  (void)self;
  struct timespec ts;
  double s = floor(t);
  ts.tv_sec = (time_t)s;
  ts.tv_nsec = (long)((t - s) * 1e9);
  if (ts.tv_nsec >= 1000000000L) ts.tv_nsec = 999999999L;
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) continue;
}

static const deco_clock monotonic = {mono_now, mono_sleep_until, NULL};

const deco_clock *deco_clock_monotonic(void) { return &monotonic; }

deco_pacer *deco_pacer_alloc(deco_ctx *ctx, const deco_clock *clk, double factor, int skip) {
  if (!clk || !clk->now || !clk->sleep_until || !(factor > 0.0) || !isfinite(factor)) {
    DECO_RAISE(ctx, DECO_EINVAL, "real time: a clock and a positive finite factor, not %g",
               factor);
    return NULL;
  }
  deco_pacer *p = deco_alloc(ctx, 1, sizeof *p);
  if (!p) return NULL;
  p->clk = clk;
  p->factor = factor;
  p->skip = skip;
  return p;
}

void deco_pacer_free(deco_pacer *p) { deco_free(p); }

double deco_pacer_deadline(const deco_pacer *p, double t) { return p->start + t / p->factor; }

static void record(deco_pacer *p, double late_s) {
  double us = late_s * 1e6;
  if (us > p->max_us) p->max_us = us;
  if (us < BIN_LO_US) {
    p->under++;
    return;
  }
  int b = (int)(log(us / BIN_LO_US) / log(BIN_RATIO));
  if (b >= NBINS) b = NBINS - 1;
  p->bins[b]++;
}

int deco_pacer_frame(deco_pacer *p, double t) {
  const deco_clock *c = p->clk;
  if (p->frames == 0) p->start = c->now(c->self) - t / p->factor;
  double deadline = p->start + t / p->factor;
  /* The previous frame was an overrun if it left after this deadline. */
  if (p->have_last && p->last_release > deadline) p->overruns++;
  double now = c->now(c->self);
  int late = now > deadline;
  if (!late) {
    c->sleep_until(c->self, deadline);
    now = c->now(c->self);
  }
  record(p, now > deadline ? now - deadline : 0.0);
  p->last_release = now;
  p->have_last = 1;
  p->frames++;
  return late;
}

/* The upper edge of the bin holding the q-quantile. */
static double quantile_us(const deco_pacer *p, double q) {
  if (p->frames == 0) return NAN;
  long want = (long)ceil(q * (double)p->frames), seen = p->under;
  if (seen >= want) return BIN_LO_US;
  for (int b = 0; b < NBINS; b++) {
    seen += p->bins[b];
    if (seen >= want) return fmin(BIN_LO_US * pow(BIN_RATIO, b + 1), p->max_us);
  }
  return p->max_us;
}

void deco_pacer_stats(const deco_pacer *p, deco_realtime *s) {
  memset(s, 0, sizeof *s);
  s->factor = p->factor;
  s->frames = p->frames;
  s->overruns = p->overruns;
  s->lateness_p50_us = quantile_us(p, 0.50);
  s->lateness_p99_us = quantile_us(p, 0.99);
  s->lateness_max_us = p->frames ? p->max_us : NAN;
  s->skip = p->skip;
}

int deco_pacer_skips(const deco_pacer *p) { return p->skip; }
