/* The builder (deco_lang_load): text -> model, environment and settings.
 *
 * Expected coefficients come from expanding the written polynomials by hand
 * (each value below is the closed-form product of the literals in the model
 * text), and signal values from their definitions; none comes from decosim's
 * own output.  Errors are checked with their status, message, place and
 * notes.  A fault-injection loop fails every allocation of a load in turn. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "decosim/lang.h"
#include "testutil.h"

typedef struct loaded {
  deco_ctx *ctx;
  deco_model *m;
  deco_env *env;
  deco_settings set;
  int rc;
} loaded;

static char tmpdir[64];

static int group_setup(void **state) {
  (void)state;
  snprintf(tmpdir, sizeof tmpdir, "/tmp/deco_builder_XXXXXX");
  return mkdtemp(tmpdir) ? 0 : -1;
}

static void write_file(const char *name, const char *text) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", tmpdir, name);
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

static int group_teardown(void **state) {
  (void)state;
  static const char *const files[] = {"u.csv", "a.mtx", "b.mtx", "x0.mtx"};
  for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
    char path[256];
    snprintf(path, sizeof path, "%s/%s", tmpdir, files[i]);
    remove(path);
  }
  rmdir(tmpdir);
  return 0;
}

static loaded load_n(const char *text, size_t len) {
  loaded l;
  memset(&l, 0, sizeof l);
  l.ctx = deco_ctx_alloc();
  l.rc = deco_lang_load(l.ctx, "t.deco", text, len, tmpdir, &l.m, &l.env, &l.set);
  return l;
}

static loaded load(const char *text) {
  return load_n(text, strlen(text));
}

static void done(loaded *l) {
  deco_model_free(l->m);
  deco_env_free(l->env);
  deco_ctx_free(l->ctx);
}

static loaded ok(const char *text) {
  loaded l = load(text);
  if (l.rc)
    print_error("%s\n  fails: %d:%d: %s\n", text, deco_ctx_loc(l.ctx).line, deco_ctx_loc(l.ctx).col,
                deco_ctx_message(l.ctx));
  assert_int_equal(l.rc, DECO_OK);
  assert_non_null(l.m);
  assert_non_null(l.env);
  return l;
}

/* An error: status, place, message; note (may be NULL) is the first note. */
static void fails(const char *text, int status, int line, int col, const char *msg,
                  const char *note, int nline, int ncol) {
  loaded l = load(text);
  deco_loc at = deco_ctx_loc(l.ctx);
  if (l.rc != status || at.line != line || at.col != col || strcmp(deco_ctx_message(l.ctx), msg))
    print_error("%s\n  gives %d at %d:%d: %s\n  expected %d at %d:%d: %s\n", text, l.rc, at.line,
                at.col, deco_ctx_message(l.ctx), status, line, col, msg);
  assert_int_equal(l.rc, status);
  assert_null(l.m);
  assert_null(l.env);
  assert_non_null(at.file);
  assert_string_equal(at.file, "t.deco");
  assert_int_equal(at.line, line);
  assert_int_equal(at.col, col);
  assert_string_equal(deco_ctx_message(l.ctx), msg);
  if (note) {
    assert_true(deco_ctx_nnotes(l.ctx) >= 1);
    assert_string_equal(deco_ctx_note_message(l.ctx, 0), note);
    assert_int_equal(deco_ctx_note_loc(l.ctx, 0).line, nline);
    assert_int_equal(deco_ctx_note_loc(l.ctx, 0).col, ncol);
  }
  done(&l);
}

/* The stored transfer function of block b: monic denominator coefficients a
 * (ascending, without the leading 1), numerator b, feed-through d. */
static void tf_is(const loaded *l, int blk, int n, const double *a, const double *bn, double d) {
  const double *ga, *gb;
  double gd;
  assert_int_equal(deco_model_block_tf(l->m, blk, &ga, &gb, &gd), n);
  for (int i = 0; i < n; i++) {
    assert_close(ga[i], a[i], 1e-14, 1e-15);
    assert_close(gb[i], bn[i], 1e-14, 1e-15);
  }
  assert_close(gd, d, 1e-14, 1e-15);
}

