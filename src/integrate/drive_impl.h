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
  /* coupling = jacobi (opts->coupling_step > 0): the fixed walk's steps a
   * macro step (mq), counted from the start and every breakpoint; the free and adaptive walks' stretch [ma, me] up to
   * the next breakpoint or t_end, cut into mm macro steps, the next to end
   * being number mj (mm 0: not yet cut). */
  int jacobi;
  size_t mq, mcount; /* mcount: fixed-walk steps since the last macro start */
  double ma, me;
  size_t mm, mj;
  /* Impulses (driver.c's land()): the jump of the impulses at a time, n
   * entries (runs with inputs), and the last time a jump was added (-inf
   * before any), so that a time reached by several routes jumps once. */
  double *jump;
  double tjump;
} deco_run;

/* The kinds of stop of the free and adaptive walks. */
enum { DECO_STOP_END = 0, DECO_STOP_BREAK = 1, DECO_STOP_MACRO = 2 };
/* The next stop after the position of the walk: the next breakpoint not yet
 * reached, t_end, or under jacobi the end of the current macro step when it
 * comes before them; *kind says which. */
double deco_run_stop(deco_run *r, int *kind);
/* The walk has landed on the stop deco_run_stop gave (of that kind). */
void deco_run_stop_passed(deco_run *r, int kind);
/* The stepper forgets its history at t (the start, a breakpoint, a macro
 * step's start); under jacobi the held states are refreshed first. */
int deco_run_reset(deco_run *r, double t);
/* A macro step of jacobi starts at t: the held states are refreshed and the
 * stepper reset, except a multistep one, which keeps its history (the held
 * values are an input constant over each macro step; a restart would make
 * ab2 and ab3 take rk4 steps whenever a macro step is a few steps). */
int deco_run_macro(deco_run *r, double t);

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
