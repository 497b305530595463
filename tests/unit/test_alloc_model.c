/* Fail the n-th allocation, for n = 1, 2, ... until the construction
 * succeeds: every failure must come back as DECO_ENOMEM with nothing
 * leaked (the ASan build's leak checker proves the second half). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <string.h>

#include "decosim/model.h"
#include "decosim/poly.h"
#include "testutil.h"

#define TRY(expr)                                                                                  \
  do {                                                                                             \
    if (!st) {                                                                                     \
      int r_ = (expr);                                                                             \
      if (r_ < 0)                                                                                  \
        st = r_;                                                                                   \
    }                                                                                              \
  } while (0)

static const deco_loc here = {"alloc.deco", 1, 1};

static deco_sigref input(int i) {
  deco_sigref s = {DECO_SIG_INPUT, i, 0, {"alloc.deco", 2, 2}};
  return s;
}

static deco_sigref blk(int b, int p) {
  deco_sigref s = {DECO_SIG_BLOCK, b, p, {"other.deco", 3, 3}};
  return s;
}

/* Matrices made once, outside the fault injection. */
typedef struct fixture {
  deco_coo A, B, C, D;
} fixture;

/* A model with every kind of block, a feedback loop, outputs, a decompose
 * request and enough names to grow the name table; then its assembly. */
static int model_scenario(deco_ctx *ctx, const fixture *f) {
  int st = DECO_OK;
  deco_model *m = deco_model_alloc(ctx);
  deco_system *s = NULL;
  if (!m)
    return deco_ctx_status(ctx);
  TRY(deco_model_declare_input(ctx, m, "u", here));
  TRY(deco_model_declare_input(ctx, m, "w", here));
  TRY(deco_model_declare_block(ctx, m, "tf", here));
  TRY(deco_model_declare_block(ctx, m, "zpk", here));
  TRY(deco_model_declare_block(ctx, m, "ss", here));
  TRY(deco_model_declare_block(ctx, m, "sum", here));
  char name[16];
  for (int i = 0; i < 40; i++) {
    snprintf(name, sizeof name, "g%d", i);
    TRY(deco_model_declare_block(ctx, m, name, here));
  }
  TRY(deco_model_set_tf(ctx, m, 0, here, (double[]){1, 2, 3}, 2, (double[]){2, 3, 1}, 2,
                        blk(3, 0)));
  TRY(deco_model_set_zpk(ctx, m, 1, here, (double[]){-1}, (double[]){0}, 1, (double[]){-1, -1, -2},
                         (double[]){1, -1, 0}, 3, 2.0, input(1)));
  deco_sigref ssin[2] = {input(0), blk(1, 0)};
  double x0[2] = {1, 2};
  deco_ss_def def = {
      .A = &f->A, .B = &f->B, .C = &f->C, .D = &f->D, .x0 = x0, .x0_len = 2, .nin = 2, .in = ssin};
  TRY(deco_model_set_ss(ctx, m, 2, here, &def));
  deco_sigref sumin[2] = {input(0), blk(2, 1)};
  TRY(deco_model_set_sum(ctx, m, 3, here, 2, (double[]){1, -1}, sumin));
  for (int i = 0; i < 40; i++)
    TRY(deco_model_set_gain(ctx, m, 4 + i, here, 0.5, i == 0 ? blk(0, 0) : blk(3 + i, 0)));
  TRY(deco_model_add_output(ctx, m, "y", "m/s", blk(43, 0), here));
  TRY(deco_model_add_output(ctx, m, "ss2", "", blk(2, 1), here));
  TRY(deco_model_add_decompose(ctx, m, 2, 2, here));
  if (!st && !(s = deco_system_assemble(ctx, m)))
    st = deco_ctx_status(ctx);
  if (!st) {
    assert_int_equal((int)deco_system_nstates(s), 2 + 3 + 2);
    assert_int_equal(deco_system_ngroups(s), 3);
    assert_int_equal(deco_system_group_parts(s, 2), 2);
    assert_string_equal(deco_system_output_unit(s, 0), "m/s");
  }
  deco_system_free(s);
  deco_model_free(m);
  return st;
}

