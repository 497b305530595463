/* The driver: walks the output grid with a stepper (the "evolve" and
 * "driver" layers of GSL's odeiv2, in one place).
 *
 * Fixed-step walk.  Output times t_k come from the grid of core.h (products,
 * never sums).  Each output interval [t_k, t_k+1] is cut into steps of
 * h_eff = dt_out / m, m = dt_out / h rounded up (an integer ratio within 1e-9
 * is taken as that integer), at the times t_k + j h_eff, the last one exactly
 * t_k+1; a breakpoint inside a step splits it there.  A step is passed to the
 * stepper with its nominal size: h_eff when its length is h_eff up to 1e-9
 * (relative), its actual length otherwise.  So the step size the stepper sees
 * is the same double all run long, and its caches (factorisations, matrix
 * exponentials, multistep history) key on it exactly, while the rounding of
 * t_k + j h_eff stays in the time axis where it belongs.  After landing on a
 * breakpoint the stepper is reset: the signal changes piece there, and no
 * history or first-same-as-last stage from before it may be used after it.
 *
 * Impulses.  An impulse of area a on input j at t0 moves the state at once,
 * x(t0+) = x(t0-) + B[:, j] a (deco_env_jump), and is otherwise 0.  Every
 * walk lands on t0 (a breakpoint; t0 = 0 is the start), and the jump is
 * applied there by one function, land(), before the stepper's reset (so no
 * history from before the jump is used after it, and under jacobi the held
 * states are refreshed with it) and before a sample at t0, which is so the
 * state from the right, as a step's input at its t0 is sampled from the
 * right (an impulse at t_end is so in the last sample).  land() applies
 * the impulses at t once: the walks reach t0 by
 * several routes (a sample, the reset after the breakpoint, a macro step's
 * reset at the same time), and only the first one adds the jump.  Each
 * worker of a backend adds the jump to its own rows; the increment is the
 * same double everywhere, so every backend gives the same bits.
 *
 * All memory (state, sample buffers, breakpoints, the field, the stepper) is
 * allocated before the first step and freed after the last. */
#include "integrate/drive_impl.h"

#include <math.h>
#include <string.h>

#define RATIO_TOL 1e-9

/* Steps of size h that cover a length L: L / h, rounded up unless it is
 * within RATIO_TOL of an integer.  *exact tells whether it was. */
static size_t steps_for(double L, double h, int *exact) {
  double r = L / h, m = nearbyint(r);
  if (m >= 1.0 && fabs(r - m) <= RATIO_TOL * m) {
    if (exact) *exact = 1;
    return (size_t)m;
  }
  if (exact) *exact = 0;
  double c = ceil(r);
  return c < 1.0 ? 1 : (size_t)c;
}

/* Adds the jump of the impulses at exactly t to x (r->x or r->xnew: the
 * walk's own state at t), once per time: r->tjump is the last time a jump
 * was added.  t_end is no breakpoint, but its sample lands here too, so an
 * impulse at t_end is in the last sample, as the reference has it.  In
 * single precision the increment is added in double and the sum rounded
 * once. */
static void land(deco_run *r, deco_real *x, double t) {
  if (r->ninputs == 0 || !r->env) return;
  if (!r->jump || !(t > r->tjump) || deco_env_jumps_at(r->env, t) == 0) return;
  r->tjump = t;
  deco_env_jump(r->env, r->sys, t, r->rhs->first, r->n, r->jump);
  const double *dx = r->jump;
  DECO_PAR(&r->field, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) x[i] = DECO_R((double)x[i] + dx[i]);
  });
}

size_t deco_run_first_nonfinite(deco_run *r, const deco_real *x) {
  return deco_vec_first_nonfinite(&r->field, x);
}

/* An input that is not finite at t (a ramp of 1e308 past t = 1.8 s): the
 * cause, to be named before the states it made overflow, and not a
 * divergence (DECO_EVALUE), so nothing blames the step.  Evaluates the
 * inputs into r->u. */
static int input_overflow(deco_run *r, double t) {
  if (r->ninputs == 0) return DECO_OK;
  deco_env_eval(r->env, t, DECO_SIDE_RIGHT, r->u);
  for (int j = 0; j < r->ninputs; j++)
    if (!isfinite(r->u[j]))
      return DECO_RAISE(r->ctx, DECO_EVALUE, "input %s overflows at t = %.9g s",
                        deco_system_input_name(r->sys, j), t);
  return DECO_OK;
}

