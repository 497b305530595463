/* Adams-Bashforth methods of two and three steps (Hairer, Norsett & Wanner,
 * Solving ODEs I, III.1, Table 1.1):
 *
 *   ab2: x_{n+1} = x_n + h (3/2 f_n - 1/2 f_{n-1})
 *   ab3: x_{n+1} = x_n + h (23/12 f_n - 16/12 f_{n-1} + 5/12 f_{n-2})
 *
 * One derivative per step, the real-time simulator's choice.  The formulas
 * assume equally spaced past derivatives of the same signal piece, so the
 * history is dropped at every reset (the start and every breakpoint) and at
 * every change of the step size; until k derivatives are available the method
 * takes classical rk4 steps whose first stage is the derivative already
 * computed for the history. */
#include "integrate/stepper_impl.h"

#include <string.h>

typedef struct multistep_state {
  deco_rk rk; /* the rk4 starter */
  int k;      /* steps of the method */
  int run;    /* equally spaced derivatives held, newest in f[0] */
  double hprev;
  deco_real *f[3];
  deco_real *xnew;
} multistep_state;

static const double ab_beta[2][3] = {
    {3.0 / 2.0, -1.0 / 2.0, 0.0},
    {23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0},
};

static void multistep_free(void *p) {
  multistep_state *st = p;
  if (!st) return;
  deco_rk_clear(&st->rk);
  for (int i = 0; i < 3; i++) deco_free(st->f[i]);
  deco_free(st->xnew);
  deco_free(st);
}

static void *multistep_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                             const deco_stepper_setup *s) {
  multistep_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  if (deco_rk_init(ctx, &st->rk, &deco_tableau_rk4, s->n) != DECO_OK) {
    deco_free(st);
    return NULL;
  }
  st->k = (int)type->param;
  int ok = 1;
  for (int i = 0; ok && i < st->k; i++) ok = (st->f[i] = deco_alloc(ctx, s->n, sizeof(deco_real))) != NULL;
  if (ok) ok = (st->xnew = deco_alloc(ctx, s->n, sizeof(deco_real))) != NULL;
  if (!ok) {
    multistep_free(st);
    return NULL;
  }
  return st;
}

static int multistep_reset(deco_ctx *ctx, void *p, deco_field *f, double t,
                           const deco_real *x) {
  (void)ctx;
  (void)f;
  (void)t;
  (void)x;
  multistep_state *st = p;
  st->run = 0;
  st->hprev = 0.0;
  return DECO_OK;
}

static int multistep_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                          deco_real *x) {
  (void)ctx;
  multistep_state *st = p;
  if (h != st->hprev) st->run = 0;
  st->hprev = h;
  /* Rotate the history so that f[0] receives f_n. */
  deco_real *oldest = st->f[st->k - 1];
  for (int i = st->k - 1; i > 0; i--) st->f[i] = st->f[i - 1];
  st->f[0] = oldest;
  deco_field_eval(f, t, x, st->f[0]);
  if (st->run < st->k) st->run++;
  if (st->run < st->k) {
    deco_vec_copy(f, st->rk.k[0], st->f[0]);
    st->rk.k1_valid = 1;
    deco_rk_stages(&st->rk, f, t, h, x, st->xnew);
    deco_vec_copy(f, x, st->xnew);
    return DECO_OK;
  }
  const double *beta_ = ab_beta[st->k - 2];
  const deco_real beta[3] = {DECO_R(beta_[0]), DECO_R(beta_[1]), DECO_R(beta_[2])};
  const deco_real hr = DECO_R(h);
  const int k = st->k;
  deco_real *const *fh = st->f;
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) {
      deco_real acc = beta[0] * fh[0][i];
      for (int j = 1; j < k; j++) acc += beta[j] * fh[j][i];
      x[i] = x[i] + hr * acc;
    }
  });
  return DECO_OK;
}

const deco_stepper_type deco_stepper_ab2 = {
    "ab2", 2, DECO_STEPPER_MULTISTEP, NULL, 2.0, multistep_alloc, multistep_free,
    multistep_reset, multistep_step, NULL, NULL, NULL, NULL, NULL};
const deco_stepper_type deco_stepper_ab3 = {
    "ab3", 3, DECO_STEPPER_MULTISTEP, NULL, 3.0, multistep_alloc, multistep_free,
    multistep_reset, multistep_step, NULL, NULL, NULL, NULL, NULL};
