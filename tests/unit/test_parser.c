/* The parser: accepted forms and the trees they give (printed as
 * S-expressions), the grammar's corner cases (GRAMMAR.md "Decisions"), the
 * error messages with their places and notes, the limits, and linear time on
 * a 1 MB line.  Everything goes through deco_lang_check_syntax or
 * parse_model: no model is built here. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lang/lang_impl.h"
#include "testutil.h"

/* ---- Printing a tree ---- */

typedef struct out {
  char buf[4096];
  size_t n;
} out;

static void put(out *o, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  int w = vsnprintf(o->buf + o->n, sizeof o->buf - o->n, fmt, ap);
  va_end(ap);
  if (w > 0)
    o->n += (size_t)w;
  if (o->n >= sizeof o->buf)
    o->n = sizeof o->buf - 1;
}

static void print_node(out *o, const node *n) {
  const node *k;
  switch (n->kind) {
  case N_NUM:
    put(o, "%g", n->num);
    break;
  case N_IMAG:
    put(o, "%gj", n->num);
    break;
  case N_S:
    put(o, "s");
    break;
  case N_NAME:
    put(o, "%.*s", (int)n->name.n, n->name.p);
    if (n->ival)
      put(o, ".y[%ld]", n->ival);
    break;
  case N_SUM:
  case N_PROD:
  case N_IMPL:
    put(o, "(");
    for (k = n->kids; k; k = k->next) {
      if (k != n->kids)
        put(o, n->kind == N_IMPL ? " . " : " %c ", k->op);
      print_node(o, k);
    }
    put(o, ")");
    break;
  case N_NEG:
    put(o, "(- ");
    print_node(o, n->kids);
    put(o, ")");
    break;
  case N_POW:
    put(o, "(");
    print_node(o, n->kids);
    put(o, " ^ %ld)", n->ival);
    break;
  case N_MATRIX:
    put(o, "[");
    for (k = n->kids; k; k = k->next) {
      if (k != n->kids)
        put(o, "; ");
      print_node(o, k);
    }
    put(o, "]");
    break;
  case N_ROW:
    for (k = n->kids; k; k = k->next) {
      if (k != n->kids)
        put(o, ", ");
      print_node(o, k);
    }
    break;
  default:
    put(o, "?");
  }
}

