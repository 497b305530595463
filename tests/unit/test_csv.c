/* The CSV sink: header text and RFC 4180 quoting, %.17g values that read back
 * exactly, the .partial protocol (created at alloc, renamed at commit, left
 * by abort, removed when never opened), write failures mid-run, call order,
 * no allocation per sample, and a fail-the-N-th-allocation loop. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "testutil.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "decosim/core.h"
#include "decosim/observe.h"

typedef struct fixture {
  char dir[64];
  char path[128];
  char partial[160];
  deco_ctx *ctx;
} fixture;

static int setup(void **state) {
  fixture *fx = calloc(1, sizeof *fx);
  if (!fx) return -1;
  snprintf(fx->dir, sizeof fx->dir, "/tmp/deco_test_csv_XXXXXX");
  if (!mkdtemp(fx->dir)) return -1;
  snprintf(fx->path, sizeof fx->path, "%s/out.csv", fx->dir);
  snprintf(fx->partial, sizeof fx->partial, "%s.partial", fx->path);
  fx->ctx = deco_ctx_alloc();
  *state = fx;
  return fx->ctx ? 0 : -1;
}

static int teardown(void **state) {
  fixture *fx = *state;
  char sub[160];
  snprintf(sub, sizeof sub, "%s/out.csv/keep", fx->dir);
  remove(sub);
  remove(fx->path);
  remove(fx->partial);
  rmdir(fx->path);
  rmdir(fx->dir);
  deco_ctx_free(fx->ctx);
  free(fx);
  return 0;
}

static int exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

/* The whole file as a NUL-terminated string (caller frees), or NULL. */
static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 4096, n = 0;
  char *buf = malloc(cap);
  size_t got;
  while (buf && (got = fread(buf + n, 1, cap - n - 1, f)) > 0) {
    n += got;
    if (cap - n < 2) {
      char *b = realloc(buf, cap *= 2);
      if (!b) free(buf);
      buf = b;
    }
  }
  fclose(f);
  if (buf) buf[n] = '\0';
  return buf;
}

static const char *const two_names[] = {"y1", "v"};
static const char *const two_units[] = {"", "m/s"};

static void header_and_exact_values(void **state) {
  fixture *fx = *state;
  static const double values[][3] = {
      {0.0, 0.1, 1.0 / 3.0},
      {0.5, -1e-300, 4.9406564584124654e-324},
      {1.0, 1.7976931348623157e308, -0.0},
  };
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_true(exists(fx->partial));
  assert_false(exists(fx->path));
  deco_sink_header h = {2, two_names, two_units, 3};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  for (int k = 0; k < 3; k++)
    assert_int_equal(deco_sink_write(fx->ctx, s, values[k][0], values[k] + 1), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  assert_false(exists(fx->partial));
  assert_null(deco_sink_abort(s)); /* after commit: nothing partial */
  deco_sink_free(s);

  char *text = slurp(fx->path);
  assert_non_null(text);
  const char *hdr = "t [s],y1,v [m/s]\n";
  assert_memory_equal(text, hdr, strlen(hdr));
  char *p = text + strlen(hdr);
  for (int k = 0; k < 3; k++) {
    for (int j = 0; j < 3; j++) {
      char *end;
      double v = strtod(p, &end);
      assert_true(end > p);
      assert_close(v, values[k][j], 0.0, 0.0);
      assert_int_equal(*end, j < 2 ? ',' : '\n');
      p = end + 1;
    }
  }
  assert_int_equal(*p, '\0');
  /* -0.0 keeps its sign when read back. */
  assert_true(strstr(text, ",-0\n") != NULL);
  free(text);
}

static void header_quoting(void **state) {
  fixture *fx = *state;
  static const char *const names[] = {"a,b", "q\"x", "v", "w", "plain"};
  static const char *const units[] = {"", "", "in \"", "m\ns", "m, s"};
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {5, names, units, 0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  char *text = slurp(fx->path);
  assert_non_null(text);
  assert_string_equal(text,
                      "t [s],\"a,b\",\"q\"\"x\",\"v [in \"\"]\",\"w [m\ns]\",\"plain [m, s]\"\n");
  free(text);
}

static void no_outputs_and_nonfinite(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  static const char *const names[] = {"y"};
  static const char *const units[] = {""};
  deco_sink_header h = {1, names, units, 2};
  double y = NAN;
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.25, &y), DECO_OK);
  y = 2.0;
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.5, &y), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  char *text = slurp(fx->path);
  assert_non_null(text);
  assert_string_equal(text, "t [s],y\n0.25,\n0.5,2\n");
  free(text);
}

