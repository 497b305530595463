/* Polynomial and rational arithmetic against expansions done by hand. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <string.h>

#include "decosim/poly.h"
#include "testutil.h"

static const deco_loc here = {"m.deco", 3, 7};

/* p = c[0] + c[1] s + ... + c[deg] s^deg. */
static deco_poly make(deco_ctx *ctx, int deg, const double *c) {
  deco_poly p;
  p.deg = deg;
  p.c = deco_alloc(ctx, (size_t)deg + 1, sizeof(double));
  assert_non_null(p.c);
  memcpy(p.c, c, ((size_t)deg + 1) * sizeof(double));
  return p;
}

static void expect(const deco_poly *p, int deg, const double *c) {
  assert_int_equal(p->deg, deg);
  for (int i = 0; i <= deg; i++)
    assert_close(p->c[i], c[i], 1e-15, 0.0);
}

static deco_ratfn rat(deco_ctx *ctx, int nd, const double *n, int dd, const double *d) {
  deco_ratfn r;
  r.num = make(ctx, nd, n);
  r.den = make(ctx, dd, d);
  return r;
}

static void test_mul_add_sub(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_poly a = make(ctx, 1, (double[]){1, 1}), b = make(ctx, 1, (double[]){2, 1}), r, q;
  /* (s + 1)(s + 2) = s^2 + 3 s + 2 */
  assert_int_equal(deco_poly_mul(ctx, here, &r, &a, &b), DECO_OK);
  expect(&r, 2, (double[]){2, 3, 1});
  assert_close(deco_poly_eval(&r, 2.0), 12.0, 0, 0);
  /* (s^2 + 3 s + 2) - (s^2 + s) = 2 s + 2: the leading term cancels and is trimmed */
  deco_poly c = make(ctx, 2, (double[]){0, 1, 1});
  assert_int_equal(deco_poly_sub(ctx, here, &q, &r, &c), DECO_OK);
  expect(&q, 1, (double[]){2, 2});
  deco_poly_clear(&q);
  /* a - a is the zero polynomial: degree 0, c[0] = 0 */
  assert_int_equal(deco_poly_sub(ctx, here, &q, &a, &a), DECO_OK);
  assert_true(deco_poly_is_zero(&q));
  assert_int_equal(q.deg, 0);
  deco_poly_clear(&q);
  /* The output may be an operand: r = r + a = s^2 + 4 s + 3 */
  assert_int_equal(deco_poly_add(ctx, here, &r, &r, &a), DECO_OK);
  expect(&r, 2, (double[]){3, 4, 1});
  assert_int_equal(deco_poly_scale(ctx, here, &r, &r, -2.0), DECO_OK);
  expect(&r, 2, (double[]){-6, -8, -2});
  /* The aircraft's A12 numerator, expanded by hand:
   * -0.11 (9.81 s + 620.973) - 0.42 (-9.81 s - 10.0062) = 3.0411 s - 64.104426 */
  deco_poly p1 = make(ctx, 1, (double[]){620.973, 9.81}),
            p2 = make(ctx, 1, (double[]){-10.0062, -9.81});
  deco_poly t1, t2, t3;
  assert_int_equal(deco_poly_scale(ctx, here, &t1, &p1, -0.11), DECO_OK);
  assert_int_equal(deco_poly_scale(ctx, here, &t2, &p2, 0.42), DECO_OK);
  assert_int_equal(deco_poly_sub(ctx, here, &t3, &t1, &t2), DECO_OK);
  assert_int_equal(t3.deg, 1);
  assert_close(t3.c[0], -64.104426, 1e-14, 0);
  assert_close(t3.c[1], 3.0411, 1e-14, 0);
  deco_poly *all[] = {&a, &b, &r, &c, &p1, &p2, &t1, &t2, &t3};
  for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
    deco_poly_clear(all[i]);
  deco_ctx_free(ctx);
}

