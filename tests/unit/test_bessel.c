/* The Bessel sequence of the chebyshev method (src/integrate/chebyshev.c,
 * deco_bessel_j_seq) against mpmath: the values below are
 *   /usr/bin/python3 -c "import mpmath as mp; mp.mp.dps = 30; print(mp.besselj(k, x))"
 * for each (x, k), to 20 digits.  Absolute agreement to 1e-15 where |J| is
 * O(1), and relative to 1e-12 in the tail (far below the terms chebyshev
 * cuts). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <math.h>

#include "integrate/stepper_impl.h"
#include "testutil.h"

typedef struct bessel_case {
  double x;
  int k;
  double j;
} bessel_case;

static const bessel_case cases[] = {
    {1, 0, 0.76519768655796655145},      {1, 1, 0.44005058574493351596},
    {1, 2, 0.11490348493190048047},      {1, 3, 0.019563353982668405919},
    {10, 0, -0.2459357644513483352},     {10, 5, -0.23406152818679364044},
    {10, 20, 0.000011513369247813397783}, {79.5, 0, -0.088146348629108516397},
    {79.5, 50, -0.072167486433966157369}, {79.5, 79, 0.11517625643398402684},
    {79.5, 120, 1.1646333841104337461e-13}, {0.001, 0, 0.999999750000015625},
    {0.001, 1, 0.00049999993750000261457}, {0.001, 2, 1.2499998958333366406e-7},
    {250, 0, -0.026053373425204233664},   {250, 100, 0.04089958980654091626},
    {250, 249, 0.081300987026839380201},  {250, 300, 2.6464484999761608706e-11},
};

static void test_values(void **state) {
  (void)state;
  double j[400];
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    deco_bessel_j_seq(cases[c].x, 320, j);
    double got = j[cases[c].k], want = cases[c].j;
    if (!(fabs(got - want) <= 1e-15 + 1e-12 * fabs(want)))
      print_error("J_%d(%g) = %.17g, want %.17g\n", cases[c].k, cases[c].x, got, want);
    assert_true(fabs(got - want) <= 1e-15 + 1e-12 * fabs(want));
  }
}

/* x = 0: J_0 = 1, every other 0; and the normalisation identity
 * J_0 + 2 sum J_2k = 1 at a large argument. */
static void test_edges(void **state) {
  (void)state;
  double j[400];
  deco_bessel_j_seq(0.0, 10, j);
  assert_true(j[0] == 1.0);
  for (int k = 1; k <= 10; k++) assert_true(j[k] == 0.0);
  deco_bessel_j_seq(150.0, 399, j);
  double sum = j[0];
  for (int k = 2; k <= 398; k += 2) sum += 2.0 * j[k];
  assert_close(sum, 1.0, 0.0, 1e-14);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_values),
      cmocka_unit_test(test_edges),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
