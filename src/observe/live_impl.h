/* Internal to src/observe: the live view's state, shared by the sink side
 * (live.c: the ops table, the history of kept samples) and the server side
 * (live_serve.c: the address, the HTTP routes, the event streams).
 *
 * Threads.  The sink ops run on the sink thread (or the caller's), one at a
 * time; the server's handlers run on libmicrohttpd's threads, one per
 * connection; alloc, summary, hold and free run on the main thread.  All
 * that more than one of them touches lives in the `shared` part below, under
 * mu; cv is broadcast when an event is kept, when the run ends, when the
 * summary comes and when the sink is freed.  No server thread ever sees a
 * deco_ctx (a context is not thread-safe): the watch is read directly. */
#ifndef DECO_LIVE_IMPL_H
#define DECO_LIVE_IMPL_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include "observe_impl.h"

/* The outputs an event carries (as many as the figure's panels). */
#define LIVE_SHOWN_MAX 16
/* Kept events remembered for a (re)connecting page. */
#define LIVE_HISTORY 10000
/* Samples kept by index: every m-th, m = ceil(nsamples / LIVE_EVENTS). */
#define LIVE_EVENTS 5000
/* And any sample this long (wall clock) after the last kept one, so that a
 * paced run draws smoothly whatever m is. */
#define LIVE_GAP_S 0.020
/* A progress event at least this often while a stream waits. */
#define LIVE_PROGRESS_S 0.25

/* One kept sample: index, time, the shown outputs and their errors against
 * the exact outputs (has_exact 0: none came). */
typedef struct live_event {
  size_t k;
  double t;
  int has_exact;
  double y[LIVE_SHOWN_MAX];
  double err[LIVE_SHOWN_MAX];
} live_event;

enum live_summary { LIVE_SUMMARY_NONE, LIVE_SUMMARY_DONE, LIVE_SUMMARY_FAILED };

struct MHD_Daemon;

typedef struct live {
  /* Set by alloc, read-only afterwards (any thread). */
  struct MHD_Daemon *daemon;
  const deco_watch *watch; /* borrowed from the context (it outlives the sink), or NULL */
  uint32_t addr;           /* the bound IPv4 address, host order; 0: every interface */
  unsigned port;           /* the bound port */
  char url[64];            /* "http://127.0.0.1:PORT/" */
  /* Written by the sink ops only (one at a time). */
  double last_keep_s; /* CLOCK_MONOTONIC of the last kept event */
  /* Shared, under mu. */
  pthread_mutex_t mu;
  pthread_cond_t cv; /* on CLOCK_MONOTONIC */
  int opened;
  char *meta; /* the /meta JSON (one line), from open; immutable once set */
  size_t meta_len;
  size_t nsamples;
  double t_end;
  deco_stamp stamp; /* an event's t is the CSV's time stamp, read back */
  int noutputs, shown;
  size_t every;      /* m */
  live_event *ring;  /* LIVE_HISTORY events; event n (kept n-th) at n % LIVE_HISTORY */
  size_t nkept;      /* events kept so far */
  live_event last;   /* the last sample written */
  int have_last;     /* last holds a sample */
  int last_kept;     /* ... and it is the newest kept event */
  int ended, end_ok; /* commit (1, 1) or abort (1, 0) came */
  int summary_state; /* enum live_summary */
  char *summary;     /* the JSON for /summary (DONE or FAILED) */
  size_t summary_len;
  int stopping; /* free has begun: every stream ends */
} live;

/* Monotonic seconds. */
double live_now(void);
/* An absolute CLOCK_MONOTONIC deadline s seconds after now, for cv. */
void live_deadline(struct timespec *ts, double s);
/* Appends JSON for v (its shortest decimal, which reads back to the same
 * bits, as the CSV's cells do; null for a non-finite value) at buf + *pos,
 * which must have 26 bytes free. */
void live_put_number(char *buf, size_t *pos, double v);

/* The server (live_serve.c).  live_listen parses text ("HOST:PORT"),
 * binds, listens and starts the daemon on L's state (mu and cv ready):
 * DECO_EVALUE for a malformed address, DECO_EIO "cannot listen on TEXT:
 * <reason>".  live_stop ends every stream and stops the daemon (joins
 * its threads); a no-op when it never started. */
int live_listen(deco_ctx *ctx, live *L, const char *text);
void live_stop(live *L);

#endif
