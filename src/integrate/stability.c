/* The largest stable step of each method for a linear system (absolute
 * stability: Hairer & Wanner, Solving Ordinary Differential Equations II,
 * 2nd ed., IV.2 for Runge-Kutta methods and V.1 for multistep methods).
 *
 * Per pole lambda = r e^{i theta} (r > 0, cos theta <= 0) the step h is
 * stable when z = h lambda = x e^{i theta}, x = h r, lies in the method's
 * stability region; the limit is the end of the first stable interval of x,
 * divided by r, and the system's limit the minimum over its poles.
 *
 * Explicit Runge-Kutta methods.  R(z) = 1 + z b^T (I - z A)^{-1} 1 =
 * sum_k r_k z^k with r_k = b^T A^{k-1} 1 (the series ends at k = s since A is
 * strictly lower triangular), computed from the tableau itself.  Then
 *   g(x) = |R(x e^{i theta})|^2 - 1 = sum_{m>=1} G_m x^m,
 *   G_m = sum_{j+k=m} r_j r_k cos((j-k) theta),
 * a real polynomial (cos(n theta) by the Chebyshev recurrence, so an on-axis
 * pole, cos theta = 0, gives exact zeros and +-1).  Coefficients that are zero
 * up to the rounding of their terms are zero: for rk4 on the imaginary axis
 * G_2..G_5 vanish and G_6 = -1/72 decides.  With m0 the first nonzero index,
 * q(x) = g(x) / x^m0 has q(0) = G_m0: positive means unstable for every small
 * step (limit 0); negative, the limit is the first sign change of q to
 * positive, found by scanning a geometric grid up to Cauchy's bound on the
 * roots of q (beyond which q has the sign of its leading coefficient
 * r_s^2 > 0) and bisecting.
 *
 * Adams-Bashforth methods.  The root condition of
 *   pi(zeta; z) = rho(zeta) - z sigma(zeta),  rho = zeta^k - zeta^{k-1},
 * can change along the ray only where a root crosses the unit circle, i.e.
 * where the ray meets the boundary locus z(phi) = rho(e^{i phi}) /
 * sigma(e^{i phi}) (Hairer & Wanner II, V.1, "root locus curve").  The
 * crossings x_1 < x_2 < ... are found by scanning phi (densely near 0, where
 * a nearly undamped pole meets the locus close to the origin, down to where
 * the locus's real part sinks into rounding; see ab_method) and bisecting;
 * the status of each interval between crossings is tested at its midpoint by
 * the largest root modulus (Durand-Kerner iteration; away from a crossing the
 * test is well conditioned).  Near x = 0 the principal root is e^z + O(z^{p+1}),
 * so the first interval is stable when cos theta < 0; on the axis its
 * midpoint decides.
 *
 * Implicit theta methods with theta >= 1/2 (backward Euler, trapezoid) are
 * A-stable and the exact stepper has no step limit.
 *
 * The growth factor of one step at z (deco_stepper_type_growth) is what the
 * region is the set {|growth| <= 1} of: |R(z)| for explicit Runge-Kutta, the
 * largest root modulus of rho(zeta) - z sigma(zeta) for Adams-Bashforth (the
 * same Durand-Kerner iteration as the root test above), |(1 + (1 - theta) z)
 * / (1 - theta z)| for the theta methods (Hairer & Wanner II, IV.3), and
 * |e^z| = e^{Re z} for the exact stepper and the series methods, which sum
 * e^z to their tolerance. */
#include <complex.h>
#include <float.h>
#include <math.h>

#include "integrate/stepper_impl.h"

#define MAX_DEG DECO_RK_MAX_STAGES
#define SCAN_POINTS 4000
#define SCAN_DECADES 14.0
#define BISECT_ITERS 200
#define MAX_CROSSINGS 64
#define PHI_GEOM 600
#define PHI_UNIFORM 8192

/* ---- Explicit Runge-Kutta ---- */

/* r[0..s] of R(z) from the tableau; returns s. */
static int rk_poly(const deco_stepper_type *t, double *r) {
  int s = 0;
  const double *a = NULL, *b = NULL, *c = NULL;
  deco_stepper_type_tableau(t, &s, &a, &b, &c);
  double v[MAX_DEG], w[MAX_DEG];
  for (int j = 0; j < s; j++)
    v[j] = 1.0;
  r[0] = 1.0;
  for (int k = 1; k <= s; k++) {
    double acc = 0.0;
    for (int j = 0; j < s; j++)
      acc += b[j] * v[j];
    r[k] = acc;
    for (int i = 0; i < s; i++) {
      double sum = 0.0;
      for (int j = 0; j < s; j++)
        sum += a[i * s + j] * v[j];
      w[i] = sum;
    }
    for (int i = 0; i < s; i++)
      v[i] = w[i];
  }
  return s;
}

