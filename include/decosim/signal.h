/* decosim environment: the input signals that drive a model, their
 * breakpoints, and the exosystem that generates each one between breakpoints.
 *
 * Signals are right-continuous.  deco_signal_value(sig, t, DECO_SIDE_RIGHT) is
 * the value at t (the value just after a breakpoint), DECO_SIDE_LEFT the limit
 * from below (the value just before).  Away from breakpoints both agree.
 *
 * Exosystem: on [tb, next breakpoint) every built-in signal is u(t) = c' z(t)
 * with z' = S z, z(tb) = z0; deco_signal_exo gives S, c and z0 for the piece
 * that starts at tb (tb = 0 or a breakpoint).  This makes model plus signals one
 * homogeneous linear system for the exact reference. */
#ifndef DECOSIM_SIGNAL_H
#define DECOSIM_SIGNAL_H

#include <stddef.h>
#include "decosim/core.h"

#ifdef __cplusplus
extern "C" {
#endif

enum deco_side { DECO_SIDE_LEFT = 0, DECO_SIDE_RIGHT = 1 };

typedef struct deco_signal deco_signal;

/* Constructors; arguments must be finite (DECO_EVALUE otherwise).  t0 and
 * width: pulse width > 0; a step or ramp with t0 <= 0 has no breakpoint at
 * t0 > 0 but still starts at t0 (value 0 before). */
deco_signal *deco_signal_step(deco_ctx *ctx, double amp, double t0);
deco_signal *deco_signal_ramp(deco_ctx *ctx, double slope, double t0);
deco_signal *deco_signal_sine(deco_ctx *ctx, double amp, double freq_hz, double phase_rad);
deco_signal *deco_signal_pulse(deco_ctx *ctx, double amp, double t0, double width);
/* Piecewise linear through (t[i], v[i]), t strictly increasing, n >= 1;
 * constant before the first and after the last point; every point is a
 * breakpoint.  Copies. */
deco_signal *deco_signal_table(deco_ctx *ctx, const double *t, const double *v, size_t n);
/* Read a table from CSV: optional header row, first column time, value in the
 * second column or in the one whose header is column (NULL: second).  Errors
 * (missing file, bad number, non-increasing time, unknown column, ragged row)
 * are raised at path:line:col with a note at `from` (the model line). */
deco_signal *deco_signal_table_read(deco_ctx *ctx, const char *path, const char *column,
                                    deco_loc from);
void deco_signal_free(deco_signal *sig);

double deco_signal_value(const deco_signal *sig, double t, int side);
/* Breakpoints in (0, inf), sorted, unique; the array is owned by the signal. */
size_t deco_signal_breakpoints(const deco_signal *sig, const double **bp);
/* Dimension of the exosystem (1 for step and pulse, 2 for ramp, sine, table). */
int deco_signal_exo_dim(const deco_signal *sig);
/* S (k-by-k column-major), c (k) and z0 (k) of the piece starting at tb. */
void deco_signal_exo(const deco_signal *sig, double tb, double *S, double *c, double *z0);

/* ---- The environment: one signal per model input, same indices ---- */

typedef struct deco_env deco_env;

deco_env *deco_env_alloc(deco_ctx *ctx, int ninputs);
void deco_env_free(deco_env *env);
/* Takes ownership of sig (also on failure). */
int deco_env_set(deco_ctx *ctx, deco_env *env, int i, deco_signal *sig);
int deco_env_ninputs(const deco_env *env);
const deco_signal *deco_env_signal(const deco_env *env, int i);
/* True when every input has a signal. */
int deco_env_complete(const deco_env *env);
/* u[i] = value of input i at t from the given side.  Does not allocate. */
void deco_env_eval(const deco_env *env, double t, int side, double *u);
/* Every breakpoint of every signal in (t0, t1), merged, sorted, unique.
 * Allocates *bp (caller frees with deco_free); *n its length. */
int deco_env_breakpoints(deco_ctx *ctx, const deco_env *env, double t0, double t1,
                         double **bp, size_t *n);
/* Total exosystem dimension (sum over inputs). */
int deco_env_exo_dim(const deco_env *env);

#ifdef __cplusplus
}
#endif
#endif
