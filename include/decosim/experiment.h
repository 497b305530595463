/* decosim experiment: what to simulate (settings), and one run end to end:
 * backend + driver + sinks + exact reference + errors.
 *
 * deco_settings is a plain parameter struct: the language fills it from
 * `simulate` lines (marking each key it set in `given`, with its loc), the CLI
 * overrides fields from flags, and deco_settings_resolve applies the
 * defaults and checks the values. */
#ifndef DECOSIM_EXPERIMENT_H
#define DECOSIM_EXPERIMENT_H

#include <signal.h>
#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "decosim/observe.h"
#include "decosim/exec.h"

#ifdef __cplusplus
extern "C" {
#endif

enum deco_key {
  DECO_KEY_T_END, DECO_KEY_H, DECO_KEY_METHOD, DECO_KEY_DT_OUT, DECO_KEY_PRECISION,
  DECO_KEY_COUPLING, DECO_KEY_COUPLING_STEP, DECO_KEY_REFERENCE, DECO_KEY_TARGET,
  DECO_KEY_RTOL, DECO_KEY_ATOL, DECO_NKEYS
};

/* Key names as written in `simulate` ("t_end", "h", ...); NULL out of range. */
const char *deco_key_name(int key);
/* Key by name, or -1. */
int deco_key_lookup(const char *name);

enum deco_reference { DECO_REF_DEFAULT = 0, DECO_REF_EXACT, DECO_REF_ESTIMATE, DECO_REF_NONE };

#define DECO_WORD_MAX 64

typedef struct deco_settings {
  double t_end, h, dt_out, coupling_step, target, rtol, atol;
  char method[DECO_WORD_MAX];    /* "rk4", "backward-euler", ... */
  char precision[DECO_WORD_MAX]; /* "double" | "single" */
  char coupling[DECO_WORD_MAX];  /* "stage" | "jacobi" */
  char reference[DECO_WORD_MAX]; /* "exact" | "estimate" | "none" | "" */
  int fixed_step;
  /* The computing environment (deco_backend_type_lookup; "" is serial) and
   * its threads (openmp; 0: min(cores, subsystems)).  Not model keys. */
  char backend[DECO_WORD_MAX];
  int threads;
  /* Steps not cut by the output grid, samples between them from the cubic
   * Hermite interpolant (deco_drive_opts.free_steps): what a --target run
   * whose chosen step exceeds dt_out uses.  Not a model key. */
  int free_steps;
  /* chebyshev's segment (deco_analysis_enclosure); halfwidth 0: the
   * experiment computes it.  Not model keys. */
  double spectrum_center, spectrum_halfwidth;
  /* The method's stability analysis when a caller has made it already
   * (deco_plan_pilot): with stab_known set for the run's method
   * (stab_method), a run takes stab_limit (its largest stable step) and
   * stab_stability (enum deco_stability) instead of computing the poles
   * again.  Not model keys. */
  int stab_known, stab_stability;
  double stab_limit;
  char stab_method[DECO_WORD_MAX];
  /* --realtime: the output frames paced to the wall clock at this factor
   * (deco_pacer, observe.h; 0: not paced), realtime_skip for
   * --overrun=skip.  Not model keys. */
  double realtime;
  int realtime_skip;
  unsigned given;                /* bit (1u << key) set for each key given */
  deco_loc loc[DECO_NKEYS];      /* where each key was given (file), or NOLOC (flag) */
} deco_settings;

/* All zero/empty, nothing given. */
void deco_settings_init(deco_settings *s);
/* Fill defaults (method rk4, dt_out = t_end/1000, h = dt_out, precision
 * double, coupling stage, coupling_step = h, rtol 1e-6, atol 1e-9) and check
 * every value: t_end given and > 0, h, dt_out > 0, finite; a known method;
 * a coupling other than the default refused as not available in this version
 * (DECO_EUNSUPPORTED).  A target (> 0) is accepted; with a target and no
 * method given the method becomes "auto", and "auto" without a target is
 * refused (DECO_EVALUE).  "auto" is for the caller to replace (the study
 * chooses the method and step, deco_study_choose): deco_experiment_run does
 * not know it.  Errors are raised at the key's loc (a model file
 * place, or NOLOC for a flag, which the CLI reports as a usage error). */
int deco_settings_resolve(deco_ctx *ctx, deco_settings *s);

/* ---- One run ---- */

typedef struct deco_result deco_result;

/* Run sys driven by env with resolved settings s, writing every sample to
 * each sink (borrowed; opened and committed here, aborted on failure).  The
 * sinks are opened first, before any analysis or reference work, so that
 * an output refused at open (DECO_ELIMIT: too large) costs nothing.
 * Computes the exact reference on the output grid unless reference is "none"
 * (or the method is exact, which is its own reference); above DECO_DENSE_MAX
 * states the reference is a step-halving estimate and a warning says so.
 * Memory is O(states + outputs * a chunk of samples), whatever the number
 * of samples: the exact reference is computed a chunk ahead of the run (for
 * a stable model after a first pass that finds the states' exact peaks, for
 * the divergence test), and the estimate reference and the double run
 * beside a single one are made alongside on a second thread, the two
 * threads taking turns (never running at once: ctx is used as by one
 * thread).  Sets the context's phase (analysis, reference, integration,
 * writing; restored on success, left where it failed) and polls its watch.
 * Returns NULL on failure with the error in ctx (DECO_EDIVERGE,
 * DECO_EINTERRUPT, ...). */
deco_result *deco_experiment_run(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                 const deco_settings *s, deco_sink *const *sinks, int nsinks);
void deco_result_free(deco_result *r);

/* What was run: method, the step actually used (after grid adjustment), and
 * whether it was adjusted; reference mode actually used (enum deco_reference). */
const char *deco_result_method(const deco_result *r);
double deco_result_h(const deco_result *r);
int deco_result_h_adjusted(const deco_result *r);
int deco_result_reference(const deco_result *r);
const char *deco_result_backend(const deco_result *r);
/* The system a run of sys uses when a block of it is split (decompose
 * BLOCK into N): sys renumbered into subsystem order, one state group per
 * subsystem (deco_partition_system), owned by the caller; NULL when no
 * block is split (sys itself is used) or on failure (an error in ctx).
 * deco_experiment_run makes it itself; a computing rank of mpi, which sets
 * its backend up without running the experiment, needs the same system. */
deco_system *deco_experiment_split(deco_ctx *ctx, const deco_system *sys);
/* The system the backends compute on for settings s, from split (the
 * system in subsystem order: deco_experiment_split's, or the assembled one
 * when it gives NULL): with coupling = jacobi the system with held states
 * (deco_system_jacobi, model.h; map gets where they are, for
 * deco_backend_opts.held), owned by the caller; NULL with stage coupling
 * (split itself is used) or on failure (an error in ctx). */
deco_system *deco_experiment_system(deco_ctx *ctx, const deco_system *split,
                                    const deco_settings *s, deco_jacobi_map *map);
/* The backend of type t over sys (deco_experiment_system's, or split) with
 * the settings' threads and map's held states (map may be NULL: none):
 * what the experiment allocates, so that a computing rank of mpi, which
 * sets its own up, builds the same one.  NULL on failure (in ctx). */
deco_backend *deco_experiment_backend(deco_ctx *ctx, const deco_backend_type *t,
                                      const deco_system *sys, const deco_settings *s,
                                      const deco_jacobi_map *map);
int deco_result_workers(const deco_result *r);
long deco_result_steps(const deco_result *r);
long deco_result_rejected(const deco_result *r);
double deco_result_wall_s(const deco_result *r);
/* mpi and hybrid: the least (largest = 0) or the largest share of a
 * computing rank's run spent in MPI calls (deco_drive_stats); NaN for a
 * run in one process. */
double deco_result_comm_share(const deco_result *r, int largest);
size_t deco_result_nsamples(const deco_result *r);
/* Per output i: value at t_end, exact value at t_end, largest |y - y_exact|
 * over the samples, and that over the largest |y_exact| (max_rel_error).
 * NaN stands for null (no reference, or exact output identically 0). */
int deco_result_noutputs(const deco_result *r);
double deco_result_final(const deco_result *r, int i);
double deco_result_exact_final(const deco_result *r, int i);
double deco_result_max_abs_error(const deco_result *r, int i);
double deco_result_max_rel_error(const deco_result *r, int i);
/* 1 when the run computed in single precision. */
int deco_result_single(const deco_result *r);
/* Single runs with a reference: the largest |y_single - y_double| of output
 * i over the samples, the double run taken with the same method and step
 * (its round-off, since their truncation errors agree to far below it);
 * NaN for double runs and runs without a reference. */
double deco_result_roundoff_error(const deco_result *r, int i);
/* coupling = jacobi: 1 for a jacobi run; the macro step it took (a whole
 * number of regular steps for the fixed-step walks); the spectral radius
 * of its macro-step map (NaN when it could not be computed; *dense, may
 * be NULL, 1 when from the map's eigenvalues, 0 when from ARPACK on the
 * map); and per output the largest |y_jacobi - y_stage| over the
 * samples, the stage run taken with the same method, step and precision
 * (NaN with reference none, and above the size deco_result_coupling_note
 * names). */
int deco_result_jacobi(const deco_result *r);
double deco_result_coupling_step(const deco_result *r);
double deco_result_coupling_radius(const deco_result *r, int *dense);
double deco_result_coupling_error(const deco_result *r, int i);
/* Why a jacobi run with a reference has no coupling error (above 2 000 000
 * states the stage run beside it is not made), or NULL. */
const char *deco_result_coupling_note(const deco_result *r);
/* A paced run (settings realtime > 0): 1 with its figures in *out, else 0. */
int deco_result_realtime(const deco_result *r, deco_realtime *out);
/* A run with sinks or pacing has a sink thread (observe.h, deco_feed): 1,
 * with the seconds the run waited on its full queue (part of wall_s) and
 * the seconds after the integration until the queue was written out (not
 * part of wall_s); else 0 and NaN. */
int deco_result_sink(const deco_result *r, double *wait_s, double *drain_s);

/* ---- Error against step (study.c) ----
 *
 * The study (`decosim study`): for one method, runs over a geometric range of
 * steps h = dt_out / m (m integer, so every step lands on the output grid and
 * no step above dt_out is tested), each point's error against the exact
 * reference (computed once, in deco_study_alloc, and reused by every run),
 * the order fitted to the asymptotic points, and the largest step of that
 * form meeting a target accuracy, found by bisection on m and checked by
 * running it.  In double (the default) or single precision
 * (deco_study_set_precision); the reference is the exact one either way. */

/* Points of a sweep on the output grid (h = dt_out / m), and in all: a
 * search for a target first tries up to DECO_STUDY_FREE_POINTS free steps
 * above dt_out (samples from the Hermite interpolant). */
#define DECO_STUDY_GRID_POINTS 10
#define DECO_STUDY_FREE_POINTS 6
#define DECO_STUDY_MAX_POINTS (DECO_STUDY_GRID_POINTS + DECO_STUDY_FREE_POINTS)
/* The default target: 0.2 % global relative accuracy, what engineering
 * applications need (section 2.2 of the paper decosim started from:
 * I. Kvasnica and P. Kvasnica, "The Accuracy of Mathematical Models in
 * Simulator Distributed Computing", CMES 107(6), 447-462, 2015). */
#define DECO_STUDY_DEFAULT_TARGET 0.002
/* A sweep stops once a point's error is at or below this (round-off). */
#define DECO_STUDY_ROUNDOFF 1e-13
/* ... or once a run would take more than this many state-steps (n t_end / h). */
#define DECO_STUDY_MAX_WORK 1e7

typedef struct deco_study_point {
  double h;             /* dt_out / m */
  long m;
  double max_rel_error; /* worst max_rel_error over the outputs; NaN: diverged */
  long rhs_evals;       /* right-hand-side evaluations of the run */
  int in_fit;           /* 1: used in the order fit */
} deco_study_point;

/* What one method's study found (plain data, filled by deco_study_method). */
typedef struct deco_study_entry {
  char method[DECO_WORD_MAX];
  int precision;         /* enum deco_precision of its runs */
  int theory_order;      /* deco_stepper_type_order */
  double stable_step;    /* largest stable step; INFINITY: no limit; 0: none */
  int npoints;
  deco_study_point points[DECO_STUDY_MAX_POINTS]; /* decreasing h */
  double order;          /* least-squares slope of log err on log h; NaN: under 2 points */
  int nfit;              /* points in the fit */
  double target;
  int found;             /* 1: a step meeting the target was found and run */
  double step_for_target; /* dt_out / m_for_target when found, else NaN */
  long m_for_target;     /* 0 for taylor, whose step is not on the grid */
  double rtol_for_target; /* taylor: the truncation tolerance chosen; else NaN */
  double error_at_step;  /* its error (from the run) */
  long rhs_evals_at_step; /* its cost: stages x steps (field evaluations) */
  int limited_by_dt_out; /* found with m = 1: the step may be larger than dt_out */
  double best_h, best_error; /* the point with the smallest error (NaN: none) */
  int nruns;             /* runs made (sweep and bisection) */
} deco_study_entry;

enum deco_study_mode {
  DECO_STUDY_FULL = 0,     /* sweep down to round-off or the work limit, fit the order */
  DECO_STUDY_TO_TARGET = 1 /* stop the sweep at the first point meeting the target */
};

typedef struct deco_study deco_study;

/* Sets up a study of sys driven by env (both borrowed; they must outlive it)
 * on the grid of s (t_end, dt_out; the context's watch is polled, other fields are
 * not used): the poles, a serial backend and the exact reference outputs,
 * computed here (kept whole up to 65536 values; a longer reference is read
 * again in chunks alongside each run, so memory does not grow with the
 * grid).  Errors: DECO_ELIMIT (above DECO_DENSE_MAX states with
 * the exosystems: no exact reference), DECO_EVALUE (no output, or every exact
 * output identically 0: no relative error), DECO_ENOMEM, DECO_ELAPACK. */
deco_study *deco_study_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                             const deco_settings *s);
/* NULL is a no-op. */
void deco_study_free(deco_study *st);
/* The precision (enum deco_precision) of the runs of the calls that follow;
 * double until set.  The sweep's round-off stop and the order fit's floor
 * follow it. */
