/* Error against step (DESIGN section 4's study) and the step for a target
 * accuracy.
 *
 * The exact reference on the output grid is set up once, in
 * deco_study_alloc, and every run of every method is compared with it as its
 * samples come (the same max_rel_error as a run: the largest |y - y_exact|
 * over the samples over the largest |y_exact|, worst over the outputs).  Up
 * to one chunk of samples (DECO_CHUNK_VALUES outputs) it is kept whole,
 * computed once; a longer one is read again alongside each run, a chunk at
 * a time (deco_exact_ref_at), so memory stays O(chunk) for any grid, at the
 * cost of one propagation of the reference per run (O(dim^2) a sample,
 * beside the run's own O(nnz) per stage and step).
 *
 * Steps are h = dt_out / m with m an integer, so that the driver never
 * adjusts them to the grid; the sweep starts at m0 = ceil(dt_out / h0), h0
 * the method's largest stable step (or t_end / 10 for a method without a
 * limit) capped at dt_out, and doubles m until the error reaches round-off,
 * the work passes DECO_STUDY_MAX_WORK state-steps, or DECO_STUDY_GRID_POINTS
 * points are done.
 *
 * The order is the least-squares slope of log(err) on log(h) over the
 * asymptotic points: finite, inside the stable region, between the
 * precision's fit floor (prec_limits) and FIT_CEIL, before the error
 * stagnates at round-off, and, starting from the
 * two smallest such steps, every larger step whose local slope stays within
 * SLOPE_TOL of theirs (larger steps are pre-asymptotic: Hairer, Norsett &
 * Wanner, Solving ODEs I, section II.4, the error constant dominates only as
 * h -> 0).
 *
 * The step for a target is bracketed by the sweep (the largest tested step
 * meeting it and the next larger one, which does not) and refined by
 * bisection on m; every step reported was run and met the target.  The
 * search for a target (DECO_STUDY_TO_TARGET) first tries steps above dt_out
 * as free steps (the driver's Hermite interpolant gives the samples between
 * them, and their error counts like any sample's), from the largest stable
 * step (or t_end / 10) halving down to dt_out; a bracket there is refined by
 * bisection in log h.  So the output grid no longer limits the step a
 * --target run takes (DESIGN section 5). */
#include "decosim/experiment.h"
#include "decosim/analysis.h"
#include "decosim/exec.h"
#include "decosim/integrate.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* Where round-off takes over, per precision.  Double: a sweep stops at
 * DECO_STUDY_ROUNDOFF; points below 1e-12 are too close to round-off (about
 * 1e-14 here) to give a slope (a 1 % perturbation changes a halving's slope
 * by 0.014); an error under 1e-9 that stops falling has stagnated.  Single:
 * the same margins above float's round-off, which on the examples is
 * 1e-7 to 1e-6 of the peak after 1e4 to 1e5 steps. */
typedef struct prec_limits {
  double roundoff, fit_floor, stagnation;
} prec_limits;
static const prec_limits limits[2] = {
    {DECO_STUDY_ROUNDOFF, 1e-12, 1e-9}, /* double */
    {2e-6, 2e-5, 1e-3},                 /* single */
};
/* Points above this error are far from the asymptotic range. */
#define FIT_CEIL 0.5
#define SLOPE_TOL 0.1
/* A run whose output error passes this many times the output's exact peak
 * has diverged (DESIGN section 5's factor, applied to the outputs). */
#define DIVERGE_FACTOR 1e6
#define MAX_METHODS 16

struct deco_study {
  const deco_system *sys;
  const deco_env *env;
  double t_end, dt_out;
  size_t n, nt;
  int p;
  deco_backend *backend;
  deco_root *poles;
  deco_exact_ref *ref; /* the exact reference, in chunks */
  deco_ctx *ctx; /* of the run going on (the sample callback reads chunks) */
  double *peak; /* p: largest |y_exact| over the samples */
  double *y;    /* p: outputs of the current sample */
  double *err;  /* p: largest |y - y_exact| of the current run */
  int precision; /* enum deco_precision of the runs */
  double spec_c, spec_b; /* chebyshev's segment (deco_analysis_enclosure), once known */
};

static const prec_limits *limits_of(const deco_study *st) {
  return &limits[st->precision == DECO_PRECISION_SINGLE ? 1 : 0];
}


