/* decosim computing environments: where the subsystems run.  Each backend is
 * an ops table known at compile time and chosen at run time; serial is always
 * built and is the reference.  A backend supplies the deco_rhs products for the
 * driver; it never changes what is computed. */
#ifndef DECOSIM_EXEC_H
#define DECOSIM_EXEC_H

#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/integrate.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct deco_backend_type deco_backend_type;
typedef struct deco_backend deco_backend;

/* "serial" (always), "openmp" (always: the compiler's OpenMP), "mpi" and
 * "hybrid" (when built with MPI: ranks, and ranks of threads); NULL when
 * unknown or not built. */
const deco_backend_type *deco_backend_type_lookup(const char *name);
const char *deco_backend_type_name(const deco_backend_type *t);
/* Every backend this build has, serial first; *n gets the count (n may be
 * NULL).  The array is static. */
const deco_backend_type *const *deco_backend_types(int *n);

/* What a backend may be told.  Zero-initialise, then set what matters. */
typedef struct deco_backend_opts {
  int threads; /* openmp: threads, 0 = min(cores, subsystems); hybrid: threads per
                * computing rank, 0 = 2; serial, mpi: ignored */
  const void *comm; /* mpi, hybrid: an MPI_Comm * (NULL: MPI_COMM_WORLD) */
  /* coupling = jacobi: the nheld held states of sys (increasing indices),
   * held[i] a copy of state source[i] refreshed at every macro step
   * (deco_rhs.hold; deco_system_jacobi gives both lists).  Borrowed for the
   * backend's life.  nheld 0: none. */
  size_t nheld;
  const size_t *held, *source;
} deco_backend_opts;

/* Set up a backend over sys (borrowed: it must outlive the backend), whose
 * state groups are the subsystems; opts may be NULL (defaults).  Allocates
 * all it needs.  Errors: DECO_EINVAL (no type, an incomplete ops table,
 * negative threads, more threads than subsystems: "3 workers but only 2
 * subsystems; ..."), DECO_ENOMEM.  Returns NULL on failure. */
deco_backend *deco_backend_alloc(deco_ctx *ctx, const deco_backend_type *t,
                                 const deco_system *sys, const deco_backend_opts *opts);
void deco_backend_free(deco_backend *b);
/* The products this backend computes, for deco_drive.  Borrowed. */
const deco_rhs *deco_backend_rhs(const deco_backend *b);
/* Threads (serial: 1). */
int deco_backend_workers(const deco_backend *b);
/* deco_drive's contract (integrate.h) where the backend computes: here
 * with deco_backend_rhs for serial and openmp; for mpi, on the other
 * processes, this process gathering the samples (it must be the central
 * node, rank 0).  Call it from the thread that set the backend up. */
int deco_backend_drive(deco_ctx *ctx, const deco_backend *b, const deco_stepper_type *type,
                       const deco_system *sys, const deco_env *env, const deco_drive_opts *opts,
                       deco_sample_fn sample, void *user, deco_drive_stats *stats);

/* A computing rank of mpi or hybrid (rank > 0) serves the central node:
 * runs each job rank 0 sends with deco_drive on its slice, and returns when
 * rank 0 says the command is over, with the exit status rank 0 sent in
 * *status.  env: the model's signals (each rank evaluates its own).
 * Errors: DECO_EINVAL (not an mpi backend, or rank 0), DECO_EUNSUPPORTED
 * (built without MPI). */
int deco_backend_serve(deco_ctx *ctx, deco_backend *b, const deco_env *env, int *status);
/* Rank 0 of MPI_COMM_WORLD at the end of the command: every computing rank
 * returns from deco_backend_serve with this status.  Nothing when MPI is
 * not initialised (or not built). */
void deco_backend_release(int status);
/* A computing rank that could not set its backend up: waits for rank 0's
 * release and gives its status in *status (answering any job with a
 * failure), so that the job ends with rank 0's message and status rather
 * than with a rank lost.  DECO_EUNSUPPORTED when MPI is not running,
 * DECO_EINTERRUPT when ctx's stop flag ends the wait (as it ends
 * deco_backend_serve's). */
int deco_backend_await_release(deco_ctx *ctx, int *status);

#ifdef __cplusplus
}
#endif
#endif
