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
 * An exact output beyond the range of double (an unstable model over a long
 * span) is +inf in Y, from the first sample where it overflows.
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
/* As deco_exact_reference, and also the largest |x_i| of the exact state over
 * the output samples in x_peak (n entries, caller's storage; NULL: not
 * wanted), for the divergence test of a run (DESIGN section 5). */
int deco_exact_reference_peaks(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               double t_end, double dt_out, double *Y, double *x_end,
                               double *x_peak);

/* ---- Poles, zeros and stability (poles.c) ----
 *
 * Dense: matrices up to DECO_DENSE_MAX; above that the caller says the dense
 * analysis is skipped (an iterative eigensolver is a later issue). */

/* A complex number: a pole or a zero. */
typedef struct deco_root {
  double re, im;
} deco_root;

enum deco_stability { DECO_STABLE = 0, DECO_MARGINAL = 1, DECO_UNSTABLE = 2 };

/* A pole counts as on the imaginary axis when |re| <= tol, and as a pole at
 * 0 when |pole| <= tol, with tol = DECO_AXIS_RTOL * max(1, largest |pole|):
 * far above the rounding of a simple eigenvalue (a few ulps of ||A|| times
 * its condition number), far below any damping a model means. */
#define DECO_AXIS_RTOL 1e-10

/* Eigenvalues of the n-by-n column-major matrix a (not modified) by LAPACK
 * dgeev with balancing (Anderson et al., LAPACK Users' Guide, 3rd ed.).
 * ev gets n entries (caller's storage) in a canonical order: real
 * eigenvalues and conjugate pairs sorted by decreasing real part, then by
 * increasing |im|; a pair is stored with its positive imaginary part first.
 * Allocates a copy of a and the workspace (freed before return).
 * Errors: DECO_EINVAL (n < 0), DECO_ELIMIT (n > DECO_DENSE_MAX, checked before
 * allocating), DECO_EVALUE (a non-finite entry), DECO_ENOMEM, DECO_ELAPACK
 * (the QR algorithm did not converge). */
int deco_analysis_eig(deco_ctx *ctx, int n, const double *a, deco_root *ev);
/* Poles of the assembled system: the eigenvalues of A, as deco_analysis_eig
 * (n = deco_system_nstates entries).  DECO_ELIMIT above DECO_DENSE_MAX. */
int deco_analysis_poles(deco_ctx *ctx, const deco_system *sys, deco_root *poles);
/* Roots of c[0] + c[1] s + ... + c[deg] s^deg (ascending coefficients):
 * exact zeros for trailing zero coefficients c[0], c[1], ..., and the
 * eigenvalues of the companion matrix of the rest (as deco_analysis_eig).
 * Leading zero coefficients (c[deg] == 0) are dropped first.  roots has deg
 * entries (caller's storage); returns the number of roots (>= 0), or a
 * negative status (DECO_ELIMIT above DECO_DENSE_MAX, DECO_EVALUE when every
 * coefficient is 0 or one is not finite, ...).  Allocates inside the call. */
int deco_analysis_roots(deco_ctx *ctx, const double *c, int deg, deco_root *roots);
/* tol for these poles (see DECO_AXIS_RTOL).  Does not allocate. */
double deco_analysis_axis_tol(const deco_root *poles, size_t n);
/* DECO_UNSTABLE when a pole has re > tol, else DECO_MARGINAL when one has
 * |re| <= tol (on the imaginary axis, 0 included), else DECO_STABLE; tol from
 * deco_analysis_axis_tol.  No poles: stable. */
int deco_analysis_stability(const deco_root *poles, size_t n);
/* "stable", "marginal", "unstable". */
const char *deco_analysis_stability_name(int stability);
/* Zeros and poles of block b of m when it is a tf or zpk block, from its
 * transfer function as stored (deco_model_block_tf, no cancellation):
 * poles are the roots of the denominator, zeros those of the numerator
 * d a(s) + b(s).  zeros and poles have deco_model_block_nstates(m, b) entries
 * each (caller's storage); *nz and *np get the counts.  Returns DECO_OK,
 * DECO_EINVAL when the block is not a tf or zpk block, or an error of
 * deco_analysis_roots.  A numerator that is identically 0 has no zeros. */
int deco_analysis_block_roots(deco_ctx *ctx, const deco_model *m, int b, deco_root *zeros,
                              int *nz, deco_root *poles, int *np);

/* ---- DC gains (dcgain.c) ----
 *
 * G_ij(0) = D_ij - C_i A^{-1} B_j over the states that input j reaches and
 * output i sees (structurally, through the pattern of A), so that a pole
 * elsewhere in the model does not touch this pair.  Notes, in increasing
 * precedence (an output's note is the highest over its inputs): */
enum deco_dc_note {
  DECO_DC_OK = 0,           /* a finite gain */
  DECO_DC_UNDAMPED = 1,     /* finite, but poles on the imaginary axis: no steady state */
  DECO_DC_TOO_LARGE = 2,    /* null: the subsystem is above DECO_DENSE_MAX states */
  DECO_DC_POLE_AT_ZERO = 3, /* null: an integrator (A singular) */
  DECO_DC_UNSTABLE = 4      /* null: a pole in the right half plane */
};

/* G[i * m + j] for output i and input j (p * m entries, caller's storage;
 * NaN where the gain is null) and note[i * m + j] (enum deco_dc_note).
 * Allocates inside the call.  Errors: DECO_ENOMEM, DECO_ELAPACK. */
int deco_analysis_dc_gain(deco_ctx *ctx, const deco_system *sys, double *G, int *note);
/* The text of a note ("no finite steady state: pole at 0", "unstable",
 * ...); NULL for DECO_DC_OK. */
