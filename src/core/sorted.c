/* Searching sorted index arrays (core.h, deco_sorted_find). */
#include "decosim/core.h"

size_t deco_sorted_find(const size_t *v, size_t n, size_t key) {
  size_t a = 0, z = n;
  while (z - a > 1) {
    size_t m = a + (z - a) / 2;
    if (v[m] <= key) a = m;
    else z = m;
  }
  return a;
}