/* The block whose state group holds state i. */
static const char *state_block(const deco_system *sys, size_t i) {
  for (int g = 0; g < deco_system_ngroups(sys); g++) {
    size_t first = deco_system_group_first(sys, g);
    if (i >= first && i < first + deco_system_group_count(sys, g))
      return deco_system_group_name(sys, g);
  }
  return NULL;
}

static int diverged_at(deco_ctx *ctx, const deco_system *sys, size_t i, double t) {
  const char *name = state_block(sys, i);
  if (!name)
    return DECO_RAISE(ctx, DECO_EDIVERGE, "state %zu is not finite at t = %.9g", i + 1, t);
  return DECO_RAISE(ctx, DECO_EDIVERGE, "state of block %s is not finite at t = %.9g", name, t);
}

int deco_run_diverged(deco_run *r, const deco_real *x, double t) {
  int bad = input_overflow(r, t);
  if (bad != DECO_OK) return bad;
  return diverged_at(r->ctx, r->sys, deco_run_first_nonfinite(r, x), t);
}

/* y = C x + D u (u NULL: C x alone), each row in column order, then its D
 * entries: the outputs, computed here or by the backend, in one place. */
static void outputs(const deco_run *r, const double *x, const double *u, double *y) {
  if (r->rhs->outputs) {
    r->rhs->outputs(r->rhs->self, x, u, y);
    return;
  }
  deco_csr C = deco_system_C(r->sys), D = deco_system_D(r->sys);
  for (int i = 0; i < deco_system_noutputs(r->sys); i++) {
    double acc = 0.0;
    if (x && C.rowptr)
      for (size_t k = C.rowptr[i]; k < C.rowptr[i + 1]; k++) acc += C.val[k] * x[C.col[k]];
    if (u && D.rowptr && r->ninputs > 0)
      for (size_t k = D.rowptr[i]; k < D.rowptr[i + 1]; k++) acc += D.val[k] * u[D.col[k]];
    y[i] = acc;
  }
}

/* y += D u (the outputs of a sample whose C x came from dense output). */
static void add_feedthrough(const deco_run *r, double *y) {
  deco_csr D = deco_system_D(r->sys);
  if (!D.rowptr || r->ninputs == 0) return;
  for (int i = 0; i < deco_system_noutputs(r->sys); i++) {
    double acc = y[i];
    for (size_t k = D.rowptr[i]; k < D.rowptr[i + 1]; k++) acc += D.val[k] * r->u[D.col[k]];
    y[i] = acc;
  }
}

/* Finite states can still give a non-finite input or output: a ramp whose
 * value overflows at a late time, or a gain of 1e308 on a signal of 1e308
 * (a block without states, so no state ever overflows). */
static int check_outputs(deco_run *r, double t, const char *why) {
  for (int i = 0; i < deco_system_noutputs(r->sys); i++)
    if (!isfinite(r->y[i]))
      return DECO_RAISE(r->ctx, DECO_EDIVERGE, "output %s is not finite at t = %.9g%s",
                        deco_system_output_name(r->sys, i), t, why);
  return DECO_OK;
}

static int call_sample(deco_run *r, size_t k, double t, const double *x, const double *cx) {
  if (!r->sample) return DECO_OK;
  deco_sample s = {k, t, r->rhs->remote_outputs ? NULL : r->y, r->u, x, cx};
  int status = r->sample(r->user, &s);
  return status < 0 ? status : DECO_OK;
}

int deco_run_sample(deco_run *r, size_t k, double t, const deco_real *xr) {
  /* A sample of the walk's state at an impulse's time comes before the
   * reset there (the adaptive and free walks sample a step's end first):
   * the jump is added now, so the sample is from the right. */
  if (xr == r->x) land(r, r->x, t);
  else if (xr == r->xnew) land(r, r->xnew, t);
  if (deco_run_first_nonfinite(r, xr) != DECO_NO_INDEX) return deco_run_diverged(r, xr, t);
#ifdef DECO_SINGLE
  /* Samples are doubles whatever the precision (float to double is exact). */
  double *xd = r->xd;
  DECO_PAR(&r->field, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) xd[i] = (double)xr[i];
  });
  const double *x = r->xd;
