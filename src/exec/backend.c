/* The backend registry: known at compile time, chosen at run time (as
 * libsoundio does); serial is always built and is the reference. */
#include "exec_impl.h"

#include <stdlib.h>
#include <string.h>

static const deco_backend_type *const registry[] = {
    &deco_backend_serial,
    &deco_backend_openmp,
#ifdef DECO_HAVE_MPI
    &deco_backend_mpi,
    &deco_backend_hybrid,
#endif
};

const deco_backend_type *const *deco_backend_types(int *n) {
  if (n) *n = (int)(sizeof registry / sizeof registry[0]);
  return registry;
}

/* The fewest states worth a thread of their own, by default.  A region
 * costs a few microseconds (more when the cores are busy: the aircraft's 16
 * states took 7.5 s on 2 threads of a loaded machine, 0.02 s on one), and a
 * state about a nanosecond of a product.  DECOSIM_OMP_MIN_STATES overrides
 * it (0: thread every loop, as the tests do to compare the bits). */
#define OMP_MIN_STATES 1024

size_t deco_omp_min_states(void) {
  const char *e = getenv("DECOSIM_OMP_MIN_STATES");
  if (!e || !*e) return OMP_MIN_STATES;
  char *end = NULL;
  unsigned long long v = strtoull(e, &end, 10);
  return end && *end == '\0' ? (size_t)v : OMP_MIN_STATES;
}

const deco_backend_type *deco_backend_type_lookup(const char *name) {
  if (!name) return NULL;
  for (size_t i = 0; i < sizeof registry / sizeof registry[0]; i++)
    if (strcmp(registry[i]->name, name) == 0) return registry[i];
  return NULL;
}

const char *deco_backend_type_name(const deco_backend_type *t) { return t->name; }

deco_backend *deco_backend_alloc(deco_ctx *ctx, const deco_backend_type *t,
                                 const deco_system *sys, const deco_backend_opts *opts) {
  if (!t) {
    DECO_RAISE(ctx, DECO_EINVAL, "no backend type");
    return NULL;
  }
  if (!t->alloc || !t->free || !t->rhs || !t->workers) {
    DECO_RAISE(ctx, DECO_EINVAL, "backend ops table is incomplete");
    return NULL;
  }
  deco_backend *b = deco_alloc(ctx, 1, sizeof *b);
  if (!b) return NULL;
  b->type = t;
  b->self = t->alloc(ctx, sys, opts);
  if (!b->self) {
    deco_free(b);
    return NULL;
  }
  return b;
}

void deco_backend_free(deco_backend *b) {
  if (!b) return;
  b->type->free(b->self);
  deco_free(b);
}

const deco_rhs *deco_backend_rhs(const deco_backend *b) { return b->type->rhs(b->self); }

int deco_backend_workers(const deco_backend *b) { return b->type->workers(b->self); }

int deco_backend_drive(deco_ctx *ctx, const deco_backend *b, const deco_stepper_type *type,
                       const deco_system *sys, const deco_env *env, const deco_drive_opts *opts,
                       deco_sample_fn sample, void *user, deco_drive_stats *stats) {
  if (b->type->drive)
    return b->type->drive(b->self, ctx, type, sys, env, opts, sample, user, stats);
  return deco_drive(ctx, type, sys, env, deco_backend_rhs(b), opts, sample, user, stats);
}
