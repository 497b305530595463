/* Step information (DESIGN section 4) from the exact response.
 *
 * For each output: the inputs that drive it (structurally) must all be
 * steps; the subsystem it sees (states reached from those inputs or from a
 * nonzero initial state, and read by the output) gives the steady state by
 * the final-value theorem (dcgain.c) when its poles are all in the open left
 * half plane.  The response itself is the exact one of model plus signal
 * exosystems (exact.c): first on a fine uniform grid (the exact reference
 * stream, reference.c), which brackets every level crossing, the last exit
 * from the 2 % band and the peak; then each is refined inside its bracket
 * of one or two grid intervals, by bisection (60 halvings: far below the
 * rounding of t) for the crossings, and for the peak on the sign of
 * y' = c' (M z)_x.
 *
 * Cost.  Inside a bracket the response is evaluated from the state at the
 * bracket's start, z_a (from a second pass of the stream, which stops at
 * the few bracket starts), by its Taylor series: with ||M||_1 l <= 1,
 * y(s0 + tau) = d' u + sum_m (tau^m / m!) c' (M^m z(s0))_x converges after
 * SERIES_TERMS terms to below 1e-19 of ||c|| ||z||, without cancellation
 * (no term exceeds ||c|| ||z||), so each bracket costs SERIES_TERMS products
 * with M and then every evaluation O(SERIES_TERMS).  A bracket longer than
 * 1 / ||M||_1 is walked in 2^j sub-intervals of length l (their ends from
 * the series, or from one propagator e^{M l} when there are many), and
 * split at breakpoints, where w is set anew (a corner of y is a candidate
 * peak, a jump a crossing).  Computing e^{M (t - tb)} anew for every
 * evaluation, as this did before, took 139 s for the 200-state chain of
 * bench/gen_chain.py (180 long double exponentials of dimension 201);
 * docs/performance.md has the figures now.  Where even 1024 sub-intervals
 * leave ||M||_1 l > 1 (a badly scaled or very stiff subsystem), the
 * evaluations inside a sub-interval fall back to that exponential. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdint.h>
#include <string.h>

#include "analysis_impl.h"
#include "decosim/dense.h"

#define GRID_MIN 2000
#define GRID_MAX 200000
#define PER_PERIOD 32.0
#define BISECTIONS 60
#define SERIES_TERMS 20  /* 1 / 21! = 2e-20 */
#define SERIES_THETA 1.0 /* ||M||_1 l at most this for the series */
#define MAX_SPLIT 1024
#define PROPAGATE_FROM 16 /* more sub-intervals than this: their ends from e^{M l} */
#define NSLOTS 4          /* bracket starts: the two levels, the band exit, the peak */
/* The grid in long double up to this many augmented states (as a run's
 * reference), in double above: on the 200-state chain the long double
 * exponential and passes took 3.7 of 4.7 s, and the double grid's rounding
 * (a few ulps per grid step, about 1e-13 of the response after 2000 steps)
 * only moves the brackets' starting states by as much. */
#define GRID_EXT_MAX 64

/* The exact response of one output's subsystem. */
typedef struct resp {
  deco_ctx *ctx;
  const deco_env *env;
  int k, m, dim;
  deco_system *sub;
  deco_exact *ex;
  double *c, *d; /* the output row: k and m entries */
  double *u;     /* m inputs */
  double *bp;    /* breakpoints in (0, t_end) */
  size_t nb;
  double mnorm;            /* ||M||_1 */
  double *g;               /* dim: M' c over the x part, so that y' = g' z (owns the
                            * block of the vectors below) */
  double *z0, *z1, *v, *w; /* dim each: sub-interval start and end, scratch */
  double *slots;           /* NSLOTS * dim: z at the bracket starts */
  double *E;               /* dim^2: the fallback exponential (owns P's block too) */
  double *P;               /* dim^2: e^{M pl}, the walk's propagator (pl 0: none yet) */
  double pl;
  /* The current sub-interval's series: y = du + sum gam[m] tau^m, y' =
   * sum dgam[m] tau^m; valid when series is set and has_series. */
  double gam[SERIES_TERMS + 1], dgam[SERIES_TERMS + 1];
  int series, has_series;
  int rc; /* the first error of an evaluation */
} resp;

static void resp_free(resp *r) {
  deco_exact_free(r->ex);
  deco_system_free(r->sub);
  deco_free(r->c);
  deco_free(r->d);
  deco_free(r->u);
  deco_free(r->bp);
  deco_free(r->g);
  deco_free(r->E);
}

static void keep_error(resp *r, int rc) {
  if (rc != DECO_OK && r->rc == DECO_OK)
    r->rc = rc;
}

/* d' u(t) from the side given. */
static double feedthrough(resp *r, double t, int side) {
  double y = 0.0;
  deco_env_eval(r->env, t, side, r->u);
  for (int j = 0; j < r->m; j++)
    y += r->d[j] * r->u[j];
  return y;
}