/* ---- Models that load ---- */

static void test_aircraft(void **state) {
  (void)state;
  char path[1024];
  snprintf(path, sizeof path, "%s/examples/aircraft.deco", DECO_SOURCE_DIR);
  FILE *f = fopen(path, "rb");
  if (!f)
    skip();
  static char text[8192];
  size_t n = fread(text, 1, sizeof text, f);
  fclose(f);
  loaded l = load_n(text, n);
  assert_int_equal(l.rc, DECO_OK);
  assert_int_equal(deco_model_ninputs(l.m), 2);
  assert_int_equal(deco_model_nblocks(l.m), 4);
  assert_int_equal(deco_model_noutputs(l.m), 4);
  /* D = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291 */
  const double a[4] = {4.09291, 28.6585, 62.7975, 1.1338};
  /* A11: 5 (s^3 + 1.12 s^2 + 62.782 s + 25.32) */
  const double b11[4] = {5 * 25.32, 5 * 62.782, 5 * 1.12, 5};
  tf_is(&l, 0, 4, a, b11, 0);
  /* A12: -0.11 (9.81 s + 620.973) - 0.42 (-9.81 s - 10.0062) */
  const double b12[4] = {-0.11 * 620.973 + 0.42 * 10.0062, -0.11 * 9.81 + 0.42 * 9.81, 0, 0};
  tf_is(&l, 1, 4, a, b12, 0);
  /* A21: 5 (0.002 s^2 - 0.2518 s - 0.1) */
  const double b21[4] = {-0.5, -5 * 0.2518, 5 * 0.002, 0};
  tf_is(&l, 2, 4, a, b21, 0);
  /* A22: -0.11 (-s^3 + 0.8862 s^2 + 0.012422 s - 2.4525) - 0.42 (-s^2 - 0.4138 s - 0.02514) */
  const double b22[4] = {0.11 * 2.4525 + 0.42 * 0.02514, -0.11 * 0.012422 + 0.42 * 0.4138,
                         -0.11 * 0.8862 + 0.42, 0.11};
  tf_is(&l, 3, 4, a, b22, 0);
  assert_int_equal(l.set.given, (1u << DECO_KEY_T_END) | (1u << DECO_KEY_H) |
                                    (1u << DECO_KEY_METHOD) | (1u << DECO_KEY_DT_OUT));
  assert_close(l.set.t_end, 25, 0, 0);
  assert_close(l.set.h, 1e-3, 0, 0);
  assert_close(l.set.dt_out, 0.01, 0, 0);
  assert_string_equal(l.set.method, "rk4");
  assert_int_equal(l.set.loc[DECO_KEY_H].line, 18);
  assert_int_equal(l.set.loc[DECO_KEY_H].col, 26);
  assert_string_equal(l.set.loc[DECO_KEY_H].file, "t.deco");
  deco_system *sys = deco_system_assemble(l.ctx, l.m);
  assert_non_null(sys);
  assert_int_equal(deco_system_nstates(sys), 16);
  assert_string_equal(deco_system_output_name(sys, 1), "dV_elevator");
  assert_string_equal(deco_system_output_unit(sys, 1), "m/s");
  assert_string_equal(deco_system_output_unit(sys, 3), "rad");
  deco_system_free(sys);
  done(&l);
}

static void test_any_order_and_lets(void **state) {
  (void)state;
  /* The block comes first, its let after; lets refer to lets declared later;
   * a constant let feeds a simulate value. */
  loaded l = ok("block g = tf(k / P, in = u)\n"
                "let P = Q (s + 2)\n"
                "let Q = s + 1\n"
                "let k = 2 c\n"
                "let c = 1.5\n"
                "input u = step(1)\n"
                "simulate t_end = 10 c, h = c / 1000\n");
  /* 3 / (s^2 + 3 s + 2) */
  const double a[2] = {2, 3}, bn[2] = {3, 0};
  tf_is(&l, 0, 2, a, bn, 0);
  assert_close(l.set.t_end, 15, 0, 0);
  assert_close(l.set.h, 1.5e-3, 1e-15, 0);
  done(&l);
}

