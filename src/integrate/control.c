/* Step-size control of the adaptive methods and the walk that samples from
 * dense output.
 *
 * The controller is the PI controller of Hairer's DOPRI5 code for an embedded
 * pair of orders 5(4) (Gustafsson 1991, "Control theoretic techniques for
 * stepsize selection in explicit Runge-Kutta methods"; Hairer, Norsett &
 * Wanner, Solving ODEs I, 2nd ed., II.4 and the DOPRI5 listing): with err the
 * scaled RMS norm of the local error estimate, a step is accepted when
 * err <= 1, and the next step is
 *   h * min(facmax, max(facmin, 0.9 err^-(1/5 - 0.75 beta) err_prev^beta)),
 * beta = 0.04, err_prev the error of the last accepted step (at least 1e-4),
 * facmin = 0.2, facmax = 10, and facmax = 1 right after a rejection.  The
 * integral-only controller (beta = 0) rejected a quarter of the steps on the
 * aircraft's lightly damped modes; the PI term damps that oscillation.  A step that would end within 1 % of
 * the next breakpoint or t_end is stretched or shortened to land on it (also
 * as in DOPRI5), so the signal changes piece only between steps; after a
 * breakpoint the stepper is reset so that the first-same-as-last stage from the
 * left of the breakpoint is not reused on its right.  Output times between two
 * accepted step ends are filled from the method's dense output. */
#include "integrate/drive_impl.h"

#include <float.h>
#include <math.h>

#define SAFETY 0.9
#define FACMIN 0.2
#define FACMAX 10.0
#define BETA 0.04
#define ERR_PREV_MIN 1e-4
#define MAX_REJECTS_IN_A_ROW 100

static double step_factor(double err, double err_prev, int after_reject) {
  double fmax_ = after_reject ? 1.0 : FACMAX;
  if (!isfinite(err)) return FACMIN;
  if (err <= 0.0) return fmax_;
  double fac = SAFETY * pow(err, -(0.2 - 0.75 * BETA)) * pow(err_prev, BETA);
  if (fac < FACMIN) fac = FACMIN;
  if (fac > fmax_) fac = fmax_;
  return fac;
}

/* Samples at the output times in (t, tb] after the step [t, t + h] = [t, tb]
 * was accepted. */
static int sample_step(deco_run *r, size_t *knext, double t, double tb, double h) {
  const deco_drive_opts *o = r->opts;
  while (*knext < r->count) {
    double tk = deco_grid_time(*knext, r->count, o->t_end, o->dt_out);
    if (tk > tb) break;
    const deco_real *xs = r->xnew;
    if (tk < tb) {
      r->type->dense(r->st, &r->field, (tk - t) / h, r->xs);
      xs = r->xs;
    }
    int status = deco_run_sample(r, *knext, tk, xs);
    if (status != DECO_OK) return status;
    (*knext)++;
  }
  return DECO_OK;
}

static int give_up(deco_run *r, double t, double h, int rejects) {
  if (deco_run_first_nonfinite(r, r->xnew) != DECO_NO_INDEX) return deco_run_diverged(r, r->xnew, t);
  return DECO_RAISE(r->ctx, DECO_EDIVERGE,
                    "%s cannot meet the tolerance at t = %.9g (step %g after %d rejections "
                    "in a row)",
                    r->type->name, t, h, rejects);
}

int deco_run_adaptive(deco_run *r) {
  const deco_drive_opts *o = r->opts;
  double t = 0.0, h = o->h;
  size_t knext = 1;
  int rejects = 0;
  double err_prev = ERR_PREV_MIN;
  r->stats->h_used = o->h;
  int status = deco_run_reset(r, t);
  if (status == DECO_OK) status = deco_run_sample(r, 0, t, r->x);
  while (status == DECO_OK && t < o->t_end) {
    int kind;
    double stop = deco_run_stop(r, &kind);
    double htry = h, tb = t + h;
    int land = t + 1.01 * h >= stop;
    if (land) {
      htry = stop - t;
      tb = stop;
    }
    deco_field_set_step(&r->field, t, tb);
    double err = 0.0;
    if ((status = deco_run_poll(r, t)) != DECO_OK) break;
    status = r->type->try_step(r->ctx, r->st, &r->field, t, htry, r->x, r->xnew, &err);
    if (status != DECO_OK) break;
    if (!(err <= 1.0)) {
      r->stats->rejected++;
      h = htry * step_factor(err, err_prev, 1);
      if (++rejects > MAX_REJECTS_IN_A_ROW || !(t + h > t) || h < DBL_MIN)
        status = give_up(r, t, h, rejects);
      continue;
    }
    r->type->accept(r->st, &r->field, r->x, r->xnew, htry);
    status = sample_step(r, &knext, t, tb, htry);
    double hnext = htry * step_factor(err, err_prev, rejects > 0);
    err_prev = fmax(err, ERR_PREV_MIN);
    if (land && hnext < h) hnext = h;
    deco_real *tmp = r->x;
    r->x = r->xnew;
    r->xnew = tmp;
    t = tb;
    h = hnext;
    rejects = 0;
    r->stats->steps++;
    if (status == DECO_OK && land) {
      deco_run_stop_passed(r, kind);
      if (kind == DECO_STOP_BREAK) status = deco_run_reset(r, t);
      if (kind == DECO_STOP_MACRO) status = deco_run_macro(r, t);
    }
  }
  return status;
}
