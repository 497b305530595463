/* The live view's sink (src/observe/live.c, live_serve.c) without the CLI:
 * the address rules (malformed: DECO_EVALUE; busy: DECO_EIO naming it), the
 * Host header rule bound to 127.0.0.1 and to 0.0.0.0, the sample index of
 * each event from its time when samples are withheld (on a grid whose last
 * interval is short, and on one of 2501 samples), no allocation per sample
 * (and the cost of a write, printed), /summary before and after
 * deco_sink_live_summary (and after a failure), the hold ended by the
 * watch, and a fail-the-N-th-allocation loop.  The server is read over a
 * plain socket. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
/* After those three (a block of its own, so that sorting keeps it there). */
#include <cmocka.h>

#include "testutil.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "decosim/core.h"
#include "decosim/observe.h"

static const char *const names[] = {"a", "b"};
static const char *const units[] = {"m", ""};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static unsigned port_of(const deco_sink *s) {
  const char *url = deco_sink_live_url(s);
  assert_non_null(url);
  assert_true(strncmp(url, "http://127.0.0.1:", 17) == 0);
  return (unsigned)strtoul(url + 17, NULL, 10);
}

/* GET path with Connection: close and that Host (NULL: 127.0.0.1:port), to
 * 127.0.0.1; the whole response (headers and body, chunked as it came)
 * into buf, NUL-terminated.  Returns the status. */
static int get_host(unsigned port, const char *host, const char *path, char *buf, size_t cap) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  assert_true(fd >= 0);
  struct sockaddr_in sa = {0};
  sa.sin_family = AF_INET;
  sa.sin_port = htons((uint16_t)port);
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  assert_int_equal(connect(fd, (struct sockaddr *)&sa, sizeof sa), 0);
  char req[512], self[32];
  snprintf(self, sizeof self, "127.0.0.1:%u", port);
  int n = snprintf(req, sizeof req, "GET %s HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n\r\n",
                   path, host ? host : self);
  assert_int_equal(write(fd, req, (size_t)n), n);
  size_t len = 0;
  ssize_t got;
  while (len + 1 < cap && (got = read(fd, buf + len, cap - 1 - len)) > 0)
    len += (size_t)got;
  buf[len] = '\0';
  close(fd);
  int status = 0;
  sscanf(buf, "HTTP/1.1 %d", &status);
  return status;
}

static int get(unsigned port, const char *path, char *buf, size_t cap) {
  return get_host(port, NULL, path, buf, cap);
}

/* A chunked body (Transfer-Encoding: chunked) joined in place, so that a
 * line a chunk boundary cut ("id: 1" | "644") is whole again.  The head is
 * kept; a body that is not chunked is left as it is. */
static void dechunk(char *text) {
  char *body = strstr(text, "\r\n\r\n");
  if (!body || !strstr(text, "Transfer-Encoding: chunked")) return;
  body += 4;
  char *in = body, *out = body;
  for (;;) {
    char *end = NULL;
    unsigned long len = strtoul(in, &end, 16);
    if (end == in || strncmp(end, "\r\n", 2) != 0 || len == 0) break;
    in = end + 2;
    if (strlen(in) < len) len = (unsigned long)strlen(in);
    memmove(out, in, len);
    out += len;
    in += len;
    if (strncmp(in, "\r\n", 2) != 0) break;
    in += 2;
  }
  *out = '\0';
}

/* The ids of the sample events in a /events response, in order. */
static int ids(char *text, size_t *out, int cap) {
  dechunk(text);
  int n = 0;
  for (const char *p = strstr(text, "\nid: "); p && n < cap; p = strstr(p + 1, "\nid: "))
    out[n++] = (size_t)strtoull(p + 5, NULL, 10);
  return n;
}

static void refusals(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const char *bad[] = {"x",
                       "127.0.0.1",
                       "127.0.0.1:",
                       ":80",
                       "127.0.0.1:65536",
                       "256.0.0.1:80",
                       "example.com:80",
                       "127.0.0.1:8x",
                       "::1:80"};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    assert_null(deco_sink_live_alloc(ctx, bad[i]));
    assert_int_equal(deco_ctx_status(ctx), DECO_EVALUE);
    assert_non_null(strstr(deco_ctx_message(ctx), "is not HOST:PORT"));
  }
  deco_sink *s = deco_sink_live_alloc(ctx, "localhost:0");
  assert_non_null(s);
  char addr[64];
  snprintf(addr, sizeof addr, "127.0.0.1:%u", port_of(s));
  assert_null(deco_sink_live_alloc(ctx, addr));
  assert_int_equal(deco_ctx_status(ctx), DECO_EIO);
  char want[128];
  snprintf(want, sizeof want, "cannot listen on %s: Address already in use", addr);
  assert_string_equal(deco_ctx_message(ctx), want);
  assert_string_equal(deco_sink_kind(s), "live");
  assert_true(deco_sink_caps(s) & DECO_SINK_THINNABLE);
  deco_sink_free(s);
  deco_ctx_free(ctx);
}

