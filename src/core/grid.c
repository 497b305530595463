/* The output grid: t_k = k dt_out as a product, and t_end always last. */
#include "decosim/core.h"

#include <math.h>

size_t deco_grid_count(double t_end, double dt_out) {
  double r = t_end / dt_out;
  double k = nearbyint(r);
  /* Never 0 intervals: t_end = 6 with dt_out = 1e300 (a ratio of 6e-300,
   * "within 1e-9 of 0") gave one sample, and the run none of its span. */
  if (k >= 1.0 && fabs(r - k) <= 1e-9 * k) return (size_t)k + 1;
  return (size_t)ceil(r) + 1;
}

double deco_grid_time(size_t k, size_t count, double t_end, double dt_out) {
  if (k + 1 >= count) return t_end;
  return (double)k * dt_out;
}

double deco_grid_step(double dt_out, double h) {
  double q = dt_out / h, m = nearbyint(q);
  if (!(m >= 1.0 && fabs(q - m) <= 1e-9 * m)) m = ceil(q) < 1.0 ? 1.0 : ceil(q);
  return dt_out / m;
}