static double dot_x(const resp *r, const double *a, const double *z) {
  double y = 0.0;
  for (int i = 0; i < r->k; i++)
    y += a[i] * z[i];
  return y;
}

static double dot(int n, const double *a, const double *z) {
  double y = 0.0;
  for (int i = 0; i < n; i++)
    y += a[i] * z[i];
  return y;
}

/* ---- One walk: a bracket [a, b] in sub-intervals ---- */

typedef struct walk {
  resp *r;
  double b;
  double p0, p1; /* the current piece (no breakpoint inside) */
  size_t ib;     /* the next breakpoint after p0 */
  long S, i;     /* its sub-intervals, and the current one */
  double ell;
  int use_P;     /* ends from r->P, not from the series */
  double s0, s1; /* the current sub-interval; z0 at s0 (right), z1 at s1 (left) */
  double du;     /* d' u on the piece */
} walk;

/* The series of the sub-interval starting at z0 (l = w->ell): gam and dgam,
 * and z1 = z(s0 + l) from the same vectors when end is set. */
static void series_at(walk *w, int end) {
  resp *r = w->r;
  int d = r->dim;
  double f = 1.0, lf = 1.0, beta[SERIES_TERMS + 2];
  memcpy(r->v, r->z0, (size_t)d * sizeof *r->v);
  if (end)
    memcpy(r->z1, r->z0, (size_t)d * sizeof *r->z1);
  for (int m = 0; m <= SERIES_TERMS + 1; m++) {
    beta[m] = dot_x(r, r->c, r->v);
    if (m == SERIES_TERMS + 1)
      break;
    deco_gemv(d, d, r->ex->M, r->v, r->w);
    memcpy(r->v, r->w, (size_t)d * sizeof *r->v);
    if (end) {
      lf *= w->ell / (double)(m + 1);
      for (int i = 0; i < d; i++)
        r->z1[i] += lf * r->v[i];
    }
  }
  for (int m = 0; m <= SERIES_TERMS; m++) {
    r->gam[m] = beta[m] / f;
    r->dgam[m] = beta[m + 1] / f;
    f *= (double)(m + 1);
  }
  r->has_series = 1;
}

/* z1 and the series (when it converges) of sub-interval i of the piece. */
static int sub_start(walk *w) {
  resp *r = w->r;
  w->s0 = w->i == 0 ? w->p0 : w->p0 + (double)w->i * w->ell;
  w->s1 = w->i + 1 == w->S ? w->p1 : w->p0 + (double)(w->i + 1) * w->ell;
  r->has_series = 0;
  if (r->dim == 0)
    return DECO_OK;
  if (!w->use_P) {
    series_at(w, 1);
    return DECO_OK;
  }
  if (r->pl != w->ell) {
    int rc = deco_exact_expm(r->ctx, r->ex, w->ell, r->P);
    if (rc != DECO_OK)
      return rc;
    r->pl = w->ell;
  }
  deco_gemv(r->dim, r->dim, r->P, r->z0, r->z1);
  return DECO_OK;
}

/* The piece from p0: its end, sub-intervals and d' u. */
static int piece_start(walk *w) {
  resp *r = w->r;
  while (w->ib < r->nb && r->bp[w->ib] <= w->p0)
    w->ib++;
  w->p1 = w->ib < r->nb && r->bp[w->ib] < w->b ? r->bp[w->ib] : w->b;
  double L = w->p1 - w->p0, x = r->mnorm * L / SERIES_THETA;
  w->S = 1;
  while ((double)w->S < x && w->S < MAX_SPLIT)
    w->S *= 2;
  w->ell = L / (double)w->S;
  r->series = r->mnorm * w->ell <= SERIES_THETA;
  w->use_P = w->S > PROPAGATE_FROM || !r->series;
  w->i = 0;
  w->du = feedthrough(r, w->p0, DECO_SIDE_RIGHT);
  return sub_start(w);
}

static int walk_start(walk *w, resp *r, double a, double b, const double *za) {
  memset(w, 0, sizeof *w);
  w->r = r;
  w->b = b;
  w->p0 = a;
  if (r->dim > 0)
    memcpy(r->z0, za, (size_t)r->dim * sizeof *za);
  return piece_start(w);
}

/* Whether s1 ends the piece at a breakpoint (w jumps there). */
static int at_breakpoint(const walk *w) {
  return w->i + 1 == w->S && w->p1 < w->b;
}

/* The next sub-interval: 1, 0 at the end of the bracket, or an error (< 0). */
static int walk_next(walk *w) {
  resp *r = w->r;
  int rc = deco_ctx_poll(r->ctx);
  if (rc != DECO_OK)
    return rc;
  if (w->s1 >= w->b)
    return 0;
  if (r->dim > 0)
    memcpy(r->z0, r->z1, (size_t)r->dim * sizeof *r->z0);
  if (w->i + 1 < w->S) {
    w->i++;
    rc = sub_start(w);
    return rc != DECO_OK ? rc : 1;
  }
  w->p0 = w->p1;
  if (r->dim > r->k && (rc = deco_exact_exo_at(r->ctx, r->ex, w->p0, r->z0 + r->k)) != DECO_OK)
    return rc;
  rc = piece_start(w);
  return rc != DECO_OK ? rc : 1;
}