void deco_study_free(deco_study *st) {
  if (!st) return;
  deco_backend_free(st->backend);
  deco_free(st->poles);
  deco_exact_ref_free(st->ref);
  deco_free(st->peak);
  deco_free(st->y);
  deco_free(st->err);
  deco_free(st);
}

/* The peaks of the exact outputs, from a first pass over the reference
 * (which is the only one when it fits in a chunk); DECO_EVALUE when none is
 * nonzero. */
static int reference_peaks(deco_ctx *ctx, deco_study *st) {
  int any = 0;
  for (int i = 0; i < st->p; i++) st->peak[i] = 0.0;
  for (size_t k = 0; k < st->nt; k++) {
    const double *yr = NULL;
    int rc = deco_exact_ref_at(ctx, st->ref, k, &yr);
    if (rc != DECO_OK) return rc;
    for (int i = 0; i < st->p; i++)
      if (fabs(yr[i]) > st->peak[i]) st->peak[i] = fabs(yr[i]);
  }
  for (int i = 0; i < st->p; i++)
    if (st->peak[i] > 0.0) any = 1;
  if (any) return DECO_OK;
  return DECO_RAISE(ctx, DECO_EVALUE,
                    "every exact output is identically 0: there is no relative error to study");
}

deco_study *deco_study_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                             const deco_settings *s) {
  size_t n = deco_system_nstates(sys), dim = n + (size_t)deco_env_exo_dim(env);
  int p = deco_system_noutputs(sys);
  if (deco_env_check_impulses(ctx, env, sys, s->t_end) != DECO_OK) return NULL;
  if (dim > DECO_DENSE_MAX) {
    DECO_RAISE(ctx, DECO_ELIMIT,
               "the error against step needs the exact reference, a dense exponential of %zu "
               "states; the limit is %d",
               dim, DECO_DENSE_MAX);
    return NULL;
  }
  if (p <= 0) {
    DECO_RAISE(ctx, DECO_EVALUE, "the model has no output to measure the error on");
    return NULL;
  }
  deco_study *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  st->sys = sys;
  st->env = env;
  st->t_end = s->t_end;
  st->dt_out = s->dt_out;
  st->n = n;
  st->p = p;
  st->nt = deco_grid_count(s->t_end, s->dt_out);
  st->poles = deco_alloc(ctx, n + 1, sizeof *st->poles);
  st->peak = deco_alloc(ctx, (size_t)p, sizeof(double));
  st->y = deco_alloc(ctx, (size_t)p, sizeof(double));
  st->err = deco_alloc(ctx, (size_t)p, sizeof(double));
  if (!st->poles || !st->peak || !st->y || !st->err) goto fail;
  st->backend = deco_backend_alloc(ctx, deco_backend_type_lookup("serial"), sys, NULL);
  if (!st->backend) goto fail;
  int phase = deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  if (deco_analysis_poles(ctx, sys, st->poles) != DECO_OK) goto fail;
  deco_ctx_set_phase(ctx, DECO_PHASE_REFERENCE);
  if (!(st->ref = deco_exact_ref_alloc(ctx, sys, env, s->t_end, s->dt_out, 0, 1))) goto fail;
  if (reference_peaks(ctx, st) != DECO_OK) goto fail;
  deco_ctx_set_phase(ctx, phase);
  return st;
fail:
  deco_study_free(st);
  return NULL;
}

/* The sample callback: the outputs' errors, and the divergence test. */
static int on_sample(void *user, const deco_sample *s) {
  deco_study *st = user;
  const double *yr = NULL;
  int rc = deco_exact_ref_at(st->ctx, st->ref, s->k, &yr);
  if (rc != DECO_OK) return rc;
  for (int i = 0; i < st->p; i++) {
    double e = fabs(s->y[i] - yr[i]);
    if (!(e <= DIVERGE_FACTOR * st->peak[i]) && st->peak[i] > 0.0) return DECO_EDIVERGE;
    if (e > st->err[i]) st->err[i] = e;
  }
  return DECO_OK;
}

/* One run of type at step h (rtol for taylor, ignored at fixed steps):
 * *err gets the worst relative error over the outputs, NaN when the run
 * diverged (which is not a failure here). */
