/* Assembly: feedback closing, gain and sum elimination, algebraic loops with
 * their notes, reference errors, outputs and groups, the system from
 * triplets, and the large cases (a 400 000-state chain from deco_coo and
 * 100 000 transfer functions). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "decosim/model.h"
#include "testutil.h"

static deco_loc at(int line, int col) {
  deco_loc l = {"fb.deco", line, col};
  return l;
}

static deco_sigref input(int i) {
  deco_sigref s = {DECO_SIG_INPUT, i, 0, {"fb.deco", 1, 1}};
  return s;
}

static deco_sigref port(int b, int p, int line, int col) {
  deco_sigref s = {DECO_SIG_BLOCK, b, p, {"fb.deco", line, col}};
  return s;
}

static deco_sigref blk(int b) {
  return port(b, 0, 50, 5);
}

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

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void set_tf(deco_ctx *ctx, deco_model *m, int b, const double *num, int nd,
                   const double *den, int dd, deco_sigref in) {
  assert_int_equal(deco_model_set_tf(ctx, m, b, at(10 + b, 3), num, nd, den, dd, in), DECO_OK);
}

static void set_sum2(deco_ctx *ctx, deco_model *m, int b, double c0, deco_sigref s0, double c1,
                     deco_sigref s1) {
  double c[2] = {c0, c1};
  deco_sigref s[2] = {s0, s1};
  assert_int_equal(deco_model_set_sum(ctx, m, b, at(10 + b, 3), 2, c, s), DECO_OK);
}

/* 1/(s+1) with unity negative feedback: e = r - y, y = P e gives
 * Y/R = 1/(s + 2), so A = -2, B = 1, C = 1, D = 0 and the pole is -2. */
static void test_feedback_first_order(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "r", at(1, 1));
  int e = deco_model_declare_block(ctx, m, "e", at(2, 1));
  int p = deco_model_declare_block(ctx, m, "P", at(3, 1));
  set_sum2(ctx, m, e, 1.0, input(0), -1.0, blk(p)); /* names P, declared later */
  set_tf(ctx, m, p, (double[]){1}, 0, (double[]){1, 1}, 1, blk(e));
  assert_int_equal(deco_model_add_output(ctx, m, "y", "m", blk(p), at(4, 1)), DECO_OK);
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  assert_int_equal((int)deco_system_nstates(s), 1);
  assert_close(csr_at(deco_system_A(s), 0, 0), -2.0, 0, 0);
  assert_close(csr_at(deco_system_B(s), 0, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_C(s), 0, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_D(s), 0, 0), 0.0, 0, 0);
  assert_int_equal(deco_system_noutputs(s), 1);
  assert_string_equal(deco_system_output_name(s, 0), "y");
  assert_string_equal(deco_system_output_unit(s, 0), "m");
  assert_string_equal(deco_system_input_name(s, 0), "r");
  assert_int_equal(deco_system_ngroups(s), 1);
  assert_string_equal(deco_system_group_name(s, 0), "P");
  deco_system_free(s);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* 1/(s^2 + 3 s + 2) with unity negative feedback is 1/(s^2 + 3 s + 3):
 * A = [0 1; -3 -3], poles -1.5 +- j sqrt(3)/2 (trace -3, determinant 3). */
static void test_feedback_second_order(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "r", at(1, 1));
  int p = deco_model_declare_block(ctx, m, "P", at(2, 1));
  int e = deco_model_declare_block(ctx, m, "e", at(3, 1));
  set_tf(ctx, m, p, (double[]){1}, 0, (double[]){2, 3, 1}, 2, blk(e));
  set_sum2(ctx, m, e, 1.0, input(0), -1.0, blk(p));
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  deco_csr A = deco_system_A(s);
  double a00 = csr_at(A, 0, 0), a01 = csr_at(A, 0, 1), a10 = csr_at(A, 1, 0), a11 = csr_at(A, 1, 1);
  assert_close(a00, 0.0, 0, 0);
  assert_close(a01, 1.0, 0, 0);
  assert_close(a10, -3.0, 0, 0);
  assert_close(a11, -3.0, 0, 0);
  assert_close(a00 + a11, -3.0, 0, 0);
  assert_close(a00 * a11 - a01 * a10, 3.0, 0, 0);
  assert_close(csr_at(deco_system_B(s), 1, 0), 1.0, 0, 0);
  /* No output statements: every block's first output, named after it */
  assert_int_equal(deco_system_noutputs(s), 2);
  assert_string_equal(deco_system_output_name(s, 0), "P");
  assert_string_equal(deco_system_output_name(s, 1), "e");
  assert_string_equal(deco_system_output_unit(s, 1), "");
  deco_csr C = deco_system_C(s), D = deco_system_D(s);
  assert_close(csr_at(C, 0, 0), 1.0, 0, 0);
  assert_close(csr_at(C, 1, 0), -1.0, 0, 0); /* e = r - P */
  assert_close(csr_at(D, 1, 0), 1.0, 0, 0);
  assert_close(csr_at(D, 0, 0), 0.0, 0, 0);
  deco_system_free(s);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* u -> g1 = 2 u -> P = 1/(s+1) -> g2 = 3 P; o = g2 - 0.5 u; o2 = g1; o3 = u.
 * By hand: x' = -x + 2 u, o = 3 x - 0.5 u, o2 = 2 u, o3 = u. */