/* y and y' at s0 + tau inside the current sub-interval. */
static void eval_inside(walk *w, double tau, double *y, double *slope) {
  resp *r = w->r;
  *y = w->du;
  *slope = 0.0;
  if (r->dim == 0)
    return;
  if (r->series) {
    if (!r->has_series)
      series_at(w, 0);
    double a = r->gam[SERIES_TERMS], da = r->dgam[SERIES_TERMS];
    for (int m = SERIES_TERMS - 1; m >= 0; m--) {
      a = a * tau + r->gam[m];
      da = da * tau + r->dgam[m];
    }
    *y += a;
    *slope = da;
    return;
  }
  int rc = deco_exact_expm(r->ctx, r->ex, tau, r->E);
  if (rc != DECO_OK) {
    keep_error(r, rc);
    *y = *slope = NAN;
    return;
  }
  deco_gemv(r->dim, r->dim, r->E, r->z0, r->v);
  *y += dot_x(r, r->c, r->v);
  *slope = dot(r->dim, r->g, r->v);
}

static double y_inside(walk *w, double t) {
  double y, sl;
  eval_inside(w, t - w->s0, &y, &sl);
  return y;
}

static double slope_inside(walk *w, double t) {
  double y, sl;
  eval_inside(w, t - w->s0, &y, &sl);
  return sl;
}

/* y at s0 (from the right) and at s1 (from the left), y' at both. */
static double y_start(const walk *w) {
  return w->du + dot_x(w->r, w->r->c, w->r->z0);
}
static double y_end(const walk *w) {
  return w->du + dot_x(w->r, w->r->c, w->r->z1);
}
static double slope_start(const walk *w) {
  return dot(w->r->dim, w->r->g, w->r->z0);
}
static double slope_end(const walk *w) {
  return dot(w->r->dim, w->r->g, w->r->z1);
}
/* y at a breakpoint s1 from the right (x carries over, u jumps). */
static double y_after(walk *w) {
  return feedthrough(w->r, w->s1, DECO_SIDE_RIGHT) + dot_x(w->r, w->r->c, w->r->z1);
}

/* ---- The response's setup ---- */

/* The subsystem as a deco_system of its own (one output); from_rest: with
 * x0 = 0 (the response of one input pair, as Octave's step). */
static deco_system *make_sub(deco_ctx *ctx, const deco_reach *rc, int i, double *c, double *d,
                             int from_rest) {
  int k = rc->count, m = deco_system_ninputs(rc->sys);
  double *A = deco_alloc(ctx, (size_t)k * k + 1, sizeof *A);
  double *B = deco_alloc(ctx, (size_t)k * m + 1, sizeof *B);
  double *x0 = deco_alloc(ctx, (size_t)k + 1, sizeof *x0);
  deco_system *sub = NULL;
  deco_coo cA = {0}, cB = {0}, cC = {0}, cD = {0};
  if (A && B && x0) {
    deco_reach_dense(rc, i, A, B, c, d);
    const double *sx0 = deco_system_x0(rc->sys);
    for (int a = 0; a < k; a++)
      x0[a] = sx0 && !from_rest ? sx0[rc->idx[a]] : 0.0;
    if (deco_coo_from_dense(ctx, &cA, k, k, A) == DECO_OK &&
        deco_coo_from_dense(ctx, &cB, k, m, B) == DECO_OK &&
        deco_coo_from_dense(ctx, &cC, 1, k, c) == DECO_OK &&
        deco_coo_from_dense(ctx, &cD, 1, m, d) == DECO_OK)
      sub = deco_system_from_coo(ctx, &cA, &cB, &cC, &cD, x0);
  }
  deco_coo_clear(&cA);
  deco_coo_clear(&cB);
  deco_coo_clear(&cC);
  deco_coo_clear(&cD);
  deco_free(A);
  deco_free(B);
  deco_free(x0);
  return sub;
}

/* ||M||_1 and g = M' c over the x part. */
static void resp_norms(resp *r) {
  int d = r->dim;
  const double *M = r->ex->M;
  r->mnorm = 0.0;
  for (int j = 0; j < d; j++) {
    double col = 0.0, gj = 0.0;
    for (int i = 0; i < d; i++)
      col += fabs(M[i + (size_t)j * d]);
    for (int i = 0; i < r->k; i++)
      gj += r->c[i] * M[i + (size_t)j * d];
    r->g[j] = gj;
    if (col > r->mnorm)
      r->mnorm = col;
  }
}