/* The Host rule (live_serve.c): bound to a loopback address, that address
 * or localhost with the port; bound to 0.0.0.0, any numeric IPv4 address or
 * localhost with the port.  (Every request goes to 127.0.0.1: only its
 * Host header differs.) */
static void host_rule(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  static char buf[1 << 16];
  char host[64];
  const char *bound[] = {"127.0.0.1:0", "0.0.0.0:0"};
  /* The Host headers and whether each is allowed bound to 127.0.0.1, to 0.0.0.0. */
  static const struct {
    const char *fmt;
    int loopback, wildcard;
  } cases[] = {
      {"127.0.0.1:%u", 1, 1},   {"localhost:%u", 1, 1},        {"LocalHost:%u", 1, 1},
      {"192.168.1.5:%u", 0, 1}, {"127.0.0.2:%u", 0, 1},        {"evil.example:%u", 0, 0},
      {"127.0.0.1:%u0", 0, 0},  {"127.0.0.1", 0, 0},           {"127.0.0.1:", 0, 0},
      {"[::1]:%u", 0, 0},       {"127.0.0.1.nip.io:%u", 0, 0},
  };
  for (int b = 0; b < 2; b++) {
    deco_sink *s = deco_sink_live_alloc(ctx, bound[b]);
    assert_non_null(s);
    unsigned port = port_of(s);
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
      snprintf(host, sizeof host, cases[i].fmt, port);
      int allowed = b ? cases[i].wildcard : cases[i].loopback;
      /* Allowed: 503 (the sink is not opened yet, so /meta has nothing). */
      int got = get_host(port, host, "/meta", buf, sizeof buf);
      if (got != (allowed ? 503 : 403))
        fail_msg("bound to %s, Host %s: %d", bound[b], host, got);
    }
    deco_sink_free(s);
  }
  deco_ctx_free(ctx);
}

/* Samples 0..count-1 of the grid (t_end, dt_out), skipping those with
 * skip[k]; the ids the stream gives must be the written ones. */
static void grid_ids(double t_end, double dt_out, const unsigned char *skip) {
  deco_ctx *ctx = deco_ctx_alloc();
  deco_sink *s = deco_sink_live_alloc(ctx, "127.0.0.1:0");
  assert_non_null(s);
  size_t count = deco_grid_count(t_end, dt_out);
  deco_sink_header h = {2, names, units, count, t_end, "grid", 0.0};
  assert_int_equal(deco_sink_open(ctx, s, &h), DECO_OK);
  size_t want[4096];
  int nwant = 0;
  for (size_t k = 0; k < count; k++) {
    if (skip[k])
      continue;
    double y[2] = {(double)k, -(double)k};
    assert_int_equal(
        deco_sink_write_at(ctx, s, k, deco_grid_time(k, count, t_end, dt_out), y, NULL), DECO_OK);
    want[nwant++] = k;
  }
  assert_int_equal(deco_sink_commit(ctx, s), DECO_OK);
  static char buf[1 << 20];
  assert_int_equal(get(port_of(s), "/events", buf, sizeof buf), 200);
  size_t got[4096];
  int n = ids(buf, got, 4096);
  assert_int_equal(n, nwant);
  for (int i = 0; i < n; i++)
    assert_int_equal(got[i], want[i]);
  assert_non_null(strstr(buf, "event: end\ndata: {\"ok\":true}"));
  deco_sink_free(s);
  deco_ctx_free(ctx);
}

/* Late frames withheld (--overrun skip): the ids are the indices the sink
 * was given (deco_sink_write_at), not a count of writes.  t_end = 1, dt_out
 * = 0.3 gives t = 0, 0.3, 0.6, 0.9, 1, a short last interval; 2501 samples
 * of 0.01 with every 7th and a run of 40 withheld; dt_out = 1/3, whose
 * ratio is within 1e-9 of 3. */
