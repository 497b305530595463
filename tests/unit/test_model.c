/* Model construction: tf realisation (companion form against the
 * coefficients), biproper feed-through, zpk conjugate pairs, ss dimension
 * errors (status, message and place), names and outputs. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <string.h>

#include "decosim/model.h"
#include "testutil.h"

static deco_loc at(int line, int col) {
  deco_loc l = {"m.deco", line, col};
  return l;
}

static deco_sigref input(int i) {
  deco_sigref s = {DECO_SIG_INPUT, i, 0, {"m.deco", 9, 1}};
  return s;
}

static deco_sigref port(int b, int p, int line) {
  deco_sigref s = {DECO_SIG_BLOCK, b, p, {"m.deco", line, 20}};
  return s;
}

/* Entry (i, j) of a CSR view, checking the row's columns are sorted and unique. */
static double csr_at(deco_csr m, int i, int j) {
  double v = 0.0;
  for (size_t q = m.rowptr[i]; q < m.rowptr[i + 1]; q++) {
    if (q > m.rowptr[i])
      assert_true(m.col[q - 1] < m.col[q]);
    if (m.col[q] == j)
      v = m.val[q];
  }
  return v;
}

static void assert_error(deco_ctx *ctx, int status, int expected, const char *msg, int line,
                         int col) {
  assert_int_equal(status, expected);
  assert_int_equal(deco_ctx_status(ctx), expected);
  assert_string_equal(deco_ctx_message(ctx), msg);
  assert_string_equal(deco_ctx_loc(ctx).file, "m.deco");
  assert_int_equal(deco_ctx_loc(ctx).line, line);
  assert_int_equal(deco_ctx_loc(ctx).col, col);
}

/* One tf block fed by input u, assembled. */
static deco_system *one_tf(deco_ctx *ctx, const double *num, int nd, const double *den, int dd) {
  deco_model *m = deco_model_alloc(ctx);
  assert_int_equal(deco_model_declare_input(ctx, m, "u", at(1, 1)), 0);
  assert_int_equal(deco_model_declare_block(ctx, m, "G", at(2, 1)), 0);
  assert_int_equal(deco_model_set_tf(ctx, m, 0, at(2, 11), num, nd, den, dd, input(0)), DECO_OK);
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  deco_model_free(m);
  return s;
}

static void test_tf_companion(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* (2 s + 3)/(2 s^2 + 6 s + 4) = (s + 1.5)/(s^2 + 3 s + 2):
   * A = [0 1; -2 -3], B = [0; 1], C = [1.5 1], D = 0 */
  deco_system *s = one_tf(ctx, (double[]){3, 2}, 1, (double[]){4, 6, 2}, 2);
  assert_int_equal((int)deco_system_nstates(s), 2);
  deco_csr A = deco_system_A(s), B = deco_system_B(s), C = deco_system_C(s), D = deco_system_D(s);
  assert_close(csr_at(A, 0, 0), 0.0, 0, 0);
  assert_close(csr_at(A, 0, 1), 1.0, 0, 0);
  assert_close(csr_at(A, 1, 0), -2.0, 0, 0);
  assert_close(csr_at(A, 1, 1), -3.0, 0, 0);
  assert_close(csr_at(B, 0, 0), 0.0, 0, 0);
  assert_close(csr_at(B, 1, 0), 1.0, 0, 0);
  assert_close(csr_at(C, 0, 0), 1.5, 0, 0);
  assert_close(csr_at(C, 0, 1), 1.0, 0, 0);
  assert_close(csr_at(D, 0, 0), 0.0, 0, 0);
  assert_int_equal((int)D.rowptr[1], 0);
  assert_int_equal(deco_system_ngroups(s), 1);
  assert_string_equal(deco_system_group_name(s, 0), "G");
  deco_system_free(s);
  /* The aircraft denominator D(s) = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291
   * with A11's numerator 5 (s^3 + 1.12 s^2 + 62.782 s + 25.32) = 5 s^3 + 5.6 s^2 + 313.91 s +
   * 126.6: the last row of A is -a, C is b (peers/problems.h lists the same numbers). */
  double den[] = {4.09291, 28.6585, 62.7975, 1.1338, 1}, num[] = {126.6, 313.91, 5.6, 5};
  s = one_tf(ctx, num, 3, den, 4);
  A = deco_system_A(s);
  C = deco_system_C(s);
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 4; j++)
      assert_close(csr_at(A, i, j), j == i + 1 ? 1.0 : 0.0, 0, 0);
  for (int j = 0; j < 4; j++) {
    assert_close(csr_at(A, 3, j), -den[j], 0, 0);
    assert_close(csr_at(C, 0, j), num[j], 0, 0);
  }
  deco_system_free(s);
  deco_ctx_free(ctx);
}

