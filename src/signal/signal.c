/* Input signals: values from either side, breakpoints, and the exosystem of
 * each piece.  Every built-in signal is, between breakpoints, the output of a
 * linear system w' = S w, u = c' w: a constant (S = 0), a ramp or a
 * first-order-hold table piece (a 2-state integrator chain) or a sinusoid (a
 * 2-state rotation).  This is the internal-model view of signals used in
 * output regulation (Francis & Wonham 1976, "The internal model principle of
 * control theory", Automatica 12). */
#include "signal_impl.h"

#include <math.h>
#include <string.h>

static const double two_pi = 6.283185307179586476925286766559;

static deco_signal *signal_new(deco_ctx *ctx, int kind) {
  deco_signal *sig = deco_alloc(ctx, 1, sizeof *sig);
  if (!sig)
    return NULL;
  sig->kind = kind;
  sig->bp = sig->edge;
  return sig;
}

/* Keeps the edges in (0, inf): signals start at t = 0. */
static void add_edge(deco_signal *sig, double t) {
  if (t > 0.0)
    sig->edge[sig->nbp++] = t;
}

deco_signal *deco_signal_step(deco_ctx *ctx, double amp, double t0) {
  if (!isfinite(amp) || !isfinite(t0)) {
    DECO_RAISE(ctx, DECO_EVALUE, "step: amplitude %g and start time %g must be finite", amp, t0);
    return NULL;
  }
  deco_signal *sig = signal_new(ctx, SIG_STEP);
  if (!sig)
    return NULL;
  sig->amp = amp;
  sig->t0 = t0;
  add_edge(sig, t0);
  return sig;
}

deco_signal *deco_signal_ramp(deco_ctx *ctx, double slope, double t0) {
  if (!isfinite(slope) || !isfinite(t0)) {
    DECO_RAISE(ctx, DECO_EVALUE, "ramp: slope %g and start time %g must be finite", slope, t0);
    return NULL;
  }
  deco_signal *sig = signal_new(ctx, SIG_RAMP);
  if (!sig)
    return NULL;
  sig->amp = slope;
  sig->t0 = t0;
  add_edge(sig, t0);
  return sig;
}

/* The impulse has no value and no exosystem: its whole effect is the jump
 * of the state at t0 (deco_env_jump), so t0 is a breakpoint that the walks
 * land on.  A t0 before the start would act before the initial state is
 * given, so it is refused rather than dropped. */
deco_signal *deco_signal_impulse(deco_ctx *ctx, double area, double t0) {
  if (!isfinite(area) || !isfinite(t0)) {
    DECO_RAISE(ctx, DECO_EVALUE, "impulse: area %g and time %g must be finite", area, t0);
    return NULL;
  }
  if (!(t0 >= 0.0)) {
    DECO_RAISE(ctx, DECO_EVALUE,
               "impulse: time t0 = %g is negative: the run starts at t = 0, so an impulse "
               "must act at t0 >= 0",
               t0);
    return NULL;
  }
  deco_signal *sig = signal_new(ctx, SIG_IMPULSE);
  if (!sig)
    return NULL;
  sig->amp = area;
  sig->t0 = t0;
  add_edge(sig, t0);
  return sig;
}

int deco_signal_impulse_of(const deco_signal *sig, double *area, double *t0) {
  if (!sig || sig->kind != SIG_IMPULSE)
    return 0;
  if (area)
    *area = sig->amp;
  if (t0)
    *t0 = sig->t0;
  return 1;
}

deco_signal *deco_signal_sine(deco_ctx *ctx, double amp, double freq_hz, double phase_rad) {
  double omega = two_pi * freq_hz;
  if (!isfinite(amp) || !isfinite(omega) || !isfinite(phase_rad)) {
    DECO_RAISE(ctx, DECO_EVALUE, "sine: amplitude %g, frequency %g and phase %g must be finite",
               amp, freq_hz, phase_rad);
    return NULL;
  }
  deco_signal *sig = signal_new(ctx, SIG_SINE);
  if (!sig)
    return NULL;
  sig->amp = amp;
  sig->freq = freq_hz;
  sig->omega = omega;
  sig->phase = phase_rad;
  return sig;
}

