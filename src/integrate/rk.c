/* One explicit Runge-Kutta engine for every tableau (SUNDIALS' ERKStep and
 * GSL's rk steppers keep the coefficients as data the same way), and the
 * fixed-step steppers built on it: euler, heun, rk4.
 *
 * Stage i evaluates f(t + c_i h, x + h sum_{j<i} a_ij k_j), skipping zero
 * a_ij; the new state is x + h sum b_j k_j, skipping zero b_j (Hairer,
 * Norsett & Wanner, Solving ODEs I, II.1, definition 1.1).  Every element's sum
 * runs over j in increasing order, so the result does not depend on how the
 * loops are nested. */
#include "integrate/stepper_impl.h"

#include <string.h>

int deco_rk_init(deco_ctx *ctx, deco_rk *rk, const deco_tableau *tab, size_t n) {
  memset(rk, 0, sizeof *rk);
  rk->tab = tab;
  rk->n = n;
  for (int i = 0; i < tab->s; i++) {
    rk->k[i] = deco_alloc(ctx, n, sizeof(deco_real));
    if (!rk->k[i]) {
      deco_rk_clear(rk);
      return DECO_ENOMEM;
    }
  }
  rk->arg = deco_alloc(ctx, n, sizeof(deco_real));
  if (!rk->arg) {
    deco_rk_clear(rk);
    return DECO_ENOMEM;
  }
  return DECO_OK;
}

void deco_rk_clear(deco_rk *rk) {
  for (int i = 0; i < DECO_RK_MAX_STAGES; i++) {
    deco_free(rk->k[i]);
    rk->k[i] = NULL;
  }
  deco_free(rk->arg);
  rk->arg = NULL;
}

/* out = x + h sum_j w[j] k[j] over the nonzero w[j], j < m, element-wise
 * over the field's layout. */
static void combine(const deco_rk *rk, deco_field *f, const deco_real *x, double h,
                    const double *w, int m, deco_real *out) {
  int idx[DECO_RK_MAX_STAGES], nz = 0;
  deco_real wr[DECO_RK_MAX_STAGES];
  for (int j = 0; j < m; j++)
    if (w[j] != 0.0) {
      idx[nz] = j;
      wr[nz++] = DECO_R(w[j]);
    }
  if (nz == 0) {
    deco_vec_copy(f, out, x);
    return;
  }
  const deco_real hr = DECO_R(h);
  deco_real *const *k = rk->k;
  DECO_PAR(f, t, lo, hi, {
    const deco_real *k0 = k[idx[0]];
    for (size_t e = lo; e < hi; e++) out[e] = wr[0] * k0[e];
    for (int q = 1; q < nz; q++) {
      const deco_real *kq = k[idx[q]], wq = wr[q];
      for (size_t e = lo; e < hi; e++) out[e] += wq * kq[e];
    }
    for (size_t e = lo; e < hi; e++) out[e] = x[e] + hr * out[e];
  });
}

void deco_rk_stages(deco_rk *rk, deco_field *f, double t, double h, const deco_real *x,
                    deco_real *xnew) {
  const deco_tableau *tab = rk->tab;
  int s = tab->s;
  if (!rk->k1_valid) deco_field_eval(f, t + tab->c[0] * h, x, rk->k[0]);
  rk->k1_valid = 0;
  for (int i = 1; i < s; i++) {
    /* An FSAL tableau's last stage argument is the new state itself. */
    deco_real *arg = (tab->fsal && i == s - 1) ? xnew : rk->arg;
    combine(rk, f, x, h, tab->a + (size_t)i * (size_t)s, i, arg);
    deco_field_eval(f, t + tab->c[i] * h, arg, rk->k[i]);
  }
  if (!tab->fsal) combine(rk, f, x, h, tab->b, s, xnew);
}

void deco_rk_fsal(deco_rk *rk) {
  int s = rk->tab->s;
  if (!rk->tab->fsal) return;
  deco_real *tmp = rk->k[0];
  rk->k[0] = rk->k[s - 1];
  rk->k[s - 1] = tmp;
  rk->k1_valid = 1;
}

/* ---- The fixed-step explicit steppers ---- */

typedef struct explicit_state {
  deco_rk rk;
  deco_real *xnew;
} explicit_state;

static void explicit_free(void *p) {
  explicit_state *st = p;
  if (!st) return;
  deco_rk_clear(&st->rk);
  deco_free(st->xnew);
  deco_free(st);
}

static void *explicit_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                            const deco_stepper_setup *s) {
  explicit_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  if (deco_rk_init(ctx, &st->rk, type->tab, s->n) != DECO_OK) {
    deco_free(st);
    return NULL;
  }
  st->xnew = deco_alloc(ctx, s->n, sizeof(deco_real));
  if (!st->xnew) {
    explicit_free(st);
    return NULL;
  }
  return st;
}

static int explicit_reset(deco_ctx *ctx, void *p, deco_field *f, double t,
                          const deco_real *x) {
  (void)ctx;
  (void)f;
  (void)t;
  (void)x;
  explicit_state *st = p;
  st->rk.k1_valid = 0;
  return DECO_OK;
}

static int explicit_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                         deco_real *x) {
  (void)ctx;
  explicit_state *st = p;
  deco_rk_stages(&st->rk, f, t, h, x, st->xnew);
  deco_vec_copy(f, x, st->xnew);
  deco_rk_fsal(&st->rk);
  return DECO_OK;
}

/* The driver's derivative at the step's end is the next first stage. */
static void explicit_first_stage(void *p, const deco_real *f) {
  explicit_state *st = p;
  memcpy(st->rk.k[0], f, st->rk.n * sizeof(deco_real));
  st->rk.k1_valid = 1;
}

const deco_stepper_type deco_stepper_euler = {
    "euler", 1, DECO_STEPPER_EXPLICIT, &deco_tableau_euler, 0.0, explicit_alloc,
    explicit_free, explicit_reset, explicit_step, NULL, NULL, NULL, NULL, explicit_first_stage};
const deco_stepper_type deco_stepper_heun = {
    "heun", 2, DECO_STEPPER_EXPLICIT, &deco_tableau_heun, 0.0, explicit_alloc,
    explicit_free, explicit_reset, explicit_step, NULL, NULL, NULL, NULL, explicit_first_stage};
const deco_stepper_type deco_stepper_rk4 = {
    "rk4", 4, DECO_STEPPER_EXPLICIT, &deco_tableau_rk4, 0.0, explicit_alloc,
    explicit_free, explicit_reset, explicit_step, NULL, NULL, NULL, NULL, explicit_first_stage};