static int resp_init(deco_ctx *ctx, resp *r, const deco_reach *rc, int i, const deco_env *env,
                     double t_end, int from_rest) {
  memset(r, 0, sizeof *r);
  r->ctx = ctx;
  r->env = env;
  r->k = rc->count;
  r->m = deco_system_ninputs(rc->sys);
  r->c = deco_alloc(ctx, (size_t)r->k + 1, sizeof *r->c);
  r->d = deco_alloc(ctx, (size_t)r->m + 1, sizeof *r->d);
  r->u = deco_alloc(ctx, (size_t)r->m + 1, sizeof *r->u);
  if (!r->c || !r->d || !r->u)
    return DECO_ENOMEM;
  int status = deco_env_breakpoints(ctx, env, 0.0, t_end, &r->bp, &r->nb);
  if (status != DECO_OK)
    return status;
  if (r->k == 0) {
    double dummy = 0.0;
    deco_reach_dense(rc, i, &dummy, &dummy, r->c, r->d);
    return DECO_OK;
  }
  if (!(r->sub = make_sub(ctx, rc, i, r->c, r->d, from_rest)))
    return deco_ctx_status(ctx);
  if (!(r->ex = deco_exact_alloc(ctx, r->sub, env)))
    return deco_ctx_status(ctx);
  r->dim = deco_exact_dim(r->ex);
  size_t d = (size_t)r->dim, dd = d * d;
  /* Two blocks: the vectors (g, z0, z1, v, w, the slots) and the matrices. */
  if (!(r->g = deco_alloc(ctx, (5 + NSLOTS) * d, sizeof *r->g)) ||
      !(r->E = deco_alloc(ctx, 2 * dd, sizeof *r->E)))
    return DECO_ENOMEM;
  r->z0 = r->g + d;
  r->z1 = r->g + 2 * d;
  r->v = r->g + 3 * d;
  r->w = r->g + 4 * d;
  r->slots = r->g + 5 * d;
  r->P = r->E + dd;
  resp_norms(r);
  return DECO_OK;
}

/* ---- The metrics ---- */

typedef struct grid {
  size_t count;
  double t_end, dt;
  double *Y;
} grid;

static double grid_t(const grid *g, size_t k) {
  return deco_grid_time(k, g->count, g->t_end, g->dt);
}

/* Where the refinements start: grid index and slot of z per bracket. */
typedef struct brackets {
  size_t k[NSLOTS]; /* the bracket's first grid index; SIZE_MAX: none */
} brackets;

enum { B_LOW, B_HIGH, B_BAND, B_PEAK };

static const double *slot(const resp *r, int b) {
  return r->dim > 0 ? r->slots + (size_t)b * (size_t)r->dim : NULL;
}

/* The first time s y(t) >= level in the bracket that starts at b's index
 * (s Y reaches it first at the next grid point). */
static double first_reach(resp *r, const grid *g, const brackets *br, int b, double s,
                          double level) {
  size_t k = br->k[b];
  double a = grid_t(g, k), e = grid_t(g, k + 1);
  walk w;
  int rc = walk_start(&w, r, a, e, slot(r, b));
  while (rc >= 0) {
    if (s * y_end(&w) >= level) {
      double lo = w.s0, hi = w.s1;
      for (int it = 0; it < BISECTIONS; it++) {
        double mid = 0.5 * (lo + hi);
        if (s * y_inside(&w, mid) >= level)
          hi = mid;
        else
          lo = mid;
      }
      return hi;
    }
    if (at_breakpoint(&w) && s * y_after(&w) >= level)
      return w.s1;
    if ((rc = walk_next(&w)) == 0)
      break;
  }
  keep_error(r, rc < 0 ? rc : DECO_OK);
  return e;
}

/* The first grid index where s Y >= level, or count. */
static size_t first_index(const grid *g, double s, double level) {
  size_t k = 0;
  while (k < g->count && !(s * g->Y[k] >= level))
    k++;
  return k;
}

/* The rise time: 10 % to 90 % of the steady state, levels from 0. */
static double rise_time(resp *r, const grid *g, const brackets *br, double yss) {
  double s = yss > 0.0 ? 1.0 : -1.0, t[2], level[2] = {0.1 * fabs(yss), 0.9 * fabs(yss)};
  for (int l = 0; l < 2; l++) {
    size_t k = first_index(g, s, level[l]);
    if (k == g->count)
      return NAN;
    t[l] = k == 0 ? 0.0 : first_reach(r, g, br, l == 0 ? B_LOW : B_HIGH, s, level[l]);
  }
  return t[1] - t[0];
}

/* The last grid index with |Y - yss| > band: count when none, and count
 * + 1 when the last sample is outside. */
static size_t last_outside(const grid *g, double yss) {
  double band = 0.02 * fabs(yss);
  if (fabs(g->Y[g->count - 1] - yss) > band)
    return g->count + 1;
  size_t last = g->count;
  for (size_t k = 0; k < g->count; k++)
    if (fabs(g->Y[k] - yss) > band)
      last = k;
  return last;
}

