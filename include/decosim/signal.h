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
#include "decosim/model.h"

#ifdef __cplusplus
extern "C" {
#endif

enum deco_side { DECO_SIDE_LEFT = 0, DECO_SIDE_RIGHT = 1 };

typedef struct deco_signal deco_signal;

/* Constructors; arguments must be finite (DECO_EVALUE otherwise).  t0 and
 * width: pulse width > 0; a step or ramp with t0 <= 0 has no breakpoint at
 * t0 > 0 but still starts at t0 (value 0 before).  Each allocates one object
 * that the caller owns (deco_signal_free, or hand it to deco_env_set).
 *   step(amp, t0):         amp for t >= t0, else 0.
 *   ramp(slope, t0):       slope (t - t0) for t >= t0, else 0.
 *   sine(amp, f, phase):   amp sin(2 pi f t + phase).
 *   pulse(amp, t0, width): amp on [t0, t0 + width), else 0 (breakpoints at
 *                          both edges; t0 + width must differ from t0).
 *   impulse(area, t0):     area times a Dirac delta at t0; t0 >= 0 (DECO_EVALUE
 *                          for a negative t0).  Its value is 0 everywhere and
 *                          it has no exosystem: its whole effect is the jump
 *                          x(t0+) = x(t0-) + B[:, j] area of the state of the
 *                          system it drives as input j (deco_env_jump).  t0 > 0
 *                          is a breakpoint; t0 = 0 acts on the initial state;
 *                          a sample at t0 is taken after the jump (from the
 *                          right, as for a step). */
deco_signal *deco_signal_step(deco_ctx *ctx, double amp, double t0);
deco_signal *deco_signal_ramp(deco_ctx *ctx, double slope, double t0);
deco_signal *deco_signal_sine(deco_ctx *ctx, double amp, double freq_hz, double phase_rad);
deco_signal *deco_signal_pulse(deco_ctx *ctx, double amp, double t0, double width);
deco_signal *deco_signal_impulse(deco_ctx *ctx, double area, double t0);
/* 1 when sig is an impulse, with its area and time in *area and *t0 (each
 * may be NULL); else 0 (also for NULL). */
int deco_signal_impulse_of(const deco_signal *sig, double *area, double *t0);
/* Piecewise linear through (t[i], v[i]), t strictly increasing, n >= 1;
 * constant before the first and after the last point; every point is a
 * breakpoint.  Copies.  DECO_EVALUE for non-finite, non-increasing or
 * overflowing (slope) data. */
deco_signal *deco_signal_table(deco_ctx *ctx, const double *t, const double *v, size_t n);
/* Read a table from CSV: optional header row, first column time, value in the
 * second column or in the one whose header is column (NULL: second).  Errors
 * (missing file, bad number, non-increasing time, unknown column, ragged row)
 * are raised at path:line:col with a note at `from` (the model line).
 * Details: the first row is a header when its first cell is not a number;
 * cells may be quoted as in RFC 4180 ("" for a quote) and are trimmed of
 * blanks; a header cell "name [unit]" (decosim's own CSV header) also matches
 * column = "name"; CRLF line ends, a UTF-8 byte-order mark and blank lines at
 * the end are accepted, a blank line between rows is not.  Codes: DECO_EIO
 * for a file that cannot be opened or read (raised at `from`, the message
 * "cannot open table file 'x.csv': No such file or directory"), DECO_EMODEL
 * for bad content, DECO_EVALUE for a non-finite number, DECO_ELIMIT for more
 * than 10 million rows or a file over 1 GiB.  Allocates the signal. */
deco_signal *deco_signal_table_read(deco_ctx *ctx, const char *path, const char *column,
                                    deco_loc from);
/* NULL is a no-op. */
void deco_signal_free(deco_signal *sig);

double deco_signal_value(const deco_signal *sig, double t, int side);
/* Breakpoints in (0, inf), sorted, unique; the array is owned by the signal. */
size_t deco_signal_breakpoints(const deco_signal *sig, const double **bp);
/* Dimension of the exosystem (1 for step and pulse, 2 for ramp, sine, table,
 * 0 for an impulse, whose value is 0 between its jumps). */
int deco_signal_exo_dim(const deco_signal *sig);
/* S (k-by-k column-major), c (k) and z0 (k) of the piece starting at tb.
 * tb may be any time: z0 is then the exosystem state at tb of the piece that
 * contains tb from the right (so z0 is the exact state at tb, and
 * c' z0 = deco_signal_value(sig, tb, DECO_SIDE_RIGHT)).  Does not allocate.
 *   step, pulse: S = 0, c = amp, z0 = 1 while the signal is on, else 0.
 *   ramp:  w = (1, t - t0), w2' = w1, c = (0, slope); zero before t0.
 *   sine:  w = (sin, cos)(omega t + phase), w1' = omega w2, w2' = -omega w1,
 *          c = (amp, 0).
 *   table: w = (value, slope of the piece), w1' = w2, c = (1, 0); the slope
 *          is 0 before the first and after the last point.
 *   impulse: nothing is written (dimension 0).
 * S and c are the same on every piece of a signal; only z0 changes. */
void deco_signal_exo(const deco_signal *sig, double tb, double *S, double *c, double *z0);

/* ---- The environment: one signal per model input, same indices ---- */

typedef struct deco_env deco_env;

/* An environment for ninputs inputs, none set yet.  NULL on failure. */
deco_env *deco_env_alloc(deco_ctx *ctx, int ninputs);
/* Frees the environment and its signals; NULL is a no-op. */
void deco_env_free(deco_env *env);
/* Takes ownership of sig (also on failure).  sig may be NULL, the result of a
 * constructor that failed: the status is then the context's error if there
 * is one (so deco_env_set(ctx, env, i, deco_signal_step(ctx, ...)) reports the
 * constructor's error), else DECO_EINVAL. */
int deco_env_set(deco_ctx *ctx, deco_env *env, int i, deco_signal *sig);
int deco_env_ninputs(const deco_env *env);
const deco_signal *deco_env_signal(const deco_env *env, int i);
/* True when every input has a signal. */
int deco_env_complete(const deco_env *env);
/* u[i] = value of input i at t from the given side (0 for an input without a
 * signal).  Does not allocate. */
void deco_env_eval(const deco_env *env, double t, int side, double *u);
/* Every breakpoint of every signal in (t0, t1), merged, sorted, unique.
 * Allocates *bp (caller frees with deco_free); *n its length.  When there is
 * none, *bp is NULL and *n is 0. */
int deco_env_breakpoints(deco_ctx *ctx, const deco_env *env, double t0, double t1,
                         double **bp, size_t *n);
/* Total exosystem dimension (sum over inputs). */
int deco_env_exo_dim(const deco_env *env);
/* ---- Impulses: the jumps of the state ----
 * Every walk of the driver and the exact reference apply the jumps through
 * these two functions, so that every method, precision and backend adds the
 * same doubles.  t is compared exactly: the walks land on the breakpoint
 * itself (the double t0), and at the start on t = 0. */
/* The number of inputs whose impulse acts at exactly t.  Does not allocate. */
int deco_env_jumps_at(const deco_env *env, double t);
/* The jump of rows [first, first + n) of the state of sys (env drives its
 * inputs, same indices) at t: dx[i] = sum, over the entries of row first + i
 * of B in column order whose input j has an impulse at exactly t, of
 * B(first + i, j) area_j.  dx has n entries (caller's); every one is
 * written (0 for rows that no impulse reaches).  Returns the number of
 * impulses at t.  Does not allocate. */
int deco_env_jump(const deco_env *env, const deco_system *sys, double t, size_t first, size_t n,
                  double *dx);
/* Before a run of sys over [0, t_end] (t_end <= 0: not known, nothing is
 * warned about it): DECO_EMODEL, at the input's place (deco_env_name), for
 * an impulse with a direct feed-through to an output (a nonzero entry of
 * D's column j), whose response would contain a Dirac delta: "impulse r
 * reaches output y through a direct feed-through (D = 2): its response
 * would contain a Dirac delta"; a warning for an impulse at t0 > t_end,
 * which the run never reaches (one at t0 = t_end is in the last sample,
 * from the right).  DECO_OK otherwise.  Allocates only the warning's
 * record (deco_ctx_warn). */
int deco_env_check_impulses(deco_ctx *ctx, const deco_env *env, const deco_system *sys,
                            double t_end);
/* Name input i for messages: copies name (NULL: unnamed, "input 3"); at is
 * where its signal is written (borrowed: at.file must outlive env; NOLOC:
 * no place).  DECO_OK, DECO_EINVAL for i out of range, DECO_ENOMEM. */
int deco_env_name(deco_ctx *ctx, deco_env *env, int i, const char *name, deco_loc at);
/* Before a run at the fixed step h: warn, at the input's place, about each
 * sine whose frequency f has f h > 0.5 (fewer than two steps per period),
 * "sine u at 1e300 Hz is not resolved by h = 0.001: ...".  h <= 0 (an exact
 * or adaptive run, whose steps are not h) checks nothing.  Returns the number
 * of sines warned about (so that a later divergence need not be blamed on
 * the stable step).  Only warns; does not allocate. */
int deco_env_check_resolution(deco_ctx *ctx, const deco_env *env, double h);

#ifdef __cplusplus
}
#endif
#endif
