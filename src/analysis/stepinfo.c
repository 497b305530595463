/* Step information (DESIGN section 4) from the exact response.
 *
 * For each output: the inputs that drive it (structurally) must all be
 * steps; the subsystem it sees (states reached from those inputs or from a
 * nonzero initial state, and read by the output) gives the steady state by
 * the final-value theorem (dcgain.c) when its poles are all in the open left
 * half plane.  The response itself is the exact one of model plus signal
 * exosystems (exact.c): first on a fine uniform grid (deco_exact_reference),
 * which brackets every level crossing, the last exit from the 2 % band and
 * the peak; then each is refined on y(t) = c' e^{M (t - tb)} z(tb) + d' u(t)
 * from the last breakpoint tb <= t, by bisection for the crossings (60
 * halvings of a grid interval: far below the rounding of t), and for the
 * peak by bisection on the sign of y' = c' (M z)_x, or where y' does not
 * change sign inside the bracket (a breakpoint at the peak) by golden-section
 * search (Kiefer 1953; Press et al., Numerical Recipes, 3rd ed., 10.2). */
#include <float.h>
#include <math.h>
#include <string.h>

#include "analysis_impl.h"
#include "decosim/dense.h"

#define GRID_MIN 2000
#define GRID_MAX 200000
#define PER_PERIOD 32.0
#define BISECTIONS 60
#define GOLDEN_ITERS 100

/* The exact response of one output's subsystem. */
typedef struct resp {
  deco_ctx *ctx;
  const deco_env *env;
  int k, m, dim;
  deco_system *sub;
  deco_exact *ex;
  double *c, *d; /* the output row: k and m entries */
  double *E, *z, *u;
  double *zb; /* (nb + 1) * dim: z at 0 and at each breakpoint, from the right */
  double *bp;
  size_t nb;
  int rc; /* the first error of an evaluation */
} resp;

static void resp_free(resp *r) {
  deco_exact_free(r->ex);
  deco_system_free(r->sub);
  deco_free(r->c);
  deco_free(r->d);
  deco_free(r->E);
  deco_free(r->z);
  deco_free(r->u);
  deco_free(r->zb);
  deco_free(r->bp);
}

/* z <- e^{M h} z. */
static int propagate(resp *r, double h, double *z) {
  int rc = deco_exact_expm(r->ctx, r->ex, h, r->E);
  if (rc != DECO_OK)
    return rc;
  deco_gemv(r->dim, r->dim, r->E, z, r->z);
  memcpy(z, r->z, (size_t)r->dim * sizeof *z);
  return DECO_OK;
}

/* zb: the state at 0 and after each breakpoint (the exosystem set anew). */
static int resp_checkpoints(resp *r, const double *x0) {
  int rc = DECO_OK;
  memcpy(r->zb, x0, (size_t)r->k * sizeof *x0);
  rc = deco_exact_exo_at(r->ctx, r->ex, 0.0, r->zb + r->k);
  for (size_t q = 1; rc == DECO_OK && q <= r->nb; q++) {
    double *z = r->zb + q * (size_t)r->dim;
    memcpy(z, z - r->dim, (size_t)r->dim * sizeof *z);
    rc = propagate(r, r->bp[q - 1] - (q > 1 ? r->bp[q - 2] : 0.0), z);
    if (rc == DECO_OK)
      rc = deco_exact_exo_at(r->ctx, r->ex, r->bp[q - 1], z + r->k);
  }
  return rc;
}

/* y(t), right-continuous.  An error is kept in r->rc (and NaN returned). */
static double resp_eval(resp *r, double t) {
  double y = 0.0;
  deco_env_eval(r->env, t, DECO_SIDE_RIGHT, r->u);
  for (int j = 0; j < r->m; j++)
    y += r->d[j] * r->u[j];
  if (r->k == 0)
    return y;
  size_t q = 0;
  while (q < r->nb && r->bp[q] <= t)
    q++;
  double *z = r->zb + q * (size_t)r->dim, *tmp = r->z + r->dim;
  memcpy(tmp, z, (size_t)r->dim * sizeof *z);
  int rc = propagate(r, t - (q > 0 ? r->bp[q - 1] : 0.0), tmp);
  if (rc != DECO_OK) {
    if (r->rc == DECO_OK)
      r->rc = rc;
    return NAN;
  }
  for (int a = 0; a < r->k; a++)
    y += r->c[a] * tmp[a];
  return y;
}

