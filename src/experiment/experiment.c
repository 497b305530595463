/* One experiment end to end: backend, driver, sinks, and the error against
 * the exact solution (or a step-halving estimate of it for models too large
 * for a dense exponential).  Each sample is compared as it is produced with
 * the reference on the same output grid, which is made alongside the run a
 * chunk of samples ahead (deco_exact_ref; the estimate and the double run
 * of a single one on a companion thread, companion.c): memory is O(states +
 * chunk * outputs) whatever the number of samples, and nothing of the run
 * itself is stored.
 *
 * Stability (DESIGN section 5): before a fixed-step run of a method with a
 * bounded stability region, the poles give the method's largest stable step
 * (integrate/stability.c) and a step beyond it is warned about.  During the
 * run, a non-finite state (found by the driver) or, for a stable model with
 * the exact reference, a state group beyond 1e6 times the largest |x| its
 * exact solution reaches over the samples stops the run with DECO_EDIVERGE,
 * naming the group (block), the time and the stable step.
 *
 * Precision (DESIGN section 5): a single-precision run is compared with the
 * double reference like any other, and also with the same method at the
 * same step in double (made alongside): the largest difference
 * is the run's round-off, and its ratio to the error is the round-off share
 * the summary shows.  An estimate reference is always a double run. */
#include "decosim/experiment.h"
#include "decosim/analysis.h"
#include "decosim/exec.h"
#include "decosim/partition.h"
#include "decosim/integrate.h"
#include "experiment_impl.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

struct deco_result {
  char method[DECO_WORD_MAX];
  double h;
  int h_adjusted;
  int reference;
  const char *backend;
  int workers;
  long steps, rejected;
  double wall_s;
  double comm_min, comm_max; /* mpi: the computing ranks' shares in MPI calls, or NaN */
  size_t nsamples;
  int p;
  double *final, *exact_final, *max_abs, *max_rel;
  double *roundoff; /* single runs: max |y - y_double| per output; else NaN */
  int single;
  /* coupling = jacobi: the macro step taken, the macro-step map's spectral
   * radius (NaN: not computed) and whether it is exact (dense), and max |y
   * - y_stage| per output (NaN: not computed) */
  int jacobi, radius_dense;
  double coupling_step, coupling_radius;
  double *coupling_error;
  char coupling_note[160]; /* why coupling_error is null, or "" */
  int paced;
  deco_realtime rt;
  /* The sink thread: the producer's time waiting on a full queue, and the
   * time after the integration until the queue was written out. */
  int has_feed;
  double sink_wait_s, sink_drain_s;
};

/* The largest model whose jacobi runs get the stage run beside them (the
 * coupling error): that run is serial, on the central node. */
#define COUPLING_CHECK_MAX 2000000

/* The stability of the model for the run's method (DESIGN section 5): known
 * when the dense analysis was possible and the method has a bounded region. */
typedef struct stab_info {
  int known;
  int stability; /* enum deco_stability */
  double limit;  /* the largest stable step; INFINITY: no limit */
  const char *method;
  int unresolved; /* sines faster than the step can follow (warned about) */
  double h;       /* the step they were checked against */
} stab_info;

/* A paced run's queue, in frames: the simulation itself stays within this
 * many frames of the wall clock (a stop stops it there, and a consumer of
 * the frames sees the run as it goes), while a frame that takes longer
 * than its period is absorbed when the ones around it are quick. */
#define PACED_QUEUE 4

/* A state beyond this many times its block's exact peak is divergence. */
#define DIVERGE_FACTOR 1e6

/* What the sample callback needs. */
typedef struct run {
  int p;
  size_t nt;
  double *y;            /* p: the outputs at this sample */
  deco_exact_ref *xref; /* the exact reference, read a chunk ahead, or NULL */
  deco_companion *eref; /* the estimate reference's run, or NULL */
  double ref_scale;     /* Richardson factor applied to |y - yref| (1 for exact) */
  double *ref_peak;     /* p: largest |y_ref| so far */
  double *ref_last;     /* p: y_ref at the last sample */
  double *max_abs;      /* p */
  double *last;         /* p: outputs at the last sample */
  deco_companion *put;  /* a companion's own run: every sample goes here, or NULL */
  deco_companion *cmp;  /* the double run at the same step (single runs), or NULL */
  double *max_cmp;      /* p: largest |y - y_double| */
  deco_companion *cpl;  /* jacobi: the stage run at the same step, or NULL */
  int self_exact;       /* the run is its own exact reference (exact in double) */
  deco_feed *feed;      /* the sink thread (the sinks, the pacing), or NULL */
  double *max_cpl;      /* p: largest |y - y_stage| */
  const deco_system *xsys; /* the system whose states the samples carry (jacobi: with
                            * held states; its group g is sys's group g, its own
                            * states first) */
  deco_ctx *ctx;
  const deco_system *sys;
  const double *gpeak;  /* per state group: the exact peak of its |x|, or NULL */
  const stab_info *si;
} run;

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* "; the largest stable step for euler is 0.0108199 s", or "" when unknown.
 * An unstable model grows whatever the step: say that, not a step limit
 * (right-half-plane poles are left out of the stable step). */
static void limit_text(const stab_info *si, char *buf, size_t size) {
  buf[0] = '\0';
  if (si && si->unresolved > 0) {
    /* sine(1, 1e300) at h = 1e-3 was blamed on the stable step, which was
     * not the cause: the input is. */
    snprintf(buf, size, "; a sine input is faster than h = %g can follow (see the warning "
                        "above), not a step outside the stable region", si->h);
    return;
  }
  if (!si || !si->known) return;
  if (si->stability == DECO_UNSTABLE)
    snprintf(buf, size, "; the model itself is unstable (a pole in the right half plane)");
  else if (isinf(si->limit))
    snprintf(buf, size, "; %s has no step limit for this model", si->method);
  else if (si->limit == 0.0)
    snprintf(buf, size, "; no positive step is stable for %s on this model", si->method);
  else
    snprintf(buf, size, "; the largest stable step for %s is %.6g s", si->method, si->limit);
}

/* A state group beyond DIVERGE_FACTOR times its exact peak stops the run,
 * naming the group that grew most (relative to its peak). */