void deco_study_set_precision(deco_study *st, int precision);

/* Studies one fixed-step method (dopri5 runs its tableau at fixed steps; exact
 * is refused with DECO_EINVAL: it is the reference) for target (> 0) in the
 * given mode (enum deco_study_mode), filling e.  A diverged run is a point
 * with error NaN, not a failure.  Allocates only inside the driver's runs.
 * Errors: DECO_EINVAL, DECO_ENOMEM, DECO_ELAPACK, DECO_EINTERRUPT. */
int deco_study_method(deco_ctx *ctx, deco_study *st, const char *method, double target,
                      int mode, deco_study_entry *e);

/* A series method (taylor or chebyshev) for a target: taylor's step is
 * DECO_TAYLOR_RHO_H / rho (rho the largest |pole|), chebyshev's
 * DECO_CHEB_MAX_ARG / beta (beta the half-width of deco_analysis_enclosure),
 * both at most t_end; the tolerance target / 10, tightened by 100 up to
 * three times while the run misses the target.  Fills e (m_for_target 0,
 * rtol_for_target the tolerance).  Errors as deco_study_method. */
int deco_study_series(deco_ctx *ctx, deco_study *st, const char *method, double target,
                      deco_study_entry *e);

/* The taylor plan for a model too large for the study (no exact
 * reference): h = DECO_TAYLOR_RHO_H / rho with rho the spectral radius from
 * the extreme poles (deco_analysis_poles_extreme; the largest absolute row
 * sum of A, an upper bound, if they cannot be had), at most t_end, and
 * rtol = target / 10.  *rho gets the radius used and *bound whether it is
 * the row-sum bound.  The run's step-halving-style estimate (taylor at a
 * tolerance 1000 times tighter) then says whether the target was met.
 * Errors: DECO_EINVAL, DECO_ENOMEM. */
