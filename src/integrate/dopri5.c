/* dopri5: the Dormand & Prince 1980 RK5(4)7M pair with its error estimate and
 * its continuous extension, as in Hairer's DOPRI5 code (Hairer, Norsett &
 * Wanner, Solving ODEs I, 2nd ed., II.4 for the error norm, II.5 for the pair,
 * II.6 for dense output).  The stages come from the common engine (rk.c); this
 * file adds the error norm, the dense output and the stepper type.  The step
 * control itself is the driver's (control.c).
 *
 * With fixed_step the driver calls step(): the fifth-order solution at a fixed
 * h, still reusing the last stage as the next first one (FSAL). */
#include "integrate/stepper_impl.h"

#include <math.h>
#include <string.h>

typedef struct dopri5_state {
  deco_rk rk;
  deco_real *xnew;
  double rtol, atol;
  size_t whole; /* the states of the whole system (the RMS norm's count; a
                 * worker of several processes holds a slice of them) */
  /* Dense output over the last accepted step (Hairer's CONT array):
   * x(t + theta h) = r0 + theta (r1 + (1 - theta) (r2 + theta (r3 + (1 - theta) r4))). */
  deco_real *r[5];
} dopri5_state;

static void dopri5_free(void *p) {
  dopri5_state *st = p;
  if (!st) return;
  deco_rk_clear(&st->rk);
  deco_free(st->xnew);
  for (int i = 0; i < 5; i++) deco_free(st->r[i]);
  deco_free(st);
}

static void *dopri5_alloc(deco_ctx *ctx, const deco_stepper_type *type,
                          const deco_stepper_setup *s) {
  dopri5_state *st = deco_alloc(ctx, 1, sizeof *st);
  if (!st) return NULL;
  if (deco_rk_init(ctx, &st->rk, type->tab, s->n) != DECO_OK) {
    deco_free(st);
    return NULL;
  }
  st->rtol = s->rtol;
  st->atol = s->atol;
  st->whole = s->sys ? deco_system_nstates(s->sys) : s->n;
  st->xnew = deco_alloc(ctx, s->n, sizeof(deco_real));
  int ok = st->xnew != NULL;
  for (int i = 0; ok && i < 5; i++) {
    st->r[i] = deco_alloc(ctx, s->n, sizeof(deco_real));
    ok = st->r[i] != NULL;
  }
  if (!ok) {
    dopri5_free(st);
    return NULL;
  }
  return st;
}

static int dopri5_reset(deco_ctx *ctx, void *p, deco_field *f, double t,
                        const deco_real *x) {
  (void)ctx;
  (void)f;
  (void)t;
  (void)x;
  dopri5_state *st = p;
  st->rk.k1_valid = 0;
  return DECO_OK;
}

static int dopri5_step(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                       deco_real *x) {
  (void)ctx;
  dopri5_state *st = p;
  deco_rk_stages(&st->rk, f, t, h, x, st->xnew);
  deco_vec_copy(f, x, st->xnew);
  deco_rk_fsal(&st->rk);
  return DECO_OK;
}

/* Hairer's RMS norm of the local error estimate h sum e_j k_j, each component
 * scaled by atol + rtol max(|x_i|, |xnew_i|) (HNW I, II.4, eq. (4.11)).  The
 * sum of squares is taken per subsystem, then over the subsystems in order,
 * so that its bits do not depend on the threads. */
static double error_norm(const dopri5_state *st, deco_field *f, double h, const deco_real *x,
                         const deco_real *xnew) {
  const deco_tableau *tab = st->rk.tab;
  size_t n = st->whole;
  deco_real *const *k = st->rk.k;
  const double rtol = st->rtol, atol = st->atol;
  const size_t *sfirst = f->sfirst;
  const int *tsub = f->tsub;
  double *subsum = f->subsum;
  DECO_PAR(f, w, lo, hi, {
    (void)lo;
    (void)hi;
    for (int b = tsub[w]; b < tsub[w + 1]; b++) {
      double sum = 0.0;
      for (size_t i = sfirst[b]; i < sfirst[b + 1]; i++) {
        double est = 0.0;
        for (int j = 0; j < tab->s; j++)
          if (tab->e[j] != 0.0) est += tab->e[j] * k[j][i];
        est *= h;
        double sc = atol + rtol * fmax(fabs(x[i]), fabs(xnew[i]));
        double q = sc > 0.0 ? est / sc : (est == 0.0 ? 0.0 : INFINITY);
        sum += q * q;
      }
      subsum[b] = sum;
    }
  });
  return n > 0 ? sqrt(deco_field_subsum_total(f) / (double)n) : 0.0;
}

static int dopri5_try(deco_ctx *ctx, void *p, deco_field *f, double t, double h,
                      const deco_real *x, deco_real *xnew, double *err) {
  (void)ctx;
  dopri5_state *st = p;
  deco_rk_stages(&st->rk, f, t, h, x, xnew);
  /* k[0] = f(t, x) stays valid for a retry after a rejection. */
  st->rk.k1_valid = 1;
  *err = error_norm(st, f, h, x, xnew);
  return DECO_OK;
}

static void dopri5_accept(void *p, deco_field *f, const deco_real *x, const deco_real *xnew,
                          double h) {
  dopri5_state *st = p;
  const deco_tableau *tab = st->rk.tab;
  deco_real *const *k = st->rk.k;
  deco_real *const *r = st->r;
  const deco_real hr = DECO_R(h);
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++) {
      deco_real dx = xnew[i] - x[i];
      deco_real bspl = hr * k[0][i] - dx;
      deco_real dk = 0;
      for (int j = 0; j < tab->s; j++)
        if (tab->d[j] != 0.0) dk += DECO_R(tab->d[j]) * k[j][i];
      r[0][i] = x[i];
      r[1][i] = dx;
      r[2][i] = bspl;
      r[3][i] = dx - hr * k[tab->s - 1][i] - bspl;
      r[4][i] = hr * dk;
    }
  });
  /* The last stage, f(t + h, xnew), is the next step's first. */
  deco_rk_fsal(&st->rk);
}

static void dopri5_dense(const void *p, deco_field *f, double theta_, deco_real *xout) {
  const dopri5_state *st = p;
  const deco_real theta = DECO_R(theta_), th1 = DECO_R(1.0 - theta_);
  deco_real *const *r = st->r;
  DECO_PAR(f, w, lo, hi, {
    for (size_t i = lo; i < hi; i++)
      xout[i] = r[0][i] + theta * (r[1][i] + th1 * (r[2][i] + theta * (r[3][i] + th1 * r[4][i])));
  });
}

const deco_stepper_type deco_stepper_dopri5 = {
    "dopri5", 5, DECO_STEPPER_EXPLICIT | DECO_STEPPER_ADAPTIVE, &deco_tableau_dopri5, 0.0,
    dopri5_alloc, dopri5_free, dopri5_reset, dopri5_step, dopri5_try, dopri5_accept,
    dopri5_dense, NULL, NULL};