static void test_implicit_and_precedence(void **state) {
  (void)state;
  /* 1/2s = 1/(2s): pole at 0 with gain 0.5. */
  loaded l = ok("input u = step(1)\nblock g = tf(1/2s, in = u)\n");
  const double a1[1] = {0}, b1[1] = {0.5};
  tf_is(&l, 0, 1, a1, b1, 0);
  done(&l);
  /* -s^2 / (s^2 + 1) = -1 + 1/(s^2 + 1): biproper, feed-through -1. */
  l = ok("input u = step(1)\nblock g = tf(-s^2 / (s^2 + 1), in = u)\n");
  const double a2[2] = {1, 0}, b2[2] = {1, 0};
  tf_is(&l, 0, 2, a2, b2, -1);
  done(&l);
  /* 8 (s+1)(s+2) / (s^3 + 1), with 2^3 folded as a constant. */
  l = ok("input u = step(1)\nblock g = tf(2^3 (s+1)(s+2) / (s^3 + 1), in = u)\n");
  const double a3[3] = {1, 0, 0}, b3[3] = {16, 24, 8};
  tf_is(&l, 0, 3, a3, b3, 0);
  done(&l);
}

static void test_no_cancellation(void **state) {
  (void)state;
  /* As MATLAB's tf: (s+1)/(s+1) keeps its state, and a sum of two equal
   * fractions multiplies the denominators. */
  loaded l = ok("input u = step(1)\nblock a = tf((s+1)/(s+1), in = u)\n"
                "block b = tf(1/(s+1) + 1/(s+1), in = u)\n");
  assert_int_equal(deco_model_block_nstates(l.m, 0), 1);
  assert_int_equal(deco_model_block_nstates(l.m, 1), 2);
  done(&l);
}

static void test_signals(void **state) {
  (void)state;
  write_file("u.csv", "t,x,y\n0,0,1\n1,2,3\n");
  loaded l = ok("input a = step(2, 0.5)\ninput b = ramp(3)\ninput c = sine(1, 0.25, 0.5)\n"
                "input d = pulse(4, 1, 2)\ninput e = table(\"u.csv\", column = \"y\")\n"
                "input f = table(\"u.csv\")\n"
                "block g = sum(a + b + c + d + e + f)\n");
  const deco_env *env = l.env;
  assert_int_equal(deco_env_ninputs(env), 6);
  assert_true(deco_env_complete(env));
  assert_close(deco_signal_value(deco_env_signal(env, 0), 0.4, DECO_SIDE_RIGHT), 0, 0, 0);
  assert_close(deco_signal_value(deco_env_signal(env, 0), 0.6, DECO_SIDE_RIGHT), 2, 0, 0);
  assert_close(deco_signal_value(deco_env_signal(env, 1), 2, DECO_SIDE_RIGHT), 6, 1e-15, 0);
  /* sin(2 pi 0.25 * 1 + 0.5) = sin(pi/2 + 0.5) = cos(0.5) */
  assert_close(deco_signal_value(deco_env_signal(env, 2), 1, DECO_SIDE_RIGHT), cos(0.5), 1e-14,
               1e-15);
  assert_close(deco_signal_value(deco_env_signal(env, 3), 2.5, DECO_SIDE_RIGHT), 4, 0, 0);
  assert_close(deco_signal_value(deco_env_signal(env, 3), 3.5, DECO_SIDE_RIGHT), 0, 0, 0);
  assert_close(deco_signal_value(deco_env_signal(env, 4), 0.5, DECO_SIDE_RIGHT), 2, 1e-15, 0);
  assert_close(deco_signal_value(deco_env_signal(env, 5), 0.5, DECO_SIDE_RIGHT), 1, 1e-15, 0);
  done(&l);
}

