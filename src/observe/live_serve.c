/* The live view (observe.h): the server side, on libmicrohttpd.
 *
 * Threads.  One polling thread accepts; each connection gets its own thread
 * (MHD_USE_THREAD_PER_CONNECTION), so that an event stream may wait on the
 * condition variable (at most LIVE_PROGRESS_S, after which it sends a
 * progress event: a reader callback that returned nothing would be called
 * again at once, a busy loop).  The daemon is started with every signal
 * blocked, and the threads it makes inherit that mask, so that SIGINT and
 * the others still reach the program's thread and its handler.
 *
 * Safety, for a server that a browser on the same machine can reach:
 * - it listens on 127.0.0.1 unless told otherwise;
 * - the Host header must name the bound address and port (or localhost for
 *   a loopback address; any numeric IPv4 address or localhost when bound to
 *   0.0.0.0): a page of another site whose name an attacker re-points at
 *   127.0.0.1 (DNS rebinding) sends its own name, and is refused with 403;
 * - GET and HEAD only (405), known paths only (404), no CORS headers (a page
 *   of another origin cannot read a response), and the page's own
 *   Content-Security-Policy allows nothing but this server;
 * - at most LIVE_CONNECTIONS connections, a request line and headers of at
 *   most 8 KiB (431; a connection's whole memory is LIVE_POOL, so a longer
 *   request is refused by libmicrohttpd before it is read whole), and idle
 *   connections close after LIVE_IDLE_S. */
#include "live_impl.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <unistd.h>

#include "web_assets.h"

#define LIVE_CONNECTIONS 8u
#define LIVE_REQUEST_MAX 8192u
#define LIVE_POOL ((size_t)16384)
#define LIVE_IDLE_S 15u
/* What a browser waits before it reconnects a stream that ended. */
#define LIVE_RETRY_MS 5000

/* ---- The address ---- */

/* Splits "NAME:PORT" (":PORT" optional when port_default is not 0) into
 * name (at most 63 bytes) and *port (decimal, at most 65535); 1 on
 * success.  One parser for the address given and for Host headers. */
static int split_host(const char *text, char name[64], unsigned long *port,
                      unsigned long port_default) {
  const char *colon = strrchr(text, ':');
  size_t hn = colon ? (size_t)(colon - text) : strlen(text);
  if (hn == 0 || hn >= 64 || (!colon && !port_default))
    return 0;
  memcpy(name, text, hn);
  name[hn] = '\0';
  *port = port_default;
  if (!colon)
    return 1;
  size_t pn = strspn(colon + 1, "0123456789");
  if (pn == 0 || pn > 5 || colon[1 + pn] != '\0')
    return 0;
  *port = strtoul(colon + 1, NULL, 10);
  return *port <= 65535ul;
}

/* A numeric IPv4 address or localhost, into *a (network order); 1 on
 * success. */
static int host_addr(const char *name, struct in_addr *a) {
  if (strcasecmp(name, "localhost") == 0) {
    a->s_addr = htonl(INADDR_LOOPBACK);
    return 1;
  }
  return inet_pton(AF_INET, name, a) == 1;
}

/* "HOST:PORT": HOST a numeric IPv4 address or localhost, PORT 0 to 65535. */
static int parse_addr(deco_ctx *ctx, const char *text, struct sockaddr_in *sa) {
  char name[64];
  unsigned long port = 0;
  memset(sa, 0, sizeof *sa);
  sa->sin_family = AF_INET;
  if (!split_host(text, name, &port, 0) || !host_addr(name, &sa->sin_addr))
    return DECO_RAISE(ctx, DECO_EVALUE,
                      "live view address '%s' is not HOST:PORT (HOST a numeric IPv4 address "
                      "or localhost, PORT 0 to 65535)",
                      text);
  sa->sin_port = htons((uint16_t)port);
  return DECO_OK;
}