/* Parses "let x = EXPR" and compares the printed tree of EXPR. */
static void tree_is(const char *text, const char *want) {
  deco_ctx *ctx = deco_ctx_alloc();
  ast t;
  int rc = parse_model(ctx, "t.deco", text, strlen(text), &t);
  if (rc)
    print_error("%s: %s\n", text, deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  assert_non_null(t.first);
  const stmt *s = t.first;
  const node *n = s->kind == S_BLOCK && s->sub == BLK_SS ? s->kw[KW_A].val : s->arg[0];
  out o = {{0}, 0};
  print_node(&o, n);
  if (strcmp(o.buf, want) != 0)
    print_error("%s\n  gives %s\n  expected %s\n", text, o.buf, want);
  assert_string_equal(o.buf, want);
  ast_free(&t);
  deco_ctx_free(ctx);
}

/* The tree of a matrix given as ss's A. */
static void mat_is(const char *m, const char *want) {
  char text[256];
  snprintf(text, sizeof text, "block b = ss(A = %s, B = 1, C = 1, in = u)", m);
  tree_is(text, want);
}

static void ok(const char *text) {
  deco_ctx *ctx = deco_ctx_alloc();
  int rc = deco_lang_check_syntax(ctx, "t.deco", text, strlen(text));
  if (rc)
    print_error("%s\n  fails: %d:%d: %s\n", text, deco_ctx_loc(ctx).line, deco_ctx_loc(ctx).col,
                deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  deco_ctx_free(ctx);
}

/* An error with its status, place and message, and optionally one note. */
static void err_n(const char *text, size_t len, int status, int line, int col, const char *msg,
                  int nline, int ncol, const char *note) {
  deco_ctx *ctx = deco_ctx_alloc();
  int rc = deco_lang_check_syntax(ctx, "t.deco", text, len);
  if (rc != status || deco_ctx_loc(ctx).line != line || deco_ctx_loc(ctx).col != col ||
      strcmp(deco_ctx_message(ctx), msg) != 0)
    print_error("%s\n  gives %d at %d:%d: %s\n  expected %d at %d:%d: %s\n", text, rc,
                deco_ctx_loc(ctx).line, deco_ctx_loc(ctx).col, deco_ctx_message(ctx), status, line,
                col, msg);
  assert_int_equal(rc, status);
  assert_string_equal(deco_ctx_loc(ctx).file, "t.deco");
  assert_int_equal(deco_ctx_loc(ctx).line, line);
  assert_int_equal(deco_ctx_loc(ctx).col, col);
  assert_string_equal(deco_ctx_message(ctx), msg);
  if (note && deco_ctx_nnotes(ctx) != 1)
    print_error("%s: %d notes\n", text, deco_ctx_nnotes(ctx));
  if (!note && deco_ctx_nnotes(ctx) != 0)
    print_error("%s: unexpected note %s\n", text, deco_ctx_note_message(ctx, 0));
  if (note) {
    assert_int_equal(deco_ctx_nnotes(ctx), 1);
    assert_int_equal(deco_ctx_note_loc(ctx, 0).line, nline);
    assert_int_equal(deco_ctx_note_loc(ctx, 0).col, ncol);
    assert_string_equal(deco_ctx_note_message(ctx, 0), note);
  } else {
    assert_int_equal(deco_ctx_nnotes(ctx), 0);
  }
  deco_ctx_free(ctx);
}

static void err(const char *text, int status, int line, int col, const char *msg) {
  err_n(text, strlen(text), status, line, col, msg, 0, 0, NULL);
}

/* ---- Accepted forms ---- */

static char *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f)
    return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char *b = malloc((size_t)n + 1);
  *len = fread(b, 1, (size_t)n, f);
  fclose(f);
  return b;
}

static void test_examples_parse(void **state) {
  (void)state;
  static const char *const names[] = {"aircraft", "feedback", "mimo", "stiff"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
    char path[1024];
    size_t len = 0;
    snprintf(path, sizeof path, "%s/examples/%s.deco", DECO_SOURCE_DIR, names[i]);
    char *b = slurp(path, &len);
    if (!b)
      continue; /* examples come from another module; missing ones are skipped */
    deco_ctx *ctx = deco_ctx_alloc();
    int rc = deco_lang_check_syntax(ctx, path, b, len);
    if (rc)
      print_error("%s: %s\n", path, deco_ctx_message(ctx));
    assert_int_equal(rc, DECO_OK);
    deco_ctx_free(ctx);
    free(b);
  }
}

static void test_precedence(void **state) {
  (void)state;
  tree_is("let x = 1/2s", "(1 / (2 . s))");
  tree_is("let x = -s^2", "(- (s ^ 2))");
  tree_is("let x = -0.11 (9.81 s + 620.973)", "(- (0.11 . ((9.81 . s) + 620.973)))");
  tree_is("let x = 0.002 s^2 - 0.2518 s - 0.1", "((0.002 . (s ^ 2)) - (0.2518 . s) - 0.1)");
  tree_is("let x = 5 (s+1)", "(5 . (s + 1))");
  tree_is("let x = (s+1)(s+2)", "((s + 1) . (s + 2))");
  tree_is("let x = 2*3/4*5", "(2 * 3 / 4 * 5)");
  tree_is("let x = --3", "3");
  tree_is("let x = ---3", "(- 3)");
  tree_is("let x = 2 * -3", "(2 * (- 3))");
  tree_is("let x = (s^2)^3", "((s ^ 2) ^ 3)");
  tree_is("let x = 2^3 s", "((2 ^ 3) . s)");
  tree_is("let x = s^2 s", "((s ^ 2) . s)");
  tree_is("let x = a b.y[2]", "(a . b.y[2])");
  tree_is("let x = (1 -\n 2)", "(1 - 2)");
  tree_is("let x = 5. + .5 - 1E2", "(5 + 0.5 - 100)");
}