static void test_sum(void **state) {
  (void)state;
  static const char *const good[] = {"ref - 0.5 plant", "0.5*plant",      "plant/2",
                                     "2 (ref - plant)", "-(ref + plant)", "ref + ref - plant.y[1]",
                                     "(ref)^1"};
  for (size_t i = 0; i < sizeof good / sizeof good[0]; i++) {
    char text[256];
    snprintf(text, sizeof text,
             "input ref = step(1)\nblock e = sum(%s)\nblock plant = tf(1/(s+1), in = e)\n",
             good[i]);
    loaded l = ok(text);
    deco_system *sys = deco_system_assemble(l.ctx, l.m);
    assert_non_null(sys);
    deco_system_free(sys);
    done(&l);
  }
}

/* The feed-through row of output 0 of an assembled model, over its inputs. */
static void d_row_is(const loaded *l, const double *want, int nin) {
  deco_system *sys = deco_system_assemble(l->ctx, l->m);
  assert_non_null(sys);
  deco_csr d = deco_system_D(sys);
  double got[8] = {0};
  for (size_t q = d.rowptr[0]; q < d.rowptr[1]; q++)
    got[d.col[q]] += d.val[q];
  for (int i = 0; i < nin; i++)
    assert_close(got[i], want[i], 1e-15, 0);
  deco_system_free(sys);
}

static void test_sum_coefficients(void **state) {
  (void)state;
  /* Terms of one signal are merged: 2 a - b + 0.5 a = 2.5 a - b; and
   * 2 (a - b) / 4 = 0.5 a - 0.5 b; contextual words work as names. */
  loaded l = ok("input a = step(1)\ninput b = step(1)\nblock e = sum(2 a - b + 0.5 a)\n"
                "output y = e\n");
  const double w1[2] = {2.5, -1};
  d_row_is(&l, w1, 2);
  done(&l);
  l = ok("input in = step(1)\ninput step = step(1)\nlet sum = 4\n"
         "block e = sum(2 (in - step) / sum)\noutput y = e\n");
  const double w2[2] = {0.5, -0.5};
  d_row_is(&l, w2, 2);
  done(&l);
}

static void test_zpk_ss(void **state) {
  (void)state;
  /* zpk: 2 (s + 1) / ((s + 0.5)^2 + 4) from a complex pair. */
  loaded l = ok("input u = step(1)\n"
                "block z = zpk(zeros = -1, poles = [-0.5+2j, -0.5-2j], gain = 2, in = u)\n");
  const double a[2] = {0.25 + 4, 1}, bn[2] = {2, 2};
  tf_is(&l, 0, 2, a, bn, 0);
  done(&l);
  write_file("a.mtx", "%%MatrixMarket matrix coordinate real general\n2 2 2\n1 2 1\n2 1 -4\n");
  write_file("x0.mtx", "%%MatrixMarket matrix array real general\n2 1\n1\n-1\n");
  l = ok("input u1 = step(1)\ninput u2 = step(1)\n"
         "block p = ss(A = mtx(\"a.mtx\"), B = [1 0\n 0 1], C = [1 0; 0 1], D = 0,\n"
         "             x0 = mtx(\"x0.mtx\"), in = [u1; u2])\n"
         "block q = ss(A = -1, B = 1, C = 2, D = 0.5, x0 = 0, in = p.y[2])\n"
         "output y = q [m]\n");
  deco_system *sys = deco_system_assemble(l.ctx, l.m);
  assert_non_null(sys);
  assert_int_equal(deco_system_nstates(sys), 3);
  const double *x0 = deco_system_x0(sys);
  assert_close(x0[0], 1, 0, 0);
  assert_close(x0[1], -1, 0, 0);
  assert_close(x0[2], 0, 0, 0);
  deco_system_free(sys);
  done(&l);
}