static void uncreatable_path(void **state) {
  fixture *fx = *state;
  assert_null(deco_sink_csv_alloc(fx->ctx, "/nonexistent/x.csv"));
  assert_int_equal(deco_ctx_status(fx->ctx), DECO_EIO);
  assert_string_equal(deco_ctx_message(fx->ctx),
                      "cannot create '/nonexistent/x.csv': No such file or directory");
  assert_null(deco_sink_csv_alloc(fx->ctx, ""));
  assert_int_equal(deco_ctx_status(fx->ctx), DECO_EINVAL);
}

static void abort_leaves_partial(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {2, two_names, two_units, 10};
  double y[2] = {1.0, 2.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.0, y), DECO_OK);
  const char *p = deco_sink_abort(s);
  assert_non_null(p);
  assert_string_equal(p, fx->partial);
  assert_string_equal(deco_sink_abort(s), fx->partial); /* idempotent */
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.1, y), DECO_EINVAL);
  deco_sink_free(s);
  assert_false(exists(fx->path));
  char *text = slurp(fx->partial);
  assert_non_null(text);
  assert_string_equal(text, "t [s],y1,v [m/s]\n0,1,2\n");
  free(text);
}

static void never_opened_leaves_nothing(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_true(exists(fx->partial));
  deco_sink_free(s);
  assert_false(exists(fx->partial));

  s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_null(deco_sink_abort(s));
  assert_false(exists(fx->partial));
  deco_sink_free(s);
  deco_sink_free(NULL);
  assert_null(deco_sink_abort(NULL));
}

static void call_order(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_string_equal(deco_sink_kind(s), "csv");
  assert_true(deco_sink_caps(s) & DECO_SINK_FILE);
  assert_true(deco_sink_caps(s) & DECO_SINK_LOSSLESS);
  double y[2] = {0.0, 0.0};
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.0, y), DECO_EINVAL);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EINVAL);
  deco_sink_header h = {2, two_names, two_units, 1};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_EINVAL);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EINVAL);
  deco_sink_free(s);
  assert_true(exists(fx->path));
}

/* Writing samples allocates nothing (STYLE rule 4). */
static void write_does_not_allocate(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {2, two_names, two_units, 20000};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  long before = deco_ctx_alloc_count(fx->ctx);
  for (int k = 0; k < 20000; k++) {
    double y[2] = {-1.0 / (k + 3.0), 1e300 / (k + 1.0)};
    assert_int_equal(deco_sink_write(fx->ctx, s, 1e-3 * k, y), DECO_OK);
  }
  assert_int_equal(deco_ctx_alloc_count(fx->ctx), before);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
}

/* A file size limit makes the writes fail part way, as a full disk would. */
static void write_failure_mid_run(void **state) {
  fixture *fx = *state;
  struct rlimit old, lim;
  assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
  void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN);
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  lim = old;
  lim.rlim_cur = 100000;
  assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
  deco_sink_header h = {2, two_names, two_units, 100000};
  int rc = deco_sink_open(fx->ctx, s, &h);
  for (int k = 0; k < 100000 && rc == DECO_OK; k++) {
    double y[2] = {1.0 / 3.0, 2.0 / 3.0};
    rc = deco_sink_write(fx->ctx, s, 1.0 / 7.0 * k, y);
  }
  if (rc == DECO_OK) rc = deco_sink_commit(fx->ctx, s);
  setrlimit(RLIMIT_FSIZE, &old);
  signal(SIGXFSZ, old_handler);
  assert_int_equal(rc, DECO_EIO);
  char expect[256];
  snprintf(expect, sizeof expect, "cannot write '%s': %s", fx->partial, strerror(EFBIG));
  assert_string_equal(deco_ctx_message(fx->ctx), expect);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EINVAL);
  assert_string_equal(deco_sink_abort(s), fx->partial);
  deco_sink_free(s);
  assert_true(exists(fx->partial));
  assert_false(exists(fx->path));
}

/* The final name is a non-empty directory: the rename fails, the partial
 * file stays and abort names it. */
static void rename_failure(void **state) {
  fixture *fx = *state;
  char keep[160];
  /* The directory appears after the sink was made (a directory already
   * there is refused at once: directory_refused). */
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_int_equal(mkdir(fx->path, 0700), 0);
  snprintf(keep, sizeof keep, "%s/keep", fx->path);
  FILE *f = fopen(keep, "w");
  assert_non_null(f);
  fclose(f);
  deco_sink_header h = {2, two_names, two_units, 0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EIO);
  assert_non_null(strstr(deco_ctx_message(fx->ctx), "cannot rename"));
  assert_string_equal(deco_sink_abort(s), fx->partial);
  deco_sink_free(s);
  assert_true(exists(fx->partial));
}

/* A directory, or a name ending in '/', can never become the file: refused
 * before the run, with no partial file made inside it or beside it. */