/* The Host header against the bound address (the opening comment says
 * why).  A port of 80 may be left out, as browsers do. */
static int host_allowed(const live *L, const char *host) {
  char name[64];
  unsigned long port = 0;
  struct in_addr a;
  if (!host || !split_host(host, name, &port, 80ul) || port != L->port)
    return 0;
  int local = strcasecmp(name, "localhost") == 0;
  if (local)
    return L->addr == 0 || (L->addr >> 24) == 127u;
  return inet_pton(AF_INET, name, &a) == 1 && (L->addr == 0 || ntohl(a.s_addr) == L->addr);
}

/* ---- Responses ---- */

static void add_common(struct MHD_Response *r, const char *type, const char *cache) {
  MHD_add_response_header(r, "Content-Type", type);
  MHD_add_response_header(r, "Cache-Control", cache);
  MHD_add_response_header(r, "X-Content-Type-Options", "nosniff");
  MHD_add_response_header(r, "Referrer-Policy", "no-referrer");
}

/* data is copied unless it is static (persistent). */
static enum MHD_Result reply(struct MHD_Connection *c, unsigned status, const char *type,
                             const void *data, size_t len, int persistent, const char *cache) {
  struct MHD_Response *r = MHD_create_response_from_buffer(
      len, (void *)data, persistent ? MHD_RESPMEM_PERSISTENT : MHD_RESPMEM_MUST_COPY);
  if (!r)
    return MHD_NO;
  add_common(r, type, cache);
  if (status == MHD_HTTP_METHOD_NOT_ALLOWED)
    MHD_add_response_header(r, "Allow", "GET, HEAD");
  if (status == MHD_HTTP_SERVICE_UNAVAILABLE)
    MHD_add_response_header(r, "Retry-After", "1");
  if (strncmp(type, "text/html", 9) == 0) {
    MHD_add_response_header(r, "Content-Security-Policy",
                            "default-src 'self'; "
                            "img-src 'self' data:; frame-ancestors 'none'");
    MHD_add_response_header(r, "X-Frame-Options", "DENY");
  }
  enum MHD_Result rc = MHD_queue_response(c, status, r);
  MHD_destroy_response(r);
  return rc;
}

static enum MHD_Result reply_text(struct MHD_Connection *c, unsigned status, const char *text) {
  return reply(c, status, "text/plain; charset=utf-8", text, strlen(text), 0, "no-store");
}

/* The page and its assets, from the binary. */
static const struct route {
  const char *path, *asset, *type;
} routes[] = {
    {"/", "live.html", "text/html; charset=utf-8"},
    {"/index.html", "live.html", "text/html; charset=utf-8"},
    {"/live.js", "live.js", "text/javascript; charset=utf-8"},
    {"/live.css", "live.css", "text/css; charset=utf-8"},
    {"/uPlot.iife.min.js", "uPlot.iife.min.js", "text/javascript; charset=utf-8"},
    {"/uPlot.min.css", "uPlot.min.css", "text/css; charset=utf-8"},
    {"/uPlot-LICENSE.txt", "uPlot-LICENSE", "text/plain; charset=utf-8"},
};

static const deco_web_asset *asset_named(const char *name) {
  for (size_t i = 0; i < deco_web_nassets; i++)
    if (strcmp(deco_web_assets[i].name, name) == 0)
      return &deco_web_assets[i];
  return NULL;
}

static enum MHD_Result reply_meta(live *L, struct MHD_Connection *c) {
  pthread_mutex_lock(&L->mu);
  /* meta never changes once set, and lives until the sink is freed, after
   * the daemon has stopped: the copy can be made outside the lock. */
  const char *meta = L->opened ? L->meta : NULL;
  size_t len = L->meta_len;
  pthread_mutex_unlock(&L->mu);
  if (!meta) {
    static const char wait[] = "{\"error\":\"the run has not started yet\"}";
    return reply(c, MHD_HTTP_SERVICE_UNAVAILABLE, "application/json", wait, sizeof wait - 1, 1,
                 "no-store");
  }
  return reply(c, MHD_HTTP_OK, "application/json", meta, len, 0, "no-store");
}

