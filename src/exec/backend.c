/* The backend registry: known at compile time, chosen at run time (as
 * libsoundio does); serial is always built and is the reference. */
#include "exec_impl.h"

#include <string.h>

static const deco_backend_type *const registry[] = {
    &deco_backend_serial,
};

const deco_backend_type *deco_backend_type_lookup(const char *name) {
  if (!name) return NULL;
  for (size_t i = 0; i < sizeof registry / sizeof registry[0]; i++)
    if (strcmp(registry[i]->name, name) == 0) return registry[i];
  return NULL;
}

const char *deco_backend_type_name(const deco_backend_type *t) { return t->name; }

deco_backend *deco_backend_alloc(deco_ctx *ctx, const deco_backend_type *t,
                                 const deco_system *sys) {
  if (!t || !t->alloc || !t->free || !t->rhs || !t->workers) {
    DECO_RAISE(ctx, DECO_EINVAL, "backend ops table is incomplete");
    return NULL;
  }
  deco_backend *b = deco_alloc(ctx, 1, sizeof *b);
  if (!b) return NULL;
  b->type = t;
  b->self = t->alloc(ctx, sys);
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