#else
  const double *x = xr;
#endif
  int bad = input_overflow(r, t);
  if (bad != DECO_OK) return bad;
  if (!r->rhs->remote_outputs) {
    outputs(r, x, r->ninputs > 0 ? r->u : NULL, r->y);
    bad = check_outputs(r, t, " (the arithmetic overflows)");
    if (bad != DECO_OK) return bad;
  }
  return call_sample(r, k, t, x, NULL);
}

/* One step from t to tb (no breakpoint inside). */
static int advance(deco_run *r, double t, double tb, double h_eff) {
  int stop = deco_run_poll(r, t);
  if (stop != DECO_OK) return stop;
  double len = tb - t;
  double h = fabs(len - h_eff) <= RATIO_TOL * h_eff ? h_eff : len;
  deco_field_set_step(&r->field, t, tb);
  int status = r->type->step(r->ctx, r->st, &r->field, t, h, r->x);
  r->stats->steps++;
  return status;
}

int deco_run_reset(deco_run *r, double t) {
  land(r, r->x, t);
  if (r->jacobi && r->rhs->DECO_RHS_HOLD) r->rhs->DECO_RHS_HOLD(r->rhs->self, r->x);
  return r->type->reset(r->ctx, r->st, &r->field, t, r->x);
}

int deco_run_macro(deco_run *r, double t) {
  if (!(r->type->flags & DECO_STEPPER_MULTISTEP)) return deco_run_reset(r, t);
  if (r->rhs->DECO_RHS_HOLD) r->rhs->DECO_RHS_HOLD(r->rhs->self, r->x);
  return DECO_OK;
}

double deco_run_stop(deco_run *r, int *kind) {
  int k = r->ib < r->nb ? DECO_STOP_BREAK : DECO_STOP_END;
  double e = k == DECO_STOP_BREAK ? r->bp[r->ib] : r->opts->t_end;
  *kind = k;
  if (!r->jacobi) return e;
  if (r->mm == 0) {
    r->me = e;
    r->mm = e > r->ma ? steps_for(e - r->ma, r->opts->coupling_step, NULL) : 1;
    r->mj = 1;
  }
  if (r->mj >= r->mm) return e;
  *kind = DECO_STOP_MACRO;
  return r->ma + (double)r->mj * ((r->me - r->ma) / (double)r->mm);
}

void deco_run_stop_passed(deco_run *r, int kind) {
  if (kind == DECO_STOP_MACRO) {
    r->mj++;
    return;
  }
  if (kind == DECO_STOP_BREAK) r->ib++;
  r->ma = r->me;
  r->mm = 0;
}

/* From t to tn, splitting at the breakpoints inside and resetting after each
 * breakpoint reached (including one at tn itself). */
static int cover(deco_run *r, double t, double tn, double h_eff) {
  int status = DECO_OK;
  while (status == DECO_OK && r->ib < r->nb && r->bp[r->ib] < tn) {
    double b = r->bp[r->ib++];
    if (b > t) {
      status = advance(r, t, b, h_eff);
      t = b;
    }
    if (status == DECO_OK) status = deco_run_reset(r, t);
    r->mcount = 0;
  }
  if (status == DECO_OK && tn > t) status = advance(r, t, tn, h_eff);
  if (status == DECO_OK && r->ib < r->nb && r->bp[r->ib] == tn) {
    r->ib++;
    status = deco_run_reset(r, tn);
    r->mcount = 0;
  }
  return status;
}

/* The regular step of a fixed-step walk: the first output interval, L =
 * min(dt_out, t_end), over the steps of h that cover it.  A span shorter
 * than dt_out is one interval of length t_end (sizing it by dt_out = 1e300
 * asked for 1e303 steps, beyond any integer). */
static double grid_step(const deco_drive_opts *o, int *exact) {
  double L = fmin(o->dt_out, o->t_end);
  return L / (double)steps_for(L, o->h, exact);
}