static enum MHD_Result reply_summary(live *L, struct MHD_Connection *c) {
  static const char wait[] = "{\"error\":\"the run has not finished yet\"}";
  pthread_mutex_lock(&L->mu);
  /* The summary may be replaced (and the old one freed) by the main
   * thread: it is copied under the lock. */
  struct MHD_Response *r =
      L->summary_state == LIVE_SUMMARY_NONE
          ? MHD_create_response_from_buffer(sizeof wait - 1, (void *)wait, MHD_RESPMEM_PERSISTENT)
          : MHD_create_response_from_buffer(L->summary_len, L->summary, MHD_RESPMEM_MUST_COPY);
  unsigned status =
      L->summary_state == LIVE_SUMMARY_NONE ? MHD_HTTP_SERVICE_UNAVAILABLE : MHD_HTTP_OK;
  pthread_mutex_unlock(&L->mu);
  if (!r)
    return MHD_NO;
  add_common(r, "application/json", "no-store");
  if (status == MHD_HTTP_SERVICE_UNAVAILABLE)
    MHD_add_response_header(r, "Retry-After", "1");
  enum MHD_Result rc = MHD_queue_response(c, status, r);
  MHD_destroy_response(r);
  return rc;
}

/* ---- The event stream ---- */

enum { SENT_RETRY = 1, SENT_META = 2, SENT_END = 4 };

typedef struct client {
  live *L;
  size_t next;        /* the next event to send (its keep number) */
  int reset;          /* a `reset` goes before the history */
  unsigned sent;      /* SENT_* */
  int done;           /* the stream ends once buf is sent */
  double progress_at; /* when the last progress event went */
  char *buf;          /* what is formatted and not yet sent: buf[off, len) */
  size_t cap, len, off;
  live_event ev; /* the event being formatted, copied out of the ring */
  int shown;
} client;

#define EVENT_MAX (96 + 27 * (1 + 2 * LIVE_SHOWN_MAX))

static void put_raw(client *c, const char *s) {
  size_t n = strlen(s);
  memcpy(c->buf + c->len, s, n);
  c->len += n;
}

static void put_values(client *c, const double *v, int n, int null) {
  for (int i = 0; i < n; i++) {
    if (i)
      c->buf[c->len++] = ',';
    live_put_number(c->buf, &c->len, null ? NAN : v[i]);
  }
}

/* `id: k` and the sample's data, into buf (empty, cap >= EVENT_MAX). */
static void format_event(client *c) {
  const live_event *e = &c->ev;
  c->len = (size_t)snprintf(c->buf, c->cap, "id: %zu\ndata: {\"k\":%zu,\"t\":", e->k, e->k);
  live_put_number(c->buf, &c->len, e->t);
  put_raw(c, ",\"y\":[");
  put_values(c, e->y, c->shown, 0);
  put_raw(c, "],\"err\":[");
  put_values(c, e->err, c->shown, !e->has_exact);
  put_raw(c, "]}\n\n");
}

/* The phase and its progress (the caller holds mu). */
static void format_progress(client *c) {
  const live *L = c->L;
  const deco_watch *w = L->watch;
  int permille = w ? (int)w->permille : -1;
  c->len =
      (size_t)snprintf(c->buf, c->cap, "event: progress\ndata: {\"phase\":\"%s\",\"fraction\":",
                       w ? deco_phase_name((int)w->phase) : "idle");
  if (permille >= 0 && permille <= 1000)
    c->len += (size_t)snprintf(c->buf + c->len, c->cap - c->len, "%.3f", permille / 1000.0);
  else
    put_raw(c, "null");
  if (L->have_last)
    c->len += (size_t)snprintf(c->buf + c->len, c->cap - c->len, ",\"k\":%zu", L->last.k);
  else
    put_raw(c, ",\"k\":null");
  if (L->opened)
    c->len +=
        (size_t)snprintf(c->buf + c->len, c->cap - c->len, ",\"nsamples\":%zu}\n\n", L->nsamples);
  else
    put_raw(c, ",\"nsamples\":null}\n\n");
}