/* The last time |y - yss| > 2 % |yss|: 0 if never, NaN if still at t_end. */
static double settling_time(resp *r, const grid *g, double yss) {
  double band = 0.02 * fabs(yss);
  size_t last = last_outside(g, yss);
  if (last == g->count + 1)
    return NAN;
  if (last == g->count)
    return 0.0;
  double a = grid_t(g, last), e = grid_t(g, last + 1), found = a;
  walk w;
  int rc = walk_start(&w, r, a, e, slot(r, B_BAND));
  while (rc >= 0) {
    int out0 = fabs(y_start(&w) - yss) > band, out1 = fabs(y_end(&w) - yss) > band;
    if (out0 && !out1) {
      double lo = w.s0, hi = w.s1;
      for (int it = 0; it < BISECTIONS; it++) {
        double mid = 0.5 * (lo + hi);
        if (fabs(y_inside(&w, mid) - yss) > band)
          lo = mid;
        else
          hi = mid;
      }
      found = lo;
    } else if (out1 && at_breakpoint(&w) && !(fabs(y_after(&w) - yss) > band)) {
      found = w.s1; /* leaves the band by a jump */
    }
    if ((rc = walk_next(&w)) == 0)
      break;
  }
  keep_error(r, rc < 0 ? rc : DECO_OK);
  return found;
}

/* The grid index of the peak of s y (first reached), and whether it is
 * still approaching at t_end. */
static size_t peak_index(const resp *r, const grid *g, double yss, double *best) {
  double s = yss > 0.0 ? 1.0 : -1.0;
  size_t kb = 0;
  *best = -INFINITY;
  for (size_t k = 0; k < g->count; k++)
    if (s * g->Y[k] > *best) {
      *best = s * g->Y[k];
      kb = k;
    }
  /* A dynamic response that creeps up to its final value (a fast lag that
   * reaches 1 - 1e-16 early) is still approaching at t_end up to rounding:
   * its peak is the value at t_end, not the first grid point that rounded
   * highest.  (Without states the response is a true plateau, first reached
   * where it starts.) */
  double last = s * g->Y[g->count - 1];
  if (r->k > 0 && last >= *best - 16.0 * DBL_EPSILON * fmax(fabs(*best), fabs(yss))) {
    *best = last;
    kb = g->count - 1;
  }
  return kb;
}

/* Peak (signed, on the side of yss), its first time, and the overshoot:
 * inside [t_{kb-1}, t_{kb+1}] the largest of the smooth maxima (roots of y'
 * from + to -) and of the values at breakpoints (corners, from either
 * side). */
static void peak(resp *r, const grid *g, double yss, deco_step_info *info) {
  double s = yss > 0.0 ? 1.0 : -1.0, best;
  size_t kb = peak_index(r, g, yss, &best);
  double tp = grid_t(g, kb);
  if (kb > 0 && kb + 1 < g->count) {
    walk w;
    int rc = walk_start(&w, r, grid_t(g, kb - 1), grid_t(g, kb + 1), slot(r, B_PEAK));
    while (rc >= 0) {
      if (s * slope_start(&w) > 0.0 && s * slope_end(&w) < 0.0) {
        /* A smooth maximum: the root of y', to the rounding of t (a maximum
         * located from values of y alone is only good to sqrt(eps)). */
        double a = w.s0, b = w.s1;
        for (int it = 0; it < BISECTIONS; it++) {
          double mid = 0.5 * (a + b);
          if (s * slope_inside(&w, mid) > 0.0)
            a = mid;
          else
            b = mid;
        }
        double tr = 0.5 * (a + b), fr = s * y_inside(&w, tr);
        if (fr > best) {
          best = fr;
          tp = tr;
        }
      }
      if (at_breakpoint(&w)) {
        /* A corner, or a jump onto a plateau (first reached there, not at
         * the grid point after it). */
        double fl = s * y_end(&w), fa = s * y_after(&w), f = fmax(fl, fa);
        if (f > best || (f == best && w.s1 < tp)) {
          best = f;
          tp = w.s1;
        }
      }
      if ((rc = walk_next(&w)) == 0)
        break;
    }
    keep_error(r, rc < 0 ? rc : DECO_OK);
  }
  info->peak = s * best;
  info->peak_time = tp;
  info->overshoot_pct = fmax(0.0, 100.0 * (best - fabs(yss)) / fabs(yss));
}

/* The brackets the metrics will refine (as rise_time, settling_time and
 * peak find them), and z at their starts from a second pass of the
 * stream, which stops at each. */