static void test_matrix_spacing(void **state) {
  (void)state;
  mat_is("[1 -2]", "[1, (- 2)]");
  mat_is("[1 - 2]", "[(1 - 2)]");
  mat_is("[1-2]", "[(1 - 2)]");
  mat_is("[1- 2]", "[(1 - 2)]");
  mat_is("[1 +2 +3]", "[1, 2, 3]");
  mat_is("[2 a]", "[2, a]");
  mat_is("[2 (3)]", "[2, 3]");
  mat_is("[(1 -2)]", "[(1 - 2)]");
  mat_is("[(2 a)]", "[(2 . a)]");
  mat_is("[1 2; 3 4]", "[1, 2; 3, 4]");
  mat_is("[1 2; # c\n 3 4]", "[1, 2; 3, 4]");
  mat_is("[1;;2]", "[1; 2]");
  mat_is("[\n1, 2,\n3 4;\n]", "[1, 2; 3, 4]");
  mat_is("[]", "[]");
  mat_is("[1,; 2]", "[1; 2]");
  mat_is("[2*3 -4/2]", "[(2 * 3), ((- 4) / 2)]");
  mat_is("[-0.3377+7.8936j -0.3377-7.8936j]", "[((- 0.3377) + 7.8936j), ((- 0.3377) - 7.8936j)]");
  mat_is("[2^2 -1]", "[(2 ^ 2), (- 1)]");
  /* '[' inside '(' inside '[' uses the matrix rules again. */
  mat_is("[(1 -\n 2) 3]", "[(1 - 2), 3]");
  mat_is("3", "3");
  ok("block b = ss(A = [1 2\n 3 4], B = [1; 0], C = [1 0], D = 0, x0 = [1; 2], in = [u1, u2])");
  ok("block b = ss(in = [u1\n u2], A = mtx(\"a.mtx\"), B = mtx (\"b.mtx\"), C = 1)");
  ok("let mtx = 2\nblock b = ss(A = mtx, B = 3 mtx, C = 1, in = u)");
}

static void test_statements(void **state) {
  (void)state;
  ok("");
  ok("\n\n# only a comment\n   \n");
  ok("\xEF\xBB\xBFlet x = 1\r\nlet y = 2\r\n");
  ok("input step = step(1)\nlet in = 2\nblock tf = tf(in, in = step)");
  ok("input u = step(1, 0.5)\ninput r = ramp(2)\ninput w = sine(1, 50, 0.1)\n"
     "input p = pulse(1, 0, 2)\ninput t = table(\"a.csv\")\n"
     "input t2 = table(\"a.csv\", column = \"x\")");
  ok("block z = zpk(in = u, gain = 2, poles = [-1 -2], zeros = [])");
  ok("block z = zpk(zeros = -1, poles = [-0.3377+7.8936j, -0.3377-7.8936j], gain = 1, in = u)");
  ok("block g = gain(-2.5, in = p.y[2])");
  ok("block e = sum(ref - 0.5 plant)\nblock f = sum(2 (a - b))");
  ok("output y = p.y[2] [m/s]\noutput z = p [°/s]\noutput w = p []\noutput v = p # c [x]");
  ok("output y = p[m/s]");
  ok("output y = p [ # not a comment ]");
  ok("decompose plant into 4");
  ok("simulate t_end = 25, h = 1e-3, method = rk4, dt_out = 0.01\n"
     "simulate method = backward-euler, precision = \"double\", coupling = stage\n"
     "simulate reference = none, target = 1e-6, rtol = 1e-6, atol = 1e-9, coupling_step = 2 h");
  ok("block a = tf(1/(s+1),\n in = u)");
}

/* ---- Errors ---- */

