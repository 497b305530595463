/* The step-size cache of the implicit and exact steppers.  A run takes the
 * usual step almost always and a few shortened ones near output times and
 * breakpoints, so the factorisation (or exponential) of the usual step is
 * kept for good, the shortened ones used most often are kept beside it, and
 * every other step size is recomputed into one scratch slot.  The counting is
 * a small least-frequently-used policy: a scratch entry that has been used
 * more often than the least used kept entry is promoted by swapping roles, so
 * nothing is ever copied and nothing is allocated after set-up. */
#include "integrate/stepper_impl.h"

#include <string.h>

/* The memory all slots of one stepper may take together; the usual slot and
 * the scratch are always there, whatever their size. */
#define HCACHE_BUDGET ((size_t)512 << 20)

int deco_hcache_slots(size_t slot_bytes) {
  size_t k = slot_bytes > 0 ? HCACHE_BUDGET / slot_bytes : DECO_HCACHE_MAX;
  if (k < 2) k = 2;
  if (k > DECO_HCACHE_MAX) k = DECO_HCACHE_MAX;
  return (int)k;
}

void deco_hcache_init(deco_hcache *c, int nslots, double h_usual) {
  memset(c, 0, sizeof *c);
  if (nslots < 2) nslots = 2;
  if (nslots > DECO_HCACHE_MAX) nslots = DECO_HCACHE_MAX;
  c->nroles = nslots;
  for (int r = 0; r < nslots; r++) c->role[r].phys = r;
  c->role[0].h = h_usual;
}

/* Promote the scratch entry over the least used kept one when it is used more. */
static int promote(deco_hcache *c) {
  int scratch = c->nroles - 1, rmin = -1;
  for (int r = 1; r < scratch; r++)
    if (rmin < 0 || c->role[r].uses < c->role[rmin].uses) rmin = r;
  if (rmin < 0 || c->role[scratch].uses <= c->role[rmin].uses) return scratch;
  int phys = c->role[scratch].phys;
  double h = c->role[scratch].h;
  long uses = c->role[scratch].uses;
  c->role[scratch] = c->role[rmin];
  c->role[rmin].phys = phys;
  c->role[rmin].h = h;
  c->role[rmin].uses = uses;
  c->role[rmin].valid = 1;
  return rmin;
}

int deco_hcache_find(deco_hcache *c, double h, int *fresh) {
  int scratch = c->nroles - 1;
  *fresh = 0;
  for (int r = 0; r < c->nroles; r++) {
    if (!c->role[r].valid || c->role[r].h != h) continue;
    c->role[r].uses++;
    if (r == scratch) r = promote(c);
    return c->role[r].phys;
  }
  int r = scratch;
  if (h == c->role[0].h) {
    r = 0;
  } else {
    for (int q = 1; q < scratch; q++)
      if (!c->role[q].valid) {
        r = q;
        break;
      }
  }
  c->role[r].h = h;
  c->role[r].uses = 1;
  c->role[r].valid = 1;
  *fresh = 1;
  return c->role[r].phys;
}

void deco_hcache_drop(deco_hcache *c, int phys) {
  for (int r = 0; r < c->nroles; r++)
    if (c->role[r].phys == phys) c->role[r].valid = 0;
}
