/* The live view (observe.h): the sink side.  The server (live_serve.c)
 * streams what this side keeps; live_impl.h says which thread touches what.
 *
 * What is kept.  A browser cannot draw 10^8 samples, and a page that
 * reconnects must not make the server hold them all: a sample becomes an
 * event when its index k is a multiple of m = ceil(nsamples / 5000) (about
 * 5000 events over the run), or when 20 ms of wall clock have passed since
 * the last kept one (a paced run then draws at 50 frames a second whatever
 * m is), and the last sample always.  The last LIVE_HISTORY events are kept
 * in a ring, for a page that connects late or comes back.
 *
 * The index k comes with each sample (deco_sink_write_at): the sink thread
 * may withhold samples (late frames under --overrun skip), so a count of
 * writes would fall behind.
 *
 * write never allocates: it copies the shown outputs and their errors
 * into storage made by open, under the mutex, and wakes the streams. */
#include "live_impl.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

double live_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void live_deadline(struct timespec *ts, double s) {
  clock_gettime(CLOCK_MONOTONIC, ts);
  long ns = ts->tv_nsec + (long)(s * 1e9);
  ts->tv_sec += ns / 1000000000L;
  ts->tv_nsec = ns % 1000000000L;
}

/* The shortest decimal that reads back as v (as the CSV writes it). */
void live_put_number(char *buf, size_t *pos, double v) {
  int n = isfinite(v) ? deco_format_shortest(v, buf + *pos) : snprintf(buf + *pos, 26, "null");
  *pos += (size_t)(n > 0 ? n : 0);
}

/* The time an event carries: the CSV's time stamp of sample k, read back
 * (the double nearest k x dt_out in decimal; the last one t_end). */
static double grid_time(const live *L, size_t k, double t) {
  char buf[DECO_DECIMAL_MAX];
  return deco_stamp_format(&L->stamp, k, t, buf) > 0 ? strtod(buf, NULL) : t;
}

/* JSON string of s (quotes included) at out + *pos; out NULL only counts.
 * Control characters as \u00XX; other bytes (UTF-8) as they are. */
static void put_string(char *out, size_t *pos, const char *s) {
  static const char hex[] = "0123456789abcdef";
  char esc[7];
  if (out)
    out[*pos] = '"';
  (*pos)++;
  for (const unsigned char *p = (const unsigned char *)(s ? s : ""); *p; p++) {
    size_t n = 1;
    esc[0] = (char)*p;
    if (*p == '"' || *p == '\\') {
      esc[0] = '\\';
      esc[1] = (char)*p;
      n = 2;
    } else if (*p < 0x20) {
      memcpy(esc, "\\u00", 4);
      esc[4] = hex[*p >> 4];
      esc[5] = hex[*p & 15];
      n = 6;
    }
    if (out)
      memcpy(out + *pos, esc, n);
    *pos += n;
  }
  if (out)
    out[*pos] = '"';
  (*pos)++;
}

static void put_text(char *out, size_t *pos, const char *s) {
  size_t n = strlen(s);
  if (out)
    memcpy(out + *pos, s, n);
  *pos += n;
}

/* The /meta document; out NULL only counts its length. */
static size_t meta_json(char *out, const deco_sink_header *h, int shown, size_t every) {
  char num[96];
  size_t pos = 0, at;
  put_text(out, &pos, "{\"title\":");
  put_string(out, &pos, h->title);
  snprintf(num, sizeof num, ",\"noutputs\":%d,\"shown\":%d,\"names\":[", h->noutputs, shown);
  put_text(out, &pos, num);
  for (int i = 0; i < shown; i++) {
    if (i)
      put_text(out, &pos, ",");
    put_string(out, &pos, h->names[i]);
  }
  put_text(out, &pos, "],\"units\":[");
  for (int i = 0; i < shown; i++) {
    if (i)
      put_text(out, &pos, ",");
    put_string(out, &pos, h->units[i]);
  }
  snprintf(num, sizeof num, "],\"nsamples\":%zu,\"t_end\":", h->nsamples);
  put_text(out, &pos, num);
  at = 0;
  live_put_number(num, &at, h->t_end);
  num[at] = '\0';
  put_text(out, &pos, num);
  snprintf(num, sizeof num, ",\"keep_every\":%zu,\"history\":%d,\"note\":", every, LIVE_HISTORY);
  put_text(out, &pos, num);
  if (h->noutputs > shown) {
    snprintf(num, sizeof num, "\"the first %d of the %d outputs are shown\"}", shown, h->noutputs);
    put_text(out, &pos, num);
  } else {
    put_text(out, &pos, "null}");
  }
  return pos;
}