static int run_fixed(deco_run *r) {
  const deco_drive_opts *o = r->opts;
  int exact = 0;
  double h_eff = grid_step(o, &exact);
  r->stats->h_used = h_eff;
  r->stats->h_adjusted = !exact;
  if (r->jacobi) {
    double q = nearbyint(o->coupling_step / h_eff);
    r->mq = q < 1.0 ? 1 : q > 1e15 ? (size_t)1e15 : (size_t)q;
  }
  int status = deco_run_reset(r, 0.0);
  if (status == DECO_OK) status = deco_run_sample(r, 0, 0.0, r->x);
  for (size_t k = 0; status == DECO_OK && k + 1 < r->count; k++) {
    double tk = deco_grid_time(k, r->count, o->t_end, o->dt_out);
    double tk1 = deco_grid_time(k + 1, r->count, o->t_end, o->dt_out);
    size_t mk = steps_for(tk1 - tk, h_eff, NULL);
    double t = tk;
    for (size_t j = 1; status == DECO_OK && j <= mk; j++) {
      double tn = j == mk ? tk1 : tk + (double)j * h_eff;
      if (tn > tk1) tn = tk1;
      /* Jacobi: a macro step starts every mq steps from the start or the
       * last breakpoint. */
      if (r->jacobi && r->mcount++ % r->mq == 0) status = deco_run_macro(r, t);
      if (status == DECO_OK) status = cover(r, t, tn, h_eff);
      t = tn;
    }
    if (status == DECO_OK) status = deco_run_sample(r, k + 1, tk1, r->x);
  }
  return status;
}

/* An output-only sample (FREE steppers between step ends): cx = C x(t). */
static int sample_outputs(deco_run *r, size_t k, double t, const double *cx) {
  if (r->ninputs > 0) deco_env_eval(r->env, t, DECO_SIDE_RIGHT, r->u);
  if (r->rhs->remote_outputs) return call_sample(r, k, t, NULL, cx);
  int p = deco_system_noutputs(r->sys);
  memcpy(r->y, cx, (size_t)p * sizeof(double));
  int bad = check_outputs(r, t, "");
  if (bad != DECO_OK) return bad;
  add_feedthrough(r, r->y);
  return call_sample(r, k, t, NULL, cx);
}

/* The cubic Hermite interpolant on [t, tn] (h = tn - t) at theta from the
 * states and derivatives at both ends (HNW I, II.6, (6.7)). */
static void hermite(deco_run *r, double theta, double h, deco_real *out) {
  const double t2 = theta * theta, t3 = t2 * theta;
  const deco_real h00 = DECO_R(2.0 * t3 - 3.0 * t2 + 1.0), h10 = DECO_R((t3 - 2.0 * t2 + theta) * h),
                  h01 = DECO_R(3.0 * t2 - 2.0 * t3), h11 = DECO_R((t3 - t2) * h);
  const deco_real *hx = r->hx, *hf = r->hf, *x = r->x, *hfn = r->hfn;
  DECO_PAR(&r->field, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) out[i] = h00 * hx[i] + h10 * hf[i] + h01 * x[i] + h11 * hfn[i];
  });
}

/* After a step [t, tn]: the output times in (t, tn) from dense output (the
 * stepper's own for FREE types, outputs only when the caller takes them;
 * the Hermite interpolant for the others), and tn itself, if it is an
 * output time, from the state. */
static int sample_free(deco_run *r, size_t *knext, double t, double tn) {
  const deco_drive_opts *o = r->opts;
  const int own = (r->type->flags & DECO_STEPPER_FREE) != 0;
  while (*knext < r->count) {
    double tk = deco_grid_time(*knext, r->count, o->t_end, o->dt_out);
    if (tk > tn) break;
    int status;
    double theta = (tk - t) / (tn - t);
    if (tk == tn) {
      status = deco_run_sample(r, *knext, tk, r->x);
    } else if (own && o->outputs_only) {
      r->type->dense_outputs(r->st, theta, r->cx);
      status = sample_outputs(r, *knext, tk, r->cx);
    } else {
      if (own) r->type->dense(r->st, &r->field, theta, r->xs);
      else hermite(r, theta, tn - t, r->xs);
      status = deco_run_sample(r, *knext, tk, r->xs);
    }
    if (status != DECO_OK) return status;
    (*knext)++;
  }
  return DECO_OK;
}

/* f(t, x) at the start of [t, tb] (from the right) into f. */
static void derivative(deco_run *r, double t, double tb, deco_real *f) {
  deco_field_set_step(&r->field, t, tb);
  deco_field_eval(&r->field, t, r->x, f);
}

