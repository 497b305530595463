/* Unit tests of the stepper tables: the registry, the Butcher tableaux (the
 * order conditions up to order 5, from the rooted trees of Butcher's theory,
 * Hairer, Norsett & Wanner, Solving ODEs I, II.2 Table 2.2), the dopri5
 * embedded pair and dense output, and the step-size cache policy. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <math.h>
#include <string.h>

#include "testutil.h"
#include "integrate/stepper_impl.h"

#define MAXS DECO_RK_MAX_STAGES

typedef struct tab {
  int s;
  const double *a, *b, *c;
} tab;

/* y = A v. */
static void amul(const tab *t, const double *v, double *y) {
  for (int i = 0; i < t->s; i++) {
    y[i] = 0.0;
    for (int j = 0; j < t->s; j++) y[i] += t->a[i * t->s + j] * v[j];
  }
}

static double bdot(const tab *t, const double *w, const double *v) {
  double acc = 0.0;
  for (int i = 0; i < t->s; i++) acc += w[i] * v[i];
  return acc;
}

/* The 17 order conditions of the trees with up to 5 vertices: for each tree,
 * the elementary weight sum b' Phi and its required value 1/gamma.  Returns
 * the count, fills ord[] with each tree's order. */
static int conditions(const tab *t, const double *w, double *lhs, double *rhs, int *ord) {
  int s = t->s, m = 0;
  double one[MAXS], c[MAXS], c2[MAXS], c3[MAXS], c4[MAXS], ac[MAXS], ac2[MAXS], ac3[MAXS];
  double a2c[MAXS], a3c[MAXS], a2c2[MAXS], v[MAXS], av[MAXS];
  for (int i = 0; i < s; i++) {
    one[i] = 1.0;
    c[i] = t->c[i];
    c2[i] = c[i] * c[i];
    c3[i] = c2[i] * c[i];
    c4[i] = c3[i] * c[i];
  }
  amul(t, c, ac);
  amul(t, c2, ac2);
  amul(t, c3, ac3);
  amul(t, ac, a2c);
  amul(t, a2c, a3c);
  amul(t, ac2, a2c2);
#define COND(o, value, g)    \
  do {                       \
    lhs[m] = (value);        \
    rhs[m] = 1.0 / (g);      \
    ord[m++] = (o);          \
  } while (0)
  COND(1, bdot(t, w, one), 1.0);
  COND(2, bdot(t, w, c), 2.0);
  COND(3, bdot(t, w, c2), 3.0);
  COND(3, bdot(t, w, ac), 6.0);
  COND(4, bdot(t, w, c3), 4.0);
  for (int i = 0; i < s; i++) v[i] = c[i] * ac[i];
  COND(4, bdot(t, w, v), 8.0);
  COND(4, bdot(t, w, ac2), 12.0);
  COND(4, bdot(t, w, a2c), 24.0);
  COND(5, bdot(t, w, c4), 5.0);
  for (int i = 0; i < s; i++) v[i] = c2[i] * ac[i];
  COND(5, bdot(t, w, v), 10.0);
  for (int i = 0; i < s; i++) v[i] = c[i] * ac2[i];
  COND(5, bdot(t, w, v), 15.0);
  for (int i = 0; i < s; i++) v[i] = c[i] * a2c[i];
  COND(5, bdot(t, w, v), 30.0);
  for (int i = 0; i < s; i++) v[i] = ac[i] * ac[i];
  COND(5, bdot(t, w, v), 20.0);
  COND(5, bdot(t, w, ac3), 20.0);
  for (int i = 0; i < s; i++) v[i] = c[i] * ac[i];
  amul(t, v, av);
  COND(5, bdot(t, w, av), 40.0);
  COND(5, bdot(t, w, a2c2), 60.0);
  COND(5, bdot(t, w, a3c), 120.0);
#undef COND
  return m;
}

/* Order of the weights w: the largest p <= 5 whose conditions all hold. */
static int observed_order(const tab *t, const double *w) {
  double lhs[17], rhs[17];
  int ord[17];
  int m = conditions(t, w, lhs, rhs, ord), p = 5;
  for (int i = 0; i < m; i++)
    if (fabs(lhs[i] - rhs[i]) > 1e-14 && ord[i] - 1 < p) p = ord[i] - 1;
  return p;
}

static tab get_tab(const char *name) {
  const deco_stepper_type *type = deco_stepper_type_lookup(name);
  assert_non_null(type);
  tab t;
  assert_int_equal(deco_stepper_type_tableau(type, &t.s, &t.a, &t.b, &t.c), 1);
  return t;
}