/* q(x) = sum_i q[i] x^i by Horner. */
static double horner(const double *q, int deg, double x) {
  double acc = q[deg];
  for (int i = deg - 1; i >= 0; i--)
    acc = acc * x + q[i];
  return acc;
}

/* The first x > 0 where q turns positive, q(0) < 0.  Returns INFINITY when q
 * never does (a leading coefficient that is not positive). */
static double first_positive(const double *q, int deg) {
  double bound = 1.0;
  for (int i = 0; i < deg; i++)
    if (fabs(q[i]) / fabs(q[deg]) + 1.0 > bound)
      bound = fabs(q[i]) / fabs(q[deg]) + 1.0;
  double lo = 0.0, hi = -1.0;
  for (int i = 0; i <= SCAN_POINTS && hi < 0.0; i++) {
    double x = bound * pow(10.0, -SCAN_DECADES * (1.0 - (double)i / SCAN_POINTS));
    if (horner(q, deg, x) > 0.0)
      hi = x;
    else
      lo = x;
  }
  if (hi < 0.0) {
    if (!(q[deg] > 0.0))
      return INFINITY;
    hi = 2.0 * bound;
  }
  for (int it = 0; it < BISECT_ITERS && hi - lo > 1e-15 * hi; it++) {
    double mid = 0.5 * (lo + hi);
    if (horner(q, deg, mid) > 0.0)
      hi = mid;
    else
      lo = mid;
  }
  return hi;
}

/* The end of the first stable interval of x = h r for direction cos theta. */
static double rk_limit(const double *r, int s, double cth) {
  double T[2 * MAX_DEG + 1], G[2 * MAX_DEG + 1], q[2 * MAX_DEG + 1];
  T[0] = 1.0;
  T[1] = cth;
  for (int m = 1; m < 2 * s; m++)
    T[m + 1] = 2.0 * cth * T[m] - T[m - 1];
  int m0 = -1, top = -1;
  for (int m = 1; m <= 2 * s; m++) {
    double sum = 0.0, scale = 0.0;
    for (int j = m - s > 0 ? m - s : 0; j <= s && j <= m; j++) {
      int d = 2 * j - m;
      sum += r[j] * r[m - j] * T[d < 0 ? -d : d];
      scale += fabs(r[j] * r[m - j]);
    }
    G[m] = fabs(sum) <= 32.0 * DBL_EPSILON * scale ? 0.0 : sum;
    if (G[m] != 0.0) {
      if (m0 < 0)
        m0 = m;
      top = m;
    }
  }
  if (m0 < 0)
    return INFINITY; /* |R| = 1 along the whole ray */
  if (G[m0] > 0.0)
    return 0.0;
  for (int m = m0; m <= top; m++)
    q[m - m0] = G[m];
  if (top == m0)
    return INFINITY;
  return first_positive(q, top - m0);
}

/* ---- Adams-Bashforth ---- */

/* x_{n+1} = x_n + h sum_j beta_j f_{n-j} (Hairer, Norsett & Wanner I, III.1,
 * Table 1.1), the coefficients multistep.c steps with. */
static const double ab_beta[2][3] = {
    {3.0 / 2.0, -1.0 / 2.0, 0.0},
    {23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0},
};

/* phi_min: below it the locus is z(phi) = i phi + c phi^{p+1} + ... with the
 * real part under the rounding of z (c phi^p < 1e-12), so its crossings
 * cannot be told from noise; the scan starts there, and a pole whose
 * damping is below that resolution (|cos theta| < AB_AXIS) counts as on the
 * axis. */
typedef struct ab_method {
  int k;
  const double *beta;
  double phi_min;
} ab_method;

#define AB_AXIS 1e-11

/* sigma(zeta) = sum_j beta_j zeta^{k-1-j}. */
static double complex ab_sigma(const ab_method *m, double complex zeta) {
  double complex acc = 0.0;
  for (int j = 0; j < m->k; j++)
    acc = acc * zeta + m->beta[j];
  return acc;
}

/* rho(e^{i phi}) = e^{i (k-1) phi} (e^{i phi} - 1), with e^{i phi} - 1 =
 * -2 sin^2(phi/2) + i sin(phi) so that small phi keeps its digits. */
static double complex ab_rho(const ab_method *m, double phi) {
  double sh = sin(0.5 * phi);
  return cexp(I * (double)(m->k - 1) * phi) * (-2.0 * sh * sh + I * sin(phi));
}

/* Largest root modulus of rho(zeta) - z sigma(zeta) (monic, degree k <= 3) by
 * the Durand-Kerner iteration (Weierstrass 1891; Kerner 1966). */
