/* Shared test helpers.  Include after <setjmp.h>, <stdarg.h>, <stddef.h> and
 * <cmocka.h>.  Debian 12's cmocka 1.1.5 has no assert_double_equal and
 * assert_float_equal casts to float, so doubles go through assert_close. */
#ifndef DECO_TESTUTIL_H
#define DECO_TESTUTIL_H

#include <math.h>
#include <stdio.h>

/* |a - b| <= atol + rtol |b|, with a message naming both values. */
#define assert_close(a, b, rtol, atol)                                              \
  do {                                                                              \
    double a_ = (a), b_ = (b);                                                      \
    if (!(fabs(a_ - b_) <= (atol) + (rtol)*fabs(b_))) {                             \
      print_error("%s = %.17g, expected %s = %.17g (rtol %g, atol %g)\n", #a, a_,   \
                  #b, b_, (double)(rtol), (double)(atol));                          \
      fail();                                                                       \
    }                                                                               \
  } while (0)

#endif
