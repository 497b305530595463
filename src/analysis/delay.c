/* What a Pade delay costs: the step response of the block as simulated
 * (its delay-free part times the [N/N] Pade approximant of exp(-sT))
 * against the true delayed response, the delay-free part's step response
 * shifted by T.  Both are computed exactly on the grid, by the matrix
 * exponential of the augmented system z = [x; u], z' = [A B; 0 0] z
 * (Van Loan 1978, "Computing integrals involving the matrix exponential",
 * IEEE Trans. Autom. Control 23(3)), so the difference is the
 * approximation's alone. */
#include "analysis_impl.h"

#include <math.h>
#include <string.h>

#include "decosim/dense.h"
#include "decosim/poly.h"

#define DELAY_GRID 2000
#define DELAY_MAX_ORDER 200

/* The augmented matrix M (n + 1 square) of the controllable companion form
 * of num/den, and the output row [C D] in c (n + 1). */
static int augmented(deco_ctx *ctx, const double *num, int nd, const double *den, int dd,
                     double **M, double **c) {
  while (dd > 0 && den[dd] == 0.0)
    dd--;
  while (nd > 0 && num[nd] == 0.0)
    nd--;
  if (den[dd] == 0.0 || nd > dd)
    return DECO_RAISE(ctx, DECO_EINVAL, "delay error: the transfer function is not proper");
  if (dd > DELAY_MAX_ORDER)
    return DECO_RAISE(ctx, DECO_ELIMIT, "delay error: order %d above %d", dd, DELAY_MAX_ORDER);
  int n = dd, k = n + 1;
  *M = deco_alloc(ctx, (size_t)k * (size_t)k, sizeof **M);
  *c = deco_alloc(ctx, (size_t)k, sizeof **c);
  if (!*M || !*c)
    return DECO_ENOMEM;
  /* B is M's last column, D the last entry of the output row. */
  deco_companion_dense(num, nd, den, n, *M, k, *M + (size_t)n * k, *c, *c + n);
  return DECO_OK;
}

typedef struct stepper {
  int k;
  double *M, *c, *E, *z, *t, *work;
  int *iwork;
} stepper;

static void stepper_free(stepper *s) {
  deco_free(s->M);
  deco_free(s->c);
  deco_free(s->E);
  deco_free(s->z);
  deco_free(s->t);
  deco_free(s->work);
  deco_free(s->iwork);
}

static int stepper_init(deco_ctx *ctx, stepper *s, const double *num, int nd, const double *den,
                        int dd) {
  memset(s, 0, sizeof *s);
  int rc = augmented(ctx, num, nd, den, dd, &s->M, &s->c);
  if (rc)
    return rc;
  while (dd > 0 && den[dd] == 0.0)
    dd--;
  s->k = dd + 1;
  size_t k = (size_t)s->k;
  s->E = deco_alloc(ctx, k * k, sizeof *s->E);
  s->z = deco_alloc(ctx, k, sizeof *s->z);
  s->t = deco_alloc(ctx, k, sizeof *s->t);
  s->work = deco_alloc(ctx, deco_expm_work_size(s->k), sizeof *s->work);
  s->iwork = deco_alloc(ctx, deco_expm_iwork_size(s->k), sizeof *s->iwork);
  if (!s->E || !s->z || !s->t || !s->work || !s->iwork)
    return DECO_ENOMEM;
  s->z[k - 1] = 1.0; /* x = 0, u = 1 */
  return DECO_OK;
}

/* z = exp(M h) z, with a fresh exponential. */
static int advance(deco_ctx *ctx, stepper *s, double h) {
  if (h == 0.0)
    return DECO_OK;
  int rc = deco_expm(ctx, s->k, s->M, h, s->E, s->work, s->iwork);
  if (rc)
    return rc;
  deco_gemv(s->k, s->k, s->E, s->z, s->t);
  memcpy(s->z, s->t, (size_t)s->k * sizeof *s->z);
  return DECO_OK;
}

/* z = E z with the exponential already in E. */
static void again(stepper *s) {
  deco_gemv(s->k, s->k, s->E, s->z, s->t);
  memcpy(s->z, s->t, (size_t)s->k * sizeof *s->z);
}

static double output(const stepper *s) {
  double y = 0.0;
  for (int i = 0; i < s->k; i++)
    y += s->c[i] * s->z[i];
  return y;
}

int deco_analysis_delay_error(deco_ctx *ctx, const double *num, int nd, const double *den, int dd,
                              const double *rnum, int rnd, const double *rden, int rdd, double T,
                              double t_end, double *err) {
  if (!num || !den || !rnum || !rden || !err || nd < 0 || dd < 0 || rnd < 0 || rdd < 0 ||
      !(T >= 0.0) || !(t_end > 0.0) || !isfinite(t_end))
    return DECO_RAISE(ctx, DECO_EINVAL, "delay error: bad arguments");
  *err = NAN;
  stepper g, r;
  memset(&r, 0, sizeof r);
  int rc = stepper_init(ctx, &g, num, nd, den, dd);
  if (!rc)
    rc = stepper_init(ctx, &r, rnum, rnd, rden, rdd);
  double h = t_end / DELAY_GRID, worst = 0.0;
  /* The shifted response starts at the first grid point at or after T. */
  double q = T / h;
  long k0 = q > DELAY_GRID ? DELAY_GRID + 1 : (long)ceil(q);
  if (!rc && k0 <= DELAY_GRID)
    rc = advance(ctx, &r, (double)k0 * h - T);
  if (!rc)
    rc = deco_expm(ctx, g.k, g.M, h, g.E, g.work, g.iwork);
  if (!rc)
    rc = deco_expm(ctx, r.k, r.M, h, r.E, r.work, r.iwork);
  for (long k = 0; k <= DELAY_GRID && !rc; k++) {
    double yg = output(&g), yr = k >= k0 ? output(&r) : 0.0;
    double e = fabs(yg - yr);
    if (!(e <= worst))
      worst = e; /* NaN propagates */
    again(&g);
    if (k >= k0)
      again(&r);
  }
  if (!rc)
    *err = worst;
  stepper_free(&g);
  stepper_free(&r);
  return rc;
}