static double ab_max_root(const ab_method *m, double complex z) {
  double complex p[4]; /* monic, p[i] the coefficient of zeta^i */
  int k = m->k;
  for (int i = 0; i <= k; i++)
    p[i] = 0.0;
  p[k] = 1.0;
  p[k - 1] = -1.0;
  for (int j = 0; j < k; j++)
    p[k - 1 - j] -= z * m->beta[j];
  double complex x[3], seed = 0.4 + 0.9 * I;
  for (int i = 0; i < k; i++)
    x[i] = cpow(seed, i) * (1.0 + cabs(z));
  for (int it = 0; it < 500; it++) {
    double change = 0.0;
    for (int i = 0; i < k; i++) {
      double complex num = p[k];
      for (int d = k - 1; d >= 0; d--)
        num = num * x[i] + p[d];
      double complex den = 1.0;
      for (int j = 0; j < k; j++)
        if (j != i)
          den *= x[i] - x[j];
      double complex dx = den != 0.0 ? num / den : 1e-3;
      x[i] -= dx;
      if (cabs(dx) > change)
        change = cabs(dx);
    }
    if (change <= 1e-15 * (1.0 + cabs(z)))
      break;
  }
  double best = 0.0;
  for (int i = 0; i < k; i++)
    if (cabs(x[i]) > best)
      best = cabs(x[i]);
  return best;
}

static int ab_stable(const ab_method *m, double complex dir, double x) {
  return ab_max_root(m, x * dir) <= 1.0;
}

/* The i-th point of the phi grid on (0, 2 pi): geometric from lo to 1e-2,
 * uniform in between, and the mirror image near 2 pi. */
static double phi_at(int i, double lo) {
  const double two_pi = 6.28318530717958647692, hi = 1e-2;
  if (i < PHI_GEOM)
    return lo * pow(hi / lo, (double)i / PHI_GEOM);
  i -= PHI_GEOM;
  if (i < PHI_UNIFORM)
    return hi + (two_pi - 2.0 * hi) * (double)i / PHI_UNIFORM;
  i -= PHI_UNIFORM;
  return two_pi - lo * pow(hi / lo, 1.0 - (double)i / PHI_GEOM);
}

/* Im and Re of z(phi) e^{-i theta}, up to the positive factor |sigma|^2. */
static double complex locus(const ab_method *m, double complex conj_dir, double phi) {
  return ab_rho(m, phi) * conj(ab_sigma(m, cexp(I * phi))) * conj_dir;
}

static double crossing_x(const ab_method *m, double complex conj_dir, double phi) {
  return creal(ab_rho(m, phi) / ab_sigma(m, cexp(I * phi)) * conj_dir);
}

/* The crossings x > 0 of the ray with the boundary locus, sorted; returns
 * their count (at most MAX_CROSSINGS). */
