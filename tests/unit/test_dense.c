/* Dense LU (LAPACK) and the fixed-order products. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <string.h>

#include "testutil.h"

#include "decosim/dense.h"

/* A = [[4 -2 1], [-2 4 -2], [1 -2 4]] with x = [1 2 3] gives b = A x = [3 0 9]. */
static const double A3[9] = {4, -2, 1, -2, 4, -2, 1, -2, 4};

static void test_lu_solves(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double lu[9];
  int ipiv[3];
  for (int i = 0; i < 9; i++)
    lu[i] = A3[i];
  assert_int_equal(deco_lu_factor(ctx, 3, lu, ipiv), DECO_OK);
  /* two right-hand sides: x1 = [1 2 3], x2 = [-1 0 0.5] */
  double x[6] = {1, 2, 3, -1, 0, 0.5}, b[6];
  deco_gemm(3, 2, 3, A3, x, b);
  assert_close(b[0], 3.0, 0, 1e-15);
  assert_close(b[1], 0.0, 0, 1e-15);
  assert_close(b[2], 9.0, 0, 1e-15);
  deco_lu_solve(3, lu, ipiv, b, 2);
  for (int i = 0; i < 6; i++)
    assert_close(b[i], x[i], 1e-14, 1e-15);
  deco_ctx_free(ctx);
}

static void test_lu_pivots(void **state) {
  (void)state;
  /* A zero leading entry needs a row exchange: [[0 1], [1 0]] x = [2 3]. */
  deco_ctx *ctx = deco_ctx_alloc();
  double a[4] = {0, 1, 1, 0}, b[2] = {2, 3};
  int ipiv[2];
  assert_int_equal(deco_lu_factor(ctx, 2, a, ipiv), DECO_OK);
  deco_lu_solve(2, a, ipiv, b, 1);
  assert_close(b[0], 3.0, 0, 0);
  assert_close(b[1], 2.0, 0, 0);
  deco_ctx_free(ctx);
}

static void test_lu_singular(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  double a[4] = {1, 2, 2, 4}; /* rank one */
  int ipiv[2];
  assert_int_equal(deco_lu_factor(ctx, 2, a, ipiv), DECO_ELAPACK);
  assert_int_equal(deco_ctx_status(ctx), DECO_ELAPACK);
  assert_non_null(strstr(deco_ctx_message(ctx), "singular"));
  assert_non_null(strstr(deco_ctx_message(ctx), "U(2,2)"));
  deco_ctx_free(ctx);
}

static void test_lu_empty(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  assert_int_equal(deco_lu_factor(ctx, 0, NULL, NULL), DECO_OK);
  deco_lu_solve(0, NULL, NULL, NULL, 1);
  assert_int_equal(deco_lu_factor(ctx, -1, NULL, NULL), DECO_EINVAL);
  deco_ctx_free(ctx);
}

static void test_gemm_rectangular(void **state) {
  (void)state;
  /* a = [[1 2 3], [4 5 6]] (2x3), b = [[1 0], [0 1], [1 1]] (3x2):
   * a b = [[4 5], [10 11]]. */
  double a[6] = {1, 4, 2, 5, 3, 6}, b[6] = {1, 0, 1, 0, 1, 1}, c[4];
  deco_gemm(2, 2, 3, a, b, c);
  assert_close(c[0], 4, 0, 0);
  assert_close(c[1], 10, 0, 0);
  assert_close(c[2], 5, 0, 0);
  assert_close(c[3], 11, 0, 0);
  double x[3] = {1, -1, 2}, y[2];
  deco_gemv(2, 3, a, x, y);
  assert_close(y[0], 5, 0, 0);  /* 1 - 2 + 6 */
  assert_close(y[1], 11, 0, 0); /* 4 - 5 + 12 */
}

static void test_gemm_order_is_fixed(void **state) {
  (void)state;
  /* The sum is accumulated over p in increasing order: (1e16 + 1) - 1e16 is 0
   * in double, so c = 0, whereas the order 1 + (1e16 - 1e16) would give 1. */
  double a[3] = {1e16, 1, -1e16}, b[3] = {1, 1, 1}, c[1];
  deco_gemm(1, 1, 3, a, b, c);
  assert_close(c[0], 0.0, 0, 0);
  double y[1];
  deco_gemv(1, 3, a, b, y);
  assert_close(y[0], 0.0, 0, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lu_solves),        cmocka_unit_test(test_lu_pivots),
      cmocka_unit_test(test_lu_singular),      cmocka_unit_test(test_lu_empty),
      cmocka_unit_test(test_gemm_rectangular), cmocka_unit_test(test_gemm_order_is_fixed),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
