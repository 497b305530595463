/* The CSV sink: header text and RFC 4180 quoting, %.17g values that read back
 * exactly, the temporary's protocol (FILE.XXXXXX.partial created at alloc,
 * renamed at commit, left by abort when it holds a sample, removed
 * otherwise), write failures mid-run, the size limits, call order, no
 * allocation per sample, and a fail-the-N-th-allocation loop.  Devices are
 * private nodes made with mknod in the test's directory. */
#define _XOPEN_SOURCE 700 /* mknod */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "testutil.h"

#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include "decosim/core.h"
#include "decosim/observe.h"

typedef struct fixture {
  char dir[64];
  char path[128];
  char partial[400]; /* the temporary found by find_partial ("" when none) */
  deco_ctx *ctx;
} fixture;

/* Whether a temporary out.csv.XXXXXX.partial exists (its path into
 * fx->partial); two would be a leak of the first. */
static int find_partial(fixture *fx) {
  DIR *d = opendir(fx->dir);
  int found = 0;
  fx->partial[0] = '\0';
  for (struct dirent *e; d && (e = readdir(d));) {
    size_t n = strlen(e->d_name);
    if (strncmp(e->d_name, "out.csv.", 8) == 0 && n == 8 + 6 + 8 &&
        strcmp(e->d_name + n - 8, ".partial") == 0) {
      snprintf(fx->partial, sizeof fx->partial, "%s/%s", fx->dir, e->d_name);
      found++;
    }
  }
  if (d) closedir(d);
  assert_true(found <= 1);
  return found;
}

static int setup(void **state) {
  fixture *fx = calloc(1, sizeof *fx);
  if (!fx) return -1;
  snprintf(fx->dir, sizeof fx->dir, "/tmp/deco_test_csv_XXXXXX");
  if (!mkdtemp(fx->dir)) return -1;
  snprintf(fx->path, sizeof fx->path, "%s/out.csv", fx->dir);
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
  while (find_partial(fx)) remove(fx->partial);
  snprintf(sub, sizeof sub, "%s/null", fx->dir);
  remove(sub);
  snprintf(sub, sizeof sub, "%s/full", fx->dir);
  remove(sub);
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
  assert_true(find_partial(fx));
  assert_false(exists(fx->path));
  deco_sink_header h = {2, two_names, two_units, 3, 0.0, NULL, 0.0};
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
  deco_sink_header h = {5, names, units, 0, 0.0, NULL, 0.0};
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
  deco_sink_header h = {1, names, units, 2, 0.0, NULL, 0.0};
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
  deco_sink_header h = {2, two_names, two_units, 10, 0.0, NULL, 0.0};
  double y[2] = {1.0, 2.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.0, y), DECO_OK);
  const char *p = deco_sink_abort(s);
  assert_non_null(p);
  assert_true(find_partial(fx));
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
  assert_true(find_partial(fx));
  deco_sink_free(s);
  assert_false(find_partial(fx));

  s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_null(deco_sink_abort(s));
  assert_false(find_partial(fx));
  deco_sink_free(s);

  /* Opened, header written, no sample: nothing to keep either. */
  s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {2, two_names, two_units, 10, 0.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_null(deco_sink_abort(s));
  assert_false(find_partial(fx));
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
  deco_sink_header h = {2, two_names, two_units, 1, 0.0, NULL, 0.0};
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
  deco_sink_header h = {2, two_names, two_units, 20000, 0.0, NULL, 0.0};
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
  assert_true(find_partial(fx));
  lim = old;
  lim.rlim_cur = 100000;
  assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
  deco_sink_header h = {2, two_names, two_units, 100000, 0.0, NULL, 0.0};
  int rc = deco_sink_open(fx->ctx, s, &h);
  for (int k = 0; k < 100000 && rc == DECO_OK; k++) {
    double y[2] = {1.0 / 3.0, 2.0 / 3.0};
    rc = deco_sink_write(fx->ctx, s, 1.0 / 7.0 * k, y);
  }
  if (rc == DECO_OK) rc = deco_sink_commit(fx->ctx, s);
  setrlimit(RLIMIT_FSIZE, &old);
  signal(SIGXFSZ, old_handler);
  assert_int_equal(rc, DECO_EIO);
  char expect[512];
  snprintf(expect, sizeof expect, "cannot write '%s': %s", fx->partial, strerror(EFBIG));
  assert_string_equal(deco_ctx_message(fx->ctx), expect);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EINVAL);
  assert_string_equal(deco_sink_abort(s), fx->partial);
  deco_sink_free(s);
  assert_true(exists(fx->partial));
  assert_false(exists(fx->path));
  /* What is left is whole lines: the cut at the size limit is gone. */
  char *text = slurp(fx->partial);
  assert_non_null(text);
  size_t n = strlen(text);
  assert_true(n > 1000 && n <= 100000);
  assert_int_equal(text[n - 1], '\n');
  free(text);
}