/* Formats the next thing the stream owes into buf; 1 when there is one.
 * With nothing owed, waits (have: there are bytes to send already, so
 * return at once) up to the next progress event. */
static int produce(client *c, int have) {
  live *L = c->L;
  int got = 1, event = 0;
  c->len = c->off = 0;
  pthread_mutex_lock(&L->mu);
  for (;;) {
    size_t oldest = L->nkept > LIVE_HISTORY ? L->nkept - LIVE_HISTORY : 0;
    if (L->stopping || (c->sent & SENT_END)) {
      c->done = 1;
      got = 0;
    } else if (!(c->sent & SENT_RETRY)) {
      c->len =
          (size_t)snprintf(c->buf, c->cap, ": decosim live view\nretry: %d\n\n", LIVE_RETRY_MS);
      c->sent |= SENT_RETRY;
    } else if (L->opened && !(c->sent & SENT_META)) {
      if (L->meta_len + 32 > c->cap) {
        char *b = realloc(c->buf, L->meta_len + 32);
        if (!b) {
          c->done = 1;
          got = 0;
          break;
        }
        c->buf = b;
        c->cap = L->meta_len + 32;
      }
      c->len = (size_t)snprintf(c->buf, c->cap, "event: meta\ndata: %s\n\n", L->meta);
      c->sent |= SENT_META;
    } else if (c->reset && (L->opened || L->ended)) {
      put_raw(c, "event: reset\ndata: {}\n\n");
      c->reset = 0;
    } else if (live_now() - c->progress_at >= LIVE_PROGRESS_S) {
      format_progress(c);
      c->progress_at = live_now();
    } else if (c->next < L->nkept) {
      /* A stream that fell behind the ring goes on from its oldest event. */
      if (c->next < oldest)
        c->next = oldest;
      c->ev = L->ring[c->next % LIVE_HISTORY];
      c->shown = L->shown;
      c->next++;
      event = 1;
    } else if (L->ended) {
      c->len = (size_t)snprintf(c->buf, c->cap, "event: end\ndata: {\"ok\":%s}\n\n",
                                L->end_ok ? "true" : "false");
      c->sent |= SENT_END;
    } else if (have) {
      got = 0;
    } else {
      struct timespec ts;
      live_deadline(&ts, c->progress_at + LIVE_PROGRESS_S - live_now());
      pthread_cond_timedwait(&L->cv, &L->mu, &ts);
      continue;
    }
    break;
  }
  pthread_mutex_unlock(&L->mu);
  /* Formatted outside the lock, so that write() never waits for a printf. */
  if (event)
    format_event(c);
  return got;
}

static ssize_t sse_read(void *cls, uint64_t pos, char *buf, size_t max) {
  client *c = cls;
  size_t n = 0;
  (void)pos;
  for (;;) {
    if (c->off < c->len) {
      size_t k = c->len - c->off < max - n ? c->len - c->off : max - n;
      memcpy(buf + n, c->buf + c->off, k);
      c->off += k;
      n += k;
      if (n == max)
        return (ssize_t)n;
      continue;
    }
    if (c->done || !produce(c, n > 0)) {
      if (n > 0)
        return (ssize_t)n;
      if (c->done)
        return MHD_CONTENT_READER_END_OF_STREAM;
    }
  }
}

static void sse_free(void *cls) {
  client *c = cls;
  free(c->buf);
  free(c);
}

/* Where a stream starts: after the event Last-Event-ID names when it is in
 * the history, else (an id older than the oldest kept, newer than the
 * newest, or not a number) with a reset and the whole history. */