static void test_tf_biproper(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* (3 s^2 + 2 s + 1)/(s^2 + 3 s + 2) = 3 + (-7 s - 5)/(s^2 + 3 s + 2), given
   * with zero leading coefficients that are trimmed first */
  deco_system *s = one_tf(ctx, (double[]){1, 2, 3, 0}, 3, (double[]){2, 3, 1, 0, 0}, 4);
  assert_int_equal((int)deco_system_nstates(s), 2);
  deco_csr C = deco_system_C(s), D = deco_system_D(s);
  assert_close(csr_at(C, 0, 0), -5.0, 1e-15, 0);
  assert_close(csr_at(C, 0, 1), -7.0, 1e-15, 0);
  assert_close(csr_at(D, 0, 0), 3.0, 1e-15, 0);
  deco_system_free(s);
  /* A constant: tf(5/2) has no states, D = 2.5 and no state group */
  s = one_tf(ctx, (double[]){5}, 0, (double[]){2}, 0);
  assert_int_equal((int)deco_system_nstates(s), 0);
  assert_int_equal(deco_system_ngroups(s), 0);
  assert_close(csr_at(deco_system_D(s), 0, 0), 2.5, 0, 0);
  deco_system_free(s);
  deco_ctx_free(ctx);
}

static void test_tf_errors(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  assert_int_equal(deco_model_declare_block(ctx, m, "G", at(4, 7)), 0);
  int st = deco_model_set_tf(ctx, m, 0, at(4, 11), (double[]){0, 0, 0, 1}, 3, (double[]){1, 0, 1},
                             2, input(0));
  assert_error(ctx, st, DECO_EMODEL,
               "transfer function is improper: numerator degree 3 > denominator degree 2", 4, 11);
  st = deco_model_set_tf(ctx, m, 0, at(4, 11), (double[]){1}, 0, (double[]){0, 0}, 1, input(0));
  assert_error(ctx, st, DECO_EMODEL, "transfer function denominator is zero", 4, 11);
  st = deco_model_set_tf(ctx, m, 0, at(4, 11), (double[]){NAN}, 0, (double[]){1, 1}, 1, input(0));
  assert_int_equal(st, DECO_EVALUE);
  /* Normalising by a tiny leading coefficient overflows */
  st = deco_model_set_tf(ctx, m, 0, at(4, 11), (double[]){1}, 0, (double[]){1e300, 1e-300}, 1,
                         input(0));
  assert_int_equal(st, DECO_EVALUE);
  /* The block is still undefined after the failures and can be set */
  assert_int_equal(deco_model_block_kind(m, 0), DECO_BLOCK_UNDEFINED);
  st = deco_model_set_tf(ctx, m, 0, at(4, 11), (double[]){1}, 0, (double[]){1, 1}, 1, input(0));
  assert_int_equal(st, DECO_OK);
  assert_int_equal(deco_model_block_kind(m, 0), DECO_BLOCK_TF);
  st = deco_model_set_gain(ctx, m, 0, at(5, 3), 2.0, input(0));
  assert_error(ctx, st, DECO_EMODEL, "block G is already defined", 5, 3);
  assert_int_equal(deco_ctx_nnotes(ctx), 1);
  assert_int_equal(deco_ctx_note_loc(ctx, 0).line, 4);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* The stored transfer function of block 0 after a zpk definition. */
static int zpk_tf(deco_ctx *ctx, deco_model *m, const double *zr, const double *zi, int nz,
                  const double *pr, const double *pi, int np, double k) {
  return deco_model_set_zpk(ctx, m, 0, at(3, 9), zr, zi, nz, pr, pi, np, k, input(0));
}

static deco_model *zpk_model(deco_ctx *ctx) {
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  deco_model_declare_block(ctx, m, "Z", at(3, 1));
  return m;
}

static void test_zpk(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = zpk_model(ctx);
  /* 2 (s + 1) / ((s + 1 - 2j)(s + 3)(s + 1 + 2j)) = (2 s + 2)/(s^3 + 5 s^2 + 11 s + 15),
   * by hand: (s^2 + 2 s + 5)(s + 3) = s^3 + 5 s^2 + 11 s + 15.  The conjugate is
   * listed last and carries an error of 1e-13, inside the 1e-12 tolerance. */
  double pr[] = {-1, -3, -1}, pi[] = {2, 0, -2 - 1e-13};
  assert_int_equal(zpk_tf(ctx, m, (double[]){-1}, (double[]){0}, 1, pr, pi, 3, 2.0), DECO_OK);
  const double *a, *b;
  double d;
  assert_int_equal(deco_model_block_tf(m, 0, &a, &b, &d), 3);
  assert_int_equal(deco_model_block_kind(m, 0), DECO_BLOCK_ZPK);
  assert_int_equal(deco_model_block_nstates(m, 0), 3);
  double ea[] = {15, 11, 5}, eb[] = {2, 2, 0};
  for (int i = 0; i < 3; i++) {
    assert_close(a[i], ea[i], 1e-12, 1e-12);
    assert_close(b[i], eb[i], 1e-12, 1e-12);
  }
  assert_close(d, 0.0, 0, 0);
  deco_model_free(m);

  /* A biproper zpk: (s - 1)/(s + 1) = 1 + (-2)/(s + 1) */
  m = zpk_model(ctx);
  assert_int_equal(
      zpk_tf(ctx, m, (double[]){1}, (double[]){0}, 1, (double[]){-1}, (double[]){0}, 1, 1.0),
      DECO_OK);
  assert_int_equal(deco_model_block_tf(m, 0, &a, &b, &d), 1);
  assert_close(d, 1.0, 0, 0);
  assert_close(b[0], -2.0, 0, 0);
  deco_model_free(m);

  /* A conjugate outside the tolerance is no conjugate */
  m = zpk_model(ctx);
  int st = zpk_tf(ctx, m, NULL, NULL, 0, (double[]){-1, -1}, (double[]){2, -2 - 1e-9}, 2, 1.0);
  assert_error(ctx, st, DECO_EMODEL,
               "complex pole -1+2j has no conjugate (complex poles come in conjugate pairs)", 3, 9);
  st = zpk_tf(ctx, m, (double[]){0.5}, (double[]){-3}, 1, (double[]){-1, -2}, (double[]){0, 0}, 2,
              1.0);
  assert_error(ctx, st, DECO_EMODEL,
               "complex zero 0.5-3j has no conjugate (complex zeros come in conjugate pairs)", 3,
               9);
  /* Two of the same complex value are not a pair either */
  st = zpk_tf(ctx, m, NULL, NULL, 0, (double[]){-1, -1}, (double[]){2, 2}, 2, 1.0);
  assert_int_equal(st, DECO_EMODEL);
  st = zpk_tf(ctx, m, (double[]){1, 2}, (double[]){0, 0}, 2, (double[]){-1}, (double[]){0}, 1, 1.0);
  assert_error(ctx, st, DECO_EMODEL,
               "transfer function is improper: numerator degree 2 > denominator degree 1", 3, 9);
  st = zpk_tf(ctx, m, NULL, NULL, 0, (double[]){-1}, (double[]){0}, 1, INFINITY);
  assert_int_equal(st, DECO_EVALUE);
  assert_int_equal(deco_model_block_kind(m, 0), DECO_BLOCK_UNDEFINED);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* ---- ss ---- */

typedef struct ss_case {
  deco_coo A, B, C, D;
  deco_ss_def def;
  deco_sigref in[2];
} ss_case;

static void ss_init(deco_ctx *ctx, ss_case *c, int n, int an, int bn, int bm, int cp, int cn,
                    int dp, int dm, int nin) {
  double z[64] = {0};
  for (int i = 0; i < 64; i++)
    z[i] = (double)(i % 5) - 2.0;
  memset(c, 0, sizeof *c);
  assert_int_equal(deco_coo_from_dense(ctx, &c->A, n, an, z), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &c->B, bn, bm, z), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &c->C, cp, cn, z), DECO_OK);
  assert_int_equal(deco_coo_from_dense(ctx, &c->D, dp, dm, z), DECO_OK);
  c->in[0] = input(0);
  c->in[1] = input(0);
  c->def.A = &c->A;
  c->def.B = &c->B;
  c->def.C = &c->C;
  c->def.D = &c->D;
  c->def.aloc = at(6, 10);
  c->def.bloc = at(6, 20);
  c->def.cloc = at(6, 30);
  c->def.dloc = at(6, 40);
  c->def.x0loc = at(6, 50);
  c->def.nin = nin;
  c->def.in = c->in;
}