static void test_static_elimination(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  int sm = deco_model_declare_block(ctx, m, "o", at(2, 1));
  int g2 = deco_model_declare_block(ctx, m, "g2", at(3, 1));
  int p = deco_model_declare_block(ctx, m, "P", at(4, 1));
  int g1 = deco_model_declare_block(ctx, m, "g1", at(5, 1));
  set_sum2(ctx, m, sm, 1.0, blk(g2), -0.5, input(0));
  assert_int_equal(deco_model_set_gain(ctx, m, g2, at(3, 5), 3.0, blk(p)), DECO_OK);
  set_tf(ctx, m, p, (double[]){1}, 0, (double[]){1, 1}, 1, blk(g1));
  assert_int_equal(deco_model_set_gain(ctx, m, g1, at(5, 5), 2.0, input(0)), DECO_OK);
  deco_model_add_output(ctx, m, "o", "", blk(sm), at(6, 1));
  deco_model_add_output(ctx, m, "o2", "V", blk(g1), at(7, 1));
  deco_model_add_output(ctx, m, "o3", "", input(0), at(8, 1));
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  assert_int_equal((int)deco_system_nstates(s), 1);
  deco_csr A = deco_system_A(s), B = deco_system_B(s), C = deco_system_C(s), D = deco_system_D(s);
  assert_close(csr_at(A, 0, 0), -1.0, 0, 0);
  assert_close(csr_at(B, 0, 0), 2.0, 0, 0);
  assert_close(csr_at(C, 0, 0), 3.0, 0, 0);
  assert_close(csr_at(D, 0, 0), -0.5, 0, 0);
  assert_close(csr_at(C, 1, 0), 0.0, 0, 0);
  assert_close(csr_at(D, 1, 0), 2.0, 0, 0);
  assert_close(csr_at(D, 2, 0), 1.0, 0, 0);
  assert_int_equal(deco_system_ngroups(s), 1); /* gains and sums have no states */
  assert_int_equal((int)deco_system_group_first(s, 0), 0);
  assert_string_equal(deco_system_output_unit(s, 1), "V");
  deco_system_free(s);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* A multi-output ss whose y[2] (no feed-through) returns to the input that
 * feeds through to y[1] only: not an algebraic loop.  With x' = -x + v,
 * y1 = v, y2 = x and v = u + 0.5 y2: A = -0.5, B = 1, y1 = 0.5 x + u. */
static void test_ss_ports(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  int p = deco_model_declare_block(ctx, m, "P", at(2, 1));
  int v = deco_model_declare_block(ctx, m, "v", at(3, 1));
  deco_coo A, B, C, D;
  deco_coo_from_dense(ctx, &A, 1, 1, (double[]){-1});
  deco_coo_from_dense(ctx, &B, 1, 1, (double[]){1});
  deco_coo_from_dense(ctx, &C, 2, 1, (double[]){0, 1});
  deco_coo_from_dense(ctx, &D, 2, 1, (double[]){1, 0});
  deco_sigref in = blk(v);
  double x0 = 0.25;
  deco_ss_def def = {.A = &A, .B = &B, .C = &C, .D = &D, .x0 = &x0, .nin = 1, .in = &in};
  assert_int_equal(deco_model_set_ss(ctx, m, p, at(2, 5), &def), DECO_OK);
  set_sum2(ctx, m, v, 1.0, input(0), 0.5, port(p, 1, 3, 14));
  deco_model_add_output(ctx, m, "y1", "", port(p, 0, 4, 9), at(4, 1));
  deco_model_add_output(ctx, m, "y2", "", port(p, 1, 5, 9), at(5, 1));
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  assert_close(csr_at(deco_system_A(s), 0, 0), -0.5, 0, 0);
  assert_close(csr_at(deco_system_B(s), 0, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_C(s), 0, 0), 0.5, 0, 0);
  assert_close(csr_at(deco_system_D(s), 0, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_C(s), 1, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_D(s), 1, 0), 0.0, 0, 0);
  assert_close(deco_system_x0(s)[0], 0.25, 0, 0);
  deco_system_free(s);
  /* y[3] does not exist */
  deco_model_add_output(ctx, m, "y3", "", port(p, 2, 6, 9), at(6, 1));
  assert_null(deco_system_assemble(ctx, m));
  assert_int_equal(deco_ctx_status(ctx), DECO_EMODEL);
  assert_string_equal(deco_ctx_message(ctx), "block P has 2 outputs; y[3] does not exist");
  assert_int_equal(deco_ctx_loc(ctx).line, 6);
  assert_int_equal(deco_ctx_loc(ctx).col, 9);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_coo_clear(&D);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

/* X (outside), C, A, B declared in that order; the signal runs A -> B -> C
 * -> A through feed-through only.  The error is at C (first declared) and
 * lists the loop from there in signal order. */
static void test_algebraic_loop(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  int x = deco_model_declare_block(ctx, m, "X", at(2, 1));
  int c = deco_model_declare_block(ctx, m, "C", at(3, 1));
  int a = deco_model_declare_block(ctx, m, "A", at(4, 1));
  int b = deco_model_declare_block(ctx, m, "B", at(5, 1));
  set_tf(ctx, m, x, (double[]){1}, 0, (double[]){1, 1}, 1, blk(a));
  assert_int_equal(deco_model_set_gain(ctx, m, c, at(3, 5), 0.5, blk(b)), DECO_OK);
  set_sum2(ctx, m, a, 1.0, input(0), -1.0, blk(c));
  /* B biproper: (s + 2)/(s + 1) feeds through */
  set_tf(ctx, m, b, (double[]){2, 1}, 1, (double[]){1, 1}, 1, blk(a));
  assert_null(deco_system_assemble(ctx, m));
  assert_int_equal(deco_ctx_status(ctx), DECO_EMODEL);
  assert_string_equal(deco_ctx_message(ctx), "algebraic loop through blocks C, A, B");
  assert_int_equal(deco_ctx_loc(ctx).line, 3);
  assert_int_equal(deco_ctx_nnotes(ctx), 2);
  assert_string_equal(deco_ctx_note_message(ctx, 0), "block A is part of the loop");
  assert_int_equal(deco_ctx_note_loc(ctx, 0).line, 4);
  assert_string_equal(deco_ctx_note_message(ctx, 1), "block B is part of the loop");
  assert_int_equal(deco_ctx_note_loc(ctx, 1).line, 5);
  deco_model_free(m);

  /* A gain fed by itself */
  m = deco_model_alloc(ctx);
  int g = deco_model_declare_block(ctx, m, "g", at(7, 1));
  assert_int_equal(deco_model_set_gain(ctx, m, g, at(7, 5), 2.0, blk(g)), DECO_OK);
  assert_null(deco_system_assemble(ctx, m));
  assert_string_equal(deco_ctx_message(ctx), "algebraic loop through block g");
  assert_int_equal(deco_ctx_nnotes(ctx), 0);
  deco_model_free(m);

  /* A zero gain cuts the feed-through: no loop */
  m = deco_model_alloc(ctx);
  g = deco_model_declare_block(ctx, m, "g", at(7, 1));
  assert_int_equal(deco_model_set_gain(ctx, m, g, at(7, 5), 0.0, blk(g)), DECO_OK);
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  assert_int_equal((int)deco_system_nstates(s), 0);
  deco_system_free(s);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

static void test_reference_errors(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_model *m = deco_model_alloc(ctx);
  assert_null(deco_system_assemble(ctx, m));
  assert_int_equal(deco_ctx_status(ctx), DECO_EMODEL);
  assert_string_equal(deco_ctx_message(ctx), "no blocks");
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  int p = deco_model_declare_block(ctx, m, "P", at(2, 1));
  int q = deco_model_declare_block(ctx, m, "Q", at(3, 4));
  set_tf(ctx, m, p, (double[]){1}, 0, (double[]){1, 1}, 1, blk(q));
  assert_null(deco_system_assemble(ctx, m));
  assert_string_equal(deco_ctx_message(ctx), "block Q is declared but never defined");
  assert_int_equal(deco_ctx_loc(ctx).line, 3);
  assert_int_equal(deco_ctx_loc(ctx).col, 4);
  assert_int_equal(deco_model_set_gain(ctx, m, q, at(3, 9), 1.0, port(p, 1, 3, 17)), DECO_OK);
  assert_null(deco_system_assemble(ctx, m));
  assert_string_equal(deco_ctx_message(ctx), "block P has 1 output; y[2] does not exist");
  assert_int_equal(deco_ctx_loc(ctx).col, 17);
  /* decompose wants an ss block */
  deco_model_free(m);
  m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  p = deco_model_declare_block(ctx, m, "P", at(2, 1));
  set_tf(ctx, m, p, (double[]){1}, 0, (double[]){1, 1}, 1, input(0));
  deco_model_add_decompose(ctx, m, p, 2, at(9, 1));
  assert_null(deco_system_assemble(ctx, m));
  assert_string_equal(deco_ctx_message(ctx), "decompose needs an ss block; P is not one");
  assert_int_equal(deco_ctx_loc(ctx).line, 9);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

static void test_from_coo(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* Unsorted triplets with a duplicate: A = [1 2; 0 -4] written as
   * (1,1)=-1, (0,1)=2, (0,0)=1, (1,1)=-3 */
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, 2, 2, 4), DECO_OK);
  int ar[] = {1, 0, 0, 1}, ac[] = {1, 1, 0, 1};
  double av[] = {-1, 2, 1, -3};
  for (int k = 0; k < 4; k++) {
    A.row[k] = ar[k];
    A.col[k] = ac[k];
    A.val[k] = av[k];
  }
  A.nnz = 4;
  deco_coo_from_dense(ctx, &B, 2, 1, (double[]){0, 1});
  deco_coo_from_dense(ctx, &C, 3, 2, (double[]){1, 0, 2, 0, 1, 3});
  double x0[] = {0.5, -0.5};
  deco_system *s = deco_system_from_coo(ctx, &A, &B, &C, NULL, x0);
  assert_non_null(s);
  deco_csr a = deco_system_A(s);
  assert_int_equal((int)a.rowptr[2], 3);
  assert_int_equal(a.col[0], 0);
  assert_int_equal(a.col[1], 1);
  assert_close(csr_at(a, 0, 0), 1.0, 0, 0);
  assert_close(csr_at(a, 0, 1), 2.0, 0, 0);
  assert_close(csr_at(a, 1, 1), -4.0, 0, 0);
  assert_int_equal(deco_system_noutputs(s), 3);
  assert_int_equal(deco_system_ninputs(s), 1);
  assert_string_equal(deco_system_output_name(s, 2), "y3");
  assert_string_equal(deco_system_output_unit(s, 2), "");
  assert_string_equal(deco_system_input_name(s, 0), "u1");
  assert_string_equal(deco_system_group_name(s, 0), "sys");
  assert_int_equal((int)deco_system_group_count(s, 0), 2);
  assert_int_equal(deco_system_group_parts(s, 0), 0);
  deco_csr d = deco_system_D(s);
  assert_int_equal(d.rows, 3);
  assert_int_equal(d.cols, 1);
  assert_int_equal((int)d.rowptr[3], 0);
  assert_close(csr_at(deco_system_C(s), 2, 1), 3.0, 0, 0);
  assert_close(deco_system_x0(s)[1], -0.5, 0, 0);
  deco_system_free(s);
  /* Mismatched sizes and bad entries */
  assert_null(deco_system_from_coo(ctx, &A, &C, &C, NULL, NULL));
  assert_int_equal(deco_ctx_status(ctx), DECO_EINVAL);
  assert_string_equal(deco_ctx_message(ctx), "B has 3 rows but A is 2-by-2");
  A.val[0] = NAN;
  assert_null(deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL));
  assert_int_equal(deco_ctx_status(ctx), DECO_EVALUE);
  deco_system_free(NULL);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_ctx_free(ctx);
}

/* ---- Large cases ---- */

static const double AC[4] = {4.09291, 28.6585, 62.7975, 1.1338}; /* aircraft denominator */
#define EPS 0.05

static void add(deco_coo *m, int r, int c, double v) {
  m->row[m->nnz] = r;
  m->col[m->nnz] = c;
  m->val[m->nnz++] = v;
}

/* The peers' chain (peers/problems.h): N companion blocks coupled to their
 * neighbours by EPS, x_i' = A x_i + EPS (x_{i-1} + x_{i+1}) + e4 u. */
static void chain(deco_ctx *ctx, int N, deco_coo *A, deco_coo *B, deco_coo *C) {
  int n = 4 * N;
  assert_int_equal(deco_coo_init(ctx, A, n, n, (size_t)15 * N), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, B, n, 1, (size_t)N), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, C, 3, n, 3), DECO_OK);
  for (int b = 0; b < N; b++) {
    int o = 4 * b;
    for (int i = 0; i < 3; i++)
      add(A, o + i, o + i + 1, 1.0);
    for (int j = 0; j < 4; j++)
      add(A, o + 3, o + j, -AC[j]);
    for (int i = 0; i < 4; i++) {
      if (b > 0)
        add(A, o + i, o + i - 4, EPS);
      if (b < N - 1)
        add(A, o + i, o + i + 4, EPS);
    }
    add(B, o + 3, 0, 1.0);
  }
  add(C, 0, 0, 1.0);
  add(C, 1, 4 * (N / 2), 1.0);
  add(C, 2, 4 * (N - 1), 1.0);
}