static int run_at(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type, double h,
                  double rtol, int free_steps, double *err, long *evals) {
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = st->t_end;
  o.dt_out = st->dt_out;
  o.h = h;
  o.rtol = rtol;
  o.atol = 1e-9;
  o.fixed_step = 1;
  o.free_steps = free_steps;
  o.precision = st->precision;
  o.spectrum_center = st->spec_c;
  o.spectrum_halfwidth = st->spec_b;
  for (int i = 0; i < st->p; i++) st->err[i] = 0.0;
  deco_drive_stats stats;
  memset(&stats, 0, sizeof stats);
  *evals = 0;
  int rc = deco_ctx_poll(ctx);
  if (rc != DECO_OK) return rc;
  st->ctx = ctx;
  int phase = deco_ctx_set_phase(ctx, DECO_PHASE_INTEGRATION);
  rc = deco_backend_drive(ctx, st->backend, type, st->sys, st->env, &o, on_sample, st,
                  &stats);
  *evals = stats.rhs_evals;
  if (rc == DECO_EDIVERGE) {
    deco_ctx_set_phase(ctx, phase);
    *err = NAN;
    return DECO_OK;
  }
  if (rc != DECO_OK) return rc;
  deco_ctx_set_phase(ctx, phase);
  double worst = 0.0;
  for (int i = 0; i < st->p; i++)
    if (st->peak[i] > 0.0 && st->err[i] / st->peak[i] > worst) worst = st->err[i] / st->peak[i];
  *err = worst;
  return DECO_OK;
}

/* One run at h = dt_out / m. */
static int run_once(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type, long m,
                    double *err, long *evals) {
  return run_at(ctx, st, type, st->dt_out / (double)m, 1e-6, 0, err, evals);
}

/* The first m of the sweep: from the largest stable step (or t_end / 10 when
 * there is no limit, or no positive stable step), capped at dt_out. */
static long first_m(const deco_study *st, double limit) {
  double h0 = st->dt_out;
  if (isfinite(limit) && limit > 0.0) h0 = fmin(h0, limit * (1.0 - 1e-9));
  else h0 = fmin(h0, st->t_end / 10.0);
  double m = ceil(st->dt_out / h0 * (1.0 - 1e-12));
  return m < 1.0 ? 1 : (long)m;
}

/* Whether a point is inside the stable region (steps beyond the limit are
 * left out of the fit, and never reported as the step for a target). */
static int stable_point(const deco_study_entry *e, double h) {
  return !(h > e->stable_step * (1.0 + 1e-12));
}

/* Completes the point just run (its error and cost are filled in) at step
 * h (m on the grid, 0 free), counts the run, keeps the best; returns its
 * error. */
static double add_point(deco_study_entry *e, double h, long m) {
  deco_study_point *pt = &e->points[e->npoints++];
  pt->h = h;
  pt->m = m;
  pt->in_fit = 0;
  e->nruns++;
  double err = pt->max_rel_error;
  if (isfinite(err) && (!isfinite(e->best_error) || err < e->best_error)) {
    e->best_error = err;
    e->best_h = h;
  }
  return err;
}

/* Points above dt_out (the search for a target only): free steps (the
 * output grid does not cut them; samples from the Hermite interpolant) from
 * the largest stable step, or t_end / 10, halving while above dt_out.
 * Returns 1 when one met the target (the sweep stops there). */
static int sweep_free(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type,
                      deco_study_entry *e, int *rc) {
  double lim = e->stable_step;
  double h = isfinite(lim) && lim > 0.0 ? lim * (1.0 - 1e-9) : st->t_end / 10.0;
  h = fmin(h, st->t_end / 10.0);
  *rc = DECO_OK;
  for (; h > st->dt_out * (1.0 + 1e-9) && e->npoints < DECO_STUDY_FREE_POINTS; h *= 0.5) {
    deco_study_point *pt = &e->points[e->npoints];
    *rc = run_at(ctx, st, type, h, 1e-6, 1, &pt->max_rel_error, &pt->rhs_evals);
    if (*rc != DECO_OK) return 0;
    double err = add_point(e, h, 0);
    if (isfinite(err) && err <= e->target) return 1;
  }
  return 0;
}