static int bracket_states(resp *r, deco_exact_ref *ref, const grid *g, double yss, brackets *br) {
  double s = yss > 0.0 ? 1.0 : -1.0, best;
  for (int b = 0; b < NSLOTS; b++)
    br->k[b] = SIZE_MAX;
  for (int l = 0; l < 2; l++) {
    size_t k = first_index(g, s, (l == 0 ? 0.1 : 0.9) * fabs(yss));
    if (k > 0 && k < g->count)
      br->k[l == 0 ? B_LOW : B_HIGH] = k - 1;
  }
  size_t last = last_outside(g, yss);
  if (last < g->count)
    br->k[B_BAND] = last;
  size_t kb = peak_index(r, g, yss, &best);
  if (kb > 0 && kb + 1 < g->count)
    br->k[B_PEAK] = kb - 1;
  if (r->dim == 0)
    return DECO_OK;
  /* The distinct starts in increasing order, each read up to. */
  size_t want[NSLOTS];
  int nw = 0;
  for (int b = 0; b < NSLOTS; b++) {
    size_t k = br->k[b];
    int j = 0;
    if (k == SIZE_MAX)
      continue;
    while (j < nw && want[j] < k)
      j++;
    if (j < nw && want[j] == k)
      continue;
    memmove(want + j + 1, want + j, (size_t)(nw - j) * sizeof *want);
    want[j] = k;
    nw++;
  }
  deco_exact_ref_rewind(ref);
  for (int j = 0; j < nw; j++) {
    int rc =
        deco_exact_ref_read(r->ctx, ref, want[j] + 1 - deco_exact_ref_position(ref), NULL, NULL);
    if (rc != DECO_OK)
      return rc;
    for (int b = 0; b < NSLOTS; b++)
      if (br->k[b] == want[j])
        deco_exact_ref_state(ref, r->slots + (size_t)b * (size_t)r->dim);
  }
  return DECO_OK;
}

/* Grid intervals: GRID_MIN, or PER_PERIOD per period of the fastest
 * oscillation, at most GRID_MAX. */
static size_t grid_intervals(double t_end, double max_im) {
  double n = ceil(PER_PERIOD * t_end * max_im / 6.28318530717958647692);
  if (!(n > GRID_MIN))
    return GRID_MIN;
  return n > GRID_MAX ? GRID_MAX : (size_t)n;
}

static int metrics(deco_ctx *ctx, resp *r, double t_end, double max_im, deco_step_info *info) {
  grid g;
  size_t nint = grid_intervals(t_end, max_im);
  g.t_end = t_end;
  g.dt = t_end / (double)nint;
  g.count = deco_grid_count(t_end, g.dt);
  g.Y = deco_alloc(ctx, g.count, sizeof *g.Y);
  if (!g.Y)
    return DECO_ENOMEM;
  int rc = DECO_OK;
  deco_exact_ref *ref = NULL;
  if (r->k > 0) {
    ref = deco_exact_ref_alloc_in(ctx, r->sub, r->env, t_end, g.dt, 0, 0, GRID_EXT_MAX);
    rc = ref ? deco_exact_ref_read(ctx, ref, g.count, g.Y, NULL) : deco_ctx_status(ctx);
  } else {
    for (size_t k = 0; k < g.count; k++)
      g.Y[k] = feedthrough(r, grid_t(&g, k), DECO_SIDE_RIGHT);
  }
  brackets br;
  double yss = info->steady_state;
  if (rc == DECO_OK)
    rc = bracket_states(r, ref, &g, yss, &br);
  if (rc == DECO_OK) {
    info->rise_time = rise_time(r, &g, &br, yss);
    info->settling_time = settling_time(r, &g, yss);
    peak(r, &g, yss, info);
    rc = r->rc;
  }
  deco_exact_ref_free(ref);
  deco_free(g.Y);
  return rc;
}

/* ---- Per output ---- */

/* A rise or settling that t_end cuts off: say so, and where it ends, from
 * the same analysis over 4, 16 and 64 times the span (the first that
 * shows it), so that the user learns the --t-end that would. */
static int beyond_t_end(deco_ctx *ctx, deco_reach *r, const deco_env *env, int i, double t_end,
                        const deco_subset_gain *g, int from_rest, deco_step_info *info) {
  int rise = isnan(info->rise_time), settle = isnan(info->settling_time);
  if (rise) {
    snprintf(info->rise_text, sizeof info->rise_text,
             "does not reach 90 %% of its steady state by t_end = %g s", t_end);
  }
  if (settle) {
    snprintf(info->settling_text, sizeof info->settling_text,
             "not settled (within 2 %% of its steady state) by t_end = %g s", t_end);
  }
  for (double f = 4.0; f <= 64.0; f *= 4.0) {
    deco_step_info more;
    memset(&more, 0, sizeof more);
    more.steady_state = info->steady_state;
    resp re;
    int rc = resp_init(ctx, &re, r, i, env, f * t_end, from_rest);
    if (rc == DECO_OK)
      rc = metrics(ctx, &re, f * t_end, g->max_im, &more);
    resp_free(&re);
    if (rc != DECO_OK)
      return rc;
    if (!isnan(more.settling_time)) {
      if (settle)
        snprintf(info->settling_text, sizeof info->settling_text,
                 "not settled by t_end = %g s; settles at %.4g s (--t-end %g)", t_end,
                 more.settling_time, f * t_end);
      if (rise && !isnan(more.rise_time))
        snprintf(info->rise_text, sizeof info->rise_text,
                 "does not reach 90 %% of its steady state by t_end = %g s; rise time %.4g s "
                 "(--t-end %g)",
                 t_end, more.rise_time, f * t_end);
      return DECO_OK;
    }
  }
  return DECO_OK;
}