static int check_growth(run *r, double t, const double *x) {
  int worst = -1;
  double worst_ratio = DIVERGE_FACTOR;
  for (int g = 0; g < deco_system_ngroups(r->sys); g++) {
    if (!(r->gpeak[g] > 0.0)) continue;
    size_t first = deco_system_group_first(r->xsys, g), cnt = deco_system_group_count(r->sys, g);
    double mx = 0.0;
    for (size_t i = first; i < first + cnt; i++)
      if (fabs(x[i]) > mx) mx = fabs(x[i]);
    if (mx / r->gpeak[g] > worst_ratio) {
      worst_ratio = mx / r->gpeak[g];
      worst = g;
    }
  }
  if (worst < 0) return DECO_OK;
  char lim[160];
  limit_text(r->si, lim, sizeof lim);
  return DECO_RAISE(r->ctx, DECO_EDIVERGE,
                    "state of block %s grew beyond 1e6 times its exact peak at t = %.6g s%s",
                    deco_system_group_name(r->sys, worst), t, lim);
}

/* The reference outputs of sample k: the exact ones, read a chunk ahead,
 * or the estimate run's. */
static int ref_row(run *r, size_t k, const double **yr) {
  if (r->eref) return deco_companion_get(r->eref, k, yr);
  return deco_exact_ref_at(r->ctx, r->xref, k, yr);
}

/* Sample k (its outputs in r->y): against the reference and the double run
 * (first, so that a sample whose reference fails is not written), to the
 * sinks, and to the companion that waits for it. */
static int take(run *r, size_t k, double t) {
  int rc;
  const double *yexact = NULL; /* the exact outputs at t, for the figure */
  if (r->xref || r->eref) {
    const double *yr = NULL;
    if ((rc = ref_row(r, k, &yr))) return rc;
    for (int i = 0; i < r->p; i++) {
      double e = r->ref_scale * fabs(r->y[i] - yr[i]);
      if (e > r->max_abs[i]) r->max_abs[i] = e;
      if (fabs(yr[i]) > r->ref_peak[i]) r->ref_peak[i] = fabs(yr[i]);
    }
    if (k + 1 == r->nt) memcpy(r->ref_last, yr, (size_t)r->p * sizeof(double));
    if (r->xref) yexact = yr;
  }
  if (r->self_exact) yexact = r->y;
  if (!r->put && (k & 255) == 0) deco_ctx_set_progress(r->ctx, (double)(k + 1) / (double)r->nt);
  if (r->cmp) {
    const double *yc = NULL;
    if ((rc = deco_companion_get(r->cmp, k, &yc))) return rc;
    for (int i = 0; i < r->p; i++) {
      double e = fabs(r->y[i] - yc[i]);
      if (e > r->max_cmp[i]) r->max_cmp[i] = e;
    }
  }
  if (r->cpl) {
    const double *yc = NULL;
    if ((rc = deco_companion_get(r->cpl, k, &yc))) return rc;
    for (int i = 0; i < r->p; i++) r->max_cpl[i] = deco_absmax(r->max_cpl[i], r->y[i] - yc[i]);
  }
  if (r->feed && (rc = deco_feed_put(r->ctx, r->feed, k, t, r->y, yexact))) return rc;
  if (r->put && (rc = deco_companion_put(r->put, k, r->y))) return rc;
  memcpy(r->last, r->y, (size_t)r->p * sizeof(double));
  return DECO_OK;
}

/* Every sample: the outputs come computed (deco_sample.y); the growth test
 * needs states, so it is made at the samples that carry them (a free
 * stepper's step ends). */
static int on_sample(void *user, const deco_sample *s) {
  run *r = user;
  if (r->gpeak && s->x) {
    int rc = check_growth(r, s->t, s->x);
    if (rc) return rc;
  }
  memcpy(r->y, s->y, (size_t)r->p * sizeof(double));
  return take(r, s->k, s->t);
}

void deco_result_free(deco_result *r) {
  if (!r) return;
  deco_free(r->final);
  deco_free(r->exact_final);
  deco_free(r->max_abs);
  deco_free(r->max_rel);
  deco_free(r->roundoff);
  deco_free(r->coupling_error);
  deco_free(r);
}

static deco_result *result_alloc(deco_ctx *ctx, int p) {
  deco_result *r = deco_alloc(ctx, 1, sizeof *r);
  if (!r) return NULL;
  r->p = p;
  size_t n = p > 0 ? (size_t)p : 1;
  r->final = deco_alloc(ctx, n, sizeof(double));
  r->exact_final = deco_alloc(ctx, n, sizeof(double));
  r->max_abs = deco_alloc(ctx, n, sizeof(double));
  r->max_rel = deco_alloc(ctx, n, sizeof(double));
  r->roundoff = deco_alloc(ctx, n, sizeof(double));
  r->coupling_error = deco_alloc(ctx, n, sizeof(double));
  r->coupling_radius = NAN;
  for (size_t i = 0; r->coupling_error && i < n; i++) r->coupling_error[i] = NAN;
  if (!r->final || !r->exact_final || !r->max_abs || !r->max_rel || !r->roundoff ||
      !r->coupling_error) {
    deco_result_free(r);
    return NULL;
  }
  return r;
}

/* Integrate once with the given method and step, feeding the callback state. */
static int integrate_in(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                        const deco_settings *s, const deco_stepper_type *type, double h,
                        double rtol, double atol, run *r, deco_drive_stats *stats,
                        const deco_backend *backend, int precision, double H, int distributed) {
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = s->t_end;
  o.dt_out = s->dt_out;
  o.h = h;
  o.rtol = rtol;
  o.atol = atol;
  o.fixed_step = s->fixed_step;
  o.free_steps = s->free_steps;
  o.spectrum_center = s->spectrum_center;
  o.spectrum_halfwidth = s->spectrum_halfwidth;
  o.precision = precision;
  o.coupling_step = H;
  if (deco_stepper_type_flags(type) & DECO_STEPPER_FREE) o.outputs_only = 1;
  /* The main run goes where the backend runs it (other processes under
   * mpi); a companion, on its own thread, runs here with the backend's
   * products (serial ones under mpi), since only the main thread may talk
   * to the other processes. */
  if (distributed)
    return deco_backend_drive(ctx, backend, type, sys, env, &o, on_sample, r, stats);
  return deco_drive(ctx, type, sys, env, deco_backend_rhs(backend), &o, on_sample, r, stats);
}

static int is_single(const deco_settings *s) { return strcmp(s->precision, "single") == 0; }

