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
/* E = e^{M h}, dim-by-dim column-major (caller's storage).  Does not allocate.
 * It cannot poll: from 64 augmented states on it is bracketed by
 * deco_ctx_block_begin/_end. */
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
 * wanted), for the divergence test of a run (deco_experiment_run).  Y may be
 * NULL: then nothing per sample is stored, and the call needs O(dim^2)
 * memory whatever the number of samples (the first pass of a run). */
int deco_exact_reference_peaks(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               double t_end, double dt_out, double *Y, double *x_end,
                               double *x_peak);

/* The same reference as a stream, read in order a chunk at a time, so that
 * a caller holds one chunk of outputs instead of all of them.  Reading the
 * samples in chunks of any sizes gives the bits of deco_exact_reference.
 * alloc borrows sys and env (they must outlive the stream), checks t_end
 * and dt_out as deco_exact_reference does, and computes e^{M dt_out} (the
 * cost of the setup; memory as deco_exact_reference, plus n doubles with
 * peaks, plus a chunk of deco_chunk_samples outputs for deco_exact_ref_at
 * when chunked).  NULL on failure (DECO_EINVAL, DECO_ELIMIT, DECO_ENOMEM,
 * ...). */
typedef struct deco_exact_ref deco_exact_ref;
deco_exact_ref *deco_exact_ref_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                     double t_end, double dt_out, int peaks, int chunked);
/* The values a chunk of reference outputs holds, about (512 KiB), and the
 * samples of a chunk of p outputs over nt samples: DECO_CHUNK_VALUES / p,
 * at least 1, at most nt.  The aircraft's four outputs come 16384 samples
 * at a time, so a chunk's overhead (a call, a thread's turn) is far below
 * its computation. */
#define DECO_CHUNK_VALUES 65536
size_t deco_chunk_samples(size_t nt, int p);
/* The outputs of sample k (p entries, owned by r, valid until the next
 * call) of a stream allocated chunked: from its chunk, else read forward a
 * chunk at a time (in phase DECO_PHASE_REFERENCE), or, for a k behind the
 * chunk, from a rewind (a new pass; the peaks start again).  A whole
 * reference that fits in one chunk is computed once, however often it is
 * read.  Does not allocate.  Errors as deco_exact_ref_read; DECO_EINVAL
 * when not chunked or k is past the last sample. */
int deco_exact_ref_at(deco_ctx *ctx, deco_exact_ref *r, size_t k, const double **y);
/* NULL is a no-op. */
void deco_exact_ref_free(deco_exact_ref *r);
/* The number of samples, deco_grid_count(t_end, dt_out), and the index of
 * the next one to read. */
size_t deco_exact_ref_count(const deco_exact_ref *r);
size_t deco_exact_ref_position(const deco_exact_ref *r);
/* The next samples, at most max of them (fewer at the end), their outputs
 * into Y (max * p entries, caller's storage; NULL: not stored); *got (may
 * be NULL) gets how many were read.  Polls the context's watch at every
 * sample (DECO_EINTERRUPT).  Does not allocate.  Errors as
 * deco_exact_reference. */
int deco_exact_ref_read(deco_ctx *ctx, deco_exact_ref *r, size_t max, double *Y, size_t *got);
/* Back to sample 0 (the peaks too); the exponentials are kept. */
void deco_exact_ref_rewind(deco_exact_ref *r);
/* z = [x; w] at the last sample read (as many entries as deco_exact_dim
 * gives for the same system and environment; caller's storage; w from the
 * right). */
void deco_exact_ref_state(const deco_exact_ref *r, double *z);
/* The largest |x_i| over the samples read (n entries, owned by r), or NULL
 * when alloc was not asked for peaks. */
const double *deco_exact_ref_peaks(const deco_exact_ref *r);