static void test_syntax_errors(void **state) {
  (void)state;
  err("foo x = 1", DECO_ESYNTAX, 1, 1,
      "expected a statement (let, input, block, output, decompose or simulate), found 'foo'");
  err("let = 1", DECO_ESYNTAX, 1, 5, "expected a name after 'let', found '='");
  err("let s = 1", DECO_ESYNTAX, 1, 5, "'s' is the Laplace variable and cannot be declared");
  err("let x 1", DECO_ESYNTAX, 1, 7, "expected '=' after the name, found '1'");
  err("let x = 2 3", DECO_ESYNTAX, 1, 11, "missing operator before '3'");
  err("let x = s 2", DECO_ESYNTAX, 1, 11, "missing operator before '2'");
  err("let x = (s+1) 2", DECO_ESYNTAX, 1, 15, "missing operator before '2'");
  err("let x = 2 3j", DECO_ESYNTAX, 1, 11, "missing operator before '3j'");
  err("let x = 1 -\n 2", DECO_ESYNTAX, 1, 12,
      "expected a number, a name or '(', found end of line");
  err("let x = 1 +", DECO_ESYNTAX, 1, 12, "expected a number, a name or '(', found end of file");
  err("let x = 1 + \n", DECO_ESYNTAX, 1, 13, "expected a number, a name or '(', found end of line");
  err("let x = 1)", DECO_ESYNTAX, 1, 10, "unmatched ')'");
  err("let x = 1 = 2", DECO_ESYNTAX, 1, 11, "expected end of line after the statement, found '='");
  err("let x = 1; let y = 2", DECO_ESYNTAX, 1, 10,
      "expected end of line after the statement, found ';'");
  err("let x = 1 ...", DECO_ESYNTAX, 1, 11, "expected end of line after the statement, found '.'");
  err("input u = foo(1)", DECO_ESYNTAX, 1, 11,
      "expected a signal (step, ramp, sine, pulse, impulse or table), found 'foo'");
  err("input u = step", DECO_ESYNTAX, 1, 15,
      "expected '(' after the signal name, found end of file");
  err("input u = step()", DECO_ESYNTAX, 1, 16, "expected a number, a name or '(', found ')'");
  err("input u = step(1, 2, 3)", DECO_ESYNTAX, 1, 22, "step takes 1 or 2 arguments (amp[, t0])");
  err("input u = pulse(1, 2)", DECO_ESYNTAX, 1, 21, "pulse takes 3 arguments (amp, t0, width)");
  err("input u = table(x.csv)", DECO_ESYNTAX, 1, 17, "expected a file name string, found 'x'");
  err("input u = table(\"x.csv\", col = \"a\")", DECO_ESYNTAX, 1, 26,
      "expected 'column =' after the file name, found 'col'");
  err("block b = foo(1)", DECO_ESYNTAX, 1, 11,
      "expected a block (tf, zpk, ss, gain or sum), found 'foo'");
  err("block b = tf(1/s)", DECO_ESYNTAX, 1, 17,
      "expected ',' and 'in = SIGNAL' after the transfer function, found ')'");
  err("block b = tf(1/s, u)", DECO_ESYNTAX, 1, 19, "expected 'in = SIGNAL', found 'u'");
  err("block b = tf(1/s, in = s)", DECO_ESYNTAX, 1, 24,
      "'s' is the Laplace variable, not a signal");
  err("block b = tf(1/s, in = [u, v])", DECO_ESYNTAX, 1, 24,
      "this block takes one input signal; a list of signals is for ss");
  err_n("block b = gain(2, in = u, 3)", 28, DECO_ESYNTAX, 1, 25,
        "expected ')' to close '(', found ','", 1, 15, "'(' opened here");
  err("block z = zpk([1], [2], 3, in = u)", DECO_ESYNTAX, 1, 15,
      "expected 'zeros =', 'poles =', 'gain =', 'in =' or 'y0 =', found '['");
  err("block z = zpk(zeros = [], poles = [-1], in = u)", DECO_ESYNTAX, 1, 11,
      "zpk is missing 'gain ='");
  err("block z = ss(A = 1, C = 1, in = u)", DECO_ESYNTAX, 1, 11, "ss is missing 'B ='");
  err("block z = ss(A = 1, B = 1, C = 1, in = u, D = [1 2], x = 1)", DECO_ESYNTAX, 1, 54,
      "expected 'A =', 'B =', 'C =', 'D =', 'x0 =' or 'in =', found 'x'");
  err("block z = ss(A = mtx(a.mtx))", DECO_ESYNTAX, 1, 22,
      "expected a file name string in mtx(...), found 'a'");
  err("block z = zpk(zeros = [], poles = [], gain = 1, in = [u])", DECO_ESYNTAX, 1, 54,
      "zpk takes one input signal; a list of signals is for ss");
  err("block b = ss(A = 1, B = 1, C = 1, in = [u v.y[1]w])", DECO_ESYNTAX, 1, 49,
      "missing ',' or a space before 'w'");
  err("output = x", DECO_ESYNTAX, 1, 8, "expected an output name after 'output', found '='");
  err("output y = 2", DECO_ESYNTAX, 1, 12, "expected a signal name, found '2'");
  err("output y = p.y [2]", DECO_ESYNTAX, 1, 16,
      "unexpected space: a block output is written NAME.y[k], without spaces");
  err("output y = p .y[2]", DECO_ESYNTAX, 1, 14,
      "unexpected space: a block output is written NAME.y[k], without spaces");
  err("output y = p.z[2]", DECO_ESYNTAX, 1, 14,
      "expected 'y[k]' after '.' (a block output is written NAME.y[k]), found 'z'");
  err("output y = p.y[0]", DECO_ESYNTAX, 1, 16,
      "output numbers start at 1: the first output is y[1]");
  err("output y = p.y[1.5]", DECO_ESYNTAX, 1, 16,
      "expected an output number in 'y[k]', found '1.5'");
  err("output y = p [m/s", DECO_ESYNTAX, 1, 14,
      "unit is not closed: expected ']' before the end of the line");
  err("output y = p [m/s] x", DECO_ESYNTAX, 1, 20,
      "expected end of line after the statement, found 'x'");
  err("decompose p 4", DECO_ESYNTAX, 1, 13, "expected 'into' after the block name, found '4'");
  err("decompose p into 0", DECO_ESYNTAX, 1, 18, "the number of parts must be at least 1");
  err("decompose p into 2.5", DECO_ESYNTAX, 1, 18,
      "expected a whole number of parts after 'into', found '2.5'");
  err("decompose p into 99999999999999", DECO_ELIMIT, 1, 18, "the number of parts 99999999999999 is too large");
  err("simulate t_end = 1, foo = 2", DECO_ESYNTAX, 1, 21,
      "unknown simulate key 'foo' (expected t_end, h, method, dt_out, precision, coupling, "
      "coupling_step, reference, target, rtol or atol)");
  err("simulate method = 4", DECO_ESYNTAX, 1, 19,
      "expected a word or a quoted string after 'method =', found '4'");
  err("simulate method = backward - euler", DECO_ESYNTAX, 1, 28,
      "expected end of line after the statement, found '-'");
  err("simulate h 1", DECO_ESYNTAX, 1, 12, "expected '=' after 'h', found '1'");
  err("simulate", DECO_ESYNTAX, 1, 9, "expected a simulate key, found end of file");
}