static int live_open(deco_ctx *ctx, void *self, const deco_sink_header *h) {
  live *L = self;
  int shown = h->noutputs < LIVE_SHOWN_MAX ? h->noutputs : LIVE_SHOWN_MAX;
  size_t every = h->nsamples > LIVE_EVENTS ? (h->nsamples + LIVE_EVENTS - 1) / LIVE_EVENTS : 1;
  size_t len = meta_json(NULL, h, shown, every);
  char *meta = deco_alloc(ctx, len + 1, 1);
  live_event *ring = deco_alloc(ctx, LIVE_HISTORY, sizeof *ring);
  if (!meta || !ring) {
    deco_free(meta);
    deco_free(ring);
    return DECO_ENOMEM;
  }
  meta_json(meta, h, shown, every);
  /* Touch the ring now: its pages are mapped at the first write to each,
   * and that page fault belongs here, not in a write during the run. */
  memset(ring, 0, LIVE_HISTORY * sizeof *ring);
  if (h->noutputs > shown)
    deco_ctx_warn(ctx, DECO_NOLOC, "the live view shows the first %d of the %d outputs", shown,
                  h->noutputs);
  pthread_mutex_lock(&L->mu);
  L->meta = meta;
  L->meta_len = len;
  L->ring = ring;
  L->nsamples = h->nsamples;
  L->t_end = h->t_end;
  deco_stamp_init(&L->stamp, h);
  L->noutputs = h->noutputs;
  L->shown = shown;
  L->every = every;
  L->opened = 1;
  pthread_cond_broadcast(&L->cv);
  pthread_mutex_unlock(&L->mu);
  L->last_keep_s = -INFINITY;
  return DECO_OK;
}

/* Appends the last sample to the ring (the caller holds mu). */
static void keep_last(live *L) {
  L->last.t = grid_time(L, L->last.k, L->last.t);
  L->ring[L->nkept % LIVE_HISTORY] = L->last;
  L->nkept++;
  L->last_kept = 1;
  pthread_cond_broadcast(&L->cv);
}

static int live_write_exact(deco_ctx *ctx, void *self, size_t k, double t, const double *y,
                            const double *yexact) {
  (void)ctx;
  live *L = self;
  double now = live_now();
  int keep = k % L->every == 0 || now - L->last_keep_s >= LIVE_GAP_S || k + 1 >= L->nsamples;
  pthread_mutex_lock(&L->mu);
  live_event *e = &L->last;
  e->k = k;
  e->t = t;
  e->has_exact = yexact != NULL;
  for (int i = 0; i < L->shown; i++) {
    e->y[i] = y[i];
    e->err[i] = yexact ? y[i] - yexact[i] : NAN;
  }
  L->have_last = 1;
  L->last_kept = 0;
  if (keep)
    keep_last(L);
  pthread_mutex_unlock(&L->mu);
  if (keep)
    L->last_keep_s = now;
  return DECO_OK;
}

static int live_write(deco_ctx *ctx, void *self, double t, const double *y) {
  return live_write_exact(ctx, self, 0, t, y, NULL);
}

/* The end of the run: the last sample if it was not kept, then `end`. */
static void end_run(live *L, int ok) {
  pthread_mutex_lock(&L->mu);
  if (L->have_last && !L->last_kept)
    keep_last(L);
  L->ended = 1;
  L->end_ok = ok;
  pthread_cond_broadcast(&L->cv);
  pthread_mutex_unlock(&L->mu);
}

static int live_commit(deco_ctx *ctx, void *self) {
  (void)ctx;
  end_run(self, 1);
  return DECO_OK;
}

/* Nothing is left behind: the view has no file. */
static const char *live_abort(void *self, int opened) {
  (void)opened;
  end_run(self, 0);
  return NULL;
}

