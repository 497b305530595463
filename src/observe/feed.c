/* The sink thread (observe.h, deco_feed): a bounded single-producer
 * single-consumer queue of samples between the simulating thread and one
 * thread that drives every sink.
 *
 * Why a thread.  Formatting a CSV line costs about as much as the step that
 * made it once there are many outputs (1e4 outputs at h = dt_out: 0.42 s of
 * integration, 1.7 s of printf), and a figure or the live view adds its own
 * work; on the producer's thread all of it is added to the run.  On a second
 * core it overlaps the integration, and the producer waits only when the
 * queue is full.
 *
 * The queue.  A ring of cap slots, each holding k, t, the p outputs and the p
 * exact outputs (k goes to the sinks with deco_sink_write_at); head
 * (samples put) is written only by the producer, tail (samples done) only
 * by the consumer, both C11 atomics, so a slot is handed over without a
 * lock: the producer fills slot head % cap and then publishes head + 1
 * (release), the consumer reads it after loading head (acquire).
 * A side that finds nothing to do sleeps on a condition variable; it sets
 * its sleeping flag before it checks again, and the other side checks the
 * flag after it publishes (both sequentially consistent), so that one of the
 * two always sees the other: a wake-up is never lost.  The waits are timed
 * (50 ms) anyway, so that a bug there costs latency, not a hang.
 *
 * Errors.  The sink thread has its own context (a context is not
 * thread-safe); a failing sink makes it stop writing (it goes on taking
 * samples, so the producer never waits on a dead consumer), and the
 * producer's next put raises the sink's message in the producer's context:
 * the run stops at that sample.  The sink thread's context shares the
 * caller's watch, so a write that may block (a FIFO whose reader stalls) is
 * seen by the signal handler as a call that will not come back soon.
 *
 * Signals.  All are blocked in the sink thread (the program's thread gets
 * them, as without it).  After a failure or a stop, finish drains what is
 * queued without pacing, so the partial file holds every sample computed. */
#include "observe_impl.h"

#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <string.h>
#include <time.h>

#define DEFAULT_BYTES (8u << 20)
#define MIN_SLOTS 16
#define MAX_SLOTS 65536
#define WAIT_NS 20000000L

struct deco_feed {
  deco_sink *const *sinks;
  int nsinks;
  int p;
  int exact;          /* slots carry the exact outputs */
  deco_pacer *pace;   /* borrowed, or NULL */
  int skip;           /* --overrun skip: late frames withheld from thinnable sinks */
  size_t cap;
  size_t wake_at;     /* queued samples that wake an idle sink thread */
  size_t width;       /* doubles per slot: t, y (p), yexact (p when exact) */
  double *slot;       /* cap * width */
  unsigned char *has_exact; /* cap: the sample came with its exact outputs */
  size_t *k;          /* cap: the samples' indices */
  atomic_size_t head; /* samples put (producer) */
  atomic_size_t tail; /* samples done (consumer) */
  atomic_int closed;  /* the producer has put its last sample */
  atomic_int stopping; /* drain without pacing */
  atomic_int failed;  /* a sink failed: rc and msg hold why */
  atomic_int c_sleep, p_sleep;
  pthread_mutex_t mu;
  pthread_cond_t data, space;
  pthread_t thread;
  int started, joined;
  deco_ctx *sctx;     /* the sink thread's context */
  int rc;             /* the sink's failure (after failed) */
  char msg[512];
  double wait_s;      /* the producer's time on a full queue */
};

static double mono(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Wait on cv for at most WAIT_NS (the caller holds mu): also how late a
 * sample may reach an idle sink thread that was not woken for it. */
static void timed_wait(pthread_cond_t *cv, pthread_mutex_t *mu) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  ts.tv_nsec += WAIT_NS;
  if (ts.tv_nsec >= 1000000000L) {
    ts.tv_sec++;
    ts.tv_nsec -= 1000000000L;
  }
  pthread_cond_timedwait(cv, mu, &ts);
}

static void wake(deco_feed *f, atomic_int *sleeping, pthread_cond_t *cv) {
  if (!atomic_load(sleeping)) return;
  pthread_mutex_lock(&f->mu);
  pthread_cond_signal(cv);
  pthread_mutex_unlock(&f->mu);
}