/* ---- Poles, zeros and stability (poles.c) ----
 *
 * Dense: matrices up to DECO_DENSE_MAX; above that the extreme poles come
 * from ARPACK (deco_analysis_poles_extreme below).  Eigenvalues are found per
 * diagonal block of the block triangular form (the strongly connected
 * components of the matrix's incidence graph, deco_csr_scc, in their order):
 * a 1-by-1 block and a 2-by-2 block in real modal form [s w; -w s] exactly
 * (so every section of a cascade realisation gives back its roots), every
 * other block by LAPACK dgeevx with balancing (Anderson et al., LAPACK
 * Users' Guide, 3rd ed.).  A call that reaches LAPACK is bracketed by
 * deco_ctx_block_begin and _end (it cannot poll). */

/* A complex number: a pole or a zero. */
typedef struct deco_root {
  double re, im;
} deco_root;

enum deco_stability {
  DECO_STABLE = 0,
  DECO_MARGINAL = 1,
  DECO_UNSTABLE = 2,
  DECO_UNDETERMINED = 3 /* the error bound of a pole reaches across a class boundary */
};

/* A pole counts as on the imaginary axis when |re| <= tol, and as a pole at
 * 0 when |pole| <= tol, with tol = DECO_AXIS_RTOL * max(1, largest |pole|):
 * far above the rounding of a simple eigenvalue (a few ulps of ||A|| times
 * its condition number), far below any damping a model means. */
#define DECO_AXIS_RTOL 1e-10

/* Eigenvalues of the n-by-n column-major matrix a (not modified), by the
 * diagonal blocks of its block triangular form as above (for an irreducible
 * matrix, such as a companion matrix, that is dgeev's computation).
 * ev gets n entries (caller's storage) in a canonical order: real
 * eigenvalues and conjugate pairs sorted by decreasing real part, then by
 * increasing |im|; a pair is stored with its positive imaginary part first.
 * Allocates its nonzeros as CSR, a copy of the largest block and the
 * workspace (freed before return).
 * Errors: DECO_EINVAL (n < 0), DECO_ELIMIT (n > DECO_DENSE_MAX, checked before
 * allocating), DECO_EVALUE (a non-finite entry), DECO_ENOMEM, DECO_ELAPACK
 * (the QR algorithm did not converge). */
int deco_analysis_eig(deco_ctx *ctx, int n, const double *a, deco_root *ev);
/* Poles of the assembled system: the eigenvalues of A, as deco_analysis_eig
 * (n = deco_system_nstates entries), from A's sparse rows (nothing of size
 * n^2 unless one block is that large).  DECO_ELIMIT above DECO_DENSE_MAX
 * (checked before allocating), DECO_EVALUE for a non-finite entry. */
int deco_analysis_poles(deco_ctx *ctx, const deco_system *sys, deco_root *poles);
/* As deco_analysis_poles, and an error bound per pole: bound[i] (n entries,
 * caller's storage; NULL: not wanted) bounds, to first order, the distance
 * from poles[i] to an eigenvalue of A: eps ||A_kk|| / s_i from dgeevx's
 * reciprocal condition number s_i (RCONDE) and the 1-norm of the balanced
 * diagonal block (ABNRM), eps = DBL_EPSILON (LAPACK Users' Guide, 4.8.1.1);
 * 0 for the exact 1-by-1 and modal blocks; +inf when s_i is 0.  The bound
 * is about A as assembled: how faithfully a block's realisation represents
 * its transfer function is the realisation's matter (it warns when
 * ill-conditioned).  *anorm (may be NULL) gets the Frobenius norm of A, the
 * scale of deco_analysis_poles_accurate.  Asking for bounds costs both sets
 * of eigenvectors of each block that reaches LAPACK (about 3 k^2 doubles
 * for a block of k states, and several times the time of the eigenvalues
 * alone). */
