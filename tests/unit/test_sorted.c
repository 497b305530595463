/* deco_sorted_find (src/core/sorted.c) against a linear scan, on every key
 * around every entry of increasing arrays of 0 to 9 entries. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include "decosim/core.h"

/* The last i with v[i] <= key, 0 when none. */
static size_t scan(const size_t *v, size_t n, size_t key) {
  size_t last = 0;
  for (size_t i = 0; i < n; i++)
    if (v[i] <= key) last = i;
  return last;
}

static void test_against_scan(void **state) {
  (void)state;
  const size_t v[9] = {2, 3, 7, 8, 20, 21, 22, 40, 100};
  for (size_t n = 0; n <= 9; n++)
    for (size_t key = 0; key <= 101; key++)
      assert_int_equal(deco_sorted_find(v, n, key), scan(v, n, key));
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_against_scan)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