/* In the run's precision, with its coupling (H 0: stage). */
static int integrate(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                     const deco_settings *s, const deco_stepper_type *type, double h,
                     double rtol, double atol, run *r, deco_drive_stats *stats,
                     const deco_backend *backend, double H) {
  return integrate_in(ctx, sys, env, s, type, h, rtol, atol, r, stats, backend,
                      is_single(s) ? DECO_PRECISION_SINGLE : DECO_PRECISION_DOUBLE, H, 1);
}

/* A run without sinks or reference whose outputs go to a companion: the
 * estimate reference and the double run beside a single one (in double),
 * the stage run beside a jacobi one (in the run's precision).  It has its
 * own outputs and last sample (the main run's are in use when it takes its
 * turn) and the main run's growth test.  sys, backend and H: the system,
 * products and coupling step it runs with (a jacobi run's stage companions
 * run on the system without held states). */
typedef struct kept_job {
  run q;
  const deco_system *sys;
  const deco_env *env;
  const deco_settings *s;
  const deco_stepper_type *type;
  double h, rtol, atol;
  const deco_backend *backend;
  int precision;
  double H;
  double *work; /* 2p: q.y and q.last */
} kept_job;

static int kept_body(void *arg, deco_companion *c) {
  kept_job *j = arg;
  j->q.put = c;
  deco_drive_stats st;
  return integrate_in(j->q.ctx, j->sys, j->env, j->s, j->type, j->h, j->rtol, j->atol, &j->q,
                      &st, j->backend, j->precision, j->H, 0);
}

/* The companion for a kept run at (h, rtol, atol), started and primed with
 * its first chunk, so that a failure of its setup (a singular matrix at h/2,
 * out of memory) comes before the main run; NULL on failure. */
static deco_companion *kept_start(deco_ctx *ctx, kept_job *j, const run *r, double h,
                                  double rtol, double atol, size_t nt) {
  size_t pp = r->p > 0 ? (size_t)r->p : 1;
  j->q = *r;
  j->q.xref = NULL;
  j->q.eref = NULL;
  j->q.cmp = NULL;
  j->q.cpl = NULL;
  j->q.feed = NULL;
  j->q.xsys = j->sys;
  j->h = h;
  j->rtol = rtol;
  j->atol = atol;
  if (!(j->work = deco_alloc(ctx, 2 * pp, sizeof(double)))) return NULL;
  j->q.y = j->work;
  j->q.last = j->work + pp;
  deco_companion *c = deco_companion_alloc(ctx, r->p, deco_chunk_samples(nt, r->p), kept_body, j);
  const double *first = NULL;
  if (c && deco_companion_get(c, 0, &first) != DECO_OK) {
    deco_companion_free(c);
    c = NULL;
  }
  return c;
}

/* Which reference this run gets (DESIGN section 5: exact where feasible,
 * else estimate). */
static int choose_reference(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                            const deco_settings *s, const deco_stepper_type *type) {
  size_t dim = deco_system_nstates(sys) + (size_t)deco_env_exo_dim(env);
  int want = DECO_REF_DEFAULT;
  if (strcmp(s->reference, "exact") == 0) want = DECO_REF_EXACT;
  if (strcmp(s->reference, "estimate") == 0) want = DECO_REF_ESTIMATE;
  if (strcmp(s->reference, "none") == 0) want = DECO_REF_NONE;
  /* A double exact run is its own reference; a single one is measured, and
   * so is a jacobi one (its coupling is not exact). */
  if ((deco_stepper_type_flags(type) & DECO_STEPPER_EXACT) && !is_single(s) &&
      strcmp(s->coupling, "jacobi") != 0)
    return DECO_REF_EXACT;
  if (want == DECO_REF_NONE) return want;
  if (dim > DECO_DENSE_MAX && (deco_stepper_type_flags(type) & DECO_STEPPER_EXACT) &&
      strcmp(s->coupling, "jacobi") == 0) {
    /* exact under jacobi: exponentials of the subsystems alone; its error
     * is its coupling's, and the stage run that would measure it, exact or
     * at h/2, needs the exponential of the whole system. */
    if (want == DECO_REF_EXACT)
      return DECO_RAISE_AT(ctx, DECO_ELIMIT, s->loc[DECO_KEY_REFERENCE],
                           "reference = exact needs a dense exponential of %zu states; the "
                           "limit is %d",
                           dim, DECO_DENSE_MAX);
    deco_ctx_warn(ctx, DECO_NOLOC,
                  "exact under coupling = jacobi on %zu states: no reference (the exact one "
                  "and the stage run that would give the coupling error need a dense "
                  "exponential of the whole system, limited to %d states)",
                  dim, DECO_DENSE_MAX);
    return DECO_REF_NONE;
  }
  if (want == DECO_REF_ESTIMATE) return want;
  if (dim <= DECO_DENSE_MAX) return DECO_REF_EXACT;
  if (want == DECO_REF_EXACT)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, s->loc[DECO_KEY_REFERENCE],
                         "reference = exact needs a dense exponential of %zu states; the limit is "
                         "%d (use reference = estimate)",
                         dim, DECO_DENSE_MAX);
  unsigned fl = deco_stepper_type_flags(type);
  deco_ctx_warn(ctx, DECO_NOLOC,
                "the model has %zu states, too many for a dense exponential (limit %d): the error "
                "is an estimate (%s), not the exact solution",
                dim, DECO_DENSE_MAX,
                fl & DECO_STEPPER_FREE ? "the same steps at a tolerance 1000 times tighter"
                : (fl & DECO_STEPPER_ADAPTIVE) && !s->fixed_step
                    ? "a run at tolerances 32 times tighter"
                    : "step halving");
  return DECO_REF_ESTIMATE;
}

/* The reference run of a step-halving estimate: the same method at h/2
 * (adaptive methods: tolerances / 32), and the Richardson factor
 * 2^p / (2^p - 1) that turns |y_h - y_{h/2}| into an estimate of y_h's
 * error; started as a companion of the main run. */
static deco_companion *estimate_reference(deco_ctx *ctx, const deco_settings *s,
                                          const deco_stepper_type *type, kept_job *j, run *r) {
  unsigned fl = deco_stepper_type_flags(type);
  if (fl & DECO_STEPPER_FREE) {
    /* taylor: the same steps with a tolerance 1000 times tighter, whose
     * truncation is negligible beside the run's. */
    r->ref_scale = 1.0;
    return kept_start(ctx, j, r, s->h, s->rtol * 1e-3, s->atol, r->nt);
  }
  int adaptive = (fl & DECO_STEPPER_ADAPTIVE) && !s->fixed_step;
  double p = (double)deco_stepper_type_order(type);
  r->ref_scale = adaptive ? 1.0 : pow(2.0, p) / (pow(2.0, p) - 1.0);
  return kept_start(ctx, j, r, adaptive ? s->h : 0.5 * s->h,
                    adaptive ? s->rtol / 32.0 : s->rtol, adaptive ? s->atol / 32.0 : s->atol,
                    r->nt);
}