static void test_exponent_errors(void **state) {
  (void)state;
  static const char *const bad[] = {"s^-1", "s^2.0",  "s^1e2",       "s^(2)",
                                    "s^+2", "s^1001", "s^100000000", "s^99999999999999999999999",
                                    "s^x",  "s^2j"};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char text[64];
    snprintf(text, sizeof text, "let x = %s", bad[i]);
    err(text, DECO_ESYNTAX, 1, 11, "transfer function exponent must be an integer literal 0..1000");
  }
  err("let x = s^2^3", DECO_ESYNTAX, 1, 12, "an exponent cannot be raised again: write (x^a)^b");
  ok("let x = (s^1000 + s^0 + s ^ 2 + s^\n2)");
  err("let x = s^\n2", DECO_ESYNTAX, 1, 11,
      "transfer function exponent must be an integer literal 0..1000");
}

static void test_matrix_errors(void **state) {
  (void)state;
  err("block b = ss(A = [2a])", DECO_ESYNTAX, 1, 20, "missing operator or separator before 'a'");
  err("block b = ss(A = [2(3)])", DECO_ESYNTAX, 1, 20, "missing operator or separator before '('");
  err("block b = ss(A = [(1)(2)])", DECO_ESYNTAX, 1, 22,
      "missing operator or separator before '('");
  err("block b = ss(A = [,1])", DECO_ESYNTAX, 1, 19, "missing matrix element before ','");
  err("block b = ss(A = [1,,2])", DECO_ESYNTAX, 1, 21, "missing matrix element before ','");
  err("block b = ss(A = [1 -\n 2])", DECO_ESYNTAX, 1, 21, "a '-' cannot end a matrix row");
  err("block b = ss(A = [1 +; 2])", DECO_ESYNTAX, 1, 21, "a '+' cannot end a matrix row");
  err("block b = ss(A = [1 -])", DECO_ESYNTAX, 1, 21, "a '-' cannot end a matrix row");
  err("block b = ss(A = [1 2; 3 *])", DECO_ESYNTAX, 1, 27,
      "expected a number, a name or '(', found ']'");
}

