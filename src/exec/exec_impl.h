/* Internal: the backend ops table.  Each computing environment fills one. */
#ifndef DECO_EXEC_IMPL_H
#define DECO_EXEC_IMPL_H

#include "decosim/exec.h"

struct deco_backend_type {
  const char *name;
  /* Build the backend's state over sys; returns NULL with the error in ctx. */
  void *(*alloc)(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *opts);
  void (*free)(void *self);
  /* The products for the driver (borrowed from self). */
  const deco_rhs *(*rhs)(const void *self);
  int (*workers)(const void *self);
  /* Optional: runs deco_drive's contract where this backend computes
   * (other processes); NULL: deco_drive here with rhs(). */
  int (*drive)(void *self, deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
               const deco_env *env, const deco_drive_opts *opts, deco_sample_fn sample,
               void *user, deco_drive_stats *stats);
};

struct deco_backend {
  const deco_backend_type *type;
  void *self;
};

extern const deco_backend_type deco_backend_serial;
extern const deco_backend_type deco_backend_openmp;
#ifdef DECO_HAVE_MPI
extern const deco_backend_type deco_backend_mpi;
extern const deco_backend_type deco_backend_hybrid;
#endif

/* One BLAS thread (OpenBLAS's pthreads build), for every backend that runs
 * threads of its own (backend.c). */
/* The fewest states worth a thread of their own (backend.c). */
size_t deco_omp_min_states(void);

#endif
