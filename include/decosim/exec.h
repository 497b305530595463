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

/* "serial" (always), later "openmp", "mpi", "hybrid"; NULL when unknown or
 * not built. */
const deco_backend_type *deco_backend_type_lookup(const char *name);
const char *deco_backend_type_name(const deco_backend_type *t);

/* Set up a backend over sys (borrowed).  Allocates all it needs. */
deco_backend *deco_backend_alloc(deco_ctx *ctx, const deco_backend_type *t,
                                 const deco_system *sys);
void deco_backend_free(deco_backend *b);
/* The products this backend computes, for deco_drive.  Borrowed. */
const deco_rhs *deco_backend_rhs(const deco_backend *b);
int deco_backend_workers(const deco_backend *b);

#ifdef __cplusplus
}
#endif
#endif
