/* decosim simulator: steppers (explicit Runge-Kutta engine with tableaux as
 * data, implicit, multistep, adaptive, exact), and the driver that walks the
 * time grid.
 *
 * Steppers never know where they run.  They see the model only through a
 * deco_field: f(tau, x) = A x + B u(tau), where the computing environment
 * (exec) supplies the products with A and B (a deco_rhs) and the driver
 * supplies u with the breakpoint rule: inside a step [t, t+h] the signal is the
 * one valid on that open interval, so a stage at tau = t+h takes the value
 * from the left and one at tau = t from the right. */
#ifndef DECOSIM_INTEGRATE_H
#define DECOSIM_INTEGRATE_H

#include <signal.h>
#include <stddef.h>
#include "decosim/core.h"
#include "decosim/analysis.h"
#include "decosim/model.h"
#include "decosim/signal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A worker's view of its computing environment (as SUNDIALS' N_Vector: the
 * backend owns the vector's layout and the operations that cross it).
 *
 * The n states are the worker's slice, in subsystem order: nsub subsystems,
 * subsystem i at [sub_first[i], sub_first[i + 1]).  The backend runs the
 * slice on nthreads threads, thread w over the subsystems [thread_sub[w],
 * thread_sub[w + 1]) (contiguous, so thread w owns one index range).  The
 * steppers' element-wise loops run over those ranges (stepper_impl.h,
 * DECO_PAR), and every reduction is defined so that its bits do not depend
 * on the ranges: a max norm is exact in any order (a NaN anywhere gives
 * NaN), a sum is taken per subsystem in index order, then over subsystems
 * in subsystem order.  nsub == 0 means one subsystem over the whole slice
 * and nthreads <= 1 one thread (a hand-made rhs sets neither).
 *
 * apply: dx = A x + B u (u has ninputs entries; u == NULL means u = 0), each
 * row's sum in the column order of the assembled matrix, then its B
 * entries; rows on the backend's threads.  Must not allocate.
 * outputs (optional): y = C x + D u (u NULL: y = C x), p entries, each row
 * in column order, then its D entries: the one place the outputs are
 * computed (x in double; the driver converts single states first).  NULL:
 * the driver computes them from the system's C and D in that order. */
typedef struct deco_rhs {
  void *self;
  size_t n;
  int ninputs;
  int nsub;
  const size_t *sub_first; /* nsub + 1 entries, or NULL with nsub == 0 */
  int nthreads;
  const int *thread_sub;   /* nthreads + 1 entries, or NULL with nthreads <= 1 */
  void (*outputs)(void *self, const double *x, const double *u, double *y);
  /* Across processes (mpi), NULL within one: the slice's first state is
   * state `first` of the whole system (0 within one process); reduce
   * makes v[0 .. m-1] the maximum over every worker of maxima (op
   * DECO_REDUCE_MAX: values >= 0 or NaN, combined by deco_absmax) or the minimum
   * (DECO_REDUCE_MIN); sum_subsystems gives the sum of every subsystem's
   * value in subsystem order, from this worker's nsub values.  Collective:
   * every worker calls them in the same sequence. */
  size_t first;
  void (*reduce)(void *self, int op, double *v, int m);
  double (*sum_subsystems)(void *self, const double *local);
  /* Optional: cv = C v for the output rows this worker computes (every row
   * within one process; a row left alone is not this worker's), each row in
   * column order; v in the kernel's type.  NULL: the system's C. */
  void (*outputs_of)(void *self, const double *v, double *cv);
  void (*outputs_of_single)(void *self, const float *v, double *cv);
  /* 1: the outputs are computed elsewhere (the central node of mpi, from
   * the states this worker sends it): the driver neither computes nor
   * checks them here, and deco_sample.y is NULL. */
  int remote_outputs;
  void (*apply)(void *self, const double *x, const double *u, double *dx);
  /* The same products in single precision (float data, float sums), for
   * runs with precision single; NULL when the environment has none. */
  void (*apply_single)(void *self, const float *x, const float *u, float *dx);
  /* Optional, fused for the taylor method (one pass over the rows instead
   * of two): v_i = s (A y + B u)_i, ynext_i = v_i, acc_i += v_i, and
   * norms[0] = max |ynext_i|, norms[1] = max |acc_i| (NaN propagates).  The
   * same operations in the same order as apply followed by that loop, so the
   * bits do not depend on whether it is given.  NULL: not fused. */
  void (*taylor_term)(void *self, const double *y, const double *u, double s, double *ynext,
                      double *acc, double *norms);
  void (*taylor_term_single)(void *self, const float *y, const float *u, float s, float *ynext,
                             float *acc, float *norms);
  /* Optional, fused for chebyshev: v_i = 2 ((A p + B u)_i - c p_i) ib + pm_i,
   * pn_i = v_i, acc_i += a v_i, norms[0] = max |v_i|, norms[1] = max |acc_i|
   * (NaN propagates); the same operations in the same order as apply
   * followed by that loop.  NULL: not fused. */
  void (*cheb_term)(void *self, const double *p, const double *u, const double *pm, double c,
                    double ib, double a, double *pn, double *acc, double *norms);
  void (*cheb_term_single)(void *self, const float *p, const float *u, const float *pm,
                           float c, float ib, float a, float *pn, float *acc, float *norms);
  /* coupling = jacobi (deco_drive_opts.coupling_step > 0) on a system with
   * held states (deco_system_jacobi, model.h; deco_backend_opts.held): each
   * held state of this worker's slice x becomes a copy of its source state,
   * x[held] = x[source] with the source's bits, the value fetched from the
   * worker that holds it: the one exchange of a macro step.  Collective.
   * NULL: no held states (then jacobi runs need none: nothing is
   * coupled). */
  void (*hold)(void *self, double *x);
  void (*hold_single)(void *self, float *x);
} deco_rhs;