int deco_analysis_poles_bounded(deco_ctx *ctx, const deco_system *sys, deco_root *poles,
                                double *bound, double *anorm);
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
/* As deco_analysis_stability, with each pole's real part known only to
 * within bound[i] (NULL: all 0; NaN counts as unbounded): DECO_UNSTABLE when
 * some pole is unstable over its whole interval [re - b, re + b], else
 * DECO_UNDETERMINED when some pole's interval meets two of the classes
 * (re < -tol, |re| <= tol, re > tol): a bound that crosses the imaginary
 * axis and is wider than tol, or that straddles the edge of the axis band;
 * else as deco_analysis_stability.  Does not allocate. */
int deco_analysis_stability_bounded(const deco_root *poles, const double *bound, size_t n);
/* 1 when every bound[i] <= 1e-6 max(|poles[i]|, eps anorm) (eps =
 * DBL_EPSILON, anorm from deco_analysis_poles_bounded): each pole known to
 * six digits of its size, or of the rounding of A when it is smaller; 0
 * otherwise (a NaN bound too).  A pole at or near 0 inside a larger block
 * (not an exact 1-by-1 one) is known only to about eps ||A_kk||, which
 * fails this test.  Does not allocate. */
int deco_analysis_poles_accurate(const deco_root *poles, const double *bound, size_t n,
                                 double anorm);
/* "stable", "marginal", "unstable", "undetermined". */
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

/* ---- Minimal realisations, hidden modes and zeros (slicot.c) ----
 *
 * Dense state-space systems (A n-by-n, B n-by-m, C p-by-n, D p-by-m,
 * column-major, leading dimensions n, n, p, p) through SLICOT, the library
 * of the Octave control package.  n above DECO_DENSE_MAX is DECO_ELIMIT
 * (checked before allocating).  tol <= 0 asks for SLICOT's default rank
 * tolerance (about n^2 eps times the norm of [B A], resp. of the system
 * matrix).  Each call allocates inside the call (O((n + m + p)^2) doubles,
 * freed before return) and is bracketed by deco_ctx_block_begin/_end from
 * DECO_BLOCK_DIM states on (it cannot poll).  Errors: DECO_EINVAL (bad
 * sizes, NULL arrays), DECO_ELIMIT, DECO_ENOMEM, DECO_ELAPACK (SLICOT or
 * LAPACK reported INFO != 0; the code is in the message), DECO_EVALUE (a
 * non-finite entry reaching the eigenvalues). */

/* The minimal realisation of (A, B, C), SLICOT TB01PD job 'M' with equilibration ('S'):
 * A n-by-n, B n-by-m, C p-by-n, dense column-major with leading dimensions n, n, p, overwritten
 * on return by the minimal realisation: A nr-by-nr (leading dimension nr), B nr-by-m (ld nr),
 * C p-by-nr (ld p).  tol <= 0: SLICOT's default tolerance.  D is unchanged by minreal.
 * Errors: DECO_EINVAL for bad sizes, DECO_ENOMEM, DECO_ELAPACK (SLICOT is built on LAPACK) when
 * SLICOT reports INFO != 0; DECO_ELIMIT above DECO_DENSE_MAX. */
int deco_ss_minreal(deco_ctx *ctx, int n, int m, int p, double *A, double *B, double *C,
                    double tol, int *nr);
/* The uncontrollable modes of (A, B) into unc (*nunc of them) and the
 * unobservable modes of (A, C) into unobs (*nunobs), each with room for n
 * entries (caller's storage), in deco_analysis_eig's order: the
 * eigenvalues of the block that the controllability staircase (TB01UD,
 * after TB01ID balancing) splits off, and the same for the dual
 * (A', C', B').  A mode both uncontrollable and unobservable is in both
 * lists.  A, B, C are not modified.  m = 0: every mode is uncontrollable;
 * p = 0: every mode is unobservable. */
int deco_ss_hidden_modes(deco_ctx *ctx, int n, int m, int p, const double *A, const double *B,
                         const double *C, double tol, deco_root *unc, int *nunc,
                         deco_root *unobs, int *nunobs);