static int sweep(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type, int mode,
                 deco_study_entry *e) {
  if (mode == DECO_STUDY_TO_TARGET) {
    int rc;
    if (sweep_free(ctx, st, type, e, &rc)) return DECO_OK;
    if (rc != DECO_OK) return rc;
  }
  long m = first_m(st, e->stable_step);
  for (int k = 0; k < DECO_STUDY_GRID_POINTS && e->npoints < DECO_STUDY_MAX_POINTS; k++, m *= 2) {
    double h = st->dt_out / (double)m;
    if (k > 0 && (double)st->n * st->t_end / h > DECO_STUDY_MAX_WORK) break;
    deco_study_point *pt = &e->points[e->npoints];
    int rc = run_once(ctx, st, type, m, &pt->max_rel_error, &pt->rhs_evals);
    if (rc != DECO_OK) return rc;
    double err = add_point(e, h, m);
    if (isfinite(err) && err <= limits_of(st)->roundoff) break;
    if (mode == DECO_STUDY_TO_TARGET && isfinite(err) && err <= e->target && stable_point(e, h))
      break;
  }
  return DECO_OK;
}

/* Marks the asymptotic points (see the top of the file) and fits the order. */
static void fit_order(const deco_study *st, deco_study_entry *e) {
  const prec_limits *lim = limits_of(st);
  int idx[DECO_STUDY_MAX_POINTS], nv = 0;
  double prev = NAN;
  for (int k = 0; k < e->npoints; k++) {
    double err = e->points[k].max_rel_error;
    if (!isfinite(err)) continue;
    /* Stagnation at round-off: the error stopped falling. */
    if (isfinite(prev) && prev < lim->stagnation && err > prev / 1.3) break;
    prev = err;
    if (err < lim->fit_floor) break;
    if (err > FIT_CEIL || !stable_point(e, e->points[k].h)) continue;
    idx[nv++] = k;
  }
  e->order = NAN;
  e->nfit = 0;
  if (nv < 2) return;
  double lh[DECO_STUDY_MAX_POINTS], le[DECO_STUDY_MAX_POINTS];
  for (int i = 0; i < nv; i++) {
    lh[i] = log(e->points[idx[i]].h);
    le[i] = log(e->points[idx[i]].max_rel_error);
  }
  double seed = (le[nv - 2] - le[nv - 1]) / (lh[nv - 2] - lh[nv - 1]);
  int first = nv - 2;
  while (first > 0) {
    double s = (le[first - 1] - le[first]) / (lh[first - 1] - lh[first]);
    if (fabs(s - seed) > SLOPE_TOL) break;
    first--;
  }
  double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0, cnt = (double)(nv - first);
  for (int i = first; i < nv; i++) {
    sx += lh[i];
    sy += le[i];
    e->points[idx[i]].in_fit = 1;
  }
  for (int i = first; i < nv; i++) {
    sxx += (lh[i] - sx / cnt) * (lh[i] - sx / cnt);
    sxy += (lh[i] - sx / cnt) * (le[i] - sy / cnt);
  }
  e->order = sxy / sxx;
  e->nfit = nv - first;
}

/* The bracket from the sweep: hi the smallest m (largest step) meeting the
 * target inside the stable region, lo the largest m below it known or taken
 * to fail (the next larger tested step, or the stability limit).  Returns 0
 * when no tested step meets the target. */
static int bracket(const deco_study *st, const deco_study_entry *e, long *lo, long *hi,
                   double *err_hi, long *evals_hi) {
  for (int k = 0; k < e->npoints; k++) {
    const deco_study_point *pt = &e->points[k];
    if (!(pt->max_rel_error <= e->target) || !stable_point(e, pt->h)) continue;
    *hi = pt->m;
    *err_hi = pt->max_rel_error;
    *evals_hi = pt->rhs_evals;
    if (k > 0) {
      *lo = e->points[k - 1].m;
    } else {
      /* Above the first tested step: only stable steps dt_out / m count. */
      double lim = e->stable_step;
      double mmin = isfinite(lim) && lim > 0.0 ? ceil(st->dt_out / lim * (1.0 - 1e-12)) : 1.0;
      *lo = mmin < 1.0 ? 0 : (long)mmin - 1;
    }
    return 1;
  }
  return 0;
}

/* Records the step found for the target: m on the grid (0: a free step). */
static void set_found(deco_study_entry *e, long m, double h, double err, long evals) {
  e->found = 1;
  e->m_for_target = m;
  e->step_for_target = h;
  e->error_at_step = err;
  e->rhs_evals_at_step = evals;
  e->limited_by_dt_out = m == 1;
}