static void ss_done(ss_case *c) {
  deco_coo_clear(&c->A);
  deco_coo_clear(&c->B);
  deco_coo_clear(&c->C);
  deco_coo_clear(&c->D);
}

/* Sets block 0 of a fresh model from the case; returns the status. */
static int ss_try(deco_ctx *ctx, ss_case *c) {
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  deco_model_declare_block(ctx, m, "P", at(6, 1));
  int st = deco_model_set_ss(ctx, m, 0, at(6, 7), &c->def);
  deco_model_free(m);
  return st;
}

static void test_ss_dims(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  ss_case c;
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 2, 1, 1, 1);
  assert_int_equal(ss_try(ctx, &c), DECO_OK);
  ss_done(&c);
  ss_init(ctx, &c, 2, 3, 2, 1, 1, 2, 1, 1, 1);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "A is 2-by-3; it must be square", 6, 10);
  ss_done(&c);
  ss_init(ctx, &c, 2, 2, 3, 1, 1, 2, 1, 1, 1);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "B has 3 rows but A is 2-by-2", 6, 20);
  ss_done(&c);
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 2, 1, 1, 2);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL,
               "B has 1 column but the block has 2 input signals", 6, 20);
  ss_done(&c);
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 3, 1, 1, 1);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "C has 3 columns but A is 2-by-2", 6, 30);
  ss_done(&c);
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 2, 2, 1, 1);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "D has 2 rows but C has 1", 6, 40);
  ss_done(&c);
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 2, 1, 2, 1);
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL,
               "D has 2 columns but the block has 1 input signal", 6, 40);
  ss_done(&c);
  /* x0 with a stated length */
  ss_init(ctx, &c, 2, 2, 2, 1, 1, 2, 1, 1, 1);
  double x0[3] = {1, 2, 3};
  c.def.x0 = x0;
  c.def.x0_len = 3;
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "x0 has 3 entries but A is 2-by-2", 6, 50);
  x0[1] = NAN;
  c.def.x0_len = 2;
  assert_int_equal(ss_try(ctx, &c), DECO_EVALUE);
  assert_int_equal(deco_ctx_loc(ctx).col, 50);
  c.def.x0 = NULL;
  /* Entries out of range and not finite, at the matrix's loc */
  c.A.row[0] = 5;
  assert_error(ctx, ss_try(ctx, &c), DECO_EMODEL, "A entry (6, 1) is outside the 2-by-2 matrix", 6,
               10);
  c.A.row[0] = 0;
  c.C.val[0] = INFINITY;
  assert_int_equal(ss_try(ctx, &c), DECO_EVALUE);
  assert_int_equal(deco_ctx_loc(ctx).col, 30);
  ss_done(&c);
  /* A beyond DECO_MAX_STATES is refused before anything is allocated */
  ss_init(ctx, &c, 1, 1, 1, 1, 1, 1, 1, 1, 1);
  c.A.rows = c.A.cols = c.B.rows = c.C.cols = DECO_MAX_STATES + 1;
  assert_int_equal(ss_try(ctx, &c), DECO_ELIMIT);
  assert_int_equal(deco_ctx_loc(ctx).col, 10);
  ss_done(&c);
  deco_ctx_free(ctx);
}