/* y'(t) = c' (M z)_x: between breakpoints a step input is constant, so d' u
 * adds nothing.  0 without states. */
static double resp_slope(resp *r, double t) {
  if (r->k == 0)
    return 0.0;
  size_t q = 0;
  while (q < r->nb && r->bp[q] <= t)
    q++;
  double *tmp = r->z + r->dim;
  memcpy(tmp, r->zb + q * (size_t)r->dim, (size_t)r->dim * sizeof *tmp);
  int rc = propagate(r, t - (q > 0 ? r->bp[q - 1] : 0.0), tmp);
  if (rc != DECO_OK) {
    if (r->rc == DECO_OK)
      r->rc = rc;
    return NAN;
  }
  double slope = 0.0;
  const double *M = r->ex->M;
  for (int a = 0; a < r->k; a++) {
    double row = 0.0;
    for (int b = 0; b < r->dim; b++)
      row += M[a + (size_t)b * r->dim] * tmp[b];
    slope += r->c[a] * row;
  }
  return slope;
}

/* The subsystem as a deco_system of its own (one output). */
static deco_system *make_sub(deco_ctx *ctx, const deco_reach *rc, int i, double *c, double *d) {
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
      x0[a] = sx0 ? sx0[rc->idx[a]] : 0.0;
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

static int resp_init(deco_ctx *ctx, resp *r, const deco_reach *rc, int i, const deco_env *env,
                     double t_end) {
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
  if (r->k == 0) {
    double dummy = 0.0;
    deco_reach_dense(rc, i, &dummy, &dummy, r->c, r->d);
    return DECO_OK;
  }
  if (!(r->sub = make_sub(ctx, rc, i, r->c, r->d)))
    return deco_ctx_status(ctx);
  if (!(r->ex = deco_exact_alloc(ctx, r->sub, env)))
    return deco_ctx_status(ctx);
  r->dim = deco_exact_dim(r->ex);
  int status = deco_env_breakpoints(ctx, env, 0.0, t_end, &r->bp, &r->nb);
  if (status != DECO_OK)
    return status;
  size_t dd = (size_t)r->dim * r->dim;
  r->E = deco_alloc(ctx, dd, sizeof *r->E);
  r->z = deco_alloc(ctx, 2 * (size_t)r->dim, sizeof *r->z);
  r->zb = deco_alloc(ctx, (r->nb + 1) * (size_t)r->dim, sizeof *r->zb);
  if (!r->E || !r->z || !r->zb)
    return DECO_ENOMEM;
  return resp_checkpoints(r, deco_system_x0(r->sub));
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

/* The first time s y(t) >= level, given s Y[k] >= level first at k. */
static double first_reach(resp *r, const grid *g, double s, double level, size_t k) {
  if (k == 0)
    return 0.0;
  double lo = grid_t(g, k - 1), hi = grid_t(g, k);
  for (int it = 0; it < BISECTIONS; it++) {
    double mid = 0.5 * (lo + hi);
    if (s * resp_eval(r, mid) >= level)
      hi = mid;
    else
      lo = mid;
  }
  return hi;
}

/* The rise time: 10 % to 90 % of the steady state, levels from 0. */
static double rise_time(resp *r, const grid *g, double yss) {
  double s = yss > 0.0 ? 1.0 : -1.0, t[2], level[2] = {0.1 * fabs(yss), 0.9 * fabs(yss)};
  for (int l = 0; l < 2; l++) {
    size_t k = 0;
    while (k < g->count && !(s * g->Y[k] >= level[l]))
      k++;
    if (k == g->count)
      return NAN;
    t[l] = first_reach(r, g, s, level[l], k);
  }
  return t[1] - t[0];
}

/* The last time |y - yss| > 2 % |yss|: 0 if never, NaN if still at t_end. */
static double settling_time(resp *r, const grid *g, double yss) {
  double band = 0.02 * fabs(yss);
  if (fabs(g->Y[g->count - 1] - yss) > band)
    return NAN;
  size_t last = g->count;
  for (size_t k = 0; k < g->count; k++)
    if (fabs(g->Y[k] - yss) > band)
      last = k;
  if (last == g->count)
    return 0.0;
  double lo = grid_t(g, last), hi = grid_t(g, last + 1);
  for (int it = 0; it < BISECTIONS; it++) {
    double mid = 0.5 * (lo + hi);
    if (fabs(resp_eval(r, mid) - yss) > band)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

/* The maximum of s y on [a, b] by golden-section search; *tp its time. */
static double golden_max(resp *r, double s, double a, double b, double *tp) {
  const double gr = 0.61803398874989484820;
  double x1 = b - gr * (b - a), x2 = a + gr * (b - a);
  double f1 = s * resp_eval(r, x1), f2 = s * resp_eval(r, x2);
  for (int it = 0; it < GOLDEN_ITERS && b - a > 1e-15 * fmax(1.0, fabs(b)); it++) {
    if (f1 >= f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - gr * (b - a);
      f1 = s * resp_eval(r, x1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + gr * (b - a);
      f2 = s * resp_eval(r, x2);
    }
  }
  *tp = f1 >= f2 ? x1 : x2;
  return f1 >= f2 ? f1 : f2;
}

/* Peak (signed, on the side of yss), its first time, and the overshoot. */
static void peak(resp *r, const grid *g, double yss, deco_step_info *info) {
  double s = yss > 0.0 ? 1.0 : -1.0, best = -INFINITY;
  size_t kb = 0;
  for (size_t k = 0; k < g->count; k++)
    if (s * g->Y[k] > best) {
      best = s * g->Y[k];
      kb = k;
    }
  /* A dynamic response that creeps up to its final value (a fast lag that
   * reaches 1 - 1e-16 early) is still approaching at t_end up to rounding:
   * its peak is the value at t_end, not the first grid point that rounded
   * highest.  (Without states the response is a true plateau, first reached
   * where it starts.) */
  double last = s * g->Y[g->count - 1];
  if (r->k > 0 && last >= best - 16.0 * DBL_EPSILON * fmax(fabs(best), fabs(yss))) {
    best = last;
    kb = g->count - 1;
  }
  double tp = grid_t(g, kb);
  if (kb > 0 && kb + 1 < g->count) {
    double a = grid_t(g, kb - 1), b = grid_t(g, kb + 1), tr, fr;
    if (s * resp_slope(r, a) > 0.0 && s * resp_slope(r, b) < 0.0) {
      /* A smooth maximum: the root of y', to the rounding of t (a maximum
       * located from values of y alone is only good to sqrt(eps)). */
      for (int it = 0; it < BISECTIONS; it++) {
        double mid = 0.5 * (a + b);
        if (s * resp_slope(r, mid) > 0.0)
          a = mid;
        else
          b = mid;
      }
      tr = 0.5 * (a + b);
      fr = s * resp_eval(r, tr);
    } else {
      fr = golden_max(r, s, a, b, &tr); /* a corner: a breakpoint inside */
    }
    if (fr > best) {
      best = fr;
      tp = tr;
    }
  }
  info->peak = s * best;
  info->peak_time = tp;
  info->overshoot_pct = fmax(0.0, 100.0 * (best - fabs(yss)) / fabs(yss));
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
  if (r->k > 0) {
    rc = deco_exact_reference(ctx, r->sub, r->env, t_end, g.dt, g.Y, NULL);
  } else {
    for (size_t k = 0; k < g.count; k++)
      g.Y[k] = resp_eval(r, grid_t(&g, k));
  }
  if (rc == DECO_OK) {
    double yss = info->steady_state;
    info->rise_time = rise_time(r, &g, yss);
    info->settling_time = settling_time(r, &g, yss);
    peak(r, &g, yss, info);
    rc = r->rc;
  }
  deco_free(g.Y);
  return rc;
}

/* ---- Per output ---- */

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
  if (r->count > DECO_STEPINFO_MAX) {
    info->why = "the subsystem the output sees is too large for the step analysis";
    return DECO_OK;
  }
  deco_subset_gain g;
  int rc = deco_subset_gain_eval(ctx, r, i, u, &g);
  if (rc != DECO_OK)
    return rc;
  info->available = 1;
  if (g.note != DECO_DC_OK || g.value == 0.0) {
    info->steady_state = g.note == DECO_DC_OK ? 0.0 : NAN;
    return DECO_OK;
  }
  info->steady_state = g.value;
  resp re;
  rc = resp_init(ctx, &re, r, i, env, t_end);
  if (rc == DECO_OK)
    rc = metrics(ctx, &re, t_end, g.max_im, info);
  resp_free(&re);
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
  int rc = u ? DECO_OK : DECO_ENOMEM;
  for (int i = 0; rc == DECO_OK && i < p; i++) {
    rc = one_output(ctx, &r, env, i, t_end, u, &info[i]);
    if (info[i].available)
      info[i].why = NULL;
  }
  deco_free(u);
  deco_reach_clear(&r);
  return rc;
}