/* Rational arithmetic of the kind the builder does: ((s + 1)/(s + 2))^5 *
 * (s + 1) - s, negated and copied; the denominator is (s + 2)^5. */
static int poly_scenario(deco_ctx *ctx) {
  deco_ratfn s1, a, b, p, q, r, t;
  int st = DECO_OK;
  memset(&s1, 0, sizeof s1);
  a = b = p = q = r = t = s1;
  TRY(deco_ratfn_s(ctx, &s1));
  TRY(deco_ratfn_const(ctx, &t, 1.0));
  TRY(deco_ratfn_add(ctx, here, &a, &s1, &t));
  deco_ratfn_clear(&t);
  TRY(deco_ratfn_const(ctx, &t, 2.0));
  TRY(deco_ratfn_add(ctx, here, &b, &s1, &t));
  TRY(deco_ratfn_div(ctx, here, &p, &a, &b));
  TRY(deco_ratfn_pow(ctx, here, &q, &p, 5));
  TRY(deco_ratfn_mul(ctx, here, &r, &q, &a));
  deco_ratfn_clear(&t);
  TRY(deco_ratfn_sub(ctx, here, &t, &r, &s1));
  deco_ratfn_clear(&p);
  TRY(deco_ratfn_neg(ctx, here, &p, &t));
  deco_ratfn_clear(&q);
  TRY(deco_ratfn_copy(ctx, &q, &p));
  if (!st)
    assert_int_equal(q.den.deg, 5);
  deco_ratfn *all[] = {&s1, &a, &b, &p, &q, &r, &t};
  for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
    deco_ratfn_clear(all[i]);
  return st;
}

static int coo_scenario(deco_ctx *ctx, const fixture *f) {
  deco_system *s = deco_system_from_coo(ctx, &f->A, &f->B, &f->C, &f->D, NULL);
  if (!s)
    return deco_ctx_status(ctx);
  deco_system_free(s);
  return DECO_OK;
}

enum { MODEL, POLY, COO };

static int run(int which, deco_ctx *ctx, const fixture *f) {
  switch (which) {
  case MODEL:
    return model_scenario(ctx, f);
  case POLY:
    return poly_scenario(ctx);
  default:
    return coo_scenario(ctx, f);
  }
}

static void fail_loop(int which, long min_allocs) {
  deco_ctx *fctx = deco_ctx_alloc();
  fixture f;
  deco_coo_from_dense(fctx, &f.A, 2, 2, (double[]){-1, 1, 0, -2});
  deco_coo_from_dense(fctx, &f.B, 2, 2, (double[]){1, 0, 0.5, 1});
  deco_coo_from_dense(fctx, &f.C, 2, 2, (double[]){1, 0, 0, 1});
  deco_coo_from_dense(fctx, &f.D, 2, 2, (double[]){0, 0, 0, 0});
  long n;
  for (n = 1;; n++) {
    deco_ctx *ctx = deco_ctx_alloc();
    deco_ctx_fail_after(ctx, n);
    int st = run(which, ctx, &f);
    if (st == DECO_OK) {
      deco_ctx_free(ctx);
      break;
    }
    assert_int_equal(st, DECO_ENOMEM);
    assert_int_equal(deco_ctx_status(ctx), DECO_ENOMEM);
    deco_ctx_free(ctx);
    assert_true(n < 100000);
  }
  /* The loop must have failed every allocation the scenario makes. */
  assert_true(n > min_allocs);
  deco_coo_clear(&f.A);
  deco_coo_clear(&f.B);
  deco_coo_clear(&f.C);
  deco_coo_clear(&f.D);
  deco_ctx_free(fctx);
}

static void test_model_constructors(void **state) {
  (void)state;
  fail_loop(MODEL, 100);
}

static void test_poly_arithmetic(void **state) {
  (void)state;
  fail_loop(POLY, 20);
}

static void test_system_from_coo(void **state) {
  (void)state;
  fail_loop(COO, 10);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_model_constructors),
      cmocka_unit_test(test_poly_arithmetic),
      cmocka_unit_test(test_system_from_coo),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
