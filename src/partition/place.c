/* Placement of subsystems on workers: contiguous runs that minimise the
 * largest run's load (the linear partition problem, "painter's partition").
 *
 * Runs must be contiguous so that a worker's states are one index range of
 * the subsystem-ordered vector.  With that restriction the optimum L* is
 * the least L for which a greedy pass (fill each run while it stays within
 * L) needs at most `workers` runs; L* lies between the largest load and the
 * total, and a binary search over that integer range finds it in
 * O(nsub log(total)) (Frederickson 1991 gives a linear algorithm; this is
 * fast enough for the millions of subsystems decosim allows).  At most
 * `workers` runs within L* become exactly `workers` by the same greedy pass
 * told to stop a run early whenever the items left would not give every
 * later worker one: a single item never exceeds L*, so the forced runs stay
 * within it. */
#include "partition/partition_impl.h"

/* Whether loads fit in `workers` runs of at most limit each. */
static int fits(const size_t *load, int nsub, int workers, size_t limit) {
  int runs = 1;
  size_t sum = 0;
  for (int i = 0; i < nsub; i++) {
    if (sum + load[i] > limit) {
      if (++runs > workers)
        return 0;
      sum = 0;
    }
    sum += load[i];
  }
  return 1;
}

/* The runs within limit, exactly `workers` of them, earlier ones filled
 * first. */
static void cut(const size_t *load, int nsub, int workers, size_t limit, int *first) {
  int i = 0;
  first[0] = 0;
  for (int w = 0; w < workers; w++) {
    size_t sum = load[i++]; /* every run gets at least one item */
    int later = workers - w - 1;
    while (i < nsub && nsub - i > later && (w == workers - 1 || sum + load[i] <= limit))
      sum += load[i++];
    first[w + 1] = i;
  }
}

int deco_partition_place(deco_ctx *ctx, const size_t *load, int nsub, int workers, int *first) {
  if (workers < 1 || nsub < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "cannot place %d subsystems on %d workers", nsub, workers);
  if (nsub == 0) {
    /* A system without states: nothing to place, every run empty. */
    for (int w = 0; w <= workers; w++)
      first[w] = 0;
    return DECO_OK;
  }
  if (workers > nsub)
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "%d worker%s but only %d subsystem%s; use at most %d, or split a block "
                      "into more subsystems (decompose BLOCK into N)",
                      workers, workers == 1 ? "" : "s", nsub, nsub == 1 ? "" : "s", nsub);
  size_t lo = 0, hi = 0;
  for (int i = 0; i < nsub; i++) {
    lo = load[i] > lo ? load[i] : lo;
    hi += load[i];
  }
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (fits(load, nsub, workers, mid))
      hi = mid;
    else
      lo = mid + 1;
  }
  cut(load, nsub, workers, lo, first);
  return DECO_OK;
}
