/* The exosystems and outputs of the series methods (series.h). */
#include "integrate/series.h"

#include <math.h>

int deco_series_exo_init(deco_ctx *ctx, deco_series_exo *e, const deco_system *sys,
                         const deco_env *env, const char *method) {
  e->m = deco_system_ninputs(sys);
  size_t m1 = e->m > 0 ? (size_t)e->m : 1;
  e->kdim = deco_alloc(ctx, m1, sizeof(int));
  e->S = e->kdim ? deco_alloc(ctx, m1 * DECO_EXO_MAX * DECO_EXO_MAX, sizeof(double)) : NULL;
  e->c = e->S ? deco_alloc(ctx, m1 * DECO_EXO_MAX, sizeof(double)) : NULL;
  if (!e->c) {
    deco_series_exo_clear(e);
    return DECO_ENOMEM;
  }
  for (int i = 0; i < e->m; i++) {
    e->kdim[i] = deco_signal_exo_dim(deco_env_signal(env, i));
    if (e->kdim[i] < 0 || e->kdim[i] > DECO_EXO_MAX) {
      int k = e->kdim[i];
      deco_series_exo_clear(e);
      return DECO_RAISE(ctx, DECO_EUNSUPPORTED, "%s: input %d has an exosystem of dimension %d",
                        method, i + 1, k);
    }
  }
  return DECO_OK;
}

void deco_series_exo_clear(deco_series_exo *e) {
  deco_free(e->kdim);
  deco_free(e->S);
  deco_free(e->c);
  e->kdim = NULL;
  e->S = e->c = NULL;
}

void deco_series_exo_at(deco_series_exo *e, const deco_env *env, double t, double *w) {
  for (int i = 0; i < e->m; i++)
    deco_signal_exo(deco_env_signal(env, i), t, e->S + (size_t)i * DECO_EXO_MAX * DECO_EXO_MAX,
                    e->c + (size_t)i * DECO_EXO_MAX, w + (size_t)i * DECO_EXO_MAX);
}

double deco_series_exo_inputs(const deco_series_exo *e, const double *w, deco_real *u) {
  double mx = 0.0;
  for (int i = 0; i < e->m; i++) {
    double a = 0.0;
    for (int q = 0; q < e->kdim[i]; q++)
      a += e->c[i * DECO_EXO_MAX + q] * w[i * DECO_EXO_MAX + q];
    if (u) u[i] = DECO_R(a);
    if (!(fabs(a) <= mx)) mx = fabs(a);
  }
  return mx;
}