/* The poles (the extreme ones above the dense limit) and from them the
 * method's stable step and the model's stability into si; si->known stays 0
 * when the extreme poles cannot be had (no warning then). */
static int stability_of(deco_ctx *ctx, const deco_system *sys, const deco_stepper_type *type,
                        int large, stab_info *si) {
  si->known = 0;
  si->method = deco_stepper_type_name(type);
  enum { NEV = 6 };
  size_t np = large ? 2 * NEV + 2 : deco_system_nstates(sys);
  deco_root *poles = deco_alloc(ctx, np + 1, sizeof *poles);
  if (!poles) return DECO_ENOMEM;
  int complete = 0, rc;
  if (large) {
    rc = deco_analysis_poles_extreme(ctx, sys, NEV, poles, &np, &complete);
    if (rc != DECO_OK && rc != DECO_ENOMEM) {
      deco_ctx_forget_error(ctx);
      deco_free(poles);
      return DECO_OK;
    }
  } else {
    rc = deco_analysis_poles(ctx, sys, poles);
  }
  if (rc == DECO_OK) rc = deco_stepper_type_stable_step(ctx, type, poles, np, &si->limit);
  if (rc == DECO_OK) {
    si->known = 1;
    si->stability = deco_analysis_stability(poles, np);
  }
  deco_free(poles);
  return rc;
}

/* The poles and the method's stable step, for fixed-step methods with a
 * bounded stability region when the model is small enough for the dense
 * analysis; and the warning before a run whose step lies outside. */
static int analyse_stability(deco_ctx *ctx, const deco_system *sys, const deco_settings *s,
                             const deco_stepper_type *type, stab_info *si) {
  unsigned fl = deco_stepper_type_flags(type);
  size_t n = deco_system_nstates(sys);
  si->known = 0;
  si->method = deco_stepper_type_name(type);
  if (!(fl & (DECO_STEPPER_EXPLICIT | DECO_STEPPER_MULTISTEP))) return DECO_OK;
  if ((fl & DECO_STEPPER_ADAPTIVE) && !s->fixed_step) return DECO_OK;
  /* Above the dense limit: the extreme poles (ARPACK), an estimate of the
   * limit (the limiting pole may be neither the largest nor the rightmost:
   * docs/numerics.md); if they cannot be had, no warning. */
  int large = n > DECO_DENSE_MAX;
  if (s->stab_known && strcmp(s->stab_method, si->method) == 0) {
    si->known = 1;
    si->limit = s->stab_limit;
    si->stability = s->stab_stability;
  } else {
    int rc = stability_of(ctx, sys, type, large, si);
    if (rc != DECO_OK) return rc;
    if (!si->known) return DECO_OK;
  }
  /* A span shorter than dt_out is one output interval of length t_end. */
  double h = s->free_steps ? fmin(s->h, s->t_end) : deco_grid_step(fmin(s->dt_out, s->t_end), s->h);
  if (h > si->limit * (1.0 + 1e-12)) {
    char lim[96];
    if (si->limit == 0.0) snprintf(lim, sizeof lim, "no positive step is stable");
    else snprintf(lim, sizeof lim, "largest stable step %.6g s", si->limit);
    deco_ctx_warn(ctx, DECO_NOLOC,
                  "h = %g is outside %s's stability region for this model (%s%s): the modes "
                  "outside it grow every step, so the run may diverge",
                  h, si->method, lim, large ? ", estimated from the extreme poles" : "");
  }
  return DECO_OK;
}

/* The exact peak of each state group from the peaks of its states. */
static void group_peaks(const deco_system *sys, const double *xpeak, double *gpeak) {
  for (int g = 0; g < deco_system_ngroups(sys); g++) {
    size_t first = deco_system_group_first(sys, g), cnt = deco_system_group_count(sys, g);
    gpeak[g] = 0.0;
    for (size_t i = first; i < first + cnt; i++)
      if (xpeak[i] > gpeak[g]) gpeak[g] = xpeak[i];
  }
}

/* A non-finite state found by the driver: its message gets the stable step. */
static void name_limit(deco_ctx *ctx, const stab_info *si) {
  char lim[160], msg[512];
  limit_text(si, lim, sizeof lim);
  if (!lim[0] || deco_ctx_status(ctx) != DECO_EDIVERGE) return;
  snprintf(msg, sizeof msg, "%s", deco_ctx_message(ctx));
  if (strstr(msg, lim) || strstr(msg, "stable step") || strstr(msg, "step limit")) return;
  DECO_RAISE(ctx, DECO_EDIVERGE, "%s%s", msg, lim);
}

/* Opens every sink with the header of sys's outputs, nt samples over
 * [0, t_end] and a title from the settings; *opened gets how many were
 * opened. */
static int open_sinks(deco_ctx *ctx, const deco_system *sys, const deco_settings *s, size_t nt,
                      deco_sink *const *sinks, int nsinks, int *opened) {
  int p = deco_system_noutputs(sys), rc = DECO_OK;
  size_t pp = p > 0 ? (size_t)p : 1;
  const char *names[256], *units[256];
  const char **pn = names, **pu = units;
  *opened = 0;
  if (nsinks <= 0) return DECO_OK;
  if (p > 256) {
    pn = deco_alloc(ctx, pp, sizeof *pn);
    pu = deco_alloc(ctx, pp, sizeof *pu);
    if (!pn || !pu) rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK) {
    for (int i = 0; i < p; i++) {
      pn[i] = deco_system_output_name(sys, i);
      pu[i] = deco_system_output_unit(sys, i);
    }
    char title[512];
    snprintf(title, sizeof title, "%s, h = %g s, %s precision, %s coupling", s->method, s->h,
             s->precision, s->coupling);
    deco_sink_header hdr = {p, pn, pu, nt, s->t_end, title, s->dt_out};
    for (; *opened < nsinks; (*opened)++)
      if ((rc = deco_sink_open(ctx, sinks[*opened], &hdr))) break;
  }
  if (pn && pn != names) deco_free((void *)pn);
  if (pu && pu != units) deco_free((void *)pu);
  return rc;
}

