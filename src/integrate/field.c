/* The field a stepper evaluates: f(tau, x) = A x + B u(tau), with the
 * computing environment's products (deco_rhs) and the environment's signals
 * taken from the side that belongs to the current step.
 *
 * Why the clamp: a stage time is t + c h, and t + h need not round to the step's
 * end tb (the driver computes tb as a product on the output grid).  A stage at
 * or past tb is the step's end and must see the signal's limit from the left,
 * never a value from beyond a breakpoint at tb. */
#include "integrate/stepper_impl.h"

#include <string.h>

int deco_field_init(deco_ctx *ctx, deco_field *f, const deco_rhs *rhs, const deco_env *env) {
  memset(f, 0, sizeof *f);
  f->rhs = rhs;
  f->env = rhs->ninputs > 0 ? env : NULL;
  f->zero = deco_alloc(ctx, rhs->n, sizeof(double));
  if (!f->zero) return DECO_ENOMEM;
  if (rhs->ninputs > 0) {
    f->u = deco_alloc(ctx, (size_t)rhs->ninputs, sizeof(double));
    if (!f->u) {
      deco_field_clear(f);
      return DECO_ENOMEM;
    }
  }
  return DECO_OK;
}

void deco_field_clear(deco_field *f) {
  deco_free(f->zero);
  deco_free(f->u);
  f->zero = NULL;
  f->u = NULL;
}

void deco_field_set_step(deco_field *f, double ta, double tb) {
  f->ta = ta;
  f->tb = tb;
}

/* u(tau) for the current step into f->u; returns the array to pass on. */
static const double *inputs_at(deco_field *f, double tau) {
  if (!f->u) return NULL;
  int side = DECO_SIDE_RIGHT;
  if (tau >= f->tb) {
    tau = f->tb;
    side = DECO_SIDE_LEFT;
  } else if (tau < f->ta) {
    tau = f->ta;
  }
  deco_env_eval(f->env, tau, side, f->u);
  return f->u;
}

void deco_field_eval(deco_field *f, double tau, const double *x, double *dx) {
  const double *u = inputs_at(f, tau);
  f->rhs->apply(f->rhs->self, x, u, dx);
  f->evals++;
}

void deco_field_forcing(deco_field *f, double tau, double *bu) {
  const double *u = inputs_at(f, tau);
  f->rhs->apply(f->rhs->self, f->zero, u, bu);
  f->evals++;
}