static void test_degree_limit(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_poly s, p600, r = {0, NULL};
  deco_ratfn rs, rr;
  assert_int_equal(deco_poly_s(ctx, &s), DECO_OK);
  assert_int_equal(deco_ratfn_s(ctx, &rs), DECO_OK);
  assert_int_equal(deco_ratfn_pow(ctx, here, &rr, &rs, 600), DECO_OK);
  assert_int_equal(rr.num.deg, 600);
  assert_int_equal(deco_poly_copy(ctx, &p600, &rr.num), DECO_OK);
  /* s^600 s^600 has degree 1200: refused before any storage is taken */
  long before = deco_ctx_alloc_count(ctx);
  assert_int_equal(deco_poly_mul(ctx, here, &r, &p600, &p600), DECO_ELIMIT);
  assert_int_equal(deco_ctx_alloc_count(ctx), before);
  assert_null(r.c);
  assert_string_equal(deco_ctx_message(ctx), "polynomial degree 1200 exceeds the limit of 1000");
  assert_int_equal(deco_ctx_loc(ctx).line, 3);
  assert_int_equal(deco_ctx_loc(ctx).col, 7);
  deco_ratfn_clear(&rr);
  /* (s^2)^501 = s^1002: also found before computing */
  deco_ratfn s2;
  assert_int_equal(deco_ratfn_pow(ctx, here, &s2, &rs, 2), DECO_OK);
  before = deco_ctx_alloc_count(ctx);
  assert_int_equal(deco_ratfn_pow(ctx, here, &rr, &s2, 501), DECO_ELIMIT);
  assert_int_equal(deco_ctx_alloc_count(ctx), before);
  assert_int_equal(deco_ratfn_pow(ctx, here, &rr, &rs, 1001), DECO_ELIMIT);
  assert_int_equal(deco_ratfn_pow(ctx, here, &rr, &rs, -1), DECO_EINVAL);
  /* exactly 1000 is allowed */
  assert_int_equal(deco_ratfn_pow(ctx, here, &rr, &rs, 1000), DECO_OK);
  assert_int_equal(rr.num.deg, 1000);
  assert_close(rr.num.c[1000], 1.0, 0, 0);
  assert_close(rr.num.c[999], 0.0, 0, 0);
  deco_ratfn_clear(&rr);
  deco_ratfn_clear(&s2);
  deco_ratfn_clear(&rs);
  deco_poly_clear(&s);
  deco_poly_clear(&p600);
  deco_ctx_free(ctx);
}

static void test_not_finite(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_poly a = make(ctx, 1, (double[]){0, 1e300}), r = {0, NULL};
  assert_int_equal(deco_poly_scale(ctx, here, &r, &a, 1e300), DECO_EVALUE);
  assert_null(r.c);
  assert_int_equal(deco_poly_mul(ctx, here, &r, &a, &a), DECO_EVALUE);
  assert_int_equal(deco_ctx_loc(ctx).col, 7);
  /* On failure an output that is also an operand keeps its value. */
  assert_int_equal(deco_poly_mul(ctx, here, &a, &a, &a), DECO_EVALUE);
  expect(&a, 1, (double[]){0, 1e300});
  assert_int_equal(deco_poly_const(ctx, &r, NAN), DECO_EVALUE);
  assert_int_equal(deco_poly_const(ctx, &r, INFINITY), DECO_EVALUE);
  deco_poly_clear(&a);
  deco_ctx_free(ctx);
}