/* The final name became a directory while the run went on: the temporary
 * is never renamed onto it; it stays and abort names it. */
static void rename_failure(void **state) {
  fixture *fx = *state;
  char keep[160];
  /* The directory appears after the sink was made (a directory already
   * there is refused at once: directory_refused). */
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  assert_true(find_partial(fx));
  assert_int_equal(mkdir(fx->path, 0700), 0);
  snprintf(keep, sizeof keep, "%s/keep", fx->path);
  FILE *f = fopen(keep, "w");
  assert_non_null(f);
  fclose(f);
  deco_sink_header h = {2, two_names, two_units, 0, 0.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EIO);
  assert_non_null(strstr(deco_ctx_message(fx->ctx), "is no longer a regular file"));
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
  assert_false(find_partial(fx));
  snprintf(slash, sizeof slash, "%s/", fx->path);
  snprintf(inside, sizeof inside, "%s/.partial", fx->path);
  assert_null(deco_sink_csv_alloc(fx->ctx, slash));
  assert_int_equal(deco_ctx_status(fx->ctx), DECO_EIO);
  assert_false(exists(inside));
}

/* A device is written through, never renamed over: a private null device
 * stays a character device and no temporary appears beside it; a private
 * full device fails at the first flush with ENOSPC, and abort has no
 * temporary to name. */
static void device_written_through(void **state) {
  fixture *fx = *state;
  struct stat st;
  char null[96], full[96];
  snprintf(null, sizeof null, "%s/null", fx->dir);
  snprintf(full, sizeof full, "%s/full", fx->dir);
  if (mknod(null, S_IFCHR | 0666, makedev(1, 3)) != 0 ||
      mknod(full, S_IFCHR | 0666, makedev(1, 7)) != 0) {
    skip(); /* not root: no device nodes */
  }
  deco_sink_header h = {2, two_names, two_units, 1, 0.0, NULL, 0.0};
  double y[2] = {1.0, 2.0};
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, null);
  assert_non_null(s);
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_write(fx->ctx, s, 0.0, y), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  assert_int_equal(stat(null, &st), 0);
  assert_true(S_ISCHR(st.st_mode));
  s = deco_sink_csv_alloc(fx->ctx, full);
  assert_non_null(s);
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_EIO);
  char expect[160];
  snprintf(expect, sizeof expect, "cannot write '%s': No space left on device", full);
  assert_string_equal(deco_ctx_message(fx->ctx), expect);
  assert_null(deco_sink_abort(s));
  deco_sink_free(s);
  assert_int_equal(stat(full, &st), 0);
  assert_true(S_ISCHR(st.st_mode));
  DIR *d = opendir(fx->dir);
  int entries = 0;
  for (struct dirent *e; d && (e = readdir(d));) entries += e->d_name[0] != '.';
  if (d) closedir(d);
  assert_int_equal(entries, 2); /* null and full, nothing beside them */
}

/* More than 1e9 cells is refused at open, before any sample, naming both
 * numbers; the temporary is removed. */
static void cell_limit(void **state) {
  fixture *fx = *state;
  deco_sink *s = deco_sink_csv_alloc(fx->ctx, fx->path);
  assert_non_null(s);
  deco_sink_header h = {2, two_names, two_units, 400000000, 0.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_ELIMIT);
  assert_non_null(strstr(deco_ctx_message(fx->ctx), "1.2e+09 cells (400000000 samples x 3"));
  assert_null(deco_sink_abort(s));
  deco_sink_free(s);
  assert_false(find_partial(fx));
  assert_false(exists(fx->path));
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
  deco_sink_header h = {2, two_names, two_units, 0, 0.0, NULL, 0.0};
  assert_int_equal(deco_sink_open(fx->ctx, s, &h), DECO_OK);
  assert_int_equal(deco_sink_commit(fx->ctx, s), DECO_OK);
  deco_sink_free(s);
  assert_int_equal(lstat(fx->path, &st), 0);
  assert_true(S_ISLNK(st.st_mode));
  char *text = slurp(target);
  assert_non_null(text);
  assert_string_equal(text, "t [s],y1,v [m/s]\n");
  free(text);
  assert_false(find_partial(fx));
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
    deco_sink_header h = {2, two_names, two_units, 1, 0.0, NULL, 0.0};
    if (s) rc = deco_sink_open(fx->ctx, s, &h);
    if (rc == DECO_OK) {
      done = 1;
      deco_sink_abort(s);
    } else {
      assert_int_equal(rc, DECO_ENOMEM);
      assert_int_equal(deco_ctx_status(fx->ctx), DECO_ENOMEM);
    }
    deco_sink_free(s);
    assert_false(find_partial(fx));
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
      cmocka_unit_test_setup_teardown(cell_limit, setup, teardown),
      cmocka_unit_test_setup_teardown(allocation_failures, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