/* Jacobi: the macro-step map's spectral radius into res, and a warning
 * before a run whose macro step makes a model that is stable (or whose
 * stability is not known) grow. */
static int coupling_stability(deco_ctx *ctx, const deco_system *jsys, const deco_jacobi_map *jm,
                              const deco_stepper_type *type, const deco_settings *s,
                              double h_eff, const stab_info *si, deco_result *res) {
  double rho = NAN, H = s->coupling_step;
  int dense = 0;
  int rc = deco_coupling_radius(ctx, jsys, jm, type, s, h_eff, &rho, &dense, &H);
  if (rc == DECO_EDIVERGE || rc == DECO_ELIMIT || rc == DECO_EUNSUPPORTED ||
      rc == DECO_ELAPACK) {
    /* An analysis that cannot be made (a map that overflows at once, an
     * exponential above the dense limit, ARPACK failing): no figure, no
     * warning; the run itself may still go. */
    deco_ctx_forget_error(ctx);
    rc = DECO_OK;
  }
  if (rc != DECO_OK) return rc;
  res->coupling_step = H;
  res->coupling_radius = rho;
  res->radius_dense = dense;
  int unstable_model = si->known && si->stability == DECO_UNSTABLE;
  /* Margin: a dense radius is within a few ulps of 1 for a marginal mode;
   * ARPACK's converges to its tolerance (about 1e-12 here). */
  double margin = dense ? 1e-9 : 1e-6;
  if (!unstable_model && rho > 1.0 + margin)
    deco_ctx_warn(ctx, DECO_NOLOC,
                  "coupling = jacobi with a macro step of %g s makes this model grow: the "
                  "macro-step map's spectral radius is %.6g%s (above 1: a perturbation grows by "
                  "that factor every macro step); shorten the coupling step (--coupling-step) or "
                  "use coupling = stage",
                  H, rho, dense ? "" : ", from ARPACK");
  return DECO_OK;
}

/* The status of a step that gave nothing: the error it raised (every one
 * raises; ENOMEM should one not). */
static int failed(deco_ctx *ctx) {
  int st = deco_ctx_status(ctx);
  return st != DECO_OK ? st : DECO_ENOMEM;
}

/* One experiment's state from set-up to the result (run_system's stages). */
typedef struct exper {
  deco_ctx *ctx;
  deco_sink *const *sinks; /* borrowed, opened */
  int nsinks;
  const deco_system *sys; /* the system in subsystem order */
  const deco_env *env;
  deco_settings local;    /* the settings, with the spectrum's segment filled in */
  const deco_settings *s;
  const deco_stepper_type *type;
  int p, jacobi, refmode, with_ref;
  size_t nt, pp;
  stab_info si;
  /* jacobi: the system the run is on (held states) and where they are */
  deco_system *jsys;
  deco_jacobi_map jmap;
  const deco_system *csys; /* jsys or sys */
  double H;                /* the coupling step, 0 for stage */
  const deco_backend_type *btype;
  deco_backend *backend, *sbackend; /* the run's; the stage companions' (jacobi) */
  double *work, *xpeak;
  deco_exact_ref *xref;
  deco_companion *eref, *cmp, *cpl;
  kept_job ej, cj, pj; /* the estimate, the double run, the stage run */
  run r;
  deco_result *res;
} exper;

/* The analysis phase: the spectrum for chebyshev, the reference to use, the
 * stability of the method's step and of the inputs' resolution. */
static int exp_analyse(exper *e) {
  deco_ctx *ctx = e->ctx;
  const deco_settings *s = e->s;
  unsigned tfl = deco_stepper_type_flags(e->type);
  deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  if ((tfl & DECO_STEPPER_SEGMENT) && !(e->local.spectrum_halfwidth > 0.0)) {
    double spread = 0.0;
    int rc = deco_analysis_enclosure(ctx, e->sys, e->env, &e->local.spectrum_center,
                                     &e->local.spectrum_halfwidth, &spread);
    if (rc) return rc;
  }
  e->refmode = choose_reference(ctx, e->sys, e->env, s, e->type);
  if (e->refmode < 0) return failed(ctx);
  int rc = analyse_stability(ctx, e->sys, s, e->type, &e->si);
  if (rc) return rc;
  /* A sine faster than the fixed step can follow (not exact or adaptive runs). */
  int fixed_h = !(tfl & DECO_STEPPER_EXACT) && (!(tfl & DECO_STEPPER_ADAPTIVE) || s->fixed_step);
  e->si.h = s->h;
  e->si.unresolved = deco_env_check_resolution(ctx, e->env, fixed_h ? s->h : 0.0);
  return DECO_OK;
}

/* The systems and the backends: under jacobi the run is on the system with
 * held states; the reference, the analysis and the stage companions stay
 * on sys, and the companions get a serial backend of their own. */
static int exp_backends(exper *e) {
  deco_ctx *ctx = e->ctx;
  const deco_settings *s = e->s;
  if (e->jacobi && !(e->jsys = deco_experiment_system(ctx, e->sys, s, &e->jmap)))
    return failed(ctx);
  e->csys = e->jacobi ? e->jsys : e->sys;
  e->H = e->jacobi ? s->coupling_step : 0.0;
  if (!(e->work = deco_alloc(ctx, 7 * e->pp, sizeof(double)))) return DECO_ENOMEM;
  const char *bname = s->backend[0] ? s->backend : "serial";
  if (!(e->btype = deco_backend_type_lookup(bname)))
    return DECO_RAISE(ctx, DECO_EUNSUPPORTED, "backend %s is not built in this decosim", bname);
  if (!(e->backend = deco_experiment_backend(ctx, e->btype, e->csys, s, &e->jmap)))
    return failed(ctx);
  if (e->jacobi) {
    deco_backend_opts so;
    memset(&so, 0, sizeof so);
    so.threads = 1;
    e->sbackend = deco_backend_alloc(ctx, deco_backend_type_lookup("serial"), e->sys, &so);
    if (!e->sbackend) return failed(ctx);
  }
  return DECO_OK;
}

/* The sample callback's state, and the runs that may go beside: the
 * estimate (the method at h/2 with stage coupling: under jacobi an
 * estimate of the run's whole error, its coupling's included), the double
 * run of a single one (the same scheme) and the stage run of a jacobi one
 * (the same step, in the run's precision). */