/* The free walk (DECO_STEPPER_FREE types, and fixed-step methods with
 * opts->free_steps): each stretch between stops (the breakpoints and t_end)
 * is cut into m = ceil(L / h) equal steps (an integer ratio within 1e-9
 * taken as it is) ending at a + j L / m, the last exactly at the stop;
 * output times inside a step come from dense output.  For the Hermite
 * interpolant the derivative at each step's end is taken from the left (the
 * step's own signal piece); inside a stretch it is also the next step's
 * first stage (no breakpoint between), and after a breakpoint it is taken
 * anew from the right. */
static int run_free(deco_run *r) {
  const deco_drive_opts *o = r->opts;
  const int herm = !(r->type->flags & DECO_STEPPER_FREE);
  size_t knext = 1;
  double a = 0.0;
  r->stats->h_used = o->h;
  int status = deco_run_reset(r, 0.0);
  if (status == DECO_OK) status = deco_run_sample(r, 0, 0.0, r->x);
  for (int kind = DECO_STOP_BREAK; status == DECO_OK && kind != DECO_STOP_END;) {
    double b = deco_run_stop(r, &kind);
    if (!(b > a)) {
      deco_run_stop_passed(r, kind);
      continue;
    }
    size_t m = steps_for(b - a, o->h, NULL);
    double hh = (b - a) / (double)m, t = a;
    if (herm) derivative(r, a, a + hh, r->hf);
    for (size_t j = 1; status == DECO_OK && j <= m; j++) {
      double tn = j == m ? b : a + (double)j * hh;
      if (herm) {
        deco_vec_copy(&r->field, r->hx, r->x);
        if (r->type->first_stage) r->type->first_stage(r->st, r->hf);
      }
      /* The nominal size, as advance() passes it (multistep history and
       * the caches of the implicit steppers key on it). */
      double len = tn - t, hs = fabs(len - hh) <= RATIO_TOL * hh ? hh : len;
      deco_field_set_step(&r->field, t, tn);
      status = deco_run_poll(r, t);
      if (status == DECO_OK) status = r->type->step(r->ctx, r->st, &r->field, t, hs, r->x);
      r->stats->steps++;
      if (status == DECO_OK && herm) {
        deco_field_eval(&r->field, tn, r->x, r->hfn);
      }
      if (status == DECO_OK) status = sample_free(r, &knext, t, tn);
      if (herm) {
        deco_real *tmp = r->hf;
        r->hf = r->hfn;
        r->hfn = tmp;
      }
      t = tn;
    }
    deco_run_stop_passed(r, kind);
    if (status == DECO_OK && kind == DECO_STOP_BREAK) status = deco_run_reset(r, b);
    if (status == DECO_OK && kind == DECO_STOP_MACRO) status = deco_run_macro(r, b);
    a = b;
  }
  return status;
}