static void directory_refused(void **state) {
  fixture *fx = *state;
  char expect[256], slash[160], inside[192];
  assert_int_equal(mkdir(fx->path, 0700), 0);
  assert_null(deco_sink_csv_alloc(fx->ctx, fx->path));
  assert_int_equal(deco_ctx_status(fx->ctx), DECO_EIO);
  snprintf(expect, sizeof expect, "cannot create '%s': %s", fx->path, strerror(EISDIR));
  assert_string_equal(deco_ctx_message(fx->ctx), expect);
  assert_false(exists(fx->partial));
  snprintf(slash, sizeof slash, "%s/", fx->path);
  snprintf(inside, sizeof inside, "%s/.partial", fx->path);
  assert_null(deco_sink_csv_alloc(fx->ctx, slash));
  assert_int_equal(deco_ctx_status(fx->ctx), DECO_EIO);
  assert_false(exists(inside));
}

/* A device is written through, never renamed over: /dev/null stays a
 * character device and no /dev/null.partial appears; /dev/full fails at the
 * first flush with ENOSPC, and abort has no partial file to name. */
static void device_written_through(void **state) {
  fixture *fx = *state;
  struct stat st;
  deco_sink_header h = {2, two_names, two_units, 1};
  double y[2] = {1.0, 2.0};
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, "/dev/null");
  assert_non_null(s);
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.0, y), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  assert_int_equal(stat("/dev/null", &st), 0);
  assert_true(S_ISCHR(st.st_mode));
  assert_false(exists("/dev/null.partial"));
  if (stat("/dev/full", &st) != 0 || !S_ISCHR(st.st_mode)) return;
  s = deco_sink_csv_alloc(fx->ctx, "/dev/full");
  assert_non_null(s);
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EIO);
  assert_string_equal(deco_ctx_message(fx->ctx),
                      "cannot write '/dev/full': No space left on device");
  assert_null(deco_sink_abort(s));
  deco_sink_free(s);
  assert_int_equal(stat("/dev/full", &st), 0);
  assert_true(S_ISCHR(st.st_mode));
  assert_false(exists("/dev/full.partial"));
}

/* A symbolic link is written through: it stays a link and its target gets
 * the file (renaming onto it would replace the link, as -o /dev/stdout did). */
static void symlink_written_through(void **state) {
  fixture *fx = *state;
  char target[160];
  struct stat st;
  snprintf(target, sizeof target, "%s/target.csv", fx->dir);
  assert_int_equal(symlink("target.csv", fx->path), 0);
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {2, two_names, two_units, 0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  assert_int_equal(lstat(fx->path, &st), 0);
  assert_true(S_ISLNK(st.st_mode));
  char *text = slurp(target);
  assert_non_null(text);
  assert_string_equal(text, "t [s],y1,v [m/s]\n");
  free(text);
  assert_false(exists(fx->partial));
  remove(target);
}

/* Fail the n-th allocation for every n until the whole sequence succeeds:
 * each failure is DECO_ENOMEM and leaves no file behind (leaks are ASan's). */
static void allocation_failures(void **state) {
  fixture *fx = *state;
  int done = 0;
  for (long n = 1; n < 100 && !done; n++) {
    deco_ctx_clear(fx->ctx);
    deco_ctx_fail_after(fx->ctx, n);
    deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
    int rc = DECO_ENOMEM;
    deco_sink_header h = {2, two_names, two_units, 1};
    if (s) rc = deco_sink_open(fx->ctx, s, &h);
    if (rc == DECO_OK) {
      done = 1;
      deco_sink_abort(s);
    } else {
      assert_int_equal(rc, DECO_ENOMEM);
      assert_int_equal(deco_ctx_status(fx->ctx), DECO_ENOMEM);
    }
    deco_sink_free(s);
    if (!s) assert_false(exists(fx->partial));
    remove(fx->partial);
  }
  deco_ctx_fail_after(fx->ctx, 0);
  assert_true(done);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(header_and_exact_values, setup, teardown),
      cmocka_unit_test_setup_teardown(header_quoting, setup, teardown),
      cmocka_unit_test_setup_teardown(no_outputs_and_nonfinite, setup, teardown),
      cmocka_unit_test_setup_teardown(uncreatable_path, setup, teardown),
      cmocka_unit_test_setup_teardown(abort_leaves_partial, setup, teardown),
      cmocka_unit_test_setup_teardown(never_opened_leaves_nothing, setup, teardown),
      cmocka_unit_test_setup_teardown(call_order, setup, teardown),
      cmocka_unit_test_setup_teardown(write_does_not_allocate, setup, teardown),
      cmocka_unit_test_setup_teardown(write_failure_mid_run, setup, teardown),
      cmocka_unit_test_setup_teardown(rename_failure, setup, teardown),
      cmocka_unit_test_setup_teardown(directory_refused, setup, teardown),
      cmocka_unit_test_setup_teardown(device_written_through, setup, teardown),
      cmocka_unit_test_setup_teardown(symlink_written_through, setup, teardown),
      cmocka_unit_test_setup_teardown(allocation_failures, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