static void resume(client *c, const char *last_id) {
  live *L = c->L;
  pthread_mutex_lock(&L->mu);
  size_t oldest = L->nkept > LIVE_HISTORY ? L->nkept - LIVE_HISTORY : 0;
  c->next = oldest;
  if (last_id && last_id[0]) {
    size_t n = strspn(last_id, "0123456789");
    char *end = NULL;
    errno = 0;
    unsigned long long id = n > 0 && last_id[n] == '\0' ? strtoull(last_id, &end, 10) : 0;
    int number = n > 0 && last_id[n] == '\0' && errno == 0;
    c->reset = 1;
    if (number && L->nkept > oldest && id >= L->ring[oldest % LIVE_HISTORY].k &&
        id <= L->ring[(L->nkept - 1) % LIVE_HISTORY].k) {
      /* The first kept event after id: k increases along the ring. */
      size_t lo = oldest, hi = L->nkept;
      while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (L->ring[mid % LIVE_HISTORY].k <= id)
          lo = mid + 1;
        else
          hi = mid;
      }
      c->next = lo;
      c->reset = 0;
    }
  }
  pthread_mutex_unlock(&L->mu);
}

static enum MHD_Result reply_events(live *L, struct MHD_Connection *conn, int head) {
  if (head)
    return reply(conn, MHD_HTTP_OK, "text/event-stream", "", 0, 1, "no-store");
  client *c = calloc(1, sizeof *c);
  char *b = malloc(EVENT_MAX);
  if (!c || !b) {
    free(c);
    free(b);
    return MHD_NO;
  }
  c->L = L;
  c->buf = b;
  c->cap = EVENT_MAX;
  c->progress_at = -1e300;
  resume(c, MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Last-Event-ID"));
  struct MHD_Response *r =
      MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 4096, sse_read, c, sse_free);
  if (!r) {
    sse_free(c);
    return MHD_NO;
  }
  add_common(r, "text/event-stream", "no-store");
  MHD_add_response_header(r, "X-Accel-Buffering", "no");
  enum MHD_Result rc = MHD_queue_response(conn, MHD_HTTP_OK, r);
  MHD_destroy_response(r);
  return rc;
}

/* ---- Requests ---- */

static enum MHD_Result count_value(void *cls, enum MHD_ValueKind kind, const char *key,
                                   const char *value) {
  (void)kind;
  *(size_t *)cls += strlen(key) + (value ? strlen(value) : 0) + 4;
  return MHD_YES;
}

