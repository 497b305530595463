/* The segment chebyshev builds its series on (integrate/chebyshev.c): a
 * centre on the real axis and an imaginary half-width that bound the
 * spectrum of model plus exosystems.  The model's poles are all of them up
 * to DECO_DENSE_MAX states and the extreme ones (ARPACK) above; each
 * exosystem's eigenvalues come from its S (at most 2 by 2 for the built-in
 * signals: 0 for steps, pulses, ramps and tables, +- i omega for a sine). */
#include "decosim/analysis.h"

#include <math.h>

/* The eigenvalues of the k-by-k column-major S (k <= 2) into ev. */
static int exo_eigenvalues(const double *S, int k, deco_root *ev) {
  if (k == 1) {
    ev[0].re = S[0];
    ev[0].im = 0.0;
    return 1;
  }
  double tr = 0.5 * (S[0] + S[3]), det = S[0] * S[3] - S[2] * S[1], disc = tr * tr - det;
  double r = sqrt(fabs(disc));
  ev[0].re = disc >= 0.0 ? tr + r : tr;
  ev[0].im = disc >= 0.0 ? 0.0 : r;
  ev[1].re = disc >= 0.0 ? tr - r : tr;
  ev[1].im = disc >= 0.0 ? 0.0 : -r;
  return 2;
}

int deco_analysis_enclosure(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            double *center, double *halfwidth, double *spread) {
  if (!sys || !center || !halfwidth || !spread)
    return DECO_RAISE(ctx, DECO_EINVAL, "enclosure: missing system or result");
  size_t n = deco_system_nstates(sys), np = 0;
  enum { NEV = 6 };
  size_t room = n <= DECO_DENSE_MAX ? n : 2 * NEV + 2;
  deco_root *poles = deco_alloc(ctx, room + 1, sizeof *poles);
  if (!poles) return DECO_ENOMEM;
  int rc = DECO_OK, complete = 0;
  if (n > DECO_DENSE_MAX) {
    rc = deco_analysis_poles_extreme(ctx, sys, NEV, poles, &np, &complete);
  } else if (n > 0) {
    rc = deco_analysis_poles(ctx, sys, poles);
    np = n;
  }
  if (rc != DECO_OK) {
    deco_free(poles);
    return rc;
  }
  double lo = INFINITY, hi = -INFINITY, im = 0.0;
  for (size_t i = 0; i < np; i++) {
    lo = fmin(lo, poles[i].re);
    hi = fmax(hi, poles[i].re);
    im = fmax(im, fabs(poles[i].im));
  }
  deco_free(poles);
  int m = env ? deco_env_ninputs(env) : 0;
  for (int j = 0; j < m; j++) {
    const deco_signal *sig = deco_env_signal(env, j);
    int k = deco_signal_exo_dim(sig);
    if (k < 1 || k > 2) continue;
    double S[4], c[2], z0[2];
    deco_root ev[2];
    deco_signal_exo(sig, 0.0, S, c, z0);
    int ne = exo_eigenvalues(S, k, ev);
    for (int q = 0; q < ne; q++) {
      lo = fmin(lo, ev[q].re);
      hi = fmax(hi, ev[q].re);
      im = fmax(im, fabs(ev[q].im));
    }
  }
  if (!(lo <= hi)) lo = hi = 0.0;
  *center = 0.5 * (lo + hi);
  *spread = 0.5 * (hi - lo);
  /* A spectrum with no imaginary extent still needs a positive width: the
   * series then converges like taylor's. */
  *halfwidth = fmax(im, *spread);
  if (!(*halfwidth > 0.0)) *halfwidth = 1.0;
  return DECO_OK;
}