/* A step: an exosystem of one state and at most one breakpoint, before which
 * it is 0 (a pulse has two edges, or is nonzero before its one edge). */
static int is_step(const deco_signal *sig, double *amp) {
  const double *bp = NULL;
  size_t nb = deco_signal_breakpoints(sig, &bp);
  if (deco_signal_exo_dim(sig) != 1 || nb > 1)
    return 0;
  if (nb == 1 && deco_signal_value(sig, bp[0], DECO_SIDE_LEFT) != 0.0)
    return 0;
  *amp = deco_signal_value(sig, nb == 1 ? bp[0] : 0.0, DECO_SIDE_RIGHT);
  return 1;
}

/* Which inputs drive output i; u[j] their final values.  Returns 0 when
 * all of them (at least one) are steps, else sets info->why. */
static int driving_steps(deco_reach *r, const deco_env *env, int i, double *u,
                         deco_step_info *info) {
  int m = deco_system_ninputs(r->sys), any = 0;
  deco_csr D = deco_system_D(r->sys);
  for (int j = 0; j < m; j++) {
    deco_reach_reset(r);
    deco_reach_from_input(r, j);
    deco_reach_to_output(r, i);
    deco_reach_subset(r);
    int drives = r->count > 0;
    for (size_t p = D.rowptr[i]; p < D.rowptr[i + 1]; p++)
      drives |= D.col[p] == j && D.val[p] != 0.0;
    u[j] = 0.0;
    if (!drives)
      continue;
    if (!is_step(deco_env_signal(env, j), &u[j])) {
      info->why = "an input that drives it is not a step";
      return -1;
    }
    any = 1;
  }
  if (!any)
    info->why = "no input drives it";
  return any ? 0 : -1;
}

/* The metrics of output i for the input weights u over r's current subset
 * (marked by the caller), the response's signals from env. */
static int subset_metrics(deco_ctx *ctx, deco_reach *r, const deco_env *env, int i, double t_end,
                          const double *u, int from_rest, deco_step_info *info) {
  if (r->count > DECO_STEPINFO_MAX) {
    info->why = "the subsystem the output sees is too large for the step analysis";
    return DECO_OK;
  }
  deco_subset_gain g;
  int rc = deco_subset_gain_eval(ctx, r, i, u, &g);
  if (rc != DECO_OK)
    return rc;
  info->available = 1;
  if ((g.note != DECO_DC_OK && g.note != DECO_DC_ZERO) || g.value == 0.0) {
    /* A steady state of 0 has no percentages: the rise (10 % to 90 % of
     * it), the 2 % band and the overshoot are fractions of 0. */
    info->steady_state = g.note == DECO_DC_OK || g.note == DECO_DC_ZERO ? 0.0 : NAN;
    if (info->steady_state == 0.0) {
      info->rise_time_note = info->settling_time_note = info->overshoot_pct_note =
          "the steady state is 0: a percentage of it is not defined";
      info->peak_note = "the steady state is 0: the peak is taken on the side of the steady "
                        "state, which 0 does not have";
      if (g.note == DECO_DC_ZERO)
        info->steady_state_note = deco_analysis_dc_note_text(DECO_DC_ZERO);
    } else {
      info->steady_state_note = info->rise_time_note = info->settling_time_note =
          info->overshoot_pct_note = info->peak_note = deco_analysis_dc_note_text(g.note);
    }
    return DECO_OK;
  }
  info->steady_state = g.value;
  resp re;
  rc = resp_init(ctx, &re, r, i, env, t_end, from_rest);
  if (rc == DECO_OK)
    rc = metrics(ctx, &re, t_end, g.max_im, info);
  resp_free(&re);
  if (rc == DECO_OK && (isnan(info->rise_time) || isnan(info->settling_time)))
    rc = beyond_t_end(ctx, r, env, i, t_end, &g, from_rest, info);
  return rc;
}

static int one_output(deco_ctx *ctx, deco_reach *r, const deco_env *env, int i, double t_end,
                      double *u, deco_step_info *info) {
  if (driving_steps(r, env, i, u, info) != 0)
    return DECO_OK;
  int m = deco_system_ninputs(r->sys);
  deco_reach_reset(r);
  for (int j = 0; j < m; j++)
    if (u[j] != 0.0)
      deco_reach_from_input(r, j);
  deco_reach_from_x0(r);
  deco_reach_to_output(r, i);
  deco_reach_subset(r);
  return subset_metrics(ctx, r, env, i, t_end, u, 0, info);
}

/* Input j drives output i: through states, or directly (D). */
static int drives(deco_reach *r, int i, int j) {
  deco_csr D = deco_system_D(r->sys);
  deco_reach_reset(r);
  deco_reach_from_input(r, j);
  deco_reach_to_output(r, i);
  deco_reach_subset(r);
  int any = r->count > 0;
  for (size_t p = D.rowptr[i]; p < D.rowptr[i + 1]; p++)
    any |= D.col[p] == j && D.val[p] != 0.0;
  return any;
}