/* The finite invariant zeros of (A, B, C, D) (the values of s where the
 * system matrix [[s I - A, -B], [C, D]] loses its normal rank, hidden modes
 * included) into zeros (room for n entries, caller's storage; *nz of them,
 * deco_analysis_eig's order): SLICOT AB08ND's regular pencil and its
 * generalised eigenvalues by LAPACK dggev.  D may be NULL when m p = 0.
 * Not modified. */
int deco_ss_invariant_zeros(deco_ctx *ctx, int n, int m, int p, const double *A,
                            const double *B, const double *C, const double *D, double tol,
                            deco_root *zeros, int *nz);
/* The transmission zeros: the invariant zeros of the minimal realisation
 * (deco_ss_minreal, then deco_ss_invariant_zeros), so that a hidden mode is
 * not reported as a zero.  Arguments as deco_ss_invariant_zeros. */
int deco_ss_transmission_zeros(deco_ctx *ctx, int n, int m, int p, const double *A,
                               const double *B, const double *C, const double *D, double tol,
                               deco_root *zeros, int *nz);
/* The assembled system as a whole (all inputs, all outputs), dense: its
 * uncontrollable and unobservable modes as deco_ss_hidden_modes, the order
 * *nr of a minimal realisation (deco_ss_minreal) and that realisation's
 * poles (the input-output poles) in minpoles, and, when zeros is not NULL,
 * its transmission zeros (the invariant zeros of that same minimal
 * realisation, so it is computed once) into zeros (*nz).  unc, unobs,
 * minpoles and zeros have deco_system_nstates(sys) entries each (caller's
 * storage).  Input-output stability is deco_analysis_stability(minpoles,
 * *nr).  DECO_ELIMIT above DECO_DENSE_MAX states (checked before
 * allocating): the caller says "not computed".  Allocates about 4 n^2
 * doubles inside the call. */
int deco_analysis_hidden(deco_ctx *ctx, const deco_system *sys, deco_root *unc, int *nunc,
                         deco_root *unobs, int *nunobs, deco_root *minpoles, int *nr,
                         deco_root *zeros, int *nz);
/* An ss block of m analysed from its own matrices as written
 * (deco_model_block_ss), dense: its poles (the eigenvalues of its A, n of
 * them), its transmission zeros (*nz) and its uncontrollable and
 * unobservable modes, as the functions above.  poles, zeros, unc and unobs
 * have deco_model_block_nstates(m, b) entries each (caller's storage).
 * DECO_EINVAL when b is not an ss block, DECO_ELIMIT above DECO_DENSE_MAX
 * states. */
int deco_analysis_block_ss(deco_ctx *ctx, const deco_model *m, int b, deco_root *poles,
                           deco_root *zeros, int *nz, deco_root *unc, int *nunc,
                           deco_root *unobs, int *nunobs);
/* The hidden modes of tf or zpk block b of m in its own realisation: the
 * controllable companion form of its stored transfer function
 * (deco_model_block_tf), which is controllable, so every cancelled pole
 * (a common root of numerator and denominator, to SLICOT's rank
 * tolerance) is an unobservable mode.  unc and unobs have
 * deco_model_block_nstates(m, b) entries each (caller's storage).
 * DECO_EINVAL when b is not a tf or zpk block; else as
 * deco_ss_hidden_modes. */
int deco_analysis_block_hidden(deco_ctx *ctx, const deco_model *m, int b, deco_root *unc,
                               int *nunc, deco_root *unobs, int *nunobs);

/* ---- DC gains (dcgain.c) ----
 *
 * G_ij(0) = D_ij - C_i A^{-1} B_j over the states that input j reaches and
 * output i sees (structurally, through the pattern of A), so that a pole
 * elsewhere in the model does not touch this pair.  Notes, in increasing
 * precedence (an output's note is the highest over its inputs): */