int deco_plan_taylor(deco_ctx *ctx, const deco_system *sys, double t_end, double target,
                     double *h, double *rtol, double *rho, int *bound);

/* The chebyshev plan for a model too large for the study: the segment of
 * deco_analysis_enclosure (*center, *halfwidth), h = DECO_CHEB_MAX_ARG /
 * halfwidth (at most t_end), rtol = target / 10, and *oscillatory = 1 when
 * the imaginary half-width is at least 4 times the real half-spread (then
 * chebyshev takes about beta t products where taylor takes e rho t; method
 * auto takes it).  Errors as deco_analysis_enclosure. */
int deco_plan_chebyshev(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                        double t_end, double target, double *h, double *rtol, double *center,
                        double *halfwidth, int *oscillatory);

/* The step of a fixed-step method for a target on a model too large for
 * the study: h0 = min(dt_out, half the stable step from the extreme poles,
 * t_end / 10); a pilot run of the method at h0 over the first eighth of the
 * span (at least 20 steps) with the step-halving estimate gives its error e;
 * taken to grow linearly to t_end, h = h0 (target / 2 / e_full)^(1/order),
 * at most 0.9 of the stable step and t_end / 10.  *free_steps says whether h
 * exceeds dt_out (the run then takes free steps).  The run's own estimate
 * says whether the target was met.  The stability analysis it makes is kept
 * in s (stab_*), so that neither the pilot nor the run repeats it.  Errors:
 * DECO_EINVAL (exact, taylor), those of deco_experiment_run. */
int deco_plan_pilot(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                    deco_settings *s, double target, double *h, int *free_steps,
                    double *pilot_error);

/* Method auto: studies every fixed-step method to the target (mode
 * DECO_STUDY_TO_TARGET), and taylor and chebyshev (deco_study_series), and
 * fills e with the cheapest one that meets it
 * (fewest right-hand-side evaluations at its step; ties: the earlier method
 * in deco_study_methods' order).  When none meets it, e is the method whose
 * best error is smallest, with found = 0.  e->nruns counts the runs of every
 * method searched.  Errors as deco_study_method. */
int deco_study_choose(deco_ctx *ctx, deco_study *st, double target, deco_study_entry *e);

/* The methods a study covers by default: every stepper type but exact, in the
 * integrator's order.  names gets up to max entries (static strings); returns
 * the count. */
int deco_study_methods(const char **names, int max);

#ifdef __cplusplus
}
#endif
#endif