static void test_chain_400k(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const int N = 100000, n = 4 * N;
  deco_coo A, B, C;
  char name[16];
  chain(ctx, N, &A, &B, &C);
  assert_int_equal((int)A.nnz, 15 * N - 8);
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  int p = deco_model_declare_block(ctx, m, "chain", at(2, 1));
  deco_sigref in = input(0);
  deco_ss_def def = {.A = &A, .B = &B, .C = &C, .nin = 1, .in = &in};
  double t0 = now();
  assert_int_equal(deco_model_set_ss(ctx, m, p, at(2, 9), &def), DECO_OK);
  deco_model_add_decompose(ctx, m, p, 8, at(3, 1));
  for (int k = 0; k < 3; k++) {
    snprintf(name, sizeof name, "x%d", k + 1);
    assert_int_equal(deco_model_add_output(ctx, m, name, "", port(p, k, 4 + k, 1), at(4 + k, 1)),
                     DECO_OK);
  }
  deco_system *s = deco_system_assemble(ctx, m);
  double t1 = now();
  assert_non_null(s);
  print_message("chain of %d states, %zu nonzeros: set + assemble %.3f s\n", n, A.nnz, t1 - t0);
  deco_csr a = deco_system_A(s);
  assert_int_equal(a.rows, n);
  assert_int_equal((int)a.rowptr[n], 15 * N - 8);
  /* Spot checks against the construction: block 7, row 3 (state 31) */
  assert_close(csr_at(a, 31, 28), -AC[0], 0, 0);
  assert_close(csr_at(a, 31, 31), -AC[3], 0, 0);
  assert_close(csr_at(a, 31, 27), EPS, 0, 0);
  assert_close(csr_at(a, 31, 35), EPS, 0, 0);
  assert_close(csr_at(a, 30, 31), 1.0, 0, 0);
  for (int r = 0; r < n; r += 997)
    (void)csr_at(a, r, 0); /* sortedness of sampled rows */
  assert_close(csr_at(deco_system_B(s), n - 1, 0), 1.0, 0, 0);
  assert_close(csr_at(deco_system_C(s), 1, 4 * (N / 2)), 1.0, 0, 0);
  assert_int_equal(deco_system_ngroups(s), 1);
  assert_int_equal(deco_system_group_parts(s, 0), 8);
  assert_int_equal(deco_system_noutputs(s), 3);
  assert_string_equal(deco_system_output_name(s, 2), "x3");
  assert_close(csr_at(deco_system_C(s), 2, n - 4), 1.0, 0, 0);
  deco_system_free(s);
  deco_model_free(m);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_ctx_free(ctx);
}