static void test_ratfn_uncancelled(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* 1/(s+1) + 1/(s+1) = (2 s + 2)/(s^2 + 2 s + 1), as MATLAB's tf gives it */
  deco_ratfn a = rat(ctx, 0, (double[]){1}, 1, (double[]){1, 1}), r;
  assert_int_equal(deco_ratfn_add(ctx, here, &r, &a, &a), DECO_OK);
  expect(&r.num, 1, (double[]){2, 2});
  expect(&r.den, 2, (double[]){1, 2, 1});
  deco_ratfn_clear(&r);
  /* 1/(s+1) - 1/(s+1) = 0/(s^2 + 2 s + 1): nothing cancels */
  assert_int_equal(deco_ratfn_sub(ctx, here, &r, &a, &a), DECO_OK);
  assert_true(deco_poly_is_zero(&r.num));
  expect(&r.den, 2, (double[]){1, 2, 1});
  deco_ratfn_clear(&r);
  /* (1/(s+1))^2 = 1/(s^2 + 2 s + 1); (1/(s+1))^0 = 1 */
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &a, 2), DECO_OK);
  expect(&r.num, 0, (double[]){1});
  expect(&r.den, 2, (double[]){1, 2, 1});
  deco_ratfn_clear(&r);
  double v = 0;
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &a, 0), DECO_OK);
  assert_true(deco_ratfn_is_const(&r, &v));
  assert_close(v, 1.0, 0, 0);
  deco_ratfn_clear(&r);
  /* s/(s+1) * (s+1)/s = (s^2 + s)/(s^2 + s) */
  deco_ratfn b = rat(ctx, 1, (double[]){0, 1}, 1, (double[]){1, 1});
  deco_ratfn c = rat(ctx, 1, (double[]){1, 1}, 1, (double[]){0, 1});
  assert_int_equal(deco_ratfn_mul(ctx, here, &r, &b, &c), DECO_OK);
  expect(&r.num, 2, (double[]){0, 1, 1});
  expect(&r.den, 2, (double[]){0, 1, 1});
  assert_false(deco_ratfn_is_const(&r, &v));
  deco_ratfn_clear(&r);
  /* (s/(s+1)) / (s/(s+1)) = (s^2 + s)/(s^2 + s) */
  assert_int_equal(deco_ratfn_div(ctx, here, &r, &b, &b), DECO_OK);
  expect(&r.num, 2, (double[]){0, 1, 1});
  expect(&r.den, 2, (double[]){0, 1, 1});
  deco_ratfn_clear(&r);
  assert_int_equal(deco_ratfn_neg(ctx, here, &r, &b), DECO_OK);
  expect(&r.num, 1, (double[]){0, -1});
  expect(&r.den, 1, (double[]){1, 1});
  deco_ratfn_clear(&r);
  deco_ratfn_clear(&a);
  deco_ratfn_clear(&b);
  deco_ratfn_clear(&c);
  deco_ctx_free(ctx);
}

static void test_ratfn_constant_den(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_ratfn s, two, r, t;
  assert_int_equal(deco_ratfn_s(ctx, &s), DECO_OK);
  assert_int_equal(deco_ratfn_const(ctx, &two, 2.0), DECO_OK);
  /* s/1 + 2/1 = (s + 2)/1: polynomials stay polynomials */
  assert_int_equal(deco_ratfn_add(ctx, here, &r, &s, &two), DECO_OK);
  expect(&r.num, 1, (double[]){2, 1});
  expect(&r.den, 0, (double[]){1});
  /* (s + 2) * (s + 2) = s^2 + 4 s + 4 over 1 */
  assert_int_equal(deco_ratfn_mul(ctx, here, &t, &r, &r), DECO_OK);
  expect(&t.num, 2, (double[]){4, 4, 1});
  expect(&t.den, 0, (double[]){1});
  deco_ratfn_clear(&t);
  deco_ratfn_clear(&r);
  /* s/2 + 1/2 = (s + 1)/2: an equal constant denominator is kept */
  deco_ratfn h = rat(ctx, 1, (double[]){0, 1}, 0, (double[]){2});
  deco_ratfn g = rat(ctx, 0, (double[]){1}, 0, (double[]){2});
  assert_int_equal(deco_ratfn_add(ctx, here, &r, &h, &g), DECO_OK);
  expect(&r.num, 1, (double[]){1, 1});
  expect(&r.den, 0, (double[]){2});
  deco_ratfn_clear(&r);
  /* s/2 + 1/3 = (3 s + 2)/6 */
  deco_ratfn k = rat(ctx, 0, (double[]){1}, 0, (double[]){3});
  assert_int_equal(deco_ratfn_add(ctx, here, &r, &h, &k), DECO_OK);
  expect(&r.num, 1, (double[]){2, 3});
  expect(&r.den, 0, (double[]){6});
  deco_ratfn_clear(&r);
  /* 1/(s+1) + 2 = (1 + 2 (s + 1))/(s + 1) = (2 s + 3)/(s + 1): the constant
   * denominator does not multiply the other up */
  deco_ratfn a = rat(ctx, 0, (double[]){1}, 1, (double[]){1, 1});
  assert_int_equal(deco_ratfn_add(ctx, here, &r, &a, &two), DECO_OK);
  expect(&r.num, 1, (double[]){3, 2});
  expect(&r.den, 1, (double[]){1, 1});
  deco_ratfn_clear(&r);
  deco_ratfn *all[] = {&s, &two, &h, &g, &k, &a};
  for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
    deco_ratfn_clear(all[i]);
  deco_ctx_free(ctx);
}