static void index_from_time(void **state) {
  (void)state;
  unsigned char skip[4096] = {0};
  skip[1] = 1;
  grid_ids(1.0, 0.3, skip);
  memset(skip, 0, sizeof skip);
  for (int k = 3; k < 2500; k += 7)
    skip[k] = 1;
  for (int k = 1000; k < 1040; k++)
    skip[k] = 1;
  grid_ids(25.0, 0.01, skip);
  memset(skip, 0, sizeof skip);
  skip[2] = 1;
  grid_ids(1.0, 1.0 / 3.0, skip);
}

static void write_does_not_allocate(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_sink *s = deco_sink_live_alloc(ctx, "127.0.0.1:0");
  assert_non_null(s);
  size_t n = 1000000;
  deco_sink_header h = {2, names, units, n, 1.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(ctx, s, &h), DECO_OK);
  long before = deco_ctx_alloc_count(ctx);
  double t0 = now_s();
  for (size_t k = 0; k < n; k++) {
    double t = deco_grid_time(k, n, 1.0, 1.0 / (double)(n - 1));
    double y[2] = {t, 2.0 * t}, ex[2] = {t, 2.0 * t + 1e-9};
    assert_int_equal(deco_sink_write_exact(ctx, s, t, y, ex), DECO_OK);
  }
  double per = (now_s() - t0) / (double)n;
  assert_int_equal(deco_ctx_alloc_count(ctx), before);
  printf("live view: %.0f ns a write (2 outputs with exact, %zu samples)\n", per * 1e9, n);
  assert_int_equal(deco_sink_commit(ctx, s), DECO_OK);
  deco_sink_free(s);
  deco_ctx_free(ctx);
}

static void summary_and_hold(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_watch w = {0, 0, 0, -1};
  deco_ctx_watch(ctx, &w);
  deco_sink *s = deco_sink_live_alloc(ctx, "127.0.0.1:0");
  assert_non_null(s);
  unsigned port = port_of(s);
  static char buf[1 << 16];
  assert_int_equal(get(port, "/summary", buf, sizeof buf), 503);
  assert_int_equal(get(port, "/meta", buf, sizeof buf), 503);
  assert_int_equal(deco_sink_live_summary(ctx, s, "{\"x\":1}"), DECO_OK);
  assert_int_equal(get(port, "/summary", buf, sizeof buf), 200);
  assert_non_null(strstr(buf, "\r\n\r\n{\"x\":1}"));
  DECO_RAISE(ctx, DECO_EDIVERGE, "it \"grew\"");
  assert_int_equal(deco_sink_live_summary(ctx, s, NULL), DECO_OK);
  assert_int_equal(get(port, "/summary", buf, sizeof buf), 200);
  assert_non_null(strstr(buf, "{\"failed\":true,\"error\":\"it \\\"grew\\\"\"}"));
  double t0 = now_s();
  assert_int_equal(deco_sink_live_hold(ctx, s, 0.2), DECO_OK);
  assert_true(now_s() - t0 >= 0.2);
  w.stop = 2;
  t0 = now_s();
  assert_int_equal(deco_sink_live_hold(ctx, s, 30.0), DECO_OK);
  assert_true(now_s() - t0 < 0.1);
  /* No live view: no URL, and the calls refuse it. */
  assert_null(deco_sink_live_url(NULL));
  assert_int_equal(deco_sink_live_summary(ctx, NULL, "{}"), DECO_EINVAL);
  assert_int_equal(deco_sink_live_hold(ctx, NULL, 1.0), DECO_EINVAL);
  deco_sink_free(s);
  deco_ctx_free(ctx);
}

static void allocation_failures(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  int done = 0;
  for (long n = 1; n < 50 && !done; n++) {
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, n);
    deco_sink *s = deco_sink_live_alloc(ctx, "127.0.0.1:0");
    int rc = DECO_ENOMEM;
    deco_sink_header h = {2, names, units, 10, 1.0, "t", 0.0};
    if (s)
      rc = deco_sink_open(ctx, s, &h);
    if (rc == DECO_OK)
      done = 1;
    else
      assert_int_equal(deco_ctx_status(ctx), DECO_ENOMEM);
    deco_sink_free(s);
  }
  deco_ctx_fail_after(ctx, 0);
  assert_true(done);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(refusals),         cmocka_unit_test(host_rule),
      cmocka_unit_test(index_from_time),  cmocka_unit_test(write_does_not_allocate),
      cmocka_unit_test(summary_and_hold), cmocka_unit_test(allocation_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