static void live_free(void *self) {
  live *L = self;
  if (!L)
    return;
  live_stop(L);
  pthread_cond_destroy(&L->cv);
  pthread_mutex_destroy(&L->mu);
  deco_free(L->ring);
  deco_free(L->meta);
  deco_free(L->summary);
  deco_free(L);
}

static const deco_sink_ops live_ops = {
    "live",      DECO_SINK_THINNABLE, live_open, live_write,
    live_commit, live_abort,          live_free, live_write_exact,
};

deco_sink *deco_sink_live_alloc(deco_ctx *ctx, const char *addr) {
  live *L = deco_alloc(ctx, 1, sizeof *L);
  if (!L)
    return NULL;
  pthread_condattr_t ca;
  int ok = pthread_condattr_init(&ca) == 0;
  if (ok) {
    ok =
        pthread_condattr_setclock(&ca, CLOCK_MONOTONIC) == 0 && pthread_cond_init(&L->cv, &ca) == 0;
    pthread_condattr_destroy(&ca);
  }
  if (ok && pthread_mutex_init(&L->mu, NULL) != 0) {
    pthread_cond_destroy(&L->cv);
    ok = 0;
  }
  if (!ok) {
    DECO_RAISE(ctx, DECO_ENOMEM, "live view: cannot make its lock");
    deco_free(L);
    return NULL;
  }
  /* The watch lives in the program (signals.c) for its whole life. */
  L->watch = deco_ctx_watched(ctx);
  L->every = 1;
  if (live_listen(ctx, L, addr ? addr : "127.0.0.1:8088") != DECO_OK) {
    live_free(L);
    return NULL;
  }
  return deco_sink_wrap(ctx, &live_ops, L);
}

const char *deco_sink_live_url(const deco_sink *s) {
  const live *L = s ? deco_sink_self(s, &live_ops) : NULL;
  return L ? L->url : NULL;
}

/* {"failed":true,"error":"..."}: what /summary says after a failed run. */
static char *failure_json(deco_ctx *ctx, size_t *len) {
  const char *why = deco_ctx_status(ctx) != DECO_OK && deco_ctx_message(ctx)[0]
                        ? deco_ctx_message(ctx)
                        : "the run failed";
  size_t n = 0;
  put_text(NULL, &n, "{\"failed\":true,\"error\":");
  put_string(NULL, &n, why);
  n++;
  char *doc = deco_alloc(ctx, n + 1, 1);
  if (!doc)
    return NULL;
  *len = 0;
  put_text(doc, len, "{\"failed\":true,\"error\":");
  put_string(doc, len, why);
  doc[(*len)++] = '}';
  return doc;
}

int deco_sink_live_summary(deco_ctx *ctx, deco_sink *s, const char *json) {
  live *L = s ? deco_sink_self(s, &live_ops) : NULL;
  if (!L)
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_sink_live_summary: not a live view");
  size_t len = json ? strlen(json) : 0;
  char *doc = json ? deco_alloc(ctx, len + 1, 1) : failure_json(ctx, &len);
  if (!doc)
    return DECO_ENOMEM;
  if (json)
    memcpy(doc, json, len);
  pthread_mutex_lock(&L->mu);
  char *old = L->summary;
  L->summary = doc;
  L->summary_len = len;
  L->summary_state = json ? LIVE_SUMMARY_DONE : LIVE_SUMMARY_FAILED;
  pthread_cond_broadcast(&L->cv);
  pthread_mutex_unlock(&L->mu);
  deco_free(old);
  return DECO_OK;
}

int deco_sink_live_hold(deco_ctx *ctx, deco_sink *s, double seconds) {
  live *L = s ? deco_sink_self(s, &live_ops) : NULL;
  if (!L)
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_sink_live_hold: not a live view");
  const deco_watch *w = deco_ctx_watched(ctx);
  double end = live_now() + (seconds > 0.0 ? seconds : 0.0);
  /* Polled every 50 ms: a Ctrl-C ends the wait at once. */
  for (;;) {
    double left = end - live_now();
    if (!(left > 0.0) || (w && w->stop))
      break;
    if (left > 0.05)
      left = 0.05;
    struct timespec ts = {0, (long)(left * 1e9)};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR && !(w && w->stop)) {
    }
  }
  return DECO_OK;
}