enum deco_dc_note {
  DECO_DC_OK = 0,           /* a finite gain */
  DECO_DC_ZERO = 1,         /* 0: the computed gain is within its round-off bound of 0 */
  DECO_DC_UNDAMPED = 2,     /* finite, but poles on the imaginary axis: no steady state */
  DECO_DC_TOO_LARGE = 3,    /* null: the subsystem is above DECO_DENSE_MAX states */
  DECO_DC_POLE_AT_ZERO = 4, /* null: an integrator (A singular) */
  DECO_DC_UNSTABLE = 5,     /* null: a pole in the right half plane */
  /* 0 exactly: the output is a zero signal of the block diagram at steady
   * state (deco_analysis_dc_structural).  Numbered last to keep the others;
   * it is set only on outputs whose every pair was DECO_DC_OK or
   * DECO_DC_ZERO, so it never meets the notes above within one output. */
  DECO_DC_STRUCTURAL = 6
};
/* DECO_DC_ZERO: |D u - C A^{-1} B u| <= 64 eps (||C||_1 ||A^{-1}||_1 ||B u||_1
 * + |D u|), with ||A^{-1}||_1 from LAPACK's condition estimate (dgecon):
 * what the solve can leave of an exact 0 (a loop with an integrator drives
 * the integrator's input to 0; the PID loop of examples/pid_error.deco
 * gave 8.9e-16 for its error e).  The gain is then 0. */

/* G[i * m + j] for output i and input j (p * m entries, caller's storage;
 * NaN where the gain is null) and note[i * m + j] (enum deco_dc_note).
 * Allocates inside the call.  Polls the context's watch for every pair
 * (phase analysis).  Errors: DECO_ENOMEM, DECO_ELAPACK, DECO_EINTERRUPT. */
int deco_analysis_dc_gain(deco_ctx *ctx, const deco_system *sys, double *G, int *note);
/* The text of a note ("no finite steady state: pole at 0", "unstable",
 * ...); NULL for DECO_DC_OK. */
const char *deco_analysis_dc_note_text(int note);
/* Structural zeros of the DC gain, after deco_analysis_dc_gain (G and note
 * as it left them): an output whose gain exists (every pair DECO_DC_OK or
 * DECO_DC_ZERO) and that is 0 at every equilibrium by the rows of [A B]
 * themselves (the input of an integrator, a block fed by such a signal,
 * a gain of it: dcgain.c says how it is found) gets G = 0 exactly and
 * DECO_DC_STRUCTURAL from every input, and its reason in why + i *
 * DECO_DC_WHY_LEN ("0 exactly: the input of integrator C at steady
 * state"; "" for the others).  why has p * DECO_DC_WHY_LEN chars
 * (caller's storage).  m (the model; may be NULL) names integrators: a tf
 * or zpk block whose denominator is 0 at s = 0 and numerator is not.
 * Subsystems above 400 states are not searched (the round-off rule
 * stays).  Allocates inside the call; polls per output.  Errors:
 * DECO_ENOMEM, DECO_EINTERRUPT. */
#define DECO_DC_WHY_LEN 160
int deco_analysis_dc_structural(deco_ctx *ctx, const deco_model *m, const deco_system *sys,
                                double *G, int *note, char *why);

/* ---- Extreme poles of large systems (arpack.c) ----
 *
 * For systems above DECO_DENSE_MAX (docs/numerics.md): the eigenvalues of A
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
 * Polls ctx (deco_ctx_poll) before each request of ARPACK's reverse
 * communication and returns DECO_EINTERRUPT when stopped, having freed
 * everything.
 * Allocates inside the call (about (ncv + 5) n doubles; freed before return).
 * Errors: DECO_EINVAL (nev outside 1 .. 100000, NULL arguments),
 * DECO_ENOMEM, DECO_ELAPACK (ARPACK error code in the message), DECO_EVALUE
 * (non-finite A), DECO_EINTERRUPT. */
int deco_analysis_poles_extreme(deco_ctx *ctx, const deco_system *sys, int nev, deco_root *out,
                                size_t *nout, int *complete);