static void test_registry(void **state) {
  (void)state;
  static const char *names[] = {"euler", "backward-euler", "trapezoid", "heun", "rk4",
                                "ab2",   "ab3",            "dopri5",    "exact", "taylor",
                                "chebyshev"};
  static const int orders[] = {1, 1, 2, 2, 4, 2, 3, 5, 0, 0, 0};
  int n = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  assert_int_equal(n, 11);
  for (int i = 0; i < n; i++) {
    assert_string_equal(deco_stepper_type_name(all[i]), names[i]);
    assert_ptr_equal(deco_stepper_type_lookup(names[i]), all[i]);
    assert_int_equal(deco_stepper_type_order(all[i]), orders[i]);
    unsigned f = deco_stepper_type_flags(all[i]);
    int explicit_rk = (f & DECO_STEPPER_EXPLICIT) != 0;
    assert_int_equal(deco_stepper_type_tableau(all[i], NULL, NULL, NULL, NULL), explicit_rk);
  }
  assert_null(deco_stepper_type_lookup("rk45"));
  assert_null(deco_stepper_type_lookup(NULL));
  assert_true(deco_stepper_type_flags(deco_stepper_type_lookup("trapezoid")) &
              DECO_STEPPER_IMPLICIT);
  assert_true(deco_stepper_type_flags(deco_stepper_type_lookup("ab3")) & DECO_STEPPER_MULTISTEP);
  assert_true(deco_stepper_type_flags(deco_stepper_type_lookup("dopri5")) &
              DECO_STEPPER_ADAPTIVE);
  assert_true(deco_stepper_type_flags(deco_stepper_type_lookup("exact")) & DECO_STEPPER_EXACT);
}

/* Explicit (strictly lower triangular a), consistent (c = row sums), and of
 * exactly the stated order: every condition up to it holds and one beyond it
 * fails. */
static void test_orders(void **state) {
  (void)state;
  static const char *names[] = {"euler", "heun", "rk4", "dopri5"};
  static const int orders[] = {1, 2, 4, 5};
  for (int k = 0; k < 4; k++) {
    tab t = get_tab(names[k]);
    for (int i = 0; i < t.s; i++) {
      double row = 0.0;
      for (int j = 0; j < t.s; j++) {
        if (j >= i) assert_true(t.a[i * t.s + j] == 0.0);
        row += t.a[i * t.s + j];
      }
      assert_close(row, t.c[i], 0.0, 1e-15);
    }
    assert_int_equal(observed_order(&t, t.b), orders[k]);
  }
  /* Orders beyond 5 are not enumerated; that rk4 is not of order 5 is. */
  tab t = get_tab("rk4");
  double lhs[17], rhs[17];
  int ord[17], fails = 0;
  int m = conditions(&t, t.b, lhs, rhs, ord);
  for (int i = 0; i < m; i++)
    if (ord[i] == 5 && fabs(lhs[i] - rhs[i]) > 1e-6) fails++;
  assert_true(fails > 0);
}

/* dopri5: FSAL (last row = b, c = 1, b_7 = 0), the embedded weights
 * bhat = b - e of order exactly 4, and e sums to zero. */
static void test_dopri5_pair(void **state) {
  (void)state;
  tab t = get_tab("dopri5");
  const deco_tableau *dp = &deco_tableau_dopri5;
  assert_int_equal(t.s, 7);
  assert_true(dp->fsal);
  for (int j = 0; j < 7; j++) assert_true(t.a[6 * 7 + j] == t.b[j]);
  assert_true(t.c[6] == 1.0 && t.b[6] == 0.0);
  double bhat[7], esum = 0.0;
  for (int j = 0; j < 7; j++) {
    bhat[j] = t.b[j] - dp->e[j];
    esum += dp->e[j];
  }
  assert_close(esum, 0.0, 0.0, 1e-16);
  assert_int_equal(observed_order(&t, bhat), 4);
  assert_close(bhat[0], 5179.0 / 57600.0, 1e-15, 0.0);
  assert_close(bhat[6], 1.0 / 40.0, 1e-15, 0.0);
}

/* ---- dense output on x' = lambda x ---- */

static void lin_apply(void *self, const double *x, const double *u, double *dx) {
  (void)u;
  dx[0] = *(const double *)self * x[0];
}

/* One accepted dopri5 step of size h from x = 1; the error of its dense output
 * at theta against e^{lambda theta h}. */
