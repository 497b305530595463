/* Internal to src/experiment: a second run whose samples a first one
 * consumes as they come (companion.c). */
#ifndef DECO_EXPERIMENT_IMPL_H
#define DECO_EXPERIMENT_IMPL_H

#include "decosim/core.h"
#include "decosim/experiment.h"
#include "decosim/integrate.h"
#include "decosim/model.h"
#include <stddef.h>

/* A companion is a run (the estimate reference, the double run beside a
 * single one) that produces p outputs per sample, k = 0, 1, ..., in order,
 * for a main run that reads them in the same order.  Its samples pass
 * through a buffer of chunk samples, so memory stays O(chunk p) for any
 * number of samples.
 *
 * The companion's run goes on a thread of its own, and the two threads take
 * turns: the main run waits while the companion fills the buffer, the
 * companion waits while the main run reads it, so exactly one thread runs
 * at any time.  Both use one context (errors, warnings, allocation counts,
 * the watch) as a single thread would, in a fixed order, and each run's
 * bits are those of the same run made alone. */
typedef struct deco_companion deco_companion;

/* The companion's work, called once on its thread: runs and hands every
 * sample to deco_companion_put(c, ...); returns its status. */
typedef int (*deco_companion_body)(void *arg, deco_companion *c);

/* Starts the thread (which waits for the first read; all signals are
 * blocked in it, so that the program's own threads take them).  body and
 * arg are borrowed and must outlive the companion.  NULL on failure
 * (DECO_ENOMEM, also when no thread can be started). */
deco_companion *deco_companion_alloc(deco_ctx *ctx, int p, size_t chunk, deco_companion_body body,
                                     void *arg);
/* On the main thread: *y gets the p outputs of sample k (valid until the
 * next call), which must be the sample after the last one read or in the
 * same chunk.  Lets the companion run (in phase DECO_PHASE_REFERENCE) when
 * k is past the buffer.  Returns DECO_OK, the companion's failure (its
 * error in the context), or DECO_EINVAL when it ended before sample k. */
int deco_companion_get(deco_companion *c, size_t k, const double **y);
/* On the companion's thread: sample k (the next one) with outputs y.
 * Waits while the buffer is full and the main run reads it.  Returns
 * DECO_OK, or DECO_EINTERRUPT without raising when the companion is being
 * freed (its run then unwinds). */
int deco_companion_put(deco_companion *c, size_t k, const double *y);
/* After the main run: lets the companion's run end and returns its
 * status (DECO_OK, or its failure with the error in the context). */
int deco_companion_finish(deco_companion *c);
/* Stops the companion's run if it is still going (it unwinds on its
 * thread while this one waits), joins the thread and frees.  NULL is a
 * no-op. */
void deco_companion_free(deco_companion *c);

/* The spectral radius of the macro-step map of coupling = jacobi for the
 * run's method and settings on the jacobi system jsys (coupling.c): *H
 * gets the macro step the run takes (a whole number of regular steps h_eff
 * for the fixed walks), *dense 1 when rho comes from Phi's eigenvalues, 0
 * when from ARPACK on the map.  Errors as the runs'. */
int deco_coupling_radius(deco_ctx *ctx, const deco_system *jsys, const deco_jacobi_map *jm,
                         const deco_stepper_type *type, const deco_settings *s, double h_eff,
                         double *rho, int *dense, double *H);

#endif