static int check_args(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
                      const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *o) {
  if (!type || !sys || !rhs || !rhs->DECO_RHS_APPLY || !o)
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "deco_drive: missing stepper, system, rhs (for this precision) or options");
  if (!type->alloc || !type->free || !type->reset || !type->step)
    return DECO_RAISE(ctx, DECO_EINVAL, "stepper %s lacks a required operation", type->name);
  if ((type->flags & DECO_STEPPER_ADAPTIVE) && (!type->try_step || !type->accept || !type->dense))
    return DECO_RAISE(ctx, DECO_EINVAL, "adaptive stepper %s lacks an operation", type->name);
  if ((type->flags & DECO_STEPPER_FREE) && (!type->dense || !type->dense_outputs))
    return DECO_RAISE(ctx, DECO_EINVAL, "stepper %s lacks dense output", type->name);
  if (o->free_steps && (type->flags & DECO_STEPPER_EXACT))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "free steps interpolate between steps: not for %s, which is exact only "
                      "at its step ends",
                      type->name);
  if (!(o->t_end > 0.0 && isfinite(o->t_end)))
    return DECO_RAISE(ctx, DECO_EINVAL, "t_end must be positive and finite, not %g", o->t_end);
  if (!(o->dt_out > 0.0 && isfinite(o->dt_out)))
    return DECO_RAISE(ctx, DECO_EINVAL, "dt_out must be positive and finite, not %g", o->dt_out);
  if (!(o->h > 0.0 && isfinite(o->h)))
    return DECO_RAISE(ctx, DECO_EINVAL, "the step h must be positive and finite, not %g", o->h);
  if (!(o->coupling_step >= 0.0 && isfinite(o->coupling_step)))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "the coupling step must be positive and finite (or 0: stage), not %g",
                      o->coupling_step);
  if ((type->flags & DECO_STEPPER_ADAPTIVE) && !o->fixed_step &&
      !(o->rtol >= 0.0 && o->atol >= 0.0 && isfinite(o->rtol) && isfinite(o->atol) &&
        o->rtol + o->atol > 0.0))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "rtol and atol must be finite and non-negative, not both zero "
                      "(rtol %g, atol %g)", o->rtol, o->atol);
  /* A worker of several processes holds a slice [first, first + n). */
  size_t whole = deco_system_nstates(sys);
  int slice_ok = rhs->reduce ? rhs->first <= whole && rhs->n <= whole - rhs->first
                             : rhs->first == 0 && rhs->n == whole;
  if (!slice_ok || rhs->ninputs != deco_system_ninputs(sys))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "the rhs has %zu states and %d inputs but the system %zu and %d", rhs->n,
                      rhs->ninputs, deco_system_nstates(sys), deco_system_ninputs(sys));
  if (rhs->ninputs > 0 && (!env || deco_env_ninputs(env) != rhs->ninputs || !deco_env_complete(env)))
    return DECO_RAISE(ctx, DECO_EINVAL, "the environment must give a signal for each of the %d inputs",
                      rhs->ninputs);
  return DECO_OK;
}

/* Whether the run takes the free walk (DECO_STEPPER_FREE types always, the
 * other non-adaptive ones with opts->free_steps). */
static int free_walk(const deco_run *r) {
  unsigned fl = r->type->flags;
  if (fl & DECO_STEPPER_FREE) return 1;
  if ((fl & DECO_STEPPER_ADAPTIVE) && !r->opts->fixed_step) return 0;
  return r->opts->free_steps != 0;
}

static void run_clear(deco_run *r) {
  if (r->st) r->type->free(r->st);
  deco_field_clear(&r->field);
  deco_free(r->x);
  deco_free(r->xnew);
  deco_free(r->xs);
  deco_free(r->xd);
  deco_free(r->cx);
  deco_free(r->y);
  deco_free(r->hx);
  deco_free(r->hf);
  deco_free(r->hfn);
  deco_free(r->u);
  deco_free(r->bp);
  deco_free(r->jump);
}

static int run_setup(deco_run *r) {
  deco_ctx *ctx = r->ctx;
  int ninputs = r->ninputs;
  if (deco_field_init(ctx, &r->field, r->rhs, r->env) != DECO_OK)
    return DECO_ENOMEM;
  r->x = deco_alloc(ctx, r->n, sizeof(deco_real));
  r->xnew = deco_alloc(ctx, r->n, sizeof(deco_real));
  r->xs = deco_alloc(ctx, r->n, sizeof(deco_real));
  r->u = deco_alloc(ctx, ninputs > 0 ? (size_t)ninputs : 1, sizeof(double));
  int p = deco_system_noutputs(r->sys);
  r->cx = deco_alloc(ctx, p > 0 ? (size_t)p : 1, sizeof(double));
  r->y = deco_alloc(ctx, p > 0 ? (size_t)p : 1, sizeof(double));
  if (!r->x || !r->xnew || !r->xs || !r->u || !r->cx || !r->y) return DECO_ENOMEM;
  if (free_walk(r) && !(r->type->flags & DECO_STEPPER_FREE)) {
    r->hx = deco_alloc(ctx, r->n, sizeof(deco_real));
    r->hf = deco_alloc(ctx, r->n, sizeof(deco_real));
    r->hfn = deco_alloc(ctx, r->n, sizeof(deco_real));
    if (!r->hx || !r->hf || !r->hfn) return DECO_ENOMEM;
  }
#ifdef DECO_SINGLE
  r->xd = deco_alloc(ctx, r->n, sizeof(double));
  if (!r->xd) return DECO_ENOMEM;
#endif
  const double *x0 = deco_system_x0(r->sys);
  if (x0)
    for (size_t i = 0; i < r->n; i++) r->x[i] = DECO_R(x0[r->rhs->first + i]);
  if (ninputs > 0) {
    int status = deco_env_breakpoints(ctx, r->env, 0.0, r->opts->t_end, &r->bp, &r->nb);
    if (status != DECO_OK) return status;
    if (!(r->jump = deco_alloc(ctx, r->n > 0 ? r->n : 1, sizeof(double)))) return DECO_ENOMEM;
  }
  deco_stepper_setup s = {r->sys, r->env, r->n, r->opts->h, r->opts->rtol, r->opts->atol,
                          r->opts->outputs_only == 0, r->opts->spectrum_center,
                          r->opts->spectrum_halfwidth, r->jacobi, r->rhs->first,
                          &r->field};
  if (!free_walk(r) && (!(r->type->flags & DECO_STEPPER_ADAPTIVE) || r->opts->fixed_step)) {
    int exact = 0;
    s.h = grid_step(r->opts, &exact);
  }
  r->st = r->type->alloc(ctx, r->type, &s);
  if (!r->st) return deco_ctx_status(ctx) != DECO_OK ? deco_ctx_status(ctx) : DECO_ENOMEM;
  return DECO_OK;
}

