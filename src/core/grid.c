/* The output grid: t_k = k dt_out as a product, and t_end always last. */
#include "decosim/core.h"

#include <math.h>

size_t deco_grid_count(double t_end, double dt_out) {
  double r = t_end / dt_out;
  double k = nearbyint(r);
  if (fabs(r - k) <= 1e-9 * (k > 1.0 ? k : 1.0)) return (size_t)k + 1;
  return (size_t)ceil(r) + 1;
}

double deco_grid_time(size_t k, size_t count, double t_end, double dt_out) {
  if (k + 1 >= count) return t_end;
  return (double)k * dt_out;
}
