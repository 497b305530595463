/* deco_format_shortest (src/core/dtoa.cc) against glibc: each text reads
 * back as its double, glibc's %.{n-1}e of it does not (no shorter text
 * would), and in fixed notation it is glibc's %.{n}g, on 2 million random
 * bit patterns (every exponent, subnormals included), values of the shape a
 * run writes (sines and exponentials over many decades), and the edges of
 * %g's layout: zero and minus zero, the switch between fixed and exponent
 * notation at 1e-5/1e-4 and 1e16/1e17, powers of ten and their neighbours,
 * the extremes of the double range, integers with trailing zeros; and the
 * decimal grid's time stamps. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/core.h"

static int mismatches;
static int shortest_ok(double v);

static void same(double v) {
  if (!shortest_ok(v) && mismatches++ < 10)
    fprintf(stderr, "shortest of %.17g is wrong\n", v);
}

/* xorshift64*: a fixed sequence, so a failure reproduces. */
static uint64_t next(uint64_t *s) {
  *s ^= *s >> 12;
  *s ^= *s << 25;
  *s ^= *s >> 27;
  return *s * 2685821657736338717ull;
}

static void test_edges(void **state) {
  (void)state;
  mismatches = 0;
  const double edges[] = {0.0,     -0.0,     1.0,      -1.0,    0.1,     0.5,     2.5,
                          1e-5,    1e-4,     9.9999999999999991e-5,    0.0001,  1e16,
                          1e17,    9.9999999999999998e16,            123456789012345678.0,
                          1e22,    1e23,     DBL_MAX,  -DBL_MAX, DBL_MIN, DBL_TRUE_MIN,
                          100.0,   1000000.0, 31.0111, -15.6818, -0.122481, 0.0685814,
                          5e-324,  2.2250738585072009e-308, 1.7976931348623157e308,
                          0.30000000000000004, 1.0 / 3.0, 2.0 / 3.0, 123.456, 1e100,
                          1e-100,  4.35,     0.001,    1e-3 * 7, 25.0};
  for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
    same(edges[i]);
    same(nextafter(edges[i], INFINITY));
    same(nextafter(edges[i], -INFINITY));
  }
  for (int e = -330; e <= 310; e++) {
    double p = pow(10.0, e);
    same(p);
    same(nextafter(p, 0.0));
    same(nextafter(p, INFINITY));
    same(-p);
  }
  for (long k = 0; k < 100000; k++) same((double)k * 1e-3); /* a time column */
  assert_int_equal(mismatches, 0);
  /* Non-finite values (never written by a run) are glibc's. */
  char a[DECO_SHORTEST_MAX];
  deco_format_shortest(INFINITY, a);
  assert_string_equal(a, "inf");
  deco_format_shortest(-INFINITY, a);
  assert_string_equal(a, "-inf");
}

static void test_random_bits(void **state) {
  (void)state;
  mismatches = 0;
  uint64_t s = 0x9e3779b97f4a7c15ull;
  for (int i = 0; i < 2000000; i++) {
    uint64_t u = next(&s);
    double v;
    memcpy(&v, &u, sizeof v);
    if (isnan(v)) continue; /* the sign of a NaN is printf's business */
    same(v);
  }
  assert_int_equal(mismatches, 0);
}

static void test_run_values(void **state) {
  (void)state;
  mismatches = 0;
  for (int i = 0; i < 1000000; i++) {
    double t = 1e-3 * i;
    same(31.0 * (1.0 - exp(-0.23 * t) * cos(0.11 * t)));
    same(sin(7.9 * t) * exp(-0.34 * t) * pow(10.0, (i % 40) - 20));
  }
  assert_int_equal(mismatches, 0);
}

/* deco_format_shortest: reads back as v, with no fewer digits possible (v
 * printed to one digit less by glibc does not read back), and the same text
 * as glibc's %.{digits}g where both use fixed notation. */