static void test_outputs_decompose(void **state) {
  (void)state;
  loaded l = ok("input u = step(1)\nblock p = ss(A = [-1 0; 0 -2], B = [1; 1], C = [1 1], in = u)\n"
                "output p = p [°/s]\n"
                "output q = p\ndecompose p into 2\n");
  assert_int_equal(deco_model_noutputs(l.m), 2);
  assert_int_equal(deco_model_ndecompose(l.m), 1);
  deco_system *sys = deco_system_assemble(l.ctx, l.m);
  assert_non_null(sys);
  assert_string_equal(deco_system_output_unit(sys, 0), "\xC2\xB0/s");
  assert_string_equal(deco_system_output_unit(sys, 1), "");
  deco_system_free(sys);
  done(&l);
}

static void test_settings(void **state) {
  (void)state;
  loaded l = ok("block g = gain(1, in = g)\nsimulate t_end = 5\nsimulate method = "
                "\"backward-euler\", rtol = 1e-8\n"
                "simulate precision = single, coupling = jacobi, reference = none, h = -1\n");
  assert_string_equal(l.set.method, "backward-euler");
  assert_string_equal(l.set.precision, "single");
  assert_string_equal(l.set.coupling, "jacobi");
  assert_string_equal(l.set.reference, "none");
  assert_close(l.set.rtol, 1e-8, 0, 0);
  /* Ranges and names are not checked here (deco_settings_resolve does). */
  assert_close(l.set.h, -1, 0, 0);
  assert_int_equal(l.set.loc[DECO_KEY_METHOD].line, 3);
  assert_int_equal(l.set.loc[DECO_KEY_METHOD].col, 19);
  assert_int_equal(l.set.loc[DECO_KEY_T_END].col, 18);
  assert_false(l.set.given & (1u << DECO_KEY_DT_OUT));
  done(&l);
  l = ok("block g = gain(1, in = g)\nsimulate method = rk7\n");
  assert_string_equal(l.set.method, "rk7");
  done(&l);
}

static void test_empty_model(void **state) {
  (void)state;
  /* An empty file parses, then fails as a whole: "no blocks" at line 0. */
  static const char *const texts[] = {"", "\xEF\xBB\xBF", "# nothing\n\n", "let x = 1\n"};
  for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
    loaded l = load(texts[i]);
    assert_int_equal(l.rc, DECO_EMODEL);
    assert_null(l.m);
    assert_string_equal(deco_ctx_message(l.ctx), "no blocks");
    assert_string_equal(deco_ctx_loc(l.ctx).file, "t.deco");
    assert_int_equal(deco_ctx_loc(l.ctx).line, 0);
    done(&l);
  }
  /* Other errors come first. */
  fails("let x = 1e300*1e300\n", DECO_EVALUE, 1, 9,
        "constant is not finite (the arithmetic overflows)", NULL, 0, 0);
}

/* ---- Errors ---- */

static void test_name_errors(void **state) {
  (void)state;
  fails("input u = step(1)\nblock b = tf(1/(s+1), in = fule)\n", DECO_EMODEL, 2, 28,
        "unknown name 'fule'", NULL, 0, 0);
  fails("let a = 1\ninput a = step(1)\n", DECO_EMODEL, 2, 7, "'a' is already declared",
        "'a' was first declared here", 1, 5);
  fails("input u = step(1)\nblock b = gain(1, in = u)\noutput y = b\noutput y = u\n", DECO_EMODEL,
        4, 8, "output 'y' is already declared", "output 'y' was first declared here", 3, 8);
  fails("let x = nan\n", DECO_EMODEL, 1, 9, "unknown name 'nan'", NULL, 0, 0);
  fails("let a = 2\nblock b = tf(1/s, in = a)\n", DECO_EMODEL, 2, 24, "'a' is a let, not a signal",
        NULL, 0, 0);
  fails("input u = step(1)\nlet a = 2 u\n", DECO_EMODEL, 2, 11,
        "'u' is an input (a signal); a let can use only numbers, 's' and other lets", NULL, 0, 0);
  fails("input u = step(1)\nblock g = tf(u/s, in = u)\n", DECO_EMODEL, 2, 14,
        "'u' is an input (a signal); only numbers, 's' and let names may appear here", NULL, 0, 0);
  fails("input u = step(1)\nblock g = gain(s, in = u)\n", DECO_EMODEL, 2, 16,
        "'s' is not allowed here: a constant is needed", NULL, 0, 0);
  fails("let D = s + 1\ninput u = step(D)\n", DECO_EMODEL, 2, 16,
        "'D' depends on s, but a constant is needed here", NULL, 0, 0);
  fails("input u = step(1)\noutput y = u.y[2]\n", DECO_EMODEL, 2, 12,
        "'u' is an input; only a block has outputs NAME.y[k]", NULL, 0, 0);
  fails("input u = step(1)\ndecompose u into 2\n", DECO_EMODEL, 2, 11,
        "'u' is an input; decompose needs a block", NULL, 0, 0);
}

