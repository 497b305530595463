/* Internal: the backend ops table.  Each computing environment fills one. */
#ifndef DECO_EXEC_IMPL_H
#define DECO_EXEC_IMPL_H

#include "decosim/exec.h"

struct deco_backend_type {
  const char *name;
  /* Build the backend's state over sys; returns NULL with the error in ctx. */
  void *(*alloc)(deco_ctx *ctx, const deco_system *sys);
  void (*free)(void *self);
  /* The products for the driver (borrowed from self). */
  const deco_rhs *(*rhs)(const void *self);
  int (*workers)(const void *self);
};

struct deco_backend {
  const deco_backend_type *type;
  void *self;
};

extern const deco_backend_type deco_backend_serial;

#endif