static void test_ratfn_errors(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  deco_ratfn zero, one, r;
  assert_int_equal(deco_ratfn_const(ctx, &zero, 0.0), DECO_OK);
  assert_int_equal(deco_ratfn_const(ctx, &one, 1.0), DECO_OK);
  assert_int_equal(deco_ratfn_div(ctx, here, &r, &one, &zero), DECO_EVALUE);
  assert_string_equal(deco_ctx_message(ctx), "division by zero");
  assert_int_equal(deco_ctx_loc(ctx).line, 3);
  assert_null(r.num.c);
  assert_null(r.den.c);
  deco_ratfn_clear(&r); /* safe after a failure */
  /* A denominator that underflows to zero: 1/(1e-200 s) * 1/1e-200 */
  deco_ratfn a = rat(ctx, 0, (double[]){1}, 1, (double[]){0, 1e-200});
  deco_ratfn b = rat(ctx, 0, (double[]){1}, 0, (double[]){1e-200});
  assert_int_equal(deco_ratfn_mul(ctx, here, &r, &a, &b), DECO_EVALUE);
  assert_null(r.den.c);
  /* An overflowing numerator */
  deco_ratfn big = rat(ctx, 1, (double[]){1e300, 1e300}, 0, (double[]){1});
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &big, 2), DECO_EVALUE);
  assert_null(r.num.c);
  assert_int_equal(deco_ratfn_const(ctx, &r, INFINITY), DECO_EVALUE);
  deco_ratfn *all[] = {&zero, &one, &a, &b, &big};
  for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
    deco_ratfn_clear(all[i]);
  deco_ctx_free(ctx);
}

static void test_pow_squaring(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* (s + 1)^5 = s^5 + 5 s^4 + 10 s^3 + 10 s^2 + 5 s + 1 (binomial) and
   * (s + 1)^7 over the constant 2^7 = 128 */
  deco_ratfn a = rat(ctx, 1, (double[]){1, 1}, 0, (double[]){2}), r;
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &a, 5), DECO_OK);
  expect(&r.num, 5, (double[]){1, 5, 10, 10, 5, 1});
  expect(&r.den, 0, (double[]){32});
  deco_ratfn_clear(&r);
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &a, 7), DECO_OK);
  expect(&r.num, 7, (double[]){1, 7, 21, 35, 35, 21, 7, 1});
  expect(&r.den, 0, (double[]){128});
  deco_ratfn_clear(&r);
  assert_int_equal(deco_ratfn_pow(ctx, here, &r, &a, 1), DECO_OK);
  expect(&r.num, 1, (double[]){1, 1});
  deco_ratfn_clear(&r);
  deco_ratfn_clear(&a);
  /* copy is deep */
  deco_ratfn c;
  assert_int_equal(deco_ratfn_s(ctx, &a), DECO_OK);
  assert_int_equal(deco_ratfn_copy(ctx, &c, &a), DECO_OK);
  assert_ptr_not_equal(c.num.c, a.num.c);
  expect(&c.num, 1, (double[]){0, 1});
  deco_ratfn_clear(&a);
  deco_ratfn_clear(&c);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_mul_add_sub),        cmocka_unit_test(test_degree_limit),
      cmocka_unit_test(test_not_finite),         cmocka_unit_test(test_ratfn_uncancelled),
      cmocka_unit_test(test_ratfn_constant_den), cmocka_unit_test(test_ratfn_errors),
      cmocka_unit_test(test_pow_squaring),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