/* Writes A (any triplet order) as a Matrix Market coordinate file. */
static void write_mtx(const char *path, const deco_coo *A) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "%%%%MatrixMarket matrix coordinate real general\n%d %d %zu\n", A->rows, A->cols,
          A->nnz);
  for (size_t k = 0; k < A->nnz; k++)
    fprintf(f, "%d %d %.17g\n", A->row[k] + 1, A->col[k] + 1, A->val[k]);
  assert_int_equal(fclose(f), 0);
}

static deco_system *chain_system(deco_ctx *ctx, const deco_coo *A, const deco_coo *B,
                                 const deco_coo *C) {
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  deco_model_declare_block(ctx, m, "chain", at(2, 1));
  deco_sigref in = input(0);
  deco_ss_def def = {.A = A, .B = B, .C = C, .nin = 1, .in = &in};
  assert_int_equal(deco_model_set_ss(ctx, m, 0, at(2, 9), &def), DECO_OK);
  deco_system *s = deco_system_assemble(ctx, m);
  assert_non_null(s);
  deco_model_free(m);
  return s;
}

/* The chain through a .mtx file (read back by deco_mtx_read, in file order)
 * assembles to the same bits as from the triplets directly. */
static void test_chain_mtx(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const int N = 2000, n = 4 * N;
  deco_coo A, B, C, F;
  chain(ctx, N, &A, &B, &C);
  char path[] = "/tmp/deco_chain_XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  close(fd);
  write_mtx(path, &A);
  assert_int_equal(deco_mtx_read(ctx, path, DECO_NOLOC, DECO_MAX_STATES, &F), DECO_OK);
  remove(path);
  deco_system *s1 = chain_system(ctx, &A, &B, &C), *s2 = chain_system(ctx, &F, &B, &C);
  deco_csr a1 = deco_system_A(s1), a2 = deco_system_A(s2);
  assert_int_equal((int)a1.rowptr[n], 15 * N - 8);
  assert_memory_equal(a1.rowptr, a2.rowptr, ((size_t)n + 1) * sizeof(size_t));
  assert_memory_equal(a1.col, a2.col, a1.rowptr[n] * sizeof(int));
  assert_memory_equal(a1.val, a2.val, a1.rowptr[n] * sizeof(double));
  deco_system_free(s1);
  deco_system_free(s2);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  deco_coo_clear(&F);
  deco_ctx_free(ctx);
}