/* One sample to every sink; the first failure is kept. */
static void deliver(deco_feed *f, size_t i) {
  const double *s = f->slot + (i % f->cap) * f->width;
  double t = s[0];
  const double *y = s + 1;
  const double *yx = f->exact && f->has_exact[i % f->cap] ? s + 1 + f->p : NULL;
  int late = 0;
  if (f->pace && !atomic_load(&f->stopping)) late = deco_pacer_frame(f->pace, t);
  for (int j = 0; j < f->nsinks; j++) {
    if (late && f->skip && (deco_sink_caps(f->sinks[j]) & DECO_SINK_THINNABLE)) continue;
    int rc = deco_sink_write_at(f->sctx, f->sinks[j], f->k[i % f->cap], t, y, yx);
    if (rc != DECO_OK) {
      f->rc = rc;
      snprintf(f->msg, sizeof f->msg, "%s", deco_ctx_message(f->sctx));
      atomic_store(&f->failed, 1);
      return;
    }
  }
}

static void *feed_main(void *v) {
  deco_feed *f = v;
  for (;;) {
    size_t tail = atomic_load_explicit(&f->tail, memory_order_relaxed);
    size_t head = atomic_load_explicit(&f->head, memory_order_acquire);
    if (head == tail) {
      if (atomic_load(&f->closed)) {
        /* closed is set after the last head: load head again. */
        if (atomic_load(&f->head) == tail) break;
        continue;
      }
      pthread_mutex_lock(&f->mu);
      atomic_store(&f->c_sleep, 1);
      if (atomic_load(&f->head) == tail && !atomic_load(&f->closed))
        timed_wait(&f->data, &f->mu);
      atomic_store(&f->c_sleep, 0);
      pthread_mutex_unlock(&f->mu);
      continue;
    }
    for (; tail != head; tail++) {
      if (!atomic_load(&f->failed)) deliver(f, tail);
      atomic_store_explicit(&f->tail, tail + 1, memory_order_release);
      wake(f, &f->p_sleep, &f->space);
    }
  }
  return NULL;
}

deco_feed *deco_feed_alloc(deco_ctx *ctx, deco_sink *const *sinks, int nsinks, int p, int exact,
                           deco_pacer *pace, size_t capacity) {
  if (nsinks < 0 || (nsinks > 0 && !sinks) || p < 0) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_feed_alloc: bad arguments");
    return NULL;
  }
  deco_feed *f = deco_alloc(ctx, 1, sizeof *f);
  if (!f) return NULL;
  f->sinks = sinks;
  f->nsinks = nsinks;
  f->p = p;
  f->exact = exact != 0;
  f->pace = pace;
  f->skip = pace ? deco_pacer_skips(pace) : 0;
  f->width = 1 + (size_t)p * (f->exact ? 2u : 1u);
  f->cap = capacity;
  if (f->cap == 0) {
    f->cap = DEFAULT_BYTES / (f->width * sizeof(double));
    if (f->cap < MIN_SLOTS) f->cap = MIN_SLOTS;
    if (f->cap > MAX_SLOTS) f->cap = MAX_SLOTS;
  }
  f->wake_at = f->cap / 8 > 0 ? f->cap / 8 : 1;
  atomic_init(&f->head, 0);
  atomic_init(&f->tail, 0);
  atomic_init(&f->closed, 0);
  atomic_init(&f->stopping, 0);
  atomic_init(&f->failed, 0);
  atomic_init(&f->c_sleep, 0);
  atomic_init(&f->p_sleep, 0);
  f->joined = 1; /* nothing to join until the thread starts */
  f->slot = deco_alloc(ctx, f->cap, f->width * sizeof(double));
  f->has_exact = deco_alloc(ctx, f->cap, 1);
  f->k = deco_alloc(ctx, f->cap, sizeof *f->k);
  if (!f->slot || !f->has_exact || !f->k) goto fail;
  if (!(f->sctx = deco_ctx_alloc())) {
    DECO_RAISE(ctx, DECO_ENOMEM, "out of memory for the sink thread's context");
    goto fail;
  }
  deco_ctx_watch(f->sctx, deco_ctx_watched(ctx));
  if (pthread_mutex_init(&f->mu, NULL) != 0) goto fail_thread;
  if (pthread_cond_init(&f->data, NULL) != 0) {
    pthread_mutex_destroy(&f->mu);
    goto fail_thread;
  }
  if (pthread_cond_init(&f->space, NULL) != 0) {
    pthread_cond_destroy(&f->data);
    pthread_mutex_destroy(&f->mu);
    goto fail_thread;
  }
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &old);
  int ok = pthread_create(&f->thread, NULL, feed_main, f) == 0;
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (!ok) {
    pthread_cond_destroy(&f->space);
    pthread_cond_destroy(&f->data);
    pthread_mutex_destroy(&f->mu);
    goto fail_thread;
  }
  f->started = 1;
  f->joined = 0;
  return f;