static void test_let_cycles(void **state) {
  (void)state;
  fails("let a = a + 1\n", DECO_EMODEL, 1, 5, "let 'a' refers to itself", NULL, 0, 0);
  fails("let x = 1\nlet a = b s\nlet b = 2 c\nlet c = a + x\n", DECO_EMODEL, 2, 5,
        "let cycle: a -> b -> c -> a", "'b' is part of the cycle", 3, 5);
  loaded l = load("let a = b\nlet b = c\nlet c = a\n");
  assert_int_equal(deco_ctx_nnotes(l.ctx), 2);
  assert_string_equal(deco_ctx_note_message(l.ctx, 1), "'c' is part of the cycle");
  assert_int_equal(deco_ctx_note_loc(l.ctx, 1).line, 3);
  done(&l);
}

static void test_value_errors(void **state) {
  (void)state;
  fails("let x = 2 + 1e300*1e300\n", DECO_EVALUE, 1, 13,
        "constant is not finite (the arithmetic overflows)", NULL, 0, 0);
  fails("let x = 10^400\n", DECO_EVALUE, 1, 9, "constant is not finite (the arithmetic overflows)",
        NULL, 0, 0);
  fails("input u = step(1)\nblock g = tf(1e400/(s+1), in = u)\n", DECO_EVALUE, 2, 14,
        "number '1e400' is too large for a double", NULL, 0, 0);
  fails("let x = 1/(2 - 2)\n", DECO_EVALUE, 1, 11, "division by zero", NULL, 0, 0);
  fails("input u = step(1)\nblock g = tf(1/(s - s), in = u)\n", DECO_EVALUE, 2, 16,
        "division by zero", NULL, 0, 0);
  fails("input u = step(1)\nblock g = tf(1/(s^600 s^600), in = u)\n", DECO_ELIMIT, 2, 16,
        "polynomial degree 1200 exceeds the limit of 1000", NULL, 0, 0);
  fails("let x = 2j\n", DECO_EMODEL, 1, 9,
        "imaginary numbers are allowed only in zpk zeros and poles", NULL, 0, 0);
  fails("input u = step(1)\nblock g = zpk(zeros = [], poles = [-1], gain = 1j, in = u)\n",
        DECO_EMODEL, 2, 48, "imaginary numbers are allowed only in zpk zeros and poles", NULL, 0,
        0);
  fails("simulate method = aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\n",
        DECO_ELIMIT, 1, 19, "the value of 'method' is too long (at most 63 bytes)", NULL, 0, 0);
  fails("simulate t_end = 1\nsimulate h = 1, t_end = 2\n", DECO_EMODEL, 2, 17,
        "simulate key 't_end' is given twice", "'t_end' was first given here", 1, 10);
}