/* 100 000 fourth-order transfer functions, each fed by the previous one's
 * output through a gain every tenth block (so there are connections). */
static void test_many_tf(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  const int N = 100000;
  double den[5] = {AC[0], AC[1], AC[2], AC[3], 1.0}, num[4] = {126.6, 313.91, 5.6, 5.0};
  char name[32];
  double t0 = now();
  deco_model *m = deco_model_alloc(ctx);
  deco_model_declare_input(ctx, m, "u", at(1, 1));
  for (int b = 0; b < N; b++) {
    snprintf(name, sizeof name, "G%d", b);
    assert_int_equal(deco_model_declare_block(ctx, m, name, at(b + 2, 1)), b);
  }
  for (int b = 0; b < N; b++) {
    deco_sigref in = b % 10 == 0 || b == 0 ? input(0) : blk(b - 1);
    assert_int_equal(deco_model_set_tf(ctx, m, b, at(b + 2, 5), num, 3, den, 4, in), DECO_OK);
  }
  double t1 = now();
  deco_system *s = deco_system_assemble(ctx, m);
  double t2 = now();
  assert_non_null(s);
  print_message("%d tf blocks: build %.3f s, assemble %.3f s\n", N, t1 - t0, t2 - t1);
  assert_int_equal((int)deco_system_nstates(s), 4 * N);
  assert_int_equal(deco_system_noutputs(s), N);
  assert_int_equal(deco_system_ngroups(s), N);
  assert_int_equal((int)deco_system_group_first(s, 12345), 4 * 12345);
  assert_string_equal(deco_system_group_name(s, 12345), "G12345");
  /* Block 12345's input is block 12344's output: its last state row holds C */
  deco_csr a = deco_system_A(s);
  int r = 4 * 12345 + 3;
  for (int j = 0; j < 4; j++) {
    assert_close(csr_at(a, r, 4 * 12344 + j), num[j], 0, 0);
    assert_close(csr_at(a, r, 4 * 12345 + j), -den[j], 0, 0);
  }
  assert_close(csr_at(deco_system_B(s), r, 0), 0.0, 0, 0);
  assert_close(csr_at(deco_system_B(s), 4 * 12340 + 3, 0), 1.0, 0, 0);
  deco_system_free(s);
  deco_model_free(m);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_feedback_first_order),
      cmocka_unit_test(test_feedback_second_order),
      cmocka_unit_test(test_static_elimination),
      cmocka_unit_test(test_ss_ports),
      cmocka_unit_test(test_algebraic_loop),
      cmocka_unit_test(test_reference_errors),
      cmocka_unit_test(test_from_coo),
      cmocka_unit_test(test_chain_400k),
      cmocka_unit_test(test_chain_mtx),
      cmocka_unit_test(test_many_tf),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