/* The request line and the headers, about as they came. */
static size_t request_size(struct MHD_Connection *c, const char *url, const char *method,
                           const char *version) {
  size_t n = strlen(method) + strlen(url) + strlen(version) + 6;
  MHD_get_connection_values(c, MHD_HEADER_KIND, count_value, &n);
  MHD_get_connection_values(c, MHD_GET_ARGUMENT_KIND, count_value, &n);
  return n;
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *conn, const char *url,
                                  const char *method, const char *version, const char *upload_data,
                                  size_t *upload_size, void **req) {
  live *L = cls;
  (void)upload_data;
  (void)upload_size;
  (void)req;
  if (!host_allowed(L, MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Host")))
    return reply_text(conn, MHD_HTTP_FORBIDDEN,
                      "403 Forbidden: the Host header must name this server's address\n");
  if (request_size(conn, url, method, version) > LIVE_REQUEST_MAX)
    return reply_text(conn, MHD_HTTP_REQUEST_HEADER_FIELDS_TOO_LARGE,
                      "431 Request Header Fields Too Large: at most 8 KiB\n");
  int head = strcmp(method, "HEAD") == 0;
  if (!head && strcmp(method, "GET") != 0)
    return reply_text(conn, MHD_HTTP_METHOD_NOT_ALLOWED, "405 Method Not Allowed: GET or HEAD\n");
  if (strcmp(url, "/events") == 0)
    return reply_events(L, conn, head);
  if (strcmp(url, "/meta") == 0)
    return reply_meta(L, conn);
  if (strcmp(url, "/summary") == 0)
    return reply_summary(L, conn);
  for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++) {
    const deco_web_asset *a =
        strcmp(url, routes[i].path) == 0 ? asset_named(routes[i].asset) : NULL;
    if (a)
      return reply(conn, MHD_HTTP_OK, routes[i].type, a->data, a->size, 1, "no-cache");
  }
  return reply_text(conn, MHD_HTTP_NOT_FOUND, "404 Not Found\n");
}

/* ---- Start and stop ---- */

int live_listen(deco_ctx *ctx, live *L, const char *text) {
  struct sockaddr_in sa;
  int rc = parse_addr(ctx, text, &sa);
  if (rc != DECO_OK)
    return rc;
  int fd = socket(AF_INET, SOCK_STREAM, 0), one = 1;
  if (fd < 0)
    return DECO_RAISE(ctx, DECO_EIO, "cannot listen on %s: %s", text, strerror(errno));
  /* SO_REUSEADDR lets a new run take the port of one that just ended (its
   * connections in TIME_WAIT); a port someone listens on stays busy. */
  if (fcntl(fd, F_SETFD, FD_CLOEXEC) != 0 ||
      setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0 ||
      bind(fd, (const struct sockaddr *)&sa, sizeof sa) != 0 || listen(fd, 16) != 0) {
    int err = errno;
    close(fd);
    return DECO_RAISE(ctx, DECO_EIO, "cannot listen on %s: %s", text, strerror(err));
  }
  struct sockaddr_in got;
  socklen_t glen = sizeof got;
  if (getsockname(fd, (struct sockaddr *)&got, &glen) != 0) {
    int err = errno;
    close(fd);
    return DECO_RAISE(ctx, DECO_EIO, "cannot listen on %s: %s", text, strerror(err));
  }
  L->addr = ntohl(sa.sin_addr.s_addr);
  L->port = ntohs(got.sin_port);
  char ip[INET_ADDRSTRLEN];
  struct in_addr shown = sa.sin_addr;
  /* Bound to every interface, the URL to print is the loopback one (this
   * machine's browser); from another machine, use its address. */
  if (L->addr == 0)
    shown.s_addr = htonl(INADDR_LOOPBACK);
  inet_ntop(AF_INET, &shown, ip, sizeof ip);
  snprintf(L->url, sizeof L->url, "http://%s:%u/", ip, L->port);
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_SETMASK, &all, &old);
  L->daemon = MHD_start_daemon(
      MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_THREAD_PER_CONNECTION | MHD_USE_POLL, 0, NULL, NULL,
      on_request, L, MHD_OPTION_LISTEN_SOCKET, (MHD_socket)fd, MHD_OPTION_CONNECTION_LIMIT,
      LIVE_CONNECTIONS, MHD_OPTION_CONNECTION_MEMORY_LIMIT, LIVE_POOL,
      MHD_OPTION_CONNECTION_TIMEOUT, LIVE_IDLE_S, MHD_OPTION_END);
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (!L->daemon) {
    /* libmicrohttpd may have closed the socket on its way out. */
    if (fcntl(fd, F_GETFD) != -1)
      close(fd);
    return DECO_RAISE(ctx, DECO_EIO, "cannot listen on %s: the HTTP server did not start", text);
  }
  return DECO_OK;
}

void live_stop(live *L) {
  pthread_mutex_lock(&L->mu);
  L->stopping = 1;
  pthread_cond_broadcast(&L->cv);
  pthread_mutex_unlock(&L->mu);
  /* Joins every connection's thread: each stream sees stopping within a
   * wait and ends; the listening socket is closed with the daemon. */
  if (L->daemon)
    MHD_stop_daemon(L->daemon);
  L->daemon = NULL;
}