/* As deco_analysis_poles_extreme, and residual[i] (as many entries as out,
 * caller's storage) for out[i]: its Ritz estimate ||A x - theta x|| (x the
 * unit Ritz vector, from the Arnoldi relation), so out[i] is an exact
 * eigenvalue of a matrix about that distance from A.  A backward error, not
 * a bound on the distance to an eigenvalue of A (that is the residual times
 * the eigenvalue's condition number, unknown here).  The estimate leaves out
 * the rounding that the restarts accumulate: on a normal matrix of 400
 * states, spectral radius 21.3, the rightmost pair was 9.6e-13 from its
 * eigenvalue with an estimate of 3.2e-14 (test_pole_bounds.c).  The dense
 * path gives eps ||A||_F, the backward error of the QR algorithm; A = 0
 * gives 0. */
int deco_analysis_poles_extreme_residuals(deco_ctx *ctx, const deco_system *sys, int nev,
                                          deco_root *out, double *residual, size_t *nout,
                                          int *complete);
/* The largest |pole| of sys alone (the largest-magnitude run above, for 6
 * poles, without the rightmost one: about half the work), into *rho;
 * *complete as above.  DECO_ELAPACK when no Ritz value converged; other
 * errors as deco_analysis_poles_extreme. */
int deco_analysis_spectral_radius(deco_ctx *ctx, const deco_system *sys, double *rho,
                                  int *complete);
/* The largest |eigenvalue| of the linear operator y = op(user, x) on R^n
 * (n >= 4), by ARPACK's implicitly restarted Arnoldi method (dnaupd, the
 * 4 of largest magnitude, 20 basis vectors, from the fixed start vector
 * above), into *rho; *complete = 1 when they converged to ARPACK's
 * tolerance, else *rho is the largest Ritz value (an estimate).  op
 * returns DECO_OK or an error, which ends the call with it.  For maps such
 * as a scheme's step that are not matrices at hand. */
