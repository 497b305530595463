/* The field a stepper evaluates: f(tau, x) = A x + B u(tau), with the
 * computing environment's products (deco_rhs) and the environment's signals
 * taken from the side that belongs to the current step.
 *
 * Why the clamp: a stage time is t + c h, and t + h need not round to the step's
 * end tb (the driver computes tb as a product on the output grid).  A stage at
 * or past tb is the step's end and must see the signal's limit from the left,
 * never a value from beyond a breakpoint at tb. */
#include "integrate/stepper_impl.h"

#include <math.h>
#include <string.h>

/* The layout of f->rhs with a hand-made rhs's defaults (one subsystem, one
 * thread); DECO_EINVAL when the rhs's layout does not cover its n states. */
static int layout_init(deco_ctx *ctx, deco_field *f) {
  const deco_rhs *rhs = f->rhs;
  f->n = rhs->n;
  f->nsub = rhs->nsub > 0 ? rhs->nsub : 1;
  f->nthreads = rhs->nthreads > 1 && rhs->thread_sub ? rhs->nthreads : 1;
  f->sfirst = deco_alloc(ctx, (size_t)f->nsub + 1, sizeof(size_t));
  f->tsub = deco_alloc(ctx, (size_t)f->nthreads + 1, sizeof(int));
  f->tfirst = deco_alloc(ctx, (size_t)f->nthreads + 1, sizeof(size_t));
  f->part = deco_alloc(ctx, (size_t)f->nthreads * DECO_PAR_SLOTS, sizeof(double));
  f->subsum = deco_alloc(ctx, (size_t)f->nsub, sizeof(double));
  if (!f->sfirst || !f->tsub || !f->tfirst || !f->part || !f->subsum) return DECO_ENOMEM;
  if (rhs->nsub > 0 && rhs->sub_first) {
    memcpy(f->sfirst, rhs->sub_first, ((size_t)f->nsub + 1) * sizeof(size_t));
  } else {
    f->sfirst[0] = 0;
    f->sfirst[1] = f->n;
  }
  if (f->nthreads > 1) {
    memcpy(f->tsub, rhs->thread_sub, ((size_t)f->nthreads + 1) * sizeof(int));
  } else {
    f->tsub[0] = 0;
    f->tsub[1] = f->nsub;
  }
  int ok = f->sfirst[0] == 0 && f->sfirst[f->nsub] == f->n && f->tsub[0] == 0 &&
           f->tsub[f->nthreads] == f->nsub;
  for (int i = 0; ok && i < f->nsub; i++) ok = f->sfirst[i] <= f->sfirst[i + 1];
  for (int w = 0; ok && w < f->nthreads; w++) ok = f->tsub[w] <= f->tsub[w + 1];
  if (!ok)
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "the backend's layout does not cover its %zu states in order", f->n);
  for (int w = 0; w <= f->nthreads; w++) f->tfirst[w] = f->sfirst[f->tsub[w]];
  return DECO_OK;
}

int deco_field_init(deco_ctx *ctx, deco_field *f, const deco_rhs *rhs, const deco_env *env) {
  memset(f, 0, sizeof *f);
  f->rhs = rhs;
  f->env = rhs->ninputs > 0 ? env : NULL;
  int rc = layout_init(ctx, f);
  if (rc != DECO_OK) {
    deco_field_clear(f);
    return rc;
  }
  f->zero = deco_alloc(ctx, rhs->n > 0 ? rhs->n : 1, sizeof(deco_real));
  if (!f->zero) {
    deco_field_clear(f);
    return DECO_ENOMEM;
  }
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
  deco_free(f->sfirst);
  deco_free(f->tsub);
  deco_free(f->tfirst);
  deco_free(f->part);
  deco_free(f->subsum);
  f->zero = NULL;
  f->u = NULL;
  f->ur = NULL;
  f->sfirst = f->tfirst = NULL;
  f->tsub = NULL;
  f->part = f->subsum = NULL;
}

double deco_field_part_max(const deco_field *f, int j) {
  double m = 0.0;
  for (int w = 0; w < f->nthreads; w++) m = deco_absmax(m, f->part[w * DECO_PAR_SLOTS + j]);
  if (f->rhs->reduce) f->rhs->reduce(f->rhs->self, DECO_REDUCE_MAX, &m, 1);
  return m;
}

