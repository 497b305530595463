/* decosim analysis: the frequency response of one input-output pair of an
 * assembled system, G(jw) = c (jwI - A)^-1 b + d, with its gain and phase
 * margins and its -3 dB bandwidth (what Octave's control package gives with
 * bode, margin and MATLAB's bandwidth; `decosim bode`).
 *
 * A pair keeps only the states that its input reaches and that reach its
 * output through the sparsity of A, B and C (the other states cannot appear
 * in G), as a dense matrix reduced once to upper Hessenberg form (LAPACK
 * dgebal scaling, dgehrd, dormhr: A = D Q H Q^T D^-1); each frequency is then
 * one complex Hessenberg solve, O(k^2) for k states.  Its poles are the
 * eigenvalues of that matrix (deco_analysis_eig), its zeros the invariant
 * zeros of (A, b, c, d) (SLICOT AB08ND and the generalised eigenvalues of
 * its reduced pencil, LAPACK dggev).
 *
 * Frequencies are in rad/s, magnitudes in dB (20 log10 |G|), phases in
 * degrees.  Nothing here prints; errors are raised in the context. */
#ifndef DECOSIM_FREQ_H
#define DECOSIM_FREQ_H

#include "decosim/analysis.h"
#include "decosim/core.h"
#include "decosim/model.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The most states a pair may keep.  The reduction costs about 10 k^3 flops
 * and each frequency about 2 k^2 complex operations on 8 k^2 bytes, and a
 * default run evaluates a few thousand frequencies (the response and the
 * margin search): measured for a chain of k states on a busy 2-core
 * machine, 500 states 0.85 s, 1000 states 3.7 s, 2000 states 46 s (its
 * 64 MB of workspace falls out of the cache).  DECO_ELIMIT above it,
 * checked before the dense matrix is allocated. */
#define DECO_FREQ_MAX_STATES 1000

typedef struct deco_freq deco_freq;

/* The pair (input in, output out) of sys (borrowed for the call: the pair
 * copies what it needs).  Computes the reduced system, its Hessenberg form,
 * its poles and zeros.  Errors: DECO_EINVAL (an index out of range),
 * DECO_ELIMIT (more than DECO_FREQ_MAX_STATES states kept), DECO_EVALUE (a
 * non-finite entry), DECO_ELAPACK (LAPACK or SLICOT failed), DECO_ENOMEM.
 * Returns a new pair owned by the caller (deco_freq_free), or NULL. */
deco_freq *deco_freq_alloc(deco_ctx *ctx, const deco_system *sys, int in, int out);
/* NULL is a no-op. */
void deco_freq_free(deco_freq *f);

/* The states kept for the pair (0: G is the constant d). */
size_t deco_freq_nstates(const deco_freq *f);
/* The poles and zeros of the pair (borrowed, valid while f lives; *n gets
 * their number).  Poles include modes that the pair's input reaches and its
 * output sees structurally but that cancel numerically (as Octave's pole of
 * G(i,j) keeps every state). */
const deco_root *deco_freq_poles(const deco_freq *f, size_t *n);
const deco_root *deco_freq_zeros(const deco_freq *f, size_t *n);
/* The zeros at s = 0 minus the poles at s = 0 (|root| within 1e-8 of the
 * largest root, or of 1): G ~ c s^k near 0.  -1 for one integrator. */
int deco_freq_origin_order(const deco_freq *f);

/* G(jw) into *re, *im (w >= 0; w = 0 is G(0)).  +inf (both parts) when
 * jwI - A is singular in working precision (jw a pole).  Does not allocate;
 * not thread-safe on one f (it uses f's workspace). */
void deco_freq_eval(deco_freq *f, double w, double *re, double *im);

/* The default range as Octave's __frequency_range__ chooses it: from one
 * decade below the smallest nonzero |pole| or |zero| (rounded down to a
 * decade) to one decade above the largest (rounded up), or two decades each
 * side when both round to one decade; 1 to 100 rad/s without nonzero
 * roots.  Does not allocate. */
void deco_freq_range(const deco_freq *f, double *w_min, double *w_max);

/* The frequency grid of [w_min, w_max] (0 < w_min < w_max, finite): points
 * log-spaced frequencies (0: DECO_FREQ_PER_DECADE a decade, at least 2),
 * plus, inside the range, every |pole| and |zero| (as Octave) and
 * DECO_FREQ_PEAK_POINTS frequencies across the peak of each lightly damped
 * pole (damping below 0.3: |p| (1 + t zeta), t in [-4, 4]); increasing, no
 * repeats.  *w is new (deco_free), *n its length.  Errors: DECO_EINVAL
 * (the range), DECO_ELIMIT (more than DECO_FREQ_MAX_POINTS asked),
 * DECO_ENOMEM. */