enum deco_reduce_op { DECO_REDUCE_MAX = 0, DECO_REDUCE_MIN = 1 };

/* The rule of every max norm, on every backend: the larger of a running
 * maximum m and |v|, NaN once either is NaN, so that the result is the same
 * in any order of the values (the rule !(|v| <= m) was not: a finite value
 * after a NaN replaced it).  Combining maxima (each >= 0 or NaN) is the same
 * call.  deco_absmaxf: the same in float. */
static inline double deco_absmax(double m, double v) {
  double a = v < 0 ? -v : v;
  if (m != m) return m;
  return (a > m || a != a) ? a : m;
}
static inline float deco_absmaxf(float m, float v) {
  float a = v < 0 ? -v : v;
  if (m != m) return m;
  return (a > m || a != a) ? a : m;
}

/* The precision of a run's state and arithmetic (docs/numerics.md): both
 * come from one source (src/integrate/real.h). */
enum deco_precision { DECO_PRECISION_DOUBLE = 0, DECO_PRECISION_SINGLE = 1 };


/* ---- Stepper types (an ops table each; the bodies are internal) ---- */

typedef struct deco_stepper_type deco_stepper_type;

enum deco_stepper_flags {
  DECO_STEPPER_EXPLICIT = 1u << 0,  /* explicit Runge-Kutta (tableau) */
  DECO_STEPPER_IMPLICIT = 1u << 1,  /* needs a factorisation of I - c h A */
  DECO_STEPPER_MULTISTEP = 1u << 2, /* keeps a history; restarts with rk4 */
  DECO_STEPPER_ADAPTIVE = 1u << 3,  /* embedded error estimate and dense output */
  DECO_STEPPER_EXACT = 1u << 4,     /* e^{M h} of model plus exosystems */
  DECO_STEPPER_FREE = 1u << 5,      /* steps not cut by the output grid: samples
                                     * between step ends from its dense output */
  DECO_STEPPER_SERIES = 1u << 6,    /* a matrix-free series (taylor, chebyshev): its
                                     * tolerance, not its step, sets its error */
  DECO_STEPPER_SEGMENT = 1u << 7    /* needs the spectrum's enclosing segment
                                     * (deco_drive_opts.spectrum_*): chebyshev */
};

/* Lookup by name ("euler", "backward-euler", "trapezoid", "heun", "rk4",
 * "ab2", "ab3", "dopri5", "exact", "taylor", "chebyshev"); NULL when
 * unknown. */