static void test_names(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  int kind = 0;
  assert_int_equal(deco_model_declare_input(ctx, m, "u", at(1, 7)), 0);
  assert_int_equal(deco_model_declare_input(ctx, m, "w", at(2, 7)), 1);
  assert_int_equal(deco_model_declare_block(ctx, m, "G", at(3, 7)), 0);
  assert_error(ctx, deco_model_declare_block(ctx, m, "u", at(4, 7)), DECO_EMODEL,
               "u is already declared", 4, 7);
  assert_int_equal(deco_ctx_nnotes(ctx), 1);
  assert_string_equal(deco_ctx_note_message(ctx, 0), "u was first declared here");
  assert_int_equal(deco_ctx_note_loc(ctx, 0).line, 1);
  assert_int_equal(deco_model_lookup(m, "w", &kind), 1);
  assert_int_equal(kind, DECO_SIG_INPUT);
  assert_int_equal(deco_model_lookup(m, "G", &kind), 0);
  assert_int_equal(kind, DECO_SIG_BLOCK);
  assert_int_equal(deco_model_lookup(m, "H", &kind), -1);
  /* Many names: the table grows and keeps them all */
  char name[32];
  for (int i = 0; i < 5000; i++) {
    snprintf(name, sizeof name, "b%d", i);
    assert_int_equal(deco_model_declare_block(ctx, m, name, at(10 + i, 1)), i + 1);
  }
  for (int i = 0; i < 5000; i += 7) {
    snprintf(name, sizeof name, "b%d", i);
    assert_int_equal(deco_model_lookup(m, name, &kind), i + 1);
  }
  assert_int_equal(deco_model_nblocks(m), 5001);
  assert_string_equal(deco_model_block_name(m, 4), "b3");
  /* The model copies the file name of a loc */
  char file[] = "tmp.deco";
  deco_loc l = {file, 99, 2};
  assert_int_equal(deco_model_declare_block(ctx, m, "late", l), 5001);
  strcpy(file, "XXX.deco");
  assert_string_equal(deco_model_block_loc(m, 5001).file, "tmp.deco");
  /* Output names are their own namespace: they may repeat a block's name,
   * not another output's */
  assert_int_equal(deco_model_add_output(ctx, m, "G", "m/s", port(0, 0, 20), at(20, 8)), DECO_OK);
  assert_int_equal(deco_model_add_output(ctx, m, "u", NULL, input(0), at(21, 8)), DECO_OK);
  assert_error(ctx, deco_model_add_output(ctx, m, "G", "", port(0, 0, 22), at(22, 8)), DECO_EMODEL,
               "output G is already defined", 22, 8);
  assert_int_equal(deco_ctx_note_loc(ctx, 0).line, 20);
  assert_int_equal(deco_model_noutputs(m), 2);
  /* Name limits */
  char longname[300];
  memset(longname, 'a', 256);
  longname[256] = '\0';
  assert_int_equal(deco_model_declare_block(ctx, m, longname, at(30, 1)), DECO_ELIMIT);
  longname[255] = '\0';
  assert_true(deco_model_declare_block(ctx, m, longname, at(30, 1)) >= 0);
  assert_int_equal(deco_model_declare_input(ctx, m, "", at(31, 1)), DECO_EINVAL);
  /* Decompose requests */
  assert_int_equal(deco_model_add_decompose(ctx, m, 0, 4, at(40, 1)), DECO_OK);
  assert_int_equal(deco_model_add_decompose(ctx, m, 0, 2, at(41, 1)), DECO_EMODEL);
  assert_int_equal(deco_model_add_decompose(ctx, m, 1, 0, at(42, 1)), DECO_EMODEL);
  assert_int_equal(deco_model_ndecompose(m), 1);
  assert_int_equal(deco_model_decompose_block(m, 0), 0);
  assert_int_equal(deco_model_decompose_parts(m, 0), 4);
  assert_int_equal(deco_model_decompose_loc(m, 0).line, 40);
  deco_model_free(m);
  deco_model_free(NULL);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_tf_companion), cmocka_unit_test(test_tf_biproper),
      cmocka_unit_test(test_tf_errors),    cmocka_unit_test(test_zpk),
      cmocka_unit_test(test_ss_dims),      cmocka_unit_test(test_names),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
