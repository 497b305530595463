/* deco_format_g17 (src/core/g17.cc) against glibc's snprintf("%.17g"), byte
 * for byte: 2 million random bit patterns (every exponent, subnormals
 * included), values of the shape a run writes (sines and exponentials over
 * many decades), and the edges of %g's layout: zero and minus zero, the
 * switch between fixed and exponent notation at 1e-5/1e-4 and 1e16/1e17,
 * powers of ten and their neighbours, the extremes of the double range,
 * integers with trailing zeros, and the non-finite values. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "decosim/core.h"

static int mismatches;

static void same(double v) {
  char a[DECO_G17_MAX], b[64];
  int n = deco_format_g17(v, a);
  int m = snprintf(b, sizeof b, "%.17g", v);
  if (n != m || strcmp(a, b) != 0) {
    if (mismatches++ < 10) fprintf(stderr, "g17 %s, printf %s\n", a, b);
  }
  assert_true((size_t)n < DECO_G17_MAX);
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
  same(INFINITY);
  same(-INFINITY);
  same(NAN);
  assert_int_equal(mismatches, 0);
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

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_edges),
      cmocka_unit_test(test_random_bits),
      cmocka_unit_test(test_run_values),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