/* An environment with a unit step at t = 0 on input j and 0 on the others
 * (a step of amplitude 0: every signal a step, so that the response's
 * exosystem is the step's). */
static deco_env *unit_env(deco_ctx *ctx, int m, int j) {
  deco_env *env = deco_env_alloc(ctx, m);
  for (int k = 0; env && k < m; k++)
    if (deco_env_set(ctx, env, k, deco_signal_step(ctx, k == j ? 1.0 : 0.0, 0.0)) != DECO_OK) {
      deco_env_free(env);
      env = NULL;
    }
  return env;
}

int deco_analysis_step_info_pairs(deco_ctx *ctx, const deco_system *sys, double t_end,
                                  deco_step_info *info) {
  if (!(t_end > 0.0) || !isfinite(t_end))
    return DECO_RAISE(ctx, DECO_EINVAL, "step information: t_end must be positive, not %g", t_end);
  int p = deco_system_noutputs(sys), m = deco_system_ninputs(sys);
  size_t pm = (size_t)p * (size_t)m;
  for (size_t k = 0; k < pm; k++) {
    memset(&info[k], 0, sizeof info[k]);
    info[k].steady_state = info[k].rise_time = info[k].settling_time = NAN;
    info[k].overshoot_pct = info[k].peak = info[k].peak_time = NAN;
    info[k].why = "this input does not drive the output";
  }
  if (pm == 0)
    return DECO_OK;
  deco_reach r;
  if (deco_reach_init(ctx, &r, sys) != DECO_OK)
    return DECO_ENOMEM;
  double *u = deco_alloc(ctx, (size_t)m, sizeof *u);
  int rc = u ? DECO_OK : DECO_ENOMEM, phase = deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  for (int j = 0; rc == DECO_OK && j < m; j++) {
    deco_env *env = unit_env(ctx, m, j);
    if (!env) {
      rc = deco_ctx_status(ctx) ? deco_ctx_status(ctx) : DECO_ENOMEM;
      break;
    }
    for (int k = 0; k < m; k++)
      u[k] = k == j;
    for (int i = 0; rc == DECO_OK && i < p; i++) {
      deco_step_info *s = &info[(size_t)i * (size_t)m + (size_t)j];
      if ((rc = deco_ctx_poll(ctx)) != DECO_OK || !drives(&r, i, j))
        continue;
      /* drives() left the subset of input j and output i marked. */
      rc = subset_metrics(ctx, &r, env, i, t_end, u, 1, s);
      if (s->available)
        s->why = NULL;
    }
    deco_env_free(env);
  }
  if (rc == DECO_OK)
    deco_ctx_set_phase(ctx, phase);
  deco_free(u);
  deco_reach_clear(&r);
  return rc;
}

int deco_analysis_step_info(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            double t_end, deco_step_info *info) {
  if (!(t_end > 0.0) || !isfinite(t_end))
    return DECO_RAISE(ctx, DECO_EINVAL, "step information: t_end must be positive, not %g", t_end);
  int p = deco_system_noutputs(sys), m = deco_system_ninputs(sys);
  for (int i = 0; i < p; i++) {
    memset(&info[i], 0, sizeof info[i]);
    info[i].steady_state = info[i].rise_time = info[i].settling_time = NAN;
    info[i].overshoot_pct = info[i].peak = info[i].peak_time = NAN;
    info[i].why = "no input drives it";
  }
  if (m == 0)
    return DECO_OK;
  if (!env || deco_env_ninputs(env) != m || !deco_env_complete(env))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "step information: the environment must give a signal "
                      "for each of the %d inputs",
                      m);
  deco_reach r;
  if (deco_reach_init(ctx, &r, sys) != DECO_OK)
    return DECO_ENOMEM;
  double *u = deco_alloc(ctx, (size_t)m, sizeof *u);
  int rc = u ? DECO_OK : DECO_ENOMEM, phase = deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  for (int i = 0; rc == DECO_OK && i < p; i++) {
    /* An output costs a dense analysis and a pass over its grid. */
    if ((rc = deco_ctx_poll(ctx)) != DECO_OK)
      break;
    rc = one_output(ctx, &r, env, i, t_end, u, &info[i]);
    if (info[i].available)
      info[i].why = NULL;
  }
  if (rc == DECO_OK)
    deco_ctx_set_phase(ctx, phase);
  deco_free(u);
  deco_reach_clear(&r);
  return rc;
}

const char *deco_step_info_note(const deco_step_info *s, int field) {
  switch (field) {
  case DECO_SI_STEADY_STATE: return s->steady_state_note;
  case DECO_SI_RISE_TIME: return s->rise_text[0] ? s->rise_text : s->rise_time_note;
  case DECO_SI_SETTLING_TIME: return s->settling_text[0] ? s->settling_text : s->settling_time_note;
  case DECO_SI_OVERSHOOT: return s->overshoot_pct_note;
  case DECO_SI_PEAK: return s->peak_note;
  default: return NULL;
  }
}