int deco_analysis_operator_radius(deco_ctx *ctx, int n, int (*op)(void *user, const double *x,
                                                                  double *y),
                                  void *user, double *rho, int *complete);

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
 * The step metrics of each output over [0, t_end] (the fields of
 * deco_step_info; docs/accuracy.md defines them), from the
 * exact response (model plus signal exosystems, as deco_exact_*) of the
 * subsystem the output sees: bracketed on a fine grid (at least 2000
 * intervals, and 32 per period of the fastest oscillation, up to 200 000),
 * then refined inside each bracket by bisection (levels, the band, and for
 * the peak the root of y') on the Taylor series of the response from the
 * bracket's start, with the values at breakpoints (corners) as candidate
 * peaks. */
#define DECO_STEPINFO_MAX 500 /* states of the output's subsystem */

typedef struct deco_step_info {
  /* 1: the output is driven by step inputs only and the fields below are its
   * metrics (each NaN where the definition gives null); 0: step_info is null
   * and why says why ("an input that drives it is not a step", ...). */
  int available;
  const char *why; /* static text, or NULL */
  double steady_state, rise_time, settling_time, overshoot_pct, peak, peak_time;
  /* Why each field that is NaN is: read them with deco_step_info_note. */
  const char *steady_state_note, *rise_time_note, *settling_time_note, *overshoot_pct_note,
      *peak_note;
  char settling_text[160], rise_text[160]; /* cut off by t_end, with the numbers */
} deco_step_info;

enum deco_step_field {
  DECO_SI_STEADY_STATE,
  DECO_SI_RISE_TIME,
  DECO_SI_SETTLING_TIME,
  DECO_SI_OVERSHOOT,
  DECO_SI_PEAK /* peak and peak_time */
};
/* Why field (enum deco_step_field) of s is null (NaN), or what qualifies
 * it: "the steady state is 0: a percentage of it is not defined", "not
 * settled by t_end = 60 s; settles at 117.4 s (--t-end 240)" (the analysis
 * repeated over 4, 16 and 64 times the span to find it), the DC note of a
 * steady state of 0 from the round-off bound; NULL when there is nothing
 * to say.  Owned by s (or static). */
const char *deco_step_info_note(const deco_step_info *s, int field);

/* info has deco_system_noutputs(sys) entries (caller's storage).  env as for
 * deco_exact_alloc; t_end > 0 and finite (DECO_EINVAL otherwise).
 * Cost: per output, two passes over its grid (O(dim^2) a point) and a few
 * dozen products with M per bracket, not an exponential per evaluation
 * (the 200-state chain of bench/gen_chain.py: 0.12 s for its three outputs).
 * Allocates inside the call (O(dim^2 + grid points)).  Polls the context's
 * watch (phase analysis).  Errors: DECO_ENOMEM, DECO_ELAPACK, DECO_EVALUE
 * (an exponential that overflows), DECO_EINTERRUPT. */
int deco_analysis_step_info(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            double t_end, deco_step_info *info);
/* The step metrics per input-output pair, as Octave's step: for each input
 * j, a unit step at t = 0 on j alone (every other input 0) from rest (x0 =
 * 0, whatever the model's initial state and its own signals), and each
 * output's response to it over [0, t_end].  info[i * m + j] for output i
 * and input j (p * m entries, caller's storage); available is 0 with why
 * "this input does not drive the output" (no state path and no
 * feed-through), or "the subsystem the output sees is too large for the
 * step analysis" (above DECO_STEPINFO_MAX states).  Notes and cost as
 * deco_analysis_step_info, once per pair.  Errors as
 * deco_analysis_step_info. */
int deco_analysis_step_info_pairs(deco_ctx *ctx, const deco_system *sys, double t_end,
                                  deco_step_info *info);

/* ---- Stability that the pole bounds alone do not decide (slicot.c) ---- */

/* Byers' test (R. Byers 1988, "A bisection method for measuring the
 * distance of a stable matrix to the unstable matrices", SIAM J. Sci.
 * Stat. Comput. 9(5)): whether no matrix within 2-norm distance
 * tau = rel ||A||_F of the system's A has an eigenvalue on the imaginary
 * axis, i.e. min over w of sigma_min(A - iwI) > tau, decided by
 * H(tau) = [[A, -tau I], [tau I, -A^T]] having no eigenvalue on the axis
 * (none with |re| <= 1e-6 ||H||_F: an undecided test says no).  Then every
 * matrix in that ball has as many unstable eigenvalues as A, so computed
 * poles that are all stable, exact for some matrix in it, make A stable
 * whatever their first-order bounds say (a multiple pole's are huge).
 * *robust 1 when decided so, with *tau; 0 (and *tau NaN) when not, or
 * above DECO_ROBUST_MAX states (not computed: a 2n-by-2n eigenproblem).
 * Errors: DECO_EINVAL, DECO_ENOMEM, deco_analysis_eig's. */
#define DECO_ROBUST_MAX 500
int deco_analysis_robustly_stable(deco_ctx *ctx, const deco_system *sys, double rel, int *robust,
                                  double *tau);

/* ---- What a Pade delay costs (delay.c) ---- */

/* The largest difference over [0, t_end] between the unit step response of
 * G = num/den (a block with its dead time replaced by a Pade approximant,
 * as simulated) and that of its delay-free part R = rnum/rden shifted by
 * the true dead time T (0 before T): max_k |y_G(t_k) - y_R(t_k - T)| on
 * the grid t_k = k t_end / 2000, both from rest and exact to rounding
 * (matrix exponentials of the companion forms).  Coefficients ascending,
 * both proper.  *err gets the value (NaN on error).  Errors: DECO_EINVAL
 * (improper, T < 0, t_end <= 0), DECO_ELIMIT (order above 200),
 * DECO_ENOMEM, and deco_expm's.  Allocates its workspace inside. */
int deco_analysis_delay_error(deco_ctx *ctx, const double *num, int nd, const double *den, int dd,
                              const double *rnum, int rnd, const double *rden, int rdd, double T,
                              double t_end, double *err);

#ifdef __cplusplus
}
#endif
#endif