static void test_sum_errors(void **state) {
  (void)state;
  static const struct {
    const char *expr;
    int col;
    const char *msg;
  } bad[] = {
      {"1/2 a", 19, "sum() cannot divide by a signal"},
      {"a a", 17, "sum() cannot multiply two signals: it must be linear"},
      {"a + 1", 19,
       "sum() cannot have a constant term: it adds signals with constant coefficients"},
      {"s a", 15, "'s' is not allowed in sum(): it adds signals; use tf for dynamics"},
      {"2", 15, "sum() needs at least one signal"},
      {"a^2", 15, "sum() cannot raise a signal to a power: it must be linear"},
      {"D a", 15, "'D' depends on s; sum() takes only constant coefficients"},
      {"a/0", 17, "division by zero"},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char text[256];
    snprintf(text, sizeof text, "let D = s\ninput a = step(1)\nblock e = sum(%s)\n", bad[i].expr);
    fails(text, bad[i].msg[0] == 'd' ? DECO_EVALUE : DECO_EMODEL, 3, bad[i].col, bad[i].msg, NULL,
          0, 0);
  }
}

static void test_matrix_errors(void **state) {
  (void)state;
  fails("input u = step(1)\nblock p = ss(A = [1 2; 3], B = [1; 1], C = [1 1], in = u)\n",
        DECO_EMODEL, 2, 24, "ragged matrix: row 2 of A has 1 element, row 1 has 2", NULL, 0, 0);
  fails("input u = step(1)\nblock p = ss(A = [1 2; 3 4], B = [1; 1; 1], C = [1 1], in = u)\n",
        DECO_EMODEL, 2, 34, "B has 3 rows but A is 2-by-2", NULL, 0, 0);
  fails("input u = step(1)\nblock p = ss(A = 1, B = 1, C = 1, in = [u u; u u])\n", DECO_EMODEL, 2,
        40, "the signal list must be one row or one column, not 2-by-2", NULL, 0, 0);
  fails("input u = step(1)\nblock p = ss(A = 1, B = 1, C = 1, x0 = [], in = u)\n", DECO_EMODEL, 2,
        40, "x0 is empty; write x0 = 0 for a zero state", NULL, 0, 0);
  fails("input u = step(1)\nblock z = zpk(zeros = [1 2; 3 4], poles = [], gain = 1, in = u)\n",
        DECO_EMODEL, 2, 23, "zeros must be one row or one column, not 2-by-2", NULL, 0, 0);
}

static void test_file_errors(void **state) {
  (void)state;
  char msg[512];
  snprintf(msg, sizeof msg, "cannot open table file '%s/none.csv': No such file or directory",
           tmpdir);
  fails("input u = table(\"none.csv\")\n", DECO_EIO, 1, 17, msg, NULL, 0, 0);
  snprintf(msg, sizeof msg, "cannot open matrix file '%s/none.mtx': No such file or directory",
           tmpdir);
  fails("input u = step(1)\nblock p = ss(A = mtx(\"none.mtx\"), B = 1, C = 1, in = u)\n", DECO_EIO,
        2, 22, msg, NULL, 0, 0);
  fails("input u = table(\"\")\n", DECO_EIO, 1, 17, "empty file name", NULL, 0, 0);
}

static void test_relocated_errors(void **state) {
  (void)state;
  /* The signal module raises a bad pulse width without a place; the error
   * gets the width argument's. */
  loaded l = load("input u = pulse(1, 0, -2)\n");
  assert_int_equal(l.rc, DECO_EVALUE);
  assert_int_equal(deco_ctx_loc(l.ctx).line, 1);
  assert_int_equal(deco_ctx_loc(l.ctx).col, 23);
  done(&l);
}

/* ---- Scale and robustness ---- */