const deco_stepper_type *deco_stepper_type_lookup(const char *name);
/* All types, in the order above; *n gets the count. */
const deco_stepper_type *const *deco_stepper_types(int *n);
const char *deco_stepper_type_name(const deco_stepper_type *t);
/* The classical order (1 euler, backward-euler; 2 trapezoid, heun, ab2;
 * 3 ab3; 4 rk4; 5 dopri5); 0 for exact, which has no truncation error, and
 * for taylor and chebyshev, whose truncation is set by their tolerance, not
 * by h. */
int deco_stepper_type_order(const deco_stepper_type *t);
unsigned deco_stepper_type_flags(const deco_stepper_type *t);
/* For explicit RK types: the Butcher tableau (s stages; a s-by-s row-major,
 * b and c of s entries).  Returns 0 for other types.  The stability
 * analysis (deco_stepper_type_stable_step) derives stability functions from it. */
int deco_stepper_type_tableau(const deco_stepper_type *t, int *s, const double **a,
                              const double **b, const double **c);

/* The step a taylor run takes for a spectral radius rho: DECO_TAYLOR_RHO_H /
 * rho.  There the terms of the series grow to about e^8 / sqrt(16 pi), 400
 * times the result, before they decay (under 3 digits lost to
 * cancellation), and a step costs about 25 to 45 products; both larger and
 * smaller steps cost more products per unit of time on the benchmark chain
 * (docs/performance.md). */
#define DECO_TAYLOR_RHO_H 8.0
/* The largest beta h of a chebyshev step (beta the imaginary half-width of
 * the spectrum): about beta h + 30 terms a step, all in a few hundred. */
#define DECO_CHEB_MAX_ARG 100.0

/* ---- The driver ---- */

typedef struct deco_drive_opts {
  double t_end;   /* > 0 */
  double dt_out;  /* > 0 */
  double h;       /* > 0: fixed step, or the first step of an adaptive method */
  double rtol, atol;
  int fixed_step; /* adaptive methods: run the tableau at fixed h */
  int precision; /* enum deco_precision (0: double) */
  /* Steppers with DECO_STEPPER_FREE (taylor, chebyshev): samples between
   * step ends come as outputs only (deco_sample.x is NULL), computed from
   * the stepper's dense output of C x, which costs O(outputs) instead of
   * O(states) a sample; samples at step ends still carry the state. */
  int outputs_only;
  /* Fixed-step methods (not exact): steps of h are not cut by the output
   * grid (only by breakpoints and t_end), and the samples between step ends
   * come from the cubic Hermite interpolant of the states and derivatives at
   * the two ends (Hairer, Norsett & Wanner, Solving ODEs I, II.6: third
   * order, an O(h^4) error like rk4's own).  The derivative at a step's end
   * is the next step's first stage, so explicit Runge-Kutta methods pay no
   * extra evaluation (the others one a step). */
  int free_steps;
  /* chebyshev: the centre (real) and the imaginary half-width of the
   * segment its series is built on (deco_analysis_enclosure); required. */
  double spectrum_center, spectrum_halfwidth;
  /* > 0: coupling = jacobi with this macro step H on a system whose
   * subsystems read each other only through held states (model.h,
   * deco_system_jacobi).  At the start of every macro step the held states
   * are refreshed (deco_rhs.hold) and the stepper is reset as after a
   * breakpoint, except a multistep one, which keeps its history.  Macro
   * steps: the fixed-step walk starts one every q = H / h_eff steps
   * (rounded to the nearest, at least 1) from the start and from every
   * breakpoint, so that a macro step always ends on a step's end (and on
   * every output time when q h_eff divides dt_out); the free and adaptive
   * walks cut the stretch between two breakpoints (or t_end) into
   * ceil(L / H) equal macro steps (an integer ratio within 1e-9 taken as
   * it is), their steps landing on each, and sample from dense output
   * between.  A breakpoint also starts one.  The implicit and exact
   * steppers factor and exponentiate each subsystem on its own.  0:
   * coupling = stage. */
  double coupling_step;
} deco_drive_opts;