double deco_field_subsum_total(const deco_field *f) {
  if (f->rhs->sum_subsystems) return f->rhs->sum_subsystems(f->rhs->self, f->subsum);
  double s = 0.0;
  for (int i = 0; i < f->nsub; i++) s += f->subsum[i];
  return s;
}

void deco_vec_copy(deco_field *f, deco_real *dst, const deco_real *src) {
  DECO_PAR(f, w, lo, hi, {
    if (hi > lo) memcpy(dst + lo, src + lo, (hi - lo) * sizeof(deco_real));
  });
}

deco_real deco_vec_max_abs(deco_field *f, const deco_real *v) {
  double *part = f->part;
  DECO_PAR(f, w, lo, hi, {
    deco_real m = 0;
    for (size_t i = lo; i < hi; i++) m = DECO_ABSMAX(m, v[i]);
    part[w * DECO_PAR_SLOTS] = (double)m;
  });
  return DECO_R(deco_field_part_max(f, 0));
}

size_t deco_vec_first_nonfinite(deco_field *f, const deco_real *v) {
  double *part = f->part;
  /* Per thread its first bad index (as a double: exact below 2^53), the
   * smallest over the threads and the processes. */
  DECO_PAR(f, w, lo, hi, {
    size_t i = lo;
    while (i < hi && isfinite(v[i])) i++;
    part[w * DECO_PAR_SLOTS] = i < hi ? (double)i : INFINITY;
  });
  double first = INFINITY;
  for (int w = 0; w < f->nthreads; w++)
    if (part[w * DECO_PAR_SLOTS] < first) first = part[w * DECO_PAR_SLOTS];
  if (first < INFINITY) first += (double)f->rhs->first;
  if (f->rhs->reduce) f->rhs->reduce(f->rhs->self, DECO_REDUCE_MIN, &first, 1);
  return first < INFINITY ? (size_t)first : DECO_NO_INDEX;
}

void deco_field_outputs_of(deco_field *f, const deco_csr *C, int p, const deco_real *v,
                           double *cv) {
  if (f->rhs->DECO_RHS_OUTPUTS_OF) {
    f->rhs->DECO_RHS_OUTPUTS_OF(f->rhs->self, v, cv);
    return;
  }
  for (int i = 0; i < p; i++) {
    double a = 0.0;
    for (size_t k = C->rowptr[i]; k < C->rowptr[i + 1]; k++) a += C->val[k] * (double)v[C->col[k]];
    cv[i] = a;
  }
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
  double *part = f->part;
  DECO_PAR(f, w, lo, hi, {
    deco_real ymax = 0, amax = 0;
    for (size_t i = lo; i < hi; i++) {
      deco_real v = s * ynext[i], a = acc[i] + v;
      ynext[i] = v;
      acc[i] = a;
      ymax = DECO_ABSMAX(ymax, v);
      amax = DECO_ABSMAX(amax, a);
    }
    part[w * DECO_PAR_SLOTS] = (double)ymax;
    part[w * DECO_PAR_SLOTS + 1] = (double)amax;
  });
  norms[0] = DECO_R(deco_field_part_max(f, 0));
  norms[1] = DECO_R(deco_field_part_max(f, 1));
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
  double *part = f->part;
  DECO_PAR(f, w, lo, hi, {
    const deco_real two = 2;
    deco_real pmax = 0, amax = 0;
    for (size_t i = lo; i < hi; i++) {
      deco_real v = two * ((pn[i] - c * p[i]) * ib) + pm[i], q = acc[i] + a * v;
      pn[i] = v;
      acc[i] = q;
      pmax = DECO_ABSMAX(pmax, v);
      amax = DECO_ABSMAX(amax, q);
    }
    part[w * DECO_PAR_SLOTS] = (double)pmax;
    part[w * DECO_PAR_SLOTS + 1] = (double)amax;
  });
  norms[0] = DECO_R(deco_field_part_max(f, 0));
  norms[1] = DECO_R(deco_field_part_max(f, 1));
}