static void exp_jobs(exper *e) {
  run *r = &e->r;
  size_t pp = e->pp;
  double *work = e->work;
  memset(r, 0, sizeof *r);
  r->p = e->p;
  r->nt = e->nt;
  r->y = work;
  r->ref_peak = work + pp;
  r->max_abs = work + 2 * pp;
  r->last = work + 3 * pp;
  r->max_cmp = work + 4 * pp;
  r->ref_last = work + 5 * pp;
  r->max_cpl = work + 6 * pp;
  r->ref_scale = 1.0;
  r->ctx = e->ctx;
  r->sys = e->sys;
  r->xsys = e->csys;
  r->si = &e->si;
  kept_job *jobs[3] = {&e->ej, &e->cj, &e->pj};
  for (int i = 0; i < 3; i++) {
    jobs[i]->sys = i == 1 ? e->csys : e->sys;
    jobs[i]->env = e->env;
    jobs[i]->s = e->s;
    jobs[i]->type = e->type;
    jobs[i]->backend = i == 1 || !e->jacobi ? e->backend : e->sbackend;
    jobs[i]->precision = DECO_PRECISION_DOUBLE;
    jobs[i]->H = i == 1 ? e->H : 0.0;
  }
  if (is_single(e->s)) e->pj.precision = DECO_PRECISION_SINGLE;
}

/* The reference phase: the exact reference (read once for the exact peaks
 * of the divergence test) or the estimate's run, and the runs beside. */
static int exp_references(exper *e) {
  deco_ctx *ctx = e->ctx;
  const deco_settings *s = e->s;
  run *r = &e->r;
  deco_ctx_set_phase(ctx, DECO_PHASE_REFERENCE);
  e->with_ref = e->refmode == DECO_REF_EXACT &&
                (!(deco_stepper_type_flags(e->type) & DECO_STEPPER_EXACT) || is_single(s) ||
                 e->jacobi);
  r->self_exact = e->refmode == DECO_REF_EXACT && !e->with_ref;
  for (int i = 0; i < e->nsinks; i++)
    if ((deco_sink_caps(e->sinks[i]) & DECO_SINK_EXACT) && e->refmode != DECO_REF_EXACT)
      return DECO_RAISE(ctx, DECO_EUNSUPPORTED,
                        "the exact columns (--csv-exact) need the exact reference; this run's "
                        "is %s",
                        e->refmode == DECO_REF_NONE ? "none" : "an estimate (the model is too "
                                                              "large for a dense exponential)");
  if (e->with_ref) {
    /* The divergence test needs the exact peaks before the run: a first
     * pass that stores nothing per sample, then the same stream rewound
     * for the run (the same bits, without a second exponential). */
    int growth = e->si.known && e->si.stability == DECO_STABLE;
    size_t n = deco_system_nstates(e->sys), ng = (size_t)deco_system_ngroups(e->sys);
    e->xref = deco_exact_ref_alloc(ctx, e->sys, e->env, s->t_end, s->dt_out, growth, 1);
    if (!e->xref) return failed(ctx);
    if (growth) {
      int rc = deco_exact_ref_read(ctx, e->xref, e->nt, NULL, NULL);
      if (rc) return rc;
      if (!(e->xpeak = deco_alloc(ctx, n + ng + 1, sizeof *e->xpeak))) return DECO_ENOMEM;
      memcpy(e->xpeak, deco_exact_ref_peaks(e->xref), n * sizeof *e->xpeak);
      group_peaks(e->sys, e->xpeak, e->xpeak + n);
      r->gpeak = e->xpeak + n;
    }
    r->xref = e->xref; /* the run's first sample rewinds it */
  } else if (e->refmode == DECO_REF_ESTIMATE) {
    if (!(e->eref = estimate_reference(ctx, s, e->type, &e->ej, r))) return failed(ctx);
    r->eref = e->eref;
  }
  if (e->refmode == DECO_REF_NONE) return DECO_OK;
  if (is_single(s)) {
    if (!(e->cmp = kept_start(ctx, &e->cj, r, s->h, s->rtol, s->atol, e->nt)))
      return failed(ctx);
    r->cmp = e->cmp;
  }
  if (e->jacobi && deco_system_nstates(e->sys) > COUPLING_CHECK_MAX) {
    snprintf(e->res->coupling_note, sizeof e->res->coupling_note,
             "not computed above %d states: the stage run beside a jacobi one is serial, as "
             "long as a serial run and as large",
             COUPLING_CHECK_MAX);
    deco_ctx_warn(ctx, DECO_NOLOC, "coupling error %s", e->res->coupling_note);
  } else if (e->jacobi) {
    if (!(e->cpl = kept_start(ctx, &e->pj, r, s->h, s->rtol, s->atol, e->nt)))
      return failed(ctx);
    r->cpl = e->cpl;
  }
  return DECO_OK;
}

/* The result from the run's statistics and the callback's maxima. */
static void exp_fill(exper *e, const deco_drive_stats *st) {
  deco_result *res = e->res;
  const run *r = &e->r;
  snprintf(res->method, sizeof res->method, "%.*s", (int)sizeof res->method - 1, e->s->method);
  res->h = st->h_used;
  res->h_adjusted = st->h_adjusted;
  res->reference = e->refmode;
  res->backend = deco_backend_type_name(e->btype);
  res->workers = deco_backend_workers(e->backend);
  res->steps = st->steps;
  res->rejected = st->rejected;
  res->comm_min = st->comm_share_min;
  res->comm_max = st->comm_share_max;
  res->nsamples = e->nt;
  res->single = is_single(e->s);
  res->jacobi = e->jacobi;
  for (int i = 0; i < e->p; i++) {
    if (e->cpl) res->coupling_error[i] = r->max_cpl[i];
    res->roundoff[i] = e->cmp ? r->max_cmp[i] : NAN;
    res->final[i] = r->last[i];
    res->exact_final[i] = NAN;
    res->max_abs[i] = NAN;
    res->max_rel[i] = NAN;
    if (e->refmode == DECO_REF_EXACT && !e->with_ref) {
      res->exact_final[i] = r->last[i]; /* the run is the reference */
    } else if (e->with_ref || e->eref) {
      if (e->with_ref) res->exact_final[i] = r->ref_last[i];
      res->max_abs[i] = r->max_abs[i];
      res->max_rel[i] = r->ref_peak[i] > 0.0 ? r->max_abs[i] / r->ref_peak[i] : NAN;
    }
  }
}