static void run_init(deco_run *r, deco_ctx *ctx, const deco_stepper_type *type,
                     const deco_system *sys, const deco_env *env, const deco_rhs *rhs,
                     const deco_drive_opts *opts, deco_sample_fn sample, void *user,
                     deco_drive_stats *stats) {
  memset(r, 0, sizeof *r);
  r->ctx = ctx;
  r->type = type;
  r->sys = sys;
  r->env = env;
  r->rhs = rhs;
  r->ninputs = rhs->ninputs;
  r->opts = opts;
  r->sample = sample;
  r->user = user;
  r->stats = stats;
  r->n = rhs->n;
  r->count = deco_grid_count(opts->t_end, opts->dt_out);
  r->jacobi = opts->coupling_step > 0.0;
  r->tjump = -INFINITY;
}

/* The walk of the run's kind, from t = 0. */
static int walk(deco_run *r) {
  if ((r->type->flags & DECO_STEPPER_ADAPTIVE) && !r->opts->fixed_step)
    return deco_run_adaptive(r);
  return free_walk(r) ? run_free(r) : run_fixed(r);
}

static int drive(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
                 const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *opts,
                 deco_sample_fn sample, void *user, deco_drive_stats *stats) {
  deco_drive_stats local;
  if (!stats) stats = &local;
  memset(stats, 0, sizeof *stats);
  stats->comm_share_min = stats->comm_share_max = NAN;
  int status = check_args(ctx, type, sys, env, rhs, opts);
  if (status != DECO_OK) return status;
  deco_run r;
  run_init(&r, ctx, type, sys, env, rhs, opts, sample, user, stats);
  status = run_setup(&r);
  if (status == DECO_OK) status = walk(&r);
  stats->rhs_evals = r.field.evals;
  run_clear(&r);
  return status;
}

int deco_drive_by_name(deco_ctx *ctx, const char *method, const deco_system *sys,
                       const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *opts,
                       deco_sample_fn sample, void *user, deco_drive_stats *stats) {
  const deco_stepper_type *type = deco_stepper_type_lookup(method);
  if (!type) {
    if (stats) memset(stats, 0, sizeof *stats);
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_drive: no method %s", method ? method : "(null)");
  }
  return drive(ctx, type, sys, env, rhs, opts, sample, user, stats);
}

#ifndef DECO_SINGLE
int deco_drive(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
               const deco_env *env, const deco_rhs *rhs, const deco_drive_opts *opts,
               deco_sample_fn sample, void *user, deco_drive_stats *stats) {
  if (type && opts && opts->precision == DECO_PRECISION_SINGLE)
    return deco_drive_by_name_s(ctx, type->name, sys, env, rhs, opts, sample, user, stats);
  if (opts && opts->precision != DECO_PRECISION_DOUBLE) {
    if (stats) memset(stats, 0, sizeof *stats);
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_drive: unknown precision %d", opts->precision);
  }
  return drive(ctx, type, sys, env, rhs, opts, sample, user, stats);
}
#endif