static double dense_error(double h, double theta, double *at0, double *at1, double *x1) {
  deco_ctx *ctx = deco_ctx_alloc();
  double lambda = -1.3;
  deco_rhs rhs = {.self = &lambda, .n = 1, .ninputs = 0, .apply = lin_apply};
  deco_field f;
  assert_int_equal(deco_field_init(ctx, &f, &rhs, NULL), DECO_OK);
  deco_stepper_setup setup = {.n = 1, .h = h, .rtol = 1e-6, .atol = 1e-9};
  const deco_stepper_type *type = &deco_stepper_dopri5;
  void *st = type->alloc(ctx, type, &setup);
  assert_non_null(st);
  double x = 1.0, xnew = 0.0, err = 0.0, out = 0.0;
  assert_int_equal(type->reset(ctx, st, &f, 0.0, &x), DECO_OK);
  deco_field_set_step(&f, 0.0, h);
  assert_int_equal(type->try_step(ctx, st, &f, 0.0, h, &x, &xnew, &err), DECO_OK);
  assert_true(err >= 0.0);
  type->accept(st, &f, &x, &xnew, h);
  type->dense(st, &f, theta, &out);
  type->dense(st, &f, 0.0, at0);
  type->dense(st, &f, 1.0, at1);
  *x1 = xnew;
  type->free(st);
  deco_field_clear(&f);
  deco_ctx_free(ctx);
  return fabs(out - exp(lambda * theta * h));
}

static void test_dense_output(void **state) {
  (void)state;
  static const double thetas[] = {0.25, 0.5, 0.8};
  for (int i = 0; i < 3; i++) {
    double a0, a1, x1;
    double e1 = dense_error(0.2, thetas[i], &a0, &a1, &x1);
    assert_close(a0, 1.0, 0.0, 1e-15);
    assert_close(a1, x1, 1e-15, 0.0);
    double e2 = dense_error(0.1, thetas[i], &a0, &a1, &x1);
    /* A continuous extension of order 4 has local error O(h^5). */
    double p = log2(e1 / e2);
    if (fabs(p - 5.0) > 0.3) print_error("theta %g: local order %g\n", thetas[i], p);
    assert_true(fabs(p - 5.0) <= 0.3);
  }
}

/* ---- the step-size cache ---- */

static void test_hcache(void **state) {
  (void)state;
  deco_hcache c;
  int fresh = 0;
  assert_int_equal(deco_hcache_slots(0), DECO_HCACHE_MAX);
  assert_int_equal(deco_hcache_slots((size_t)1 << 40), 2);
  deco_hcache_init(&c, 4, 0.1); /* usual, two kept, scratch */
  int pu = deco_hcache_find(&c, 0.1, &fresh);
  assert_int_equal(fresh, 1);
  assert_int_equal(deco_hcache_find(&c, 0.1, &fresh), pu);
  assert_int_equal(fresh, 0);
  int pa = deco_hcache_find(&c, 0.05, &fresh);
  assert_int_equal(fresh, 1);
  int pb = deco_hcache_find(&c, 0.03, &fresh);
  assert_int_equal(fresh, 1);
  assert_true(pa != pu && pb != pu && pa != pb);
  /* Both kept slots are taken: a third size goes to the scratch. */
  int ps = deco_hcache_find(&c, 0.02, &fresh);
  assert_int_equal(fresh, 1);
  assert_true(ps != pu && ps != pa && ps != pb);
  /* A fourth evicts the third from the scratch, keeping the others. */
  assert_int_equal(deco_hcache_find(&c, 0.01, &fresh), ps);
  assert_int_equal(fresh, 1);
  assert_int_equal(deco_hcache_find(&c, 0.05, &fresh), pa);
  assert_int_equal(fresh, 0);
  assert_int_equal(deco_hcache_find(&c, 0.1, &fresh), pu);
  assert_int_equal(fresh, 0);
  /* 0.01, used a second time, outranks 0.03 (used once) and is promoted:
   * 0.03 now lives in the scratch, and a new size evicts it, not 0.01. */
  assert_int_equal(deco_hcache_find(&c, 0.01, &fresh), ps);
  deco_hcache_find(&c, 0.01, &fresh);
  assert_int_equal(fresh, 0);
  deco_hcache_find(&c, 0.007, &fresh);
  assert_int_equal(fresh, 1);
  assert_int_equal(deco_hcache_find(&c, 0.01, &fresh), ps);
  assert_int_equal(fresh, 0);
  deco_hcache_find(&c, 0.03, &fresh);
  assert_int_equal(fresh, 1);
  /* A failed computation is forgotten. */
  deco_hcache_drop(&c, pu);
  deco_hcache_find(&c, 0.1, &fresh);
  assert_int_equal(fresh, 1);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_registry),    cmocka_unit_test(test_orders),
      cmocka_unit_test(test_dopri5_pair), cmocka_unit_test(test_dense_output),
      cmocka_unit_test(test_hcache),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