deco_signal *deco_signal_pulse(deco_ctx *ctx, double amp, double t0, double width) {
  if (!isfinite(amp) || !isfinite(t0) || !isfinite(width)) {
    DECO_RAISE(ctx, DECO_EVALUE, "pulse: amplitude %g, start %g and width %g must be finite", amp,
               t0, width);
    return NULL;
  }
  /* t0 + width must be a different double, or the pulse would be empty. */
  if (!(width > 0.0) || !(t0 + width > t0) || !isfinite(t0 + width)) {
    DECO_RAISE(ctx, DECO_EVALUE, "pulse: width %g must be positive and resolvable at t0 = %g",
               width, t0);
    return NULL;
  }
  deco_signal *sig = signal_new(ctx, SIG_PULSE);
  if (!sig)
    return NULL;
  sig->amp = amp;
  sig->t0 = t0;
  sig->t1 = t0 + width;
  add_edge(sig, sig->t0);
  add_edge(sig, sig->t1);
  return sig;
}

/* Validates the points and precomputes the slopes, so that the value and the
 * exosystem of a piece use the very same numbers. */
static int table_check(deco_ctx *ctx, const double *t, const double *v, size_t n) {
  if (n == 0)
    return DECO_RAISE(ctx, DECO_EVALUE, "table: no points");
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(t[i]) || !isfinite(v[i]))
      return DECO_RAISE(ctx, DECO_EVALUE, "table: point %zu (%g, %g) is not finite", i + 1, t[i],
                        v[i]);
    if (i > 0 && !(t[i] > t[i - 1]))
      return DECO_RAISE(ctx, DECO_EVALUE,
                        "table: time %.17g of point %zu is not after %.17g: times must be "
                        "strictly increasing",
                        t[i], i + 1, t[i - 1]);
  }
  return DECO_OK;
}

deco_signal *deco_signal_table_take(deco_ctx *ctx, double *t, double *v, size_t n) {
  deco_signal *sig = NULL;
  if (table_check(ctx, t, v, n) != DECO_OK || !(sig = signal_new(ctx, SIG_TABLE)))
    goto fail;
  sig->t = t;
  sig->v = v;
  sig->n = n;
  sig->slope = deco_alloc(ctx, n > 1 ? n - 1 : 1, sizeof *sig->slope);
  if (!sig->slope) {
    deco_signal_free(sig);
    return NULL;
  }
  for (size_t i = 0; i + 1 < n; i++) {
    sig->slope[i] = (v[i + 1] - v[i]) / (t[i + 1] - t[i]);
    if (!isfinite(sig->slope[i])) {
      DECO_RAISE(ctx, DECO_EVALUE, "table: the slope between points %zu and %zu overflows", i + 1,
                 i + 2);
      deco_signal_free(sig);
      return NULL;
    }
  }
  size_t first = 0;
  while (first < n && !(t[first] > 0.0))
    first++;
  sig->bp = t + first;
  sig->nbp = n - first;
  return sig;
fail:
  deco_free(t);
  deco_free(v);
  return NULL;
}

deco_signal *deco_signal_table(deco_ctx *ctx, const double *t, const double *v, size_t n) {
  if (table_check(ctx, t, v, n) != DECO_OK)
    return NULL;
  double *tc = deco_alloc(ctx, n, sizeof *tc);
  double *vc = tc ? deco_alloc(ctx, n, sizeof *vc) : NULL;
  if (!vc) {
    deco_free(tc);
    return NULL;
  }
  memcpy(tc, t, n * sizeof *tc);
  memcpy(vc, v, n * sizeof *vc);
  return deco_signal_table_take(ctx, tc, vc, n);
}

void deco_signal_free(deco_signal *sig) {
  if (!sig)
    return;
  deco_free(sig->t);
  deco_free(sig->v);
  deco_free(sig->slope);
  deco_free(sig);
}

/* The table piece at t from the given side: -1 before the first point (or at
 * it from the left), n - 1 from the last point on, else the i with t in
 * [t[i], t[i+1]) from the right or t in (t[i], t[i+1]] from the left.
 * Binary search: no allocation, O(log n). */
