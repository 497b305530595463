/* The driver's run state, shared by the fixed-step walk (driver.c) and the
 * adaptive step control (control.c).  Internal to src/integrate. */
#ifndef DECOSIM_DRIVE_IMPL_H
#define DECOSIM_DRIVE_IMPL_H

#include "integrate/stepper_impl.h"

typedef struct deco_run {
  deco_ctx *ctx;
  const deco_stepper_type *type;
  const deco_system *sys;
  const deco_env *env;
  const deco_rhs *rhs;
  int ninputs;
  const deco_drive_opts *opts;
  deco_sample_fn sample;
  void *user;
  deco_drive_stats *stats;
  deco_field field;
  void *st;      /* the stepper's state */
  size_t n;
  size_t count;  /* output samples */
  deco_real *x;     /* the state */
  deco_real *xnew;  /* adaptive: the attempted state */
  deco_real *xs;    /* adaptive: a state from dense output */
  double *xd;       /* single precision: the sampled state as double */
  double *cx;       /* FREE steppers: C x at a sample between step ends */
  double *y;        /* the outputs of a sample */
  deco_real *hx, *hf, *hfn; /* free steps: x and f at a step's start, f at its end */
  double *u;     /* the inputs passed to sample (at least one entry) */
  double *bp;    /* breakpoints in (0, t_end) */
  size_t nb, ib; /* their count, and the next one not yet reached */
} deco_run;

/* Sample k at time t with state x: checks that x is finite (DECO_EDIVERGE
 * naming the block otherwise), computes the outputs and checks them, then
 * calls the user's callback with u from the right. */
int deco_run_sample(deco_run *r, size_t k, double t, const deco_real *x);
/* DECO_OK, or DECO_EINTERRUPT raised when the context's stop flag is set.
 * Every walk calls it before each step: one load, and a run with dt_out =
 * t_end and h = 1e-6 took 14 s to answer SIGINT when the flag was read at
 * samples only. */
static inline int deco_run_poll(deco_run *r, double t) {
  if (!deco_ctx_stopping(r->ctx)) return DECO_OK;
  return DECO_RAISE(r->ctx, DECO_EINTERRUPT, "interrupted during integration at t = %.9g", t);
}
/* Raise DECO_EDIVERGE for the first non-finite entry of x, at time t. */
int deco_run_diverged(deco_run *r, const deco_real *x, double t);
/* Index of the first non-finite entry of x, or n when all are finite. */
size_t deco_run_first_nonfinite(deco_run *r, const deco_real *x);
/* The adaptive walk: steps chosen by the error estimate, landing on
 * breakpoints and t_end, samples from dense output (control.c). */
int deco_run_adaptive(deco_run *r);

/* deco_drive for the stepper type of that name, in this file's precision;
 * deco_drive (double build) hands single runs to deco_drive_by_name_s. */
int deco_drive_by_name(deco_ctx *ctx, const char *method, const deco_system *sys,
                       const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *opts,
                       deco_sample_fn sample, void *user, deco_drive_stats *stats);
int deco_drive_by_name_s(deco_ctx *ctx, const char *method, const deco_system *sys,
                         const deco_env *env, const deco_rhs *rhs,
                         const deco_drive_opts *opts, deco_sample_fn sample, void *user,
                         deco_drive_stats *stats);

#endif