static void exp_clear(exper *e) {
  /* The companions unwind (if still running) before what they use goes. */
  deco_companion_free(e->cpl);
  deco_companion_free(e->cmp);
  deco_companion_free(e->eref);
  deco_free(e->pj.work);
  deco_free(e->cj.work);
  deco_free(e->ej.work);
  deco_exact_ref_free(e->xref);
  deco_free(e->xpeak);
  deco_free(e->work);
  deco_backend_free(e->backend);
  deco_backend_free(e->sbackend);
  deco_system_free(e->jsys);
  deco_jacobi_map_clear(&e->jmap);
}

static deco_result *run_system(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               const deco_settings *s_in, deco_sink *const *sinks, int nsinks) {
  const deco_stepper_type *type = deco_stepper_type_lookup(s_in->method);
  if (!type) {
    DECO_RAISE_AT(ctx, DECO_EVALUE, s_in->loc[DECO_KEY_METHOD], "unknown method '%s'",
                  s_in->method);
    return NULL;
  }
  /* An impulse into a direct feed-through is refused before any sink is
   * opened: its output would hold a Dirac delta. */
  if (env && deco_env_check_impulses(ctx, env, sys, s_in->t_end) != DECO_OK) return NULL;
  exper e;
  memset(&e, 0, sizeof e);
  e.ctx = ctx;
  e.sinks = sinks;
  e.nsinks = nsinks;
  e.sys = sys;
  e.env = env;
  e.local = *s_in;
  e.s = &e.local;
  e.type = type;
  e.p = deco_system_noutputs(sys);
  e.nt = deco_grid_count(e.s->t_end, e.s->dt_out);
  e.pp = e.p > 0 ? (size_t)e.p : 1;
  e.jacobi = strcmp(e.s->coupling, "jacobi") == 0;
  int opened = 0, rc = DECO_OK, phase = deco_ctx_phase(ctx);
  if (!(e.res = result_alloc(ctx, e.p))) return NULL;
  /* The sinks first: an output refused at open (more cells than a CSV
   * takes, more bytes than the disk has) fails before any work. */
  rc = open_sinks(ctx, sys, e.s, e.nt, sinks, nsinks, &opened);
  if (rc == DECO_OK) rc = exp_analyse(&e);
  if (rc == DECO_OK) rc = exp_backends(&e);
  if (rc == DECO_OK) {
    exp_jobs(&e);
    if (e.jacobi) {
      double h_eff = deco_grid_step(fmin(e.s->dt_out, e.s->t_end), e.s->h);
      rc = coupling_stability(ctx, e.jsys, &e.jmap, type, e.s, h_eff, &e.si, e.res);
    }
  }
  if (rc == DECO_OK) rc = exp_references(&e);
  deco_pacer *pace = NULL;
  if (rc == DECO_OK && e.s->realtime > 0.0 &&
      !(pace = deco_pacer_alloc(ctx, deco_clock_monotonic(), e.s->realtime, e.s->realtime_skip)))
    rc = failed(ctx);
  /* The sink thread drives the sinks and the pacing (a paced run without
   * sinks still releases its frames on time). */
  if (rc == DECO_OK && (nsinks > 0 || pace) &&
      !(e.r.feed = deco_feed_alloc(ctx, sinks, nsinks, e.p, e.r.xref || e.r.self_exact, pace,
                                   pace ? PACED_QUEUE : 0)))
    rc = failed(ctx);
  deco_drive_stats st;
  memset(&st, 0, sizeof st);
  if (rc == DECO_OK) {
    deco_ctx_set_phase(ctx, DECO_PHASE_INTEGRATION);
    double t0 = now_s();
    rc = integrate(ctx, e.csys, env, e.s, type, e.s->h, e.s->rtol, e.s->atol, &e.r, &st,
                   e.backend, e.H);
    e.res->wall_s = now_s() - t0;
    if (rc == DECO_EDIVERGE) name_limit(ctx, &e.si);
  }
  /* The queued samples are written also after a failure or a signal, so
   * that the partial file holds every sample computed. */
  double td = now_s();
  int frc = deco_feed_finish(ctx, e.r.feed, rc != DECO_OK);
  e.res->sink_drain_s = now_s() - td;
  if (rc == DECO_OK) rc = frc;
  if (e.r.feed) {
    deco_feed_stats fs;
    deco_feed_stats_get(e.r.feed, &fs);
    e.res->sink_wait_s = fs.wait_s;
    e.res->has_feed = 1;
    deco_feed_free(e.r.feed);
    e.r.feed = NULL;
  }
  if (rc == DECO_OK && e.eref) rc = deco_companion_finish(e.eref);
  if (rc == DECO_OK && e.cmp) rc = deco_companion_finish(e.cmp);
  if (rc == DECO_OK && e.cpl) rc = deco_companion_finish(e.cpl);
  if (rc == DECO_OK) deco_ctx_set_phase(ctx, DECO_PHASE_WRITING);
  for (int i = 0; rc == DECO_OK && i < nsinks; i++) rc = deco_sink_commit(ctx, sinks[i]);
  deco_result *res = e.res;
  if (pace) {
    e.res->paced = 1;
    deco_pacer_stats(pace, &e.res->rt);
    deco_pacer_free(pace);
  }
  if (rc == DECO_OK) {
    exp_fill(&e, &st);
    deco_ctx_set_phase(ctx, phase);
  } else {
    for (int i = 0; i < opened && i < nsinks; i++) deco_sink_abort(sinks[i]);
    deco_result_free(res);
    res = NULL;
  }
  exp_clear(&e);
  return res;
}