static void test_long_let(void **state) {
  (void)state;
  /* 100000 terms `1 + 1 + ...` in one let, parsed and evaluated in well
   * under a second; and 20000 lets each using the next (declared later), a
   * chain no recursion could follow. */
  size_t terms = 100000, n = 0;
  char *b = malloc(8 * terms + 1000000);
  n = (size_t)sprintf(b, "block g = gain(1, in = g)\nlet x = 1");
  for (size_t i = 1; i < terms; i++)
    n += (size_t)sprintf(b + n, " + 1");
  n += (size_t)sprintf(b + n, "\nsimulate t_end = x\n");
  clock_t t0 = clock();
  loaded l = load_n(b, n);
  double secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
  assert_int_equal(l.rc, DECO_OK);
  assert_close(l.set.t_end, (double)terms, 0, 0);
  assert_true(secs < 1.0);
  done(&l);
  size_t lets = 20000;
  n = (size_t)sprintf(b, "block g = gain(1, in = g)\nsimulate t_end = a0\n");
  for (size_t i = 0; i + 1 < lets; i++)
    n += (size_t)sprintf(b + n, "let a%zu = a%zu + 1\n", i, i + 1);
  n += (size_t)sprintf(b + n, "let a%zu = 1\n", lets - 1);
  l = load_n(b, n);
  assert_int_equal(l.rc, DECO_OK);
  assert_close(l.set.t_end, (double)lets, 0, 0);
  done(&l);
  /* A sum of 20000 distinct inputs: merging terms stays fast. */
  n = 0;
  for (size_t i = 0; i < lets; i++)
    n += (size_t)sprintf(b + n, "input u%zu = step(1)\n", i);
  n += (size_t)sprintf(b + n, "block e = sum(u0");
  for (size_t i = 1; i < lets; i++)
    n += (size_t)sprintf(b + n, " + u%zu", i);
  n += (size_t)sprintf(b + n, " - u0)\n");
  t0 = clock();
  l = load_n(b, n);
  secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
  assert_int_equal(l.rc, DECO_OK);
  assert_true(secs < 1.0);
  done(&l);
  free(b);
}

static void test_alloc_failures(void **state) {
  (void)state;
  write_file("u.csv", "t,x\n0,0\n1,2\n");
  write_file("b.mtx", "%%MatrixMarket matrix coordinate real general\n1 1 1\n1 1 1\n");
  const char *text = "let D = s^2 + 2 s + 1\ninput u = step(1)\ninput v = table(\"u.csv\")\n"
                     "block g = tf(5 (s + 1) / D, in = u)\nblock e = sum(u - 0.5 g)\n"
                     "block p = ss(A = [-1], B = mtx(\"b.mtx\"), C = 1, in = [e])\n"
                     "block z = zpk(zeros = [], poles = [-1+1j, -1-1j], gain = 2, in = v)\n"
                     "output y = p [m]\ndecompose p into 1\nsimulate t_end = 2, method = rk4\n";
  deco_ctx *ctx = deco_ctx_alloc();
  int failed = 0;
  for (long k = 1; k < 2000; k++) {
    deco_model *m;
    deco_env *env;
    deco_settings set;
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, k);
    int rc = deco_lang_load(ctx, "t.deco", text, strlen(text), tmpdir, &m, &env, &set);
    deco_ctx_fail_after(ctx, 0);
    if (rc == DECO_OK) {
      deco_model_free(m);
      deco_env_free(env);
      break;
    }
    assert_int_equal(rc, DECO_ENOMEM);
    assert_null(m);
    assert_null(env);
    failed++;
  }
  assert_true(failed > 10);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_aircraft),
      cmocka_unit_test(test_any_order_and_lets),
      cmocka_unit_test(test_implicit_and_precedence),
      cmocka_unit_test(test_no_cancellation),
      cmocka_unit_test(test_signals),
      cmocka_unit_test(test_sum_coefficients),
      cmocka_unit_test(test_sum),
      cmocka_unit_test(test_zpk_ss),
      cmocka_unit_test(test_outputs_decompose),
      cmocka_unit_test(test_settings),
      cmocka_unit_test(test_empty_model),
      cmocka_unit_test(test_name_errors),
      cmocka_unit_test(test_let_cycles),
      cmocka_unit_test(test_value_errors),
      cmocka_unit_test(test_sum_errors),
      cmocka_unit_test(test_matrix_errors),
      cmocka_unit_test(test_file_errors),
      cmocka_unit_test(test_relocated_errors),
      cmocka_unit_test(test_long_let),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