const char *deco_analysis_dc_note_text(int note);

/* ---- Extreme poles of large systems (arpack.c) ----
 *
 * For systems above DECO_DENSE_MAX (DESIGN section 5): the eigenvalues of A
 * at the edge of the spectrum, by the implicitly restarted Arnoldi method of
 * ARPACK-NG (dnaupd), matrix-free with A's CSR product.  Not thread-safe:
 * ARPACK keeps its state in Fortran SAVE variables (no state is kept here). */

/* Extreme poles of sys (any size; meant for n > DECO_DENSE_MAX): up to nev
 * eigenvalues of largest magnitude and up to nev of largest real part of A,
 * by implicitly restarted Arnoldi (a run "LM" on A, then "LR" on A + sigma I,
 * sigma twice the largest |Ritz value| of the first run, so that both
 * stopping tests are relative to the spectral scale), merged with duplicates removed
 * (a conjugate pair is two entries; a pair that straddles the count of nev is
 * kept whole), in deco_analysis_eig's canonical order.  out has room for
 * 2 * nev + 2 entries (caller's storage); *nout gets the count.
 * Only converged Ritz values are returned: those whose Ritz estimate (the
 * residual ||A x - theta x|| of the unit Ritz vector) is at most 1e-3 times
 * the spectral scale; each such value is an exact eigenvalue of a matrix
 * within that distance of A, so the spectral radius and the rightmost real
 * part come out to a few digits even in a heavily clustered spectrum.
 * *complete = 1 when both runs met ARPACK's own tolerance (1e-10 relative)
 * for all nev values (then well separated eigenvalues are accurate to about
 * 1e-10 times their condition number); 0 means fewer values, or values only
 * to the looser test.  Basis size ncv = sqrt(2.5e9 / (100 n)) within
 * [20, 40], and at least 2 nev + 1 (40 up to 15 600 states, 20 from 62 500).
 * Bounded work: at most maxiter = 2.5e9 / (n ncv^2) restarts per run, clamped
 * to [8, 300] (a restart costs about 4 n ncv^2 flops and ncv - nev products
 * with A): on the chain benchmark (bench/gen_chain.py), where ARPACK's own
 * tolerance is never met, about 1 s per run at N = 1000 (4000 states, 300
 * restarts of 40 vectors) and 1.5 to 2 s at N = 1e5 (400 000 states, 15
 * restarts of 20 vectors), nev = 8, on one busy core.
 * Systems with n < 2 ncv states use the dense eigenvalues instead
 * (deco_analysis_poles), all exact, *complete = 1; A = 0 gives min(nev, n)
 * poles at 0, *complete = 1.
 * Deterministic: ARPACK starts from a fixed pseudo-random vector.
 * Allocates inside the call (about (ncv + 5) n doubles; freed before return).
 * Errors: DECO_EINVAL (nev outside 1 .. 100000, NULL arguments),
 * DECO_ENOMEM, DECO_ELAPACK (ARPACK error code in the message), DECO_EVALUE
 * (non-finite A). */
int deco_analysis_poles_extreme(deco_ctx *ctx, const deco_system *sys, int nev, deco_root *out,
                                size_t *nout, int *complete);
/* The largest |pole| of sys alone (the largest-magnitude run above, for 6
 * poles, without the rightmost one: about half the work), into *rho;
 * *complete as above.  DECO_ELAPACK when no Ritz value converged; other
 * errors as deco_analysis_poles_extreme. */
int deco_analysis_spectral_radius(deco_ctx *ctx, const deco_system *sys, double *rho,
                                  int *complete);

/* ---- The spectrum's segment for chebyshev (enclosure.c) ---- */

/* *center = the midpoint of the real parts and *spread half their range,
 * *halfwidth = the largest |imaginary part| (at least *spread; 1 when both
 * are 0), over the poles of sys (all up to DECO_DENSE_MAX states, the
 * extreme ones by ARPACK above) and the eigenvalues of env's exosystems
 * (env may be NULL).  Allocates inside the call.  Errors as
 * deco_analysis_poles and deco_analysis_poles_extreme. */
int deco_analysis_enclosure(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            double *center, double *halfwidth, double *spread);

/* ---- Step information (stepinfo.c) ----
 *
 * DESIGN section 4's step metrics of each output over [0, t_end], from the
 * exact response (model plus signal exosystems, as deco_exact_*) of the
 * subsystem the output sees: bracketed on a fine grid (at least 2000
 * intervals, and 32 per period of the fastest oscillation, up to 200 000),
 * then refined by bisection (levels, the band) and golden-section search
 * (the peak) on e^{M t} applied from the last breakpoint. */
#define DECO_STEPINFO_MAX 500 /* states of the output's subsystem */

typedef struct deco_step_info {
  /* 1: the output is driven by step inputs only and the fields below are its
   * metrics (each NaN where the definition gives null); 0: step_info is null
   * and why says why ("an input that drives it is not a step", ...). */
  int available;
  const char *why; /* static text, or NULL */
  double steady_state, rise_time, settling_time, overshoot_pct, peak, peak_time;
} deco_step_info;

/* info has deco_system_noutputs(sys) entries (caller's storage).  env as for
 * deco_exact_alloc; t_end > 0 and finite (DECO_EINVAL otherwise).
 * Allocates inside the call.  Errors: DECO_ENOMEM, DECO_ELAPACK, DECO_EVALUE
 * (an exponential that overflows). */
int deco_analysis_step_info(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            double t_end, deco_step_info *info);

#ifdef __cplusplus
}
#endif
#endif