int deco_plan_pilot(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                    deco_settings *s, double target, double *h, int *free_steps,
                    double *pilot_error) {
  const deco_stepper_type *type = deco_stepper_type_lookup(s->method);
  if (!type || !h || !free_steps || !pilot_error || !(target > 0.0))
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_plan_pilot: bad arguments");
  unsigned fl = deco_stepper_type_flags(type);
  if (fl & (DECO_STEPPER_EXACT | DECO_STEPPER_FREE))
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_plan_pilot: %s has no step to choose", s->method);
  /* The stable step from the extreme poles (as the warning before a run),
   * kept in s for the pilot and the run, which would compute the same. */
  stab_info si = {0, 0, 0.0, NULL, 0, 0.0};
  int rc = stability_of(ctx, sys, type, deco_system_nstates(sys) > DECO_DENSE_MAX, &si);
  if (rc != DECO_OK) return rc;
  s->stab_known = si.known;
  s->stab_limit = si.limit;
  s->stab_stability = si.stability;
  snprintf(s->stab_method, sizeof s->stab_method, "%.*s", (int)sizeof s->stab_method - 1,
           s->method);
  deco_settings q = *s;
  q.fixed_step = 1;
  q.free_steps = 0;
  double lim = si.known && isfinite(si.limit) && si.limit > 0.0 ? si.limit : INFINITY;
  double h0 = fmin(fmin(s->dt_out, 0.5 * lim), s->t_end / 10.0);
  /* The pilot: the first eighth of the span (at least 20 steps), with the
   * step-halving estimate. */
  q.t_end = fmin(s->t_end, fmax(s->t_end / 8.0, 20.0 * h0));
  q.dt_out = fmin(s->dt_out, q.t_end);
  q.h = h0;
  snprintf(q.reference, sizeof q.reference, "estimate");
  int nw = deco_ctx_nwarnings(ctx);
  deco_result *res = deco_experiment_run(ctx, sys, env, &q, NULL, 0);
  if (!res) return deco_ctx_status(ctx);
  double e = 0.0;
  for (int i = 0; i < deco_result_noutputs(res); i++) {
    double ei = deco_result_max_rel_error(res, i);
    if (isfinite(ei) && ei > e) e = ei;
  }
  deco_result_free(res);
  deco_ctx_drop_warnings(ctx, nw); /* the run itself will say them */
  /* Errors grow at most linearly over the span for a stable model (the
   * phase error of an oscillation); the step scales as the order's root,
   * with a factor 2 of margin. */
  double efull = e * s->t_end / q.t_end;
  int p = deco_stepper_type_order(type);
  double hn = efull > 0.0 ? h0 * pow(0.5 * target / efull, 1.0 / (double)p) : s->t_end / 10.0;
  hn = fmin(fmin(hn, 0.9 * lim), s->t_end / 10.0);
  *pilot_error = e;
  *h = hn;
  *free_steps = hn > s->dt_out * (1.0 + 1e-9);
  return DECO_OK;
}

const char *deco_result_method(const deco_result *r) { return r->method; }
double deco_result_h(const deco_result *r) { return r->h; }
int deco_result_h_adjusted(const deco_result *r) { return r->h_adjusted; }
int deco_result_reference(const deco_result *r) { return r->reference; }
const char *deco_result_backend(const deco_result *r) { return r->backend; }
int deco_result_workers(const deco_result *r) { return r->workers; }
long deco_result_steps(const deco_result *r) { return r->steps; }
long deco_result_rejected(const deco_result *r) { return r->rejected; }
double deco_result_wall_s(const deco_result *r) { return r->wall_s; }
double deco_result_comm_share(const deco_result *r, int largest) {
  return largest ? r->comm_max : r->comm_min;
}
size_t deco_result_nsamples(const deco_result *r) { return r->nsamples; }
int deco_result_noutputs(const deco_result *r) { return r->p; }
double deco_result_final(const deco_result *r, int i) { return r->final[i]; }
double deco_result_exact_final(const deco_result *r, int i) { return r->exact_final[i]; }
double deco_result_max_abs_error(const deco_result *r, int i) { return r->max_abs[i]; }
int deco_result_single(const deco_result *r) { return r->single; }
double deco_result_roundoff_error(const deco_result *r, int i) { return r->roundoff[i]; }
double deco_result_max_rel_error(const deco_result *r, int i) { return r->max_rel[i]; }
int deco_result_jacobi(const deco_result *r) { return r->jacobi; }
double deco_result_coupling_step(const deco_result *r) { return r->coupling_step; }
double deco_result_coupling_radius(const deco_result *r, int *dense) {
  if (dense) *dense = r->radius_dense;
  return r->coupling_radius;
}
double deco_result_coupling_error(const deco_result *r, int i) { return r->coupling_error[i]; }
int deco_result_realtime(const deco_result *r, deco_realtime *out) {
  if (r->paced && out) *out = r->rt;
  return r->paced;
}

int deco_result_sink(const deco_result *r, double *wait_s, double *drain_s) {
  if (wait_s) *wait_s = r->has_feed ? r->sink_wait_s : NAN;
  if (drain_s) *drain_s = r->has_feed ? r->sink_drain_s : NAN;
  return r->has_feed;
}

const char *deco_result_coupling_note(const deco_result *r) {
  return r->coupling_note[0] ? r->coupling_note : NULL;
}

/* A block to be split (decompose BLOCK into N) makes the run use the system
 * renumbered into subsystem order, whose groups are the subsystems: every
 * backend then sees the same system, and serial computes what the parallel
 * backends do (the outputs do not depend on the state order; the bits of
 * the sums do). */
static int wants_split(const deco_system *sys) {
  for (int g = 0; g < deco_system_ngroups(sys); g++)
    if (deco_system_group_parts(sys, g) > 1) return 1;
  return 0;
}

deco_system *deco_experiment_split(deco_ctx *ctx, const deco_system *sys) {
  if (!sys || !wants_split(sys)) return NULL;
  deco_partition *part = deco_partition_build(ctx, sys, 1);
  deco_system *split = part ? deco_partition_system(ctx, part, sys) : NULL;
  deco_partition_free(part);
  return split;
}

deco_system *deco_experiment_system(deco_ctx *ctx, const deco_system *split,
                                    const deco_settings *s, deco_jacobi_map *map) {
  if (map) memset(map, 0, sizeof *map);
  if (!split || !s || !map) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_experiment_system: bad arguments");
    return NULL;
  }
  if (strcmp(s->coupling, "jacobi") != 0) return NULL;
  return deco_system_jacobi(ctx, split, map);
}

deco_backend *deco_experiment_backend(deco_ctx *ctx, const deco_backend_type *t,
                                      const deco_system *sys, const deco_settings *s,
                                      const deco_jacobi_map *map) {
  deco_backend_opts o;
  memset(&o, 0, sizeof o);
  o.threads = s->threads;
  if (map) {
    o.nheld = map->nheld;
    o.held = map->held;
    o.source = map->source;
  }
  return deco_backend_alloc(ctx, t, sys, &o);
}

deco_result *deco_experiment_run(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                 const deco_settings *s, deco_sink *const *sinks, int nsinks) {
  if (!sys || !wants_split(sys)) return run_system(ctx, sys, env, s, sinks, nsinks);
  deco_system *split = deco_experiment_split(ctx, sys);
  if (!split) return NULL;
  deco_result *res = run_system(ctx, split, env, s, sinks, nsinks);
  deco_system_free(split);
  return res;
}