#ifndef DECO_SINGLE
/* ---- A run as a map of its initial state ---- */

struct deco_map {
  deco_run r;
  deco_drive_stats stats;
  double *y; /* the caller's output of the call under way */
};

/* The state at the last sample is the map's value. */
static int map_sample(void *user, const deco_sample *s) {
  deco_map *m = user;
  if (s->k + 1 == m->r.count && s->x) memcpy(m->y, s->x, m->r.n * sizeof(double));
  return DECO_OK;
}

deco_map *deco_map_alloc(deco_ctx *ctx, const deco_stepper_type *type, const deco_system *sys,
                         const deco_rhs *rhs, const deco_drive_opts *opts) {
  if (!sys || deco_system_ninputs(sys) != 0) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_map_alloc: a system without inputs");
    return NULL;
  }
  if (check_args(ctx, type, sys, NULL, rhs, opts) != DECO_OK) return NULL;
  if (opts->precision != DECO_PRECISION_DOUBLE || opts->outputs_only) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_map_alloc: double precision with states at samples");
    return NULL;
  }
  deco_map *m = deco_alloc(ctx, 1, sizeof *m);
  if (!m) return NULL;
  deco_run *r = &m->r;
  run_init(r, ctx, type, sys, NULL, rhs, opts, map_sample, m, &m->stats);
  if (run_setup(r) != DECO_OK) {
    deco_map_free(m);
    return NULL;
  }
  return m;
}

int deco_map_apply(deco_map *m, const double *x, double *y) {
  deco_run *r = &m->r;
  for (size_t i = 0; i < r->n; i++) r->x[i] = x[i];
  m->y = y;
  r->ib = 0;
  r->tjump = -INFINITY;
  r->ma = 0.0;
  r->mm = 0;
  r->mcount = 0;
  memset(r->stats, 0, sizeof *r->stats);
  return walk(r);
}

void deco_map_free(deco_map *m) {
  if (!m) return;
  run_clear(&m->r);
  deco_free(m);
}
#endif

#ifndef DECO_SINGLE
int deco_drive_diverged_at(deco_ctx *ctx, const deco_system *sys, size_t i, double t) {
  return diverged_at(ctx, sys, i, t);
}

/* ---- The central node (integrate.h) ---- */

struct deco_gather {
  deco_run r;
  deco_rhs none; /* no states here: the outputs come from the system's C, D */
  deco_drive_stats stats;
};

deco_gather *deco_gather_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               const deco_drive_opts *opts, deco_sample_fn sample, void *user) {
  deco_gather *g = deco_alloc(ctx, 1, sizeof *g);
  if (!g) return NULL;
  g->none.ninputs = deco_system_ninputs(sys);
  deco_run *r = &g->r;
  r->ctx = ctx;
  r->sys = sys;
  r->env = env;
  r->rhs = &g->none;
  r->ninputs = g->none.ninputs;
  r->opts = opts;
  r->sample = sample;
  r->user = user;
  r->stats = &g->stats;
  r->count = deco_grid_count(opts->t_end, opts->dt_out);
  int p = deco_system_noutputs(sys);
  r->u = deco_alloc(ctx, r->ninputs > 0 ? (size_t)r->ninputs : 1, sizeof(double));
  r->y = deco_alloc(ctx, p > 0 ? (size_t)p : 1, sizeof(double));
  if (!r->u || !r->y) {
    deco_gather_free(g);
    return NULL;
  }
  return g;
}

int deco_gather_sample(deco_gather *g, size_t k, const double *x, const double *cx) {
  deco_run *r = &g->r;
  double t = deco_grid_time(k, r->count, r->opts->t_end, r->opts->dt_out);
  if (!x) return sample_outputs(r, k, t, cx);
  int bad = input_overflow(r, t);
  if (bad != DECO_OK) return bad;
  outputs(r, x, r->ninputs > 0 ? r->u : NULL, r->y);
  bad = check_outputs(r, t, " (the arithmetic overflows)");
  if (bad != DECO_OK) return bad;
  return call_sample(r, k, t, NULL, NULL);
}

size_t deco_gather_count(const deco_gather *g) { return g->r.count; }

void deco_gather_free(deco_gather *g) {
  if (!g) return;
  deco_free(g->r.u);
  deco_free(g->r.y);
  deco_free(g);
}
#endif
