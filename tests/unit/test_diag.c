/* The CLI's diagnostic printer, against hand-written expected text: the
 * error line, the source line with unsafe bytes as '?', the caret line with
 * TABs kept, the 160-byte window around the column, notes with their own
 * lines, lines from other files, places without a line, and warnings.
 * cli/diag.c is compiled into this test by inclusion (it is part of the
 * decosim executable, not of the library). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "testutil.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../../cli/diag.c"

/* Captures what a printer writes. */
typedef struct capture {
  char *text;
  size_t len;
  FILE *f;
} capture;

static void cap_open(capture *c) {
  c->text = NULL;
  c->len = 0;
  c->f = open_memstream(&c->text, &c->len);
  assert_non_null(c->f);
}

/* Closes the stream, compares with expect, and frees. */
static void cap_check(capture *c, const char *expect) {
  fclose(c->f);
  assert_string_equal(c->text, expect);
  free(c->text);
}

static deco_loc at(const char *file, int line, int col) {
  deco_loc l = {file, line, col};
  return l;
}

static void error_with_note(void **state) {
  (void)state;
  static const char model[] = "let a = 1\n"
                              "block b = tf(1/(s+1), in = q)\n";
  diag_source src = {"m.deco", model, sizeof model - 1};
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  DECO_RAISE_AT(ctx, DECO_EMODEL, at("m.deco", 2, 28), "unknown signal '%s'", "q");
  deco_ctx_note(ctx, at("m.deco", 1, 5), "'a' is declared here");
  capture c;
  cap_open(&c);
  diag_print_error(c.f, &src, ctx, 1);
  cap_check(&c, "m.deco:2:28: error: unknown signal 'q'\n"
                "block b = tf(1/(s+1), in = q)\n"
                "                           ^\n"
                "m.deco:1:5: note: 'a' is declared here\n"
                "let a = 1\n"
                "    ^\n");
  deco_ctx_free(ctx);
}

static void tabs_in_caret_line(void **state) {
  (void)state;
  static const char line[] = "\tblock\tx = 1";
  capture c;
  cap_open(&c);
  diag_show_line(c.f, line, sizeof line - 1, 8);
  cap_check(&c, "\tblock\tx = 1\n"
                "\t     \t^\n");
}

static void unsafe_bytes(void **state) {
  (void)state;
  /* a, SOH, b, DEL, e-acute (valid), FF, an overlong C0 AF, a lone
   * continuation, a surrogate ED A0 80, a CR, then c. */
  static const char line[] = "a\x01"
                             "b\x7f\xc3\xa9\xff\xc0\xaf\x80\xed\xa0\x80\r"
                             "c";
  size_t n = sizeof line - 1;
  capture c;
  cap_open(&c);
  diag_show_line(c.f, line, n, (int)n);
  cap_check(&c, "a?b?\xc3\xa9"
                "????????c\n"
                "              ^\n");
}

static void truncated_utf8_at_end(void **state) {
  (void)state;
  static const char line[] = "x \xe2\x82"; /* the first two bytes of U+20AC */
  capture c;
  cap_open(&c);
  diag_show_line(c.f, line, sizeof line - 1, 3);
  cap_check(&c, "x ??\n  ^\n");
}

/* A line of n bytes of '.', with 'Y' at column col. */
static char *long_line(size_t n, int col) {
  char *s = malloc(n + 1);
  assert_non_null(s);
  memset(s, '.', n);
  s[col - 1] = 'Y';
  s[n] = '\0';
  return s;
}

static void long_line_windows(void **state) {
  (void)state;
  char expect[1024];
  capture c;
  /* Middle: cut at both ends, 80 bytes shown before the column. */
  char *s = long_line(400, 300);
  cap_open(&c);
  diag_show_line(c.f, s, 400, 300);
  snprintf(expect, sizeof expect, "...%.160s...\n   %80s^\n", s + 219, "");
  cap_check(&c, expect);
  assert_int_equal(expect[3 + 80], 'Y');
  free(s);
  /* Near the start: only the end is cut. */
  s = long_line(400, 10);
  cap_open(&c);
  diag_show_line(c.f, s, 400, 10);
  snprintf(expect, sizeof expect, "%.160s...\n%9s^\n", s, "");
  cap_check(&c, expect);
  free(s);
  /* At the last byte: only the start is cut. */
  s = long_line(400, 400);
  cap_open(&c);
  diag_show_line(c.f, s, 400, 400);
  snprintf(expect, sizeof expect, "...%s\n   %159s^\n", s + 240, "");
  cap_check(&c, expect);
  free(s);
  /* Exactly DIAG_WIDTH bytes: shown whole. */
  s = long_line(160, 160);
  cap_open(&c);
  diag_show_line(c.f, s, 160, 160);
  snprintf(expect, sizeof expect, "%s\n%159s^\n", s, "");
  cap_check(&c, expect);
  free(s);
}