/* Bisection on m in (lo, hi]: the smallest m whose run meets the target,
 * assuming the error grows with the step (each answer is a run that met it). */
static int refine_grid(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type,
                       deco_study_entry *e) {
  long lo = 0, hi = 0, evals = 0;
  double err = NAN;
  if (!bracket(st, e, &lo, &hi, &err, &evals)) return DECO_OK;
  while (hi - lo > 1) {
    long mid = lo + (hi - lo) / 2, ev = 0;
    double em;
    int rc = run_once(ctx, st, type, mid, &em, &ev);
    if (rc != DECO_OK) return rc;
    e->nruns++;
    if (em <= e->target) {
      hi = mid;
      err = em;
      evals = ev;
    } else {
      lo = mid;
    }
  }
  set_found(e, hi, st->dt_out / (double)hi, err, evals);
  return DECO_OK;
}

/* Bisection in log h between a free step that fails (lo_h, larger) and one
 * that meets the target (hi_h), six halvings of the ratio (each answer a
 * run that met it, with free steps). */
static int refine_free(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type,
                       deco_study_entry *e, double lo_h, double hi_h, double err, long evals) {
  for (int it = 0; it < 6 && isfinite(lo_h) && lo_h > hi_h * 1.01; it++) {
    double mid = sqrt(lo_h * hi_h), em;
    long ev = 0;
    int rc = run_at(ctx, st, type, mid, 1e-6, 1, &em, &ev);
    if (rc != DECO_OK) return rc;
    e->nruns++;
    if (em <= e->target) {
      hi_h = mid;
      err = em;
      evals = ev;
    } else {
      lo_h = mid;
    }
  }
  set_found(e, 0, hi_h, err, evals);
  return DECO_OK;
}

/* Bisection on m in (lo, hi]: the smallest m whose run meets the target,
 * assuming the error grows with the step (each answer is a run that met it).
 * A bracket above dt_out (free steps) is refined in h instead. */
static int refine(deco_ctx *ctx, deco_study *st, const deco_stepper_type *type,
                  deco_study_entry *e) {
  for (int k = 0; k < e->npoints; k++) {
    const deco_study_point *pt = &e->points[k];
    if (!(pt->max_rel_error <= e->target) || !stable_point(e, pt->h)) continue;
    if (pt->m == 0 || (k > 0 && e->points[k - 1].m == 0)) {
      double lo_h = k > 0 ? e->points[k - 1].h : e->stable_step;
      return refine_free(ctx, st, type, e, lo_h, pt->h, pt->max_rel_error, pt->rhs_evals);
    }
    break;
  }
  return refine_grid(ctx, st, type, e);
}

int deco_study_method(deco_ctx *ctx, deco_study *st, const char *method, double target,
                      int mode, deco_study_entry *e) {
  const deco_stepper_type *type = deco_stepper_type_lookup(method);
  memset(e, 0, sizeof *e);
  e->order = e->step_for_target = e->error_at_step = e->best_h = e->best_error = NAN;
  e->rtol_for_target = NAN;
  if (!type) return DECO_RAISE(ctx, DECO_EINVAL, "unknown method '%s'", method);
  if (deco_stepper_type_flags(type) & DECO_STEPPER_FREE)
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "method %s has no step error to study: its tolerance sets its error",
                      method);
  if (deco_stepper_type_flags(type) & DECO_STEPPER_EXACT)
    return DECO_RAISE(ctx, DECO_EINVAL, "method %s is the reference: it has no step error",
                      method);
  if (!(target > 0.0) || !isfinite(target))
    return DECO_RAISE(ctx, DECO_EINVAL, "the target must be a positive number (got %g)", target);
  snprintf(e->method, sizeof e->method, "%s", deco_stepper_type_name(type));
  e->precision = st->precision;
  e->theory_order = deco_stepper_type_order(type);
  e->target = target;
  int rc = deco_stepper_type_stable_step(ctx, type, st->poles, st->n, &e->stable_step);
  if (rc != DECO_OK) return rc;
  if ((rc = sweep(ctx, st, type, mode, e)) != DECO_OK) return rc;
  fit_order(st, e);
  return refine(ctx, st, type, e);
}

