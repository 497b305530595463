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
 * object).  Allocates every workspace it will need.  env may be NULL when sys
 * has no inputs; otherwise it must have one signal per input (DECO_EINVAL).
 * DECO_ELIMIT when n + k > DECO_DENSE_MAX (checked before allocating). */
deco_exact *deco_exact_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env);
/* NULL is a no-op. */
void deco_exact_free(deco_exact *ex);
/* n + k: the augmented dimension. */
int deco_exact_dim(const deco_exact *ex);
/* E = e^{M h}, dim-by-dim column-major (caller's storage).  Does not allocate. */
int deco_exact_expm(deco_ctx *ctx, deco_exact *ex, double h, double *E);
/* The exosystem state at time t from the right (k entries): the piece that
 * contains t starts at the last breakpoint tb <= t (or 0), w = e^{S (t - tb)}
 * w0(tb).  Evaluated in closed form (deco_signal_exo at t), which is that
 * value without the rounding of an exponential.  Does not allocate. */
int deco_exact_exo_at(deco_ctx *ctx, deco_exact *ex, double t, double *w);

/* The exact outputs on the output grid of (t_end, dt_out): Y[k * p + i] for
 * sample k and output i (p = deco_system_noutputs), y = C x + D u(t_k) with u
 * from the right.  Also the exact state at t_end in x_end (n entries) when not
 * NULL.  Allocates only inside the call (workspace freed before return).
 * Y has deco_grid_count(t_end, dt_out) * p entries (caller's storage).
 * Accuracy: up to 256 augmented states e^{M dt_out} and the propagation are
 * in long double, which keeps the result at the round-off of the outputs
 * (aircraft: 2.3e-16 relative to each output's peak over 2501 samples);
 * larger systems use double exponentials (errors of a few ulps per output
 * step, which accumulate over the slowest time constant).  Cost: one
 * exponential for dt_out plus two per breakpoint in (0, t_end), each O(dim^3),
 * and O(dim^2) per output interval.  Memory: about 12 dim^2 doubles (18 up to
 * 256 states). */
int deco_exact_reference(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                         double t_end, double dt_out, double *Y, double *x_end);

#ifdef __cplusplus
}
#endif
#endif