static void test_unclosed_brackets(void **state) {
  (void)state;
  static const char a[] = "let x = (1 + 2\n";
  err_n(a, strlen(a), DECO_ESYNTAX, 1, 15, "expected ')' to close '(', found end of file", 1, 9,
        "'(' opened here");
  static const char b[] = "block b = ss(A = [1 2\n3 4, B = 1)";
  err_n(b, strlen(b), DECO_ESYNTAX, 2, 8, "expected ']' to close '[', found '='", 1, 18,
        "'[' opened here");
  static const char c[] = "let x = (1 + 2]";
  err_n(c, strlen(c), DECO_ESYNTAX, 1, 15, "expected ')' to close '(', found ']'", 1, 9,
        "'(' opened here");
  static const char d[] = "input u = step(1, 2\noutput y = u\n";
  err_n(d, strlen(d), DECO_ESYNTAX, 2, 10, "expected ')' to close '(', found '='", 1, 15,
        "'(' opened here");
  static const char e[] = "block z = zpk(zeros = [], zeros = [1], gain = 1, in = u)";
  err_n(e, strlen(e), DECO_ESYNTAX, 1, 27, "'zeros' is given twice", 1, 15,
        "'zeros' was first given here");
}

static void test_bytes(void **state) {
  (void)state;
  err_n("let x = 1 # caf\xC3\xA9\n\x01", 19, DECO_ESYNTAX, 2, 1,
        "control byte 0x01 in the model text", 0, 0, NULL);
  err_n("let x = \"\xFF\"", 11, DECO_ESYNTAX, 1, 10, "invalid UTF-8 byte 0xff", 0, 0, NULL);
  err_n("output y = p [\xC2\xB0\xFF]", 18, DECO_ESYNTAX, 1, 17, "invalid UTF-8 byte 0xff", 0, 0,
        NULL);
  err_n("let x = 1\r\n\r", 12, DECO_ESYNTAX, 2, 1, "carriage return not followed by a line feed", 0,
        0, NULL);
  err_n("let x = 1 #\0", 12, DECO_ESYNTAX, 1, 12, "NUL byte in the model text", 0, 0, NULL);
  err("let x = 1e999", DECO_EVALUE, 1, 9, "number '1e999' is too large for a double");
  /* There are no nan or inf literals: they are names (unknown later). */
  ok("let x = nan + inf");
}

/* ---- Limits and time ---- */