fail_thread:
  DECO_RAISE(ctx, DECO_ENOMEM, "cannot start the sink thread");
fail:
  deco_ctx_free(f->sctx);
  deco_free(f->k);
  deco_free(f->has_exact);
  deco_free(f->slot);
  deco_free(f);
  return NULL;
}

static int sink_failure(deco_ctx *ctx, deco_feed *f) {
  return DECO_RAISE(ctx, f->rc, "%s", f->msg);
}

int deco_feed_put(deco_ctx *ctx, deco_feed *f, size_t k, double t, const double *y,
                  const double *yexact) {
  if (atomic_load(&f->failed)) return sink_failure(ctx, f);
  size_t head = atomic_load_explicit(&f->head, memory_order_relaxed);
  if (head - atomic_load_explicit(&f->tail, memory_order_acquire) == f->cap) {
    double t0 = mono();
    while (head - atomic_load_explicit(&f->tail, memory_order_acquire) == f->cap) {
      if (atomic_load(&f->failed)) break;
      int rc = deco_ctx_poll(ctx);
      if (rc != DECO_OK) {
        f->wait_s += mono() - t0;
        return rc;
      }
      pthread_mutex_lock(&f->mu);
      atomic_store(&f->p_sleep, 1);
      if (head - atomic_load(&f->tail) == f->cap && !atomic_load(&f->failed))
        timed_wait(&f->space, &f->mu);
      atomic_store(&f->p_sleep, 0);
      pthread_mutex_unlock(&f->mu);
    }
    f->wait_s += mono() - t0;
    if (atomic_load(&f->failed)) return sink_failure(ctx, f);
  }
  size_t i = head % f->cap;
  double *s = f->slot + i * f->width;
  f->k[i] = k;
  s[0] = t;
  memcpy(s + 1, y, (size_t)f->p * sizeof *y);
  f->has_exact[i] = f->exact && yexact;
  if (f->has_exact[i]) memcpy(s + 1 + f->p, yexact, (size_t)f->p * sizeof *yexact);
  atomic_store_explicit(&f->head, head + 1, memory_order_seq_cst);
  /* An idle sink thread is woken for a paced frame at once, otherwise only
   * once an eighth of the queue waits; the timed wait picks up the rest
   * within WAIT_NS.  Woken for every sample, the 40 000-state chain at 3
   * outputs (bench/observe.py) ran 7 % slower than without a sink by the
   * median of 9 (0.3 % by the minimum: some runs were disturbed, likely by
   * the scheduler moving the producer to the core of the thread it woke);
   * woken so, the two medians are within the noise (3.84 s against 3.96). */
  if (f->pace || head + 1 - atomic_load_explicit(&f->tail, memory_order_relaxed) >= f->wake_at)
    wake(f, &f->c_sleep, &f->data);
  return DECO_OK;
}

int deco_feed_finish(deco_ctx *ctx, deco_feed *f, int stopping) {
  if (!f) return DECO_OK;
  if (!f->joined) {
    if (stopping) atomic_store(&f->stopping, 1);
    atomic_store(&f->closed, 1);
    pthread_mutex_lock(&f->mu);
    pthread_cond_signal(&f->data);
    pthread_mutex_unlock(&f->mu);
    pthread_join(f->thread, NULL);
    f->joined = 1;
  }
  if (atomic_load(&f->failed) && !stopping) return sink_failure(ctx, f);
  return atomic_load(&f->failed) ? f->rc : DECO_OK;
}

void deco_feed_stats_get(const deco_feed *f, deco_feed_stats *st) {
  memset(st, 0, sizeof *st);
  if (!f) return;
  st->wait_s = f->wait_s;
  st->samples = atomic_load(&((deco_feed *)f)->head);
  st->capacity = f->cap;
}

void deco_feed_free(deco_feed *f) {
  if (!f) return;
  deco_feed_finish(NULL, f, 1);
  if (f->started) {
    pthread_cond_destroy(&f->space);
    pthread_cond_destroy(&f->data);
    pthread_mutex_destroy(&f->mu);
  }
  deco_ctx_free(f->sctx);
  deco_free(f->k);
  deco_free(f->has_exact);
  deco_free(f->slot);
  deco_free(f);
}