typedef struct deco_drive_stats {
  long steps;       /* accepted steps (shortened ones included) */
  long rejected;    /* rejected steps (adaptive) */
  double h_used;    /* the regular step after adjustment to the output grid
                     * (adaptive runs: the first step, opts->h) */
  int h_adjusted;   /* 1 when dt_out was not a multiple of h */
  long rhs_evals;   /* products with the rhs (field evaluations and forcings) */
  /* Runs on other processes (mpi, hybrid): over the computing ranks, the
   * least and the largest share of a rank's run spent in MPI calls
   * (exchanging coupling values, reductions, sending samples: waiting for
   * the others included); NaN for runs in one process. */
  double comm_share_min, comm_share_max;
} deco_drive_stats;

/* One output sample, as the driver hands it to its caller: the outputs y =
 * C x + D u (computed in one place: the backend's outputs, or the system's
 * C and D, each row in column order then its D entries), the inputs u at
 * t_k from the right, and the state, in double whatever the precision.
 * All borrowed for the call. */
typedef struct deco_sample {
  size_t k; /* 0 .. count-1 */
  double t; /* t_k */
  const double *y; /* noutputs entries (NULL: deco_rhs.remote_outputs) */
  const double *u; /* ninputs entries (at least one readable entry) */
  const double *x; /* the n states, or NULL for an outputs-only sample
                    * (deco_drive_opts.outputs_only) */
  const double *cx; /* an outputs-only sample: C x from dense output, before
                     * D u is added; NULL otherwise */
} deco_sample;

/* Called at every output time t_k (k = 0 .. count-1).  Return DECO_OK to
 * go on, or a negative status to stop the run (the driver returns it). */
typedef int (*deco_sample_fn)(void *user, const deco_sample *s);

/* Integrate sys driven by env from x0 (deco_system_x0) over [0, t_end] with
 * the stepper type, calling sample at every output time.  Steps of h are
 * shortened to land on every output time and every breakpoint; when dt_out is
 * not a multiple of h the step becomes dt_out / ceil(dt_out / h).  Adaptive
 * methods land on breakpoints only and sample from dense output.  Multistep
 * methods start, and restart after every breakpoint or change of step, with
 * rk4 steps.  A non-finite state stops the run with DECO_EDIVERGE ("state of
 * block NAME is not finite at t = ..."; the time is the first output time at
 * which it was seen); so does a non-finite input or output at an output time
 * ("input NAME ..." or "output NAME is not finite at t = ..."), which finite
 * states can still produce through an overflowing signal or feed-through.
 * All memory is allocated before the first step.
 *
 * Details: the steps inside an output interval end at t_k + j h_eff (products,
 * the last exactly t_k+1).  A step whose length is h_eff within 1e-9
 * (relative) is taken with the nominal size h_eff, so the size a stepper sees
 * is one double all run long; the implicit and exact steppers cache their
 * matrices by that size.  env may be NULL when the system has no inputs.
 * Errors: DECO_EINVAL (bad options, rhs or environment not matching sys),
 * DECO_ENOMEM, DECO_EUNSUPPORTED (implicit methods: a matrix with more
 * entries than KLU's int indices hold), DECO_ELIMIT (exact above
 * DECO_DENSE_MAX), DECO_ELAPACK (a singular I - c h A), DECO_EDIVERGE,
 * DECO_EINTERRUPT, or the callback's status.
 * stats may be NULL; it is filled also when the run fails. */
int deco_drive(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
               const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *opts,
               deco_sample_fn sample, void *user, deco_drive_stats *stats);

/* ---- A run as a map of its initial state ---- */

/* x(t_end) as a function of x(0) for a system without inputs: the run
 * deco_drive would make with these arguments from x(0) = x, its stepper
 * set up once (factorisations and exponentials cached across calls), for
 * the analysis of a scheme's growth such as the macro step of coupling =
 * jacobi (opts->t_end one macro step).  For an adaptive method the map is
 * not linear (the steps depend on x): use opts->fixed_step.  sys, rhs
 * and opts are borrowed for the map's life; sys must have no inputs
 * (DECO_EINVAL).  Errors as deco_drive's; NULL on failure. */
typedef struct deco_map deco_map;
deco_map *deco_map_alloc(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
                         const deco_rhs *rhs, const deco_drive_opts *opts);
/* y = x(t_end) from x(0) = x (n entries each, in double; may alias).
 * Returns DECO_OK or the run's error (DECO_EDIVERGE when a state stops
 * being finite). */
int deco_map_apply(deco_map *m, const double *x, double *y);
void deco_map_free(deco_map *m);