void deco_study_set_precision(deco_study *st, int precision) {
  st->precision = precision == DECO_PRECISION_SINGLE ? DECO_PRECISION_SINGLE
                                                     : DECO_PRECISION_DOUBLE;
}

int deco_study_series(deco_ctx *ctx, deco_study *st, const char *method, double target,
                      deco_study_entry *e) {
  memset(e, 0, sizeof *e);
  e->order = e->step_for_target = e->error_at_step = e->best_h = e->best_error = NAN;
  e->rtol_for_target = NAN;
  if (!(target > 0.0) || !isfinite(target))
    return DECO_RAISE(ctx, DECO_EINVAL, "the target must be a positive number (got %g)", target);
  const deco_stepper_type *t = deco_stepper_type_lookup(method);
  unsigned fl = t ? deco_stepper_type_flags(t) : 0u;
  int cheb = (fl & DECO_STEPPER_SEGMENT) != 0;
  if (!(fl & DECO_STEPPER_SERIES))
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_study_series: %s is not a series method", method);
  snprintf(e->method, sizeof e->method, "%s", method);
  e->precision = st->precision;
  e->target = target;
  e->stable_step = INFINITY;
  double h;
  if (cheb) {
    double spread = 0.0;
    int rc = deco_analysis_enclosure(ctx, st->sys, st->env, &st->spec_c, &st->spec_b, &spread);
    if (rc != DECO_OK) return rc;
    h = fmin(DECO_CHEB_MAX_ARG / st->spec_b, st->t_end);
  } else {
    double rho = 0.0;
    for (size_t i = 0; i < st->n; i++) rho = fmax(rho, hypot(st->poles[i].re, st->poles[i].im));
    h = rho > 0.0 ? fmin(DECO_TAYLOR_RHO_H / rho, st->t_end) : st->t_end;
  }
  const deco_stepper_type *type = deco_stepper_type_lookup(method);
  double rtol = 0.1 * target;
  for (int k = 0; k < 4; k++, rtol *= 0.01) {
    deco_study_point *pt = &e->points[e->npoints];
    int rc = run_at(ctx, st, type, h, rtol, 0, &pt->max_rel_error, &pt->rhs_evals);
    if (rc != DECO_OK) return rc;
    double err = add_point(e, h, 0);
    if (isfinite(err) && err <= target) {
      set_found(e, 0, h, err, pt->rhs_evals);
      e->rtol_for_target = rtol;
      break;
    }
  }
  return DECO_OK;
}

int deco_study_methods(const char **names, int max) {
  int n = 0, count = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  for (int i = 0; i < n && count < max; i++)
    if (!(deco_stepper_type_flags(all[i]) & (DECO_STEPPER_EXACT | DECO_STEPPER_FREE)))
      names[count++] = deco_stepper_type_name(all[i]);
  return count;
}

int deco_study_choose(deco_ctx *ctx, deco_study *st, double target, deco_study_entry *e) {
  const char *names[MAX_METHODS];
  int n = deco_study_methods(names, MAX_METHODS), have = 0, runs = 0;
  deco_study_entry cur;
  for (int i = 0; i < n; i++) {
    int rc = deco_study_method(ctx, st, names[i], target, DECO_STUDY_TO_TARGET, &cur);
    if (rc != DECO_OK) return rc;
    runs += cur.nruns;
    int better;
    if (!have) better = 1;
    else if (cur.found != e->found) better = cur.found;
    else if (cur.found) better = cur.rhs_evals_at_step < e->rhs_evals_at_step;
    else better = isfinite(cur.best_error) &&
                  (!isfinite(e->best_error) || cur.best_error < e->best_error);
    if (better) *e = cur;
    have = 1;
  }
  /* The series methods too: their cost is their products, like the others'
   * evaluations. */
  int ntypes = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&ntypes);
  for (int i = 0; i < ntypes; i++) {
    if (!(deco_stepper_type_flags(all[i]) & DECO_STEPPER_SERIES)) continue;
    int rc = deco_study_series(ctx, st, deco_stepper_type_name(all[i]), target, &cur);
    if (rc != DECO_OK) return rc;
    runs += cur.nruns;
    if (cur.found && (!e->found || cur.rhs_evals_at_step < e->rhs_evals_at_step)) *e = cur;
  }
  if (!have) return DECO_RAISE(ctx, DECO_EINVAL, "no method to choose from");
  e->nruns = runs;
  return DECO_OK;
}