static void caret_past_end_and_no_column(void **state) {
  (void)state;
  capture c;
  cap_open(&c);
  diag_show_line(c.f, "ab", 2, 9);
  cap_check(&c, "ab\n  ^\n");
  cap_open(&c);
  diag_print(c.f, NULL, "error", at("f.deco", 1, 0), "no column", 0, 1);
  cap_check(&c, "f.deco:1: error: no column\n");
  static const char model[] = "first\n";
  diag_source src = {"f.deco", model, sizeof model - 1};
  cap_open(&c);
  diag_print(c.f, &src, "error", at("f.deco", 1, 0), "no column", 0, 1);
  cap_check(&c, "f.deco:1: error: no column\nfirst\n");
}

static void places_without_a_line(void **state) {
  (void)state;
  static const char model[] = "x\n";
  diag_source src = {"dir/m.deco", model, sizeof model - 1};
  capture c;
  cap_open(&c);
  diag_print(c.f, &src, "error", DECO_NOLOC, "the model has no blocks", 1, 1);
  cap_check(&c, "dir/m.deco: error: the model has no blocks\n");
  cap_open(&c);
  diag_print(c.f, &src, "error", DECO_NOLOC, "out of memory", 0, 1);
  cap_check(&c, "decosim: error: out of memory\n");
  cap_open(&c);
  diag_print(c.f, &src, "error", at("t.csv", 0, 0), "empty table", 0, 1);
  cap_check(&c, "t.csv: error: empty table\n");
}

static void crlf_and_line_numbers(void **state) {
  (void)state;
  static const char model[] = "a = 1\r\nb = 22\r\n";
  diag_source src = {"m.deco", model, sizeof model - 1};
  capture c;
  cap_open(&c);
  diag_print(c.f, &src, "error", at("m.deco", 2, 5), "bad", 0, 1);
  cap_check(&c, "m.deco:2:5: error: bad\nb = 22\n    ^\n");
  /* The empty line after the last line end exists (an error at end of file). */
  cap_open(&c);
  diag_print(c.f, &src, "error", at("m.deco", 3, 1), "end of file", 0, 1);
  cap_check(&c, "m.deco:3:1: error: end of file\n\n^\n");
  /* Beyond it: no line shown. */
  cap_open(&c);
  diag_print(c.f, &src, "error", at("m.deco", 4, 1), "far", 0, 1);
  cap_check(&c, "m.deco:4:1: error: far\n");
}

static void line_from_another_file(void **state) {
  (void)state;
  char path[] = "/tmp/deco_test_diag_XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  static const char csv[] = "t,u\r\n0,1\n0.5,x1\n";
  assert_int_equal(write(fd, csv, sizeof csv - 1), (long)(sizeof csv - 1));
  close(fd);
  static const char model[] = "input u = table(\"t.csv\")\n";
  diag_source src = {"m.deco", model, sizeof model - 1};
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  DECO_RAISE_AT(ctx, DECO_EVALUE, at(path, 3, 5), "not a number: 'x1'");
  deco_ctx_note(ctx, at("m.deco", 1, 17), "the table is read here");
  capture c;
  cap_open(&c);
  diag_print_error(c.f, &src, ctx, 1);
  char expect[512];
  snprintf(expect, sizeof expect,
           "%s:3:5: error: not a number: 'x1'\n0.5,x1\n    ^\n"
           "m.deco:1:17: note: the table is read here\n"
           "input u = table(\"t.csv\")\n"
           "                ^\n",
           path);
  cap_check(&c, expect);
  /* Line 1 of the CSV: its CRLF is not shown. */
  cap_open(&c);
  diag_print(c.f, &src, "error", at(path, 1, 3), "x", 0, 1);
  snprintf(expect, sizeof expect, "%s:1:3: error: x\nt,u\n  ^\n", path);
  cap_check(&c, expect);
  unlink(path);
  /* Unreadable now: the line and caret are left out. */
  cap_open(&c);
  diag_print_error(c.f, &src, ctx, 1);
  snprintf(expect, sizeof expect,
           "%s:3:5: error: not a number: 'x1'\n"
           "m.deco:1:17: note: the table is read here\n"
           "input u = table(\"t.csv\")\n"
           "                ^\n",
           path);
  cap_check(&c, expect);
  deco_ctx_free(ctx);
}

static void warnings_once_each(void **state) {
  (void)state;
  static const char model[] = "simulate h = 10\n";
  diag_source src = {"m.deco", model, sizeof model - 1};
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  deco_ctx_warn(ctx, at("m.deco", 1, 14), "h = 10 is outside the stable range of rk4");
  deco_ctx_warn(ctx, DECO_NOLOC, "the error is an estimate");
  capture c;
  cap_open(&c);
  int next = diag_print_warnings(c.f, &src, ctx, 0);
  assert_int_equal(next, 2);
  assert_int_equal(diag_print_warnings(c.f, &src, ctx, next), 2);
  cap_check(&c, "m.deco:1:14: warning: h = 10 is outside the stable range of rk4\n"
                "decosim: warning: the error is an estimate\n");
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(error_with_note),
      cmocka_unit_test(tabs_in_caret_line),
      cmocka_unit_test(unsafe_bytes),
      cmocka_unit_test(truncated_utf8_at_end),
      cmocka_unit_test(long_line_windows),
      cmocka_unit_test(caret_past_end_and_no_column),
      cmocka_unit_test(places_without_a_line),
      cmocka_unit_test(crlf_and_line_numbers),
      cmocka_unit_test(line_from_another_file),
      cmocka_unit_test(warnings_once_each),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