static long table_piece(const deco_signal *sig, double t, int side) {
  const double *x = sig->t;
  size_t lo = 0, hi = sig->n; /* count of points "passed" lies in [lo, hi] */
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    int passed = side == DECO_SIDE_RIGHT ? x[mid] <= t : x[mid] < t;
    if (passed)
      lo = mid + 1;
    else
      hi = mid;
  }
  return (long)lo - 1;
}

static double table_value(const deco_signal *sig, double t, int side) {
  long i = table_piece(sig, t, side);
  if (i < 0)
    return sig->v[0];
  if ((size_t)i + 1 >= sig->n)
    return sig->v[sig->n - 1];
  return sig->v[i] + sig->slope[i] * (t - sig->t[i]);
}

/* Whether t lies at or after a from the given side (right-continuity). */
static int after(double t, double a, int side) {
  return side == DECO_SIDE_RIGHT ? t >= a : t > a;
}

double deco_signal_value(const deco_signal *sig, double t, int side) {
  switch (sig->kind) {
  case SIG_STEP:
    return after(t, sig->t0, side) ? sig->amp : 0.0;
  case SIG_RAMP:
    return after(t, sig->t0, side) ? sig->amp * (t - sig->t0) : 0.0;
  case SIG_SINE:
    return sig->amp * sin(sig->omega * t + sig->phase);
  case SIG_PULSE:
    return after(t, sig->t0, side) && !after(t, sig->t1, side) ? sig->amp : 0.0;
  case SIG_IMPULSE: /* all of it is in the jump at t0 */
    return 0.0;
  default:
    return table_value(sig, t, side);
  }
}

size_t deco_signal_breakpoints(const deco_signal *sig, const double **bp) {
  if (bp)
    *bp = sig->bp;
  return sig->nbp;
}

int deco_signal_exo_dim(const deco_signal *sig) {
  if (sig->kind == SIG_IMPULSE)
    return 0;
  return sig->kind == SIG_STEP || sig->kind == SIG_PULSE ? 1 : 2;
}

/* Table piece: w = (value, slope), w1' = w2, w2' = 0, u = w1. */
static void table_exo(const deco_signal *sig, double tb, double *S, double *c, double *z0) {
  S[0] = S[1] = S[3] = 0.0;
  S[2] = 1.0; /* S(0,1) */
  c[0] = 1.0;
  c[1] = 0.0;
  long i = table_piece(sig, tb, DECO_SIDE_RIGHT);
  if (i < 0 || (size_t)i + 1 >= sig->n) {
    z0[0] = table_value(sig, tb, DECO_SIDE_RIGHT);
    z0[1] = 0.0;
  } else {
    z0[0] = sig->v[i] + sig->slope[i] * (tb - sig->t[i]);
    z0[1] = sig->slope[i];
  }
}

void deco_signal_exo(const deco_signal *sig, double tb, double *S, double *c, double *z0) {
  int on;
  switch (sig->kind) {
  case SIG_STEP:
  case SIG_PULSE: /* w' = 0, u = amp w, w = 1 while the signal is on */
    on = sig->kind == SIG_STEP ? tb >= sig->t0 : tb >= sig->t0 && tb < sig->t1;
    S[0] = 0.0;
    c[0] = sig->amp;
    z0[0] = on ? 1.0 : 0.0;
    return;
  case SIG_RAMP: /* w = (1, t - t0): w1' = 0, w2' = w1, u = slope w2 */
    on = tb >= sig->t0;
    S[0] = S[2] = S[3] = 0.0;
    S[1] = 1.0; /* S(1,0) */
    c[0] = 0.0;
    c[1] = sig->amp;
    z0[0] = on ? 1.0 : 0.0;
    z0[1] = on ? tb - sig->t0 : 0.0;
    return;
  case SIG_SINE: /* w = (sin, cos)(omega t + phase): w1' = omega w2, w2' = -omega w1 */
    S[0] = S[3] = 0.0;
    S[1] = -sig->omega; /* S(1,0) */
    S[2] = sig->omega;  /* S(0,1) */
    c[0] = sig->amp;
    c[1] = 0.0;
    z0[0] = sin(sig->omega * tb + sig->phase);
    z0[1] = cos(sig->omega * tb + sig->phase);
    return;
  case SIG_IMPULSE: /* no exosystem: u = 0 between jumps */
    return;
  default:
    table_exo(sig, tb, S, c, z0);
  }
}
