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
  f->zero = deco_alloc(ctx, rhs->n, sizeof(deco_real));
  if (!f->zero) return DECO_ENOMEM;
  if (rhs->ninputs > 0) {
    f->u = deco_alloc(ctx, (size_t)rhs->ninputs, sizeof(double));
#ifdef DECO_SINGLE
    f->ur = f->u ? deco_alloc(ctx, (size_t)rhs->ninputs, sizeof(deco_real)) : NULL;
#else
    f->ur = f->u;
#endif
    if (!f->ur) {
      deco_field_clear(f);
      return DECO_ENOMEM;
    }
  }
  return DECO_OK;
}

void deco_field_clear(deco_field *f) {
  deco_free(f->zero);
  if ((void *)f->ur != (void *)f->u) deco_free(f->ur);
  deco_free(f->u);
  f->zero = NULL;
  f->u = NULL;
  f->ur = NULL;
}

void deco_field_set_step(deco_field *f, double ta, double tb) {
  f->ta = ta;
  f->tb = tb;
}

/* u(tau) for the current step, in the kernel's type; returns the array to
 * pass on.  A single-precision run rounds the signals' values to float here,
 * once per evaluation: the signals themselves are always computed in double. */
static const deco_real *inputs_at(deco_field *f, double tau) {
  if (!f->u) return NULL;
  int side = DECO_SIDE_RIGHT;
  if (tau >= f->tb) {
    tau = f->tb;
    side = DECO_SIDE_LEFT;
  } else if (tau < f->ta) {
    tau = f->ta;
  }
  deco_env_eval(f->env, tau, side, f->u);
#ifdef DECO_SINGLE
  for (int j = 0; j < f->rhs->ninputs; j++) f->ur[j] = DECO_R(f->u[j]);
#endif
  return f->ur;
}

void deco_field_eval(deco_field *f, double tau, const deco_real *x, deco_real *dx) {
  const deco_real *u = inputs_at(f, tau);
  f->rhs->DECO_RHS_APPLY(f->rhs->self, x, u, dx);
  f->evals++;
}

void deco_field_forcing(deco_field *f, double tau, deco_real *bu) {
  const deco_real *u = inputs_at(f, tau);
  f->rhs->DECO_RHS_APPLY(f->rhs->self, f->zero, u, bu);
  f->evals++;
}

void deco_field_apply(deco_field *f, const deco_real *x, const deco_real *u, deco_real *dx) {
  f->rhs->DECO_RHS_APPLY(f->rhs->self, x, u, dx);
  f->evals++;
}

void deco_field_taylor_term(deco_field *f, const deco_real *y, const deco_real *u, deco_real s,
                            deco_real *ynext, deco_real *acc, deco_real *norms) {
  f->evals++;
  if (f->rhs->DECO_RHS_TAYLOR) {
    f->rhs->DECO_RHS_TAYLOR(f->rhs->self, y, u, s, ynext, acc, norms);
    return;
  }
  f->rhs->DECO_RHS_APPLY(f->rhs->self, y, u, ynext);
  deco_real ymax = 0, amax = 0;
  for (size_t i = 0; i < f->rhs->n; i++) {
    deco_real v = s * ynext[i], a = acc[i] + v;
    ynext[i] = v;
    acc[i] = a;
    deco_real va = v < 0 ? -v : v, aa = a < 0 ? -a : a;
    if (!(va <= ymax)) ymax = va;
    if (!(aa <= amax)) amax = aa;
  }
  norms[0] = ymax;
  norms[1] = amax;
}

void deco_field_cheb_term(deco_field *f, const deco_real *p, const deco_real *u,
                          const deco_real *pm, deco_real c, deco_real ib, deco_real a,
                          deco_real *pn, deco_real *acc, deco_real *norms) {
  f->evals++;
  if (f->rhs->DECO_RHS_CHEB) {
    f->rhs->DECO_RHS_CHEB(f->rhs->self, p, u, pm, c, ib, a, pn, acc, norms);
    return;
  }
  f->rhs->DECO_RHS_APPLY(f->rhs->self, p, u, pn);
  const deco_real two = 2;
  deco_real pmax = 0, amax = 0;
  for (size_t i = 0; i < f->rhs->n; i++) {
    deco_real v = two * ((pn[i] - c * p[i]) * ib) + pm[i], w = acc[i] + a * v;
    pn[i] = v;
    acc[i] = w;
    deco_real va = v < 0 ? -v : v, wa = w < 0 ? -w : w;
    if (!(va <= pmax)) pmax = va;
    if (!(wa <= amax)) amax = wa;
  }
  norms[0] = pmax;
  norms[1] = amax;
}