static void test_depth(void **state) {
  (void)state;
  size_t n = 200000;
  char *b = malloc(2 * n + 16);
  memcpy(b, "let x = ", 8);
  memset(b + 8, '(', n);
  b[8 + n] = '1';
  memset(b + 9 + n, ')', n);
  err_n(b, 9 + 2 * n, DECO_ELIMIT, 1, 8 + 257, "brackets nested deeper than 256 levels", 0, 0,
        NULL);
  /* 256 open at once is fine, counting the call's own parenthesis and a
   * matrix bracket; one more is not. */
  deco_ctx *ctx = deco_ctx_alloc();
  for (size_t extra = 0; extra < 2; extra++) {
    size_t k = 254 + extra;
    n = 0;
    memcpy(b, "block b = ss(A = [", 18);
    n = 18;
    memset(b + n, '(', k);
    n += k;
    b[n++] = '1';
    memset(b + n, ')', k);
    n += k;
    memcpy(b + n, "], B = 1, C = 1, in = u)", 24);
    n += 24;
    deco_ctx_clear(ctx);
    assert_int_equal(deco_lang_check_syntax(ctx, "t.deco", b, n), extra ? DECO_ELIMIT : DECO_OK);
  }
  assert_int_equal(deco_ctx_loc(ctx).col, 18 + 255);
  deco_ctx_free(ctx);
  free(b);
}

static double seconds(void) {
  return (double)clock() / CLOCKS_PER_SEC;
}

static void test_linear_time(void **state) {
  (void)state;
  /* A 1 MB line of `1 + 1 + ...`: 250000 terms of 4 bytes. */
  size_t terms = 250000;
  char *b = malloc(4 * terms + 64);
  size_t n = 0;
  memcpy(b, "let x = 1", 9);
  n = 9;
  for (size_t i = 1; i < terms; i++) {
    memcpy(b + n, " + 1", 4);
    n += 4;
  }
  deco_ctx *ctx = deco_ctx_alloc();
  double t0 = seconds();
  assert_int_equal(deco_lang_check_syntax(ctx, "t.deco", b, n), DECO_OK);
  double t1 = seconds();
  assert_true(t1 - t0 < 1.0);
  /* A run of a million signs is a loop too. */
  memset(b + 8, '-', 1000000);
  b[8 + 1000000] = '1';
  assert_int_equal(deco_lang_check_syntax(ctx, "t.deco", b, 9 + 1000000), DECO_OK);
  /* And a one-megabyte matrix row. */
  memcpy(b, "block b = ss(A = [", 18);
  n = 18;
  for (size_t i = 0; i < terms; i++) {
    memcpy(b + n, " -1 ", 4);
    n += 4;
  }
  memcpy(b + n, "], B = 1, C = 1, in = u)", 24);
  n += 24;
  t0 = seconds();
  assert_int_equal(deco_lang_check_syntax(ctx, "t.deco", b, n), DECO_OK);
  assert_true(seconds() - t0 < 1.0);
  deco_ctx_free(ctx);
  free(b);
}

static void test_alloc_failures(void **state) {
  (void)state;
  /* Every allocation of a parse fails in turn; each must give DECO_ENOMEM
   * and leak nothing (ASan checks the leaks). */
  const char *text = "let D = s^4 + 1.1338 s^3 + 62.7975 s^2\n"
                     "block b = ss(A = [1 2; 3 4], B = [1; 2], C = [1 0], in = [u])\n";
  deco_ctx *ctx = deco_ctx_alloc();
  for (long k = 1; k < 50; k++) {
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, k);
    int rc = deco_lang_check_syntax(ctx, "t.deco", text, strlen(text));
    deco_ctx_fail_after(ctx, 0);
    if (rc == DECO_OK)
      break;
    assert_int_equal(rc, DECO_ENOMEM);
  }
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_examples_parse), cmocka_unit_test(test_precedence),
      cmocka_unit_test(test_matrix_spacing), cmocka_unit_test(test_statements),
      cmocka_unit_test(test_syntax_errors),  cmocka_unit_test(test_exponent_errors),
      cmocka_unit_test(test_matrix_errors),  cmocka_unit_test(test_unclosed_brackets),
      cmocka_unit_test(test_bytes),          cmocka_unit_test(test_depth),
      cmocka_unit_test(test_linear_time),    cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
