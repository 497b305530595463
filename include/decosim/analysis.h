/* decosim analysis: the exact solution of model plus environment.
 *
 * Between two breakpoints every built-in signal is the output of a small
 * linear exosystem (signal.h), so model and signals form one homogeneous
 * system z' = M z with z = [x; w], M = [[A, B Cw], [0, S]] (dense,
 * n + k states), and z(t) = e^{M (t - t0)} z(t0).  At each breakpoint the
 * exosystem state w is set anew from the signal's next piece; x carries over.
 *
 * This is dense: a system with more than DECO_DENSE_MAX states (model plus
 * exosystems) is refused with DECO_ELIMIT, and the caller falls back to an
 * estimate. */
#ifndef DECOSIM_ANALYSIS_H
#define DECOSIM_ANALYSIS_H

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/signal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define DECO_DENSE_MAX 2000

typedef struct deco_exact deco_exact;

/* Build M for sys driven by env.  Borrows sys and env (they must outlive the
 * object).  Allocates every workspace it will need. */
deco_exact *deco_exact_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env);
void deco_exact_free(deco_exact *ex);
/* n + k: the augmented dimension. */
int deco_exact_dim(const deco_exact *ex);
/* E = e^{M h}, dim-by-dim column-major (caller's storage).  Does not allocate. */
int deco_exact_expm(deco_ctx *ctx, deco_exact *ex, double h, double *E);
/* The exosystem state at time t from the right (k entries): the piece that
 * contains t starts at the last breakpoint tb <= t (or 0), w = e^{S (t - tb)}
 * w0(tb).  Does not allocate. */
int deco_exact_exo_at(deco_ctx *ctx, deco_exact *ex, double t, double *w);

/* The exact outputs on the output grid of (t_end, dt_out): Y[k * p + i] for
 * sample k and output i (p = deco_system_noutputs), y = C x + D u(t_k) with u
 * from the right.  Also the exact state at t_end in x_end (n entries) when not
 * NULL.  Allocates only inside the call (workspace freed before return). */
int deco_exact_reference(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                         double t_end, double dt_out, double *Y, double *x_end);

#ifdef __cplusplus
}
#endif
#endif