#define DECO_FREQ_PER_DECADE 100
#define DECO_FREQ_PEAK_POINTS 33
#define DECO_FREQ_MAX_POINTS 1000000
int deco_freq_grid(deco_ctx *ctx, const deco_freq *f, double w_min, double w_max, size_t points,
                   double **w, size_t *n);

/* |G| in dB and the phase in degrees at the n increasing frequencies w
 * (> 0), into mag_db and phase_deg (n each, caller's storage).  The phase is
 * unwrapped continuously along a path that also passes through the default
 * grid between the points given (so a coarse grid unwraps as a fine one
 * would), starting at the lowest w from the branch in (90 k - 180, 90 k +
 * 180] with k = deco_freq_origin_order (for k = 0 Octave's (-180, 180]).
 * Where G is 0 or not finite both values are NaN (and the unwrapping goes
 * on from the next finite one).  Allocates its path (freed).  Polls the
 * context's watch.  Errors: DECO_EINVAL (w not increasing and positive),
 * DECO_ENOMEM, DECO_EINTERRUPT. */
int deco_freq_response(deco_ctx *ctx, deco_freq *f, const double *w, size_t n, double *mag_db,
                       double *phase_deg);

/* Why a margin, the DC gain or the bandwidth is absent. */
enum deco_freq_note {
  DECO_FREQ_NOTE_NONE = 0,
  DECO_FREQ_NOTE_NO_PHASE_CROSSOVER, /* no gain margin: the phase never reaches -180 mod 360 */
  DECO_FREQ_NOTE_NO_GAIN_CROSSOVER,  /* no phase margin: |G| never crosses 1 */
  DECO_FREQ_NOTE_POLE_AT_ZERO,       /* G(0) infinite: no DC gain, no bandwidth */
  DECO_FREQ_NOTE_ZERO_AT_ZERO,       /* G(0) = 0: no bandwidth */
  DECO_FREQ_NOTE_NO_DROP             /* |G| stays above the -3 dB level in the search range */
};
/* The note in words; NULL for DECO_FREQ_NOTE_NONE. */
const char *deco_freq_note_text(int note);

/* One crossover.  A gain margin at a phase crossover (Im G = 0, Re G < 0):
 * factor = 1 / |G|, db = 20 log10 factor.  A phase margin at a gain
 * crossover (|G| = 1): deg = 180 + arg G with arg G in (-180, 180], so deg
 * lies in (0, 360] (Octave's margin; MATLAB's allmargin gives deg - 360
 * above 180). */
typedef struct deco_gain_margin {
  double w, db, factor;
} deco_gain_margin;
typedef struct deco_phase_margin {
  double w, deg;
} deco_phase_margin;

/* The margins of G taken as an open loop, its DC gain and bandwidth.
 * gm is ordered as Octave's margin chooses its one value: first the margins
 * of at least 0 dB from the smallest up (|Re G| <= 1: margin's "crossings
 * between 0 and -1"), then the negative ones from the closest to 0 dB down;
 * pm by increasing deg (margin's first value first).  Plain data owned by
 * the caller (deco_freq_margins_clear). */
typedef struct deco_freq_margins {
  deco_gain_margin *gm;
  size_t ngm;
  deco_phase_margin *pm;
  size_t npm;
  int gm_note, pm_note; /* enum deco_freq_note: why ngm or npm is 0 */
  double dc_gain;       /* G(0) (real), NaN with dc_note */
  int dc_note;
  double bandwidth; /* the first w with |G| = |G(0)| 10^(-3/20), NaN with bw_note */
  int bw_note;
  double search_min, search_max; /* the range the crossovers were sought in */
} deco_freq_margins;

/* Finds every crossover in [w_lo, w_hi] (0 < w_lo < w_hi; the caller passes
 * the default range widened two decades each side, joined with any range
 * the user asked for): sign changes of Im G / |G| (phase) and log |G| (gain)
 * bracketed on the default grid of that range and refined by Brent's method
 * (Brent 1973, "Algorithms for Minimization without Derivatives", ch. 4) to
 * a few ulps of w.  A tangency (a touch without a sign change) is not
 * found.  The bandwidth is the first w of the grid (from 0) where |G| falls
 * below the level, refined in the same way.  m is zeroed first.  Allocates
 * the grid (freed) and m's arrays.  Polls the context's watch.  Errors:
 * DECO_EINVAL (the range), DECO_ENOMEM, DECO_EINTERRUPT. */
int deco_freq_margins_find(deco_ctx *ctx, deco_freq *f, double w_lo, double w_hi,
                           deco_freq_margins *m);
/* Frees m's arrays and zeroes it; a zeroed m is a no-op. */
void deco_freq_margins_clear(deco_freq_margins *m);

#ifdef __cplusplus
}
#endif
#endif