static int shortest_ok(double v) {
  char a[DECO_SHORTEST_MAX], b[64];
  deco_format_shortest(v, a);
  if (strtod(a, NULL) != v) {
    fprintf(stderr, "shortest %s does not read back as %.17g\n", a, v);
    return 0;
  }
  /* Its significant digits. */
  int nd = 0, lead = 1;
  for (const char *p = a; *p && *p != 'e'; p++) {
    if (*p < '0' || *p > '9') continue;
    if (lead && *p == '0') continue;
    lead = 0;
    nd++;
  }
  /* Trailing zeros of an integer are not significant. */
  if (!strchr(a, '.') && !strchr(a, 'e'))
    for (const char *p = a + strlen(a) - 1; p > a && *p == '0' && nd > 1; p--) nd--;
  if (nd > 1) {
    snprintf(b, sizeof b, "%.*e", nd - 2, v);
    if (strtod(b, NULL) == v) {
      fprintf(stderr, "shortest %s: %s has fewer digits and reads back\n", a, b);
      return 0;
    }
  }
  double m = fabs(v);
  if (m >= 1e-4 && m < 1e15) {
    snprintf(b, sizeof b, "%.*g", nd, v);
    if (strcmp(a, b) != 0 && !strchr(b, 'e')) {
      fprintf(stderr, "shortest %s, %%.%dg %s\n", a, nd, b);
      return 0;
    }
  }
  return 1;
}

static void test_shortest(void **state) {
  (void)state;
  int bad = 0;
  const double vals[] = {0.1, 0.3, 1.0 / 3.0, 31.011071419991595, -15.681761371885813, 1e-5,
                         1e16, 1e17, 123.456, 5e-324, DBL_MAX, 0.030000000000000002};
  for (size_t i = 0; i < sizeof vals / sizeof vals[0]; i++) bad += !shortest_ok(vals[i]);
  assert_int_equal(bad, 0);
  char a[DECO_SHORTEST_MAX];
  deco_format_shortest(0.1, a);
  assert_string_equal(a, "0.1");
  deco_format_shortest(1e-5, a);
  assert_string_equal(a, "1e-05");
  deco_format_shortest(-0.0, a);
  assert_string_equal(a, "-0");
  deco_format_shortest(1.5e300, a);
  assert_string_equal(a, "1.5e+300");
}

/* The grid's decimal time stamps: k x dt_out in decimal from dt_out's
 * digits, written as the shortest decimal of that product would be. */
static void test_decimal_grid(void **state) {
  (void)state;
  unsigned long long d = 0;
  int e = 0;
  char a[DECO_DECIMAL_MAX];
  assert_int_equal(deco_decimal_of(0.01, &d, &e), 0);
  assert_true(d == 1 && e == -2);
  deco_format_decimal_product(3, d, e, a);
  assert_string_equal(a, "0.03"); /* 3 * 0.01 is 0.030000000000000002 */
  deco_format_decimal_product(35, d, e, a);
  assert_string_equal(a, "0.35");
  deco_format_decimal_product(2500, d, e, a);
  assert_string_equal(a, "25");
  deco_format_decimal_product(0, d, e, a);
  assert_string_equal(a, "0");
  assert_int_equal(deco_decimal_of(1e-5, &d, &e), 0);
  deco_format_decimal_product(7, d, e, a);
  assert_string_equal(a, "7e-05");
  deco_format_decimal_product(123456789, d, e, a);
  assert_string_equal(a, "1234.56789");
  assert_int_equal(deco_decimal_of(0.001, &d, &e), 0);
  deco_format_decimal_product(123456789, d, e, a);
  assert_string_equal(a, "123456.789");
  assert_int_equal(deco_decimal_of(2.5, &d, &e), 0);
  assert_true(d == 25 && e == -1);
  deco_format_decimal_product(4, d, e, a);
  assert_string_equal(a, "10");
  assert_int_equal(deco_decimal_of(1.0 / 3.0, &d, &e), 0);
  deco_format_decimal_product(3, d, e, a);
  assert_string_equal(a, "0.9999999999999999");
  assert_int_equal(deco_decimal_of(-1.0, &d, &e), -1);
  /* Every time stamp of the aircraft's grid (dt_out 0.01) has at most 2
   * decimals and reads back within an ulp of k * 0.01. */
  assert_int_equal(deco_decimal_of(0.01, &d, &e), 0);
  for (unsigned long long k = 0; k < 2500; k++) {
    deco_format_decimal_product(k, d, e, a);
    const char *dot = strchr(a, '.');
    assert_true(!dot || strlen(dot + 1) <= 2);
    double t = strtod(a, NULL), p = (double)k * 0.01;
    assert_true(t == p || nextafter(t, p) == p);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_edges),
      cmocka_unit_test(test_random_bits),
      cmocka_unit_test(test_run_values),
      cmocka_unit_test(test_shortest),
      cmocka_unit_test(test_decimal_grid),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