static int ab_crossings(const ab_method *m, double complex dir, double *xs) {
  double complex cd = conj(dir);
  int nc = 0, npts = 2 * PHI_GEOM + PHI_UNIFORM;
  double pa = phi_at(0, m->phi_min), fa = cimag(locus(m, cd, pa));
  for (int i = 1; i < npts && nc < MAX_CROSSINGS; i++) {
    double pb = phi_at(i, m->phi_min), fb = cimag(locus(m, cd, pb));
    if ((fa < 0.0 && fb >= 0.0) || (fa > 0.0 && fb <= 0.0)) {
      double lo = pa, hi = pb, flo = fa;
      for (int it = 0; it < BISECT_ITERS && hi - lo > 4.0 * DBL_EPSILON * hi; it++) {
        double mid = 0.5 * (lo + hi), fm = cimag(locus(m, cd, mid));
        if ((fm < 0.0) == (flo < 0.0) && fm != 0.0) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      double x = crossing_x(m, cd, 0.5 * (lo + hi));
      if (x > 0.0)
        xs[nc++] = x;
    }
    pa = pb;
    fa = fb;
  }
  for (int i = 1; i < nc; i++) /* insertion sort: a handful of values */
    for (int j = i; j > 0 && xs[j - 1] > xs[j]; j--) {
      double tmp = xs[j];
      xs[j] = xs[j - 1];
      xs[j - 1] = tmp;
    }
  return nc;
}

static double ab_limit(const ab_method *m, double cth) {
  if (cth > -AB_AXIS)
    cth = 0.0;
  double sth = sqrt(fmax(0.0, 1.0 - cth * cth));
  double complex dir = cth + sth * I;
  double xs[MAX_CROSSINGS];
  int nc = ab_crossings(m, dir, xs);
  int first_stable = cth < 0.0 ? 1 : ab_stable(m, dir, nc > 0 ? 0.5 * xs[0] : 1.0);
  if (!first_stable)
    return 0.0;
  for (int i = 0; i < nc; i++) {
    double next = i + 1 < nc ? 0.5 * (xs[i] + xs[i + 1]) : 2.0 * xs[i] + 1.0;
    if (!ab_stable(m, dir, next))
      return xs[i];
  }
  return INFINITY;
}

/* ---- Per method ---- */

/* The kinds of region: the exact propagator e^z (no limit), explicit RK,
 * Adams-Bashforth, an A-stable theta method (no limit). */
enum { REGION_EXACT = 0, REGION_RK = 1, REGION_AB = 2, REGION_THETA = 3 };

typedef struct method_region {
  int kind;
  double r[MAX_DEG + 1];
  int s;
  ab_method ab;
  double theta;
} method_region;

static int region_of(deco_ctx *ctx, const deco_stepper_type *t, method_region *mr) {
  unsigned fl = deco_stepper_type_flags(t);
  if (deco_stepper_type_tableau(t, NULL, NULL, NULL, NULL)) {
    mr->kind = REGION_RK;
    mr->s = rk_poly(t, mr->r);
    return DECO_OK;
  }
  /* exact and taylor: no stability limit (taylor's step is limited by the
   * convergence of its series, DECO_TAYLOR_RHO_H). */
  if (fl & (DECO_STEPPER_EXACT | DECO_STEPPER_FREE)) {
    mr->kind = REGION_EXACT;
    return DECO_OK;
  }
  if ((fl & DECO_STEPPER_IMPLICIT) && t->param >= 0.5) {
    mr->kind = REGION_THETA;
    mr->theta = t->param;
    return DECO_OK;
  }
  if ((fl & DECO_STEPPER_MULTISTEP) && (t->param == 2.0 || t->param == 3.0)) {
    mr->kind = REGION_AB;
    mr->ab.k = (int)t->param;
    mr->ab.beta = ab_beta[mr->ab.k - 2];
    mr->ab.phi_min = pow(1e-12, 1.0 / (double)t->order);
    return DECO_OK;
  }
  return DECO_RAISE(ctx, DECO_EUNSUPPORTED, "the stability region of %s is not known",
                    deco_stepper_type_name(t));
}

int deco_stepper_type_stable_step(deco_ctx *ctx, const deco_stepper_type *t, const deco_root *poles,
                                  size_t n, double *h) {
  if (!t || !h || (n > 0 && !poles))
    return DECO_RAISE(ctx, DECO_EINVAL, "stable step: missing method, poles or result");
  method_region mr = {0};
  int rc = region_of(ctx, t, &mr);
  if (rc != DECO_OK)
    return rc;
  *h = INFINITY;
  if (mr.kind == REGION_EXACT || mr.kind == REGION_THETA)
    return DECO_OK;
  double tol = deco_analysis_axis_tol(poles, n), last_re = NAN, last_im = NAN, last_x = 0.0;
  for (size_t i = 0; i < n; i++) {
    double re = poles[i].re, im = fabs(poles[i].im), r = hypot(re, im);
    if (!(r > tol) || re > tol)
      continue;
    if (fabs(re) <= tol)
      re = 0.0;
    double x;
    if (re == last_re && im == last_im) {
      x = last_x; /* the conjugate or a repeated pole */
    } else {
      double cth = fmax(-1.0, fmin(0.0, re / r));
      x = mr.kind == REGION_RK ? rk_limit(mr.r, mr.s, cth) : ab_limit(&mr.ab, cth);
      last_re = re;
      last_im = im;
      last_x = x;
    }
    if (x / r < *h)
      *h = x / r;
  }
  return DECO_OK;
}

/* |R(z)| by Horner's rule on the coefficients r[0..s]. */
static double rk_growth(const method_region *mr, double complex z) {
  double complex acc = mr->r[mr->s];
  for (int k = mr->s - 1; k >= 0; k--)
    acc = acc * z + mr->r[k];
  return cabs(acc);
}

static double growth_at(const method_region *mr, double complex z) {
  if (mr->kind == REGION_RK)
    return rk_growth(mr, z);
  if (mr->kind == REGION_AB)
    return ab_max_root(&mr->ab, z);
  if (mr->kind == REGION_THETA) {
    double complex den = 1.0 - mr->theta * z;
    return den == 0.0 ? INFINITY : cabs((1.0 + (1.0 - mr->theta) * z) / den);
  }
  return exp(creal(z));
}

int deco_stepper_type_growth(deco_ctx *ctx, const deco_stepper_type *t, const deco_root *z,
                             size_t n, double *g) {
  if (!t || (n > 0 && (!z || !g)))
    return DECO_RAISE(ctx, DECO_EINVAL, "growth: missing method, points or result");
  method_region mr = {0};
  int rc = region_of(ctx, t, &mr);
  if (rc != DECO_OK)
    return rc;
  for (size_t i = 0; i < n; i++) {
    double complex zi = z[i].re + z[i].im * I;
    g[i] = isfinite(z[i].re) && isfinite(z[i].im) ? growth_at(&mr, zi) : NAN;
  }
  return DECO_OK;
}