/* ---- The central node of a distributed run ---- */

/* Where the samples of a run computed by other processes arrive (the mpi
 * backend's rank 0): each goes through the checks and the outputs of
 * deco_drive's own samples (an input that overflows, y = C x + D u, an
 * output that is not finite), then to sample, with deco_sample.x NULL.
 * opts as given to the run (t_end and dt_out set the times).  Errors are
 * raised in ctx as deco_drive's. */
typedef struct deco_gather deco_gather;
deco_gather *deco_gather_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               const deco_drive_opts *opts, deco_sample_fn sample, void *user);
/* Sample k: x holds the system's states, at least those C reads (the
 * others are not read), or x is NULL and cx holds C x (an outputs-only
 * sample).  Returns DECO_OK or the error (the callback's status). */
int deco_gather_sample(deco_gather *g, size_t k, const double *x, const double *cx);
/* The run's output samples. */
size_t deco_gather_count(const deco_gather *g);
/* The message deco_drive gives for the first non-finite state being state
 * i (0-based, the whole system) at t, raised in ctx (DECO_EDIVERGE). */
int deco_drive_diverged_at(deco_ctx *ctx, const deco_system *sys, size_t i, double t);
void deco_gather_free(deco_gather *g);

/* ---- Stability regions (stability.c) ---- */

/* The largest stable step of method t for a linear system with these poles
 * (docs/accuracy.md): the end of the first interval (0, h] on which h lambda
 * lies in the method's stability region, the minimum over the poles.
 * *h = INFINITY means no limit (backward-euler and trapezoid, which are
 * A-stable, and exact; also when no pole limits the step); *h = 0 means no
 * positive step is stable (euler or heun with a pole on the imaginary axis).
 * Poles are taken with deco_analysis_axis_tol(poles, n): those within it of 0
 * are left out, those with re > tol too (their growth is the model's, not
 * the method's: no step makes a growing mode decay), and those with
 * |re| <= tol count as exactly on the axis.
 *   Explicit Runge-Kutta types: the stability polynomial R(z) = 1 +
 *   z b^T (I - z A)^{-1} 1 = sum_k (b^T A^{k-1} 1) z^k from the tableau;
 *   |R(x e^{i theta})|^2 - 1 is a real polynomial in x whose first sign
 *   change to positive is the limit (scanned, then bisected to 1e-15).
 *   ab2, ab3: the root condition of rho(zeta) - z sigma(zeta), changing only
 *   where the ray crosses the boundary locus z = rho/sigma(e^{i phi}).
 * Does not allocate.  Errors: DECO_EINVAL (NULL arguments), DECO_EUNSUPPORTED
 * (a type whose stability region is not known here). */
int deco_stepper_type_stable_step(deco_ctx *ctx, const deco_stepper_type *t,
                                  const deco_root *poles, size_t n, double *h);
/* The growth factor of one step of method t on y' = lambda y at each of the
 * n points z[i] = h lambda into g[i] (caller's storage): the stability
 * region of t is where g <= 1, its boundary the contour g = 1.
 *   Explicit Runge-Kutta types: |R(z)|, R from the tableau as above (euler
 *   |1 + z|, rk4 |1 + z + z^2/2 + z^3/6 + z^4/24|; dopri5's tableau at a
 *   fixed step).
 *   ab2, ab3: the largest modulus of the roots of rho(zeta) - z sigma(zeta)
 *   (Durand-Kerner, to about 1e-15).
 *   backward-euler, trapezoid (theta 1, 1/2): |(1 + (1 - theta) z) /
 *   (1 - theta z)|, INFINITY at z = 1 / theta.
 *   exact, taylor, chebyshev: |e^z| = e^{Re z} (the series sum e^z to their
 *   tolerance); INFINITY when it overflows.
 * A point that is not finite gets NaN.  Does not allocate.  Errors:
 * DECO_EINVAL (NULL arguments), DECO_EUNSUPPORTED (a type whose stability
 * region is not known here, as deco_stepper_type_stable_step). */
int deco_stepper_type_growth(deco_ctx *ctx, const deco_stepper_type *t, const deco_root *z,
                             size_t n, double *g);

#ifdef __cplusplus
}
#endif
#endif
