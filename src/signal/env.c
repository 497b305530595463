/* The environment: one signal per model input, evaluated together, with the
 * breakpoints of all of them merged, and the names and places of the inputs
 * for messages about them. */
#include "signal_impl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct deco_env {
  int n;
  deco_signal **sig; /* n entries, owned; NULL until set */
  char **name;       /* n entries, owned; NULL until named */
  deco_loc *at;      /* n entries; file borrowed; NOLOC until named */
};

deco_env *deco_env_alloc(deco_ctx *ctx, int ninputs) {
  if (ninputs < 0) {
    DECO_RAISE(ctx, DECO_EINVAL, "environment: negative number of inputs %d", ninputs);
    return NULL;
  }
  deco_env *env = deco_alloc(ctx, 1, sizeof *env);
  if (!env)
    return NULL;
  env->n = ninputs;
  size_t cnt = ninputs > 0 ? (size_t)ninputs : 1;
  env->sig = deco_alloc(ctx, cnt, sizeof *env->sig);
  env->name = env->sig ? deco_alloc(ctx, cnt, sizeof *env->name) : NULL;
  env->at = env->name ? deco_alloc(ctx, cnt, sizeof *env->at) : NULL;
  if (!env->at) {
    deco_free(env->name);
    deco_free(env->sig);
    deco_free(env);
    return NULL;
  }
  return env;
}

void deco_env_free(deco_env *env) {
  if (!env)
    return;
  for (int i = 0; i < env->n; i++) {
    deco_signal_free(env->sig[i]);
    deco_free(env->name[i]);
  }
  deco_free(env->sig);
  deco_free(env->name);
  deco_free(env->at);
  deco_free(env);
}

int deco_env_name(deco_ctx *ctx, deco_env *env, int i, const char *name, deco_loc at) {
  if (i < 0 || i >= env->n)
    return DECO_RAISE(ctx, DECO_EINVAL, "environment: input %d is out of range 0..%d", i,
                      env->n - 1);
  char *copy = deco_strdup(ctx, name);
  if (name && !copy)
    return DECO_ENOMEM;
  deco_free(env->name[i]);
  env->name[i] = copy;
  env->at[i] = at;
  return DECO_OK;
}

int deco_env_set(deco_ctx *ctx, deco_env *env, int i, deco_signal *sig) {
  /* A NULL signal is usually a constructor that failed: keep its error. */
  if (!sig && deco_ctx_status(ctx) != DECO_OK)
    return deco_ctx_status(ctx);
  if (!sig)
    return DECO_RAISE(ctx, DECO_EINVAL, "environment: input %d has no signal", i);
  if (i < 0 || i >= env->n) {
    deco_signal_free(sig);
    return DECO_RAISE(ctx, DECO_EINVAL, "environment: input %d is out of range 0..%d", i,
                      env->n - 1);
  }
  deco_signal_free(env->sig[i]);
  env->sig[i] = sig;
  return DECO_OK;
}

int deco_env_ninputs(const deco_env *env) {
  return env->n;
}

const deco_signal *deco_env_signal(const deco_env *env, int i) {
  return i >= 0 && i < env->n ? env->sig[i] : NULL;
}

int deco_env_complete(const deco_env *env) {
  for (int i = 0; i < env->n; i++)
    if (!env->sig[i])
      return 0;
  return 1;
}

void deco_env_eval(const deco_env *env, double t, int side, double *u) {
  for (int i = 0; i < env->n; i++)
    u[i] = env->sig[i] ? deco_signal_value(env->sig[i], t, side) : 0.0;
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int deco_env_breakpoints(deco_ctx *ctx, const deco_env *env, double t0, double t1, double **bp,
                         size_t *n) {
  *bp = NULL;
  *n = 0;
  size_t total = 0;
  for (int i = 0; i < env->n; i++)
    if (env->sig[i])
      total += deco_signal_breakpoints(env->sig[i], NULL);
  if (total == 0)
    return DECO_OK;
  double *all = deco_alloc(ctx, total, sizeof *all);
  if (!all)
    return DECO_ENOMEM;
  size_t m = 0;
  for (int i = 0; i < env->n; i++) {
    if (!env->sig[i])
      continue;
    const double *b;
    size_t nb = deco_signal_breakpoints(env->sig[i], &b);
    for (size_t j = 0; j < nb; j++)
      if (b[j] > t0 && b[j] < t1)
        all[m++] = b[j];
  }
  qsort(all, m, sizeof *all, cmp_double);
  size_t u = 0;
  for (size_t j = 0; j < m; j++)
    if (u == 0 || all[j] != all[u - 1])
      all[u++] = all[j];
  if (u == 0) {
    deco_free(all);
    return DECO_OK;
  }
  *bp = all;
  *n = u;
  return DECO_OK;
}

int deco_env_exo_dim(const deco_env *env) {
  int k = 0;
  for (int i = 0; i < env->n; i++)
    if (env->sig[i])
      k += deco_signal_exo_dim(env->sig[i]);
  return k;
}

/* The shortest decimal that reads back as v ("1e300", "0.001"): what the
 * user most likely wrote, where "%g" would print 1e+300. */
static void shortest(char *buf, size_t size, double v) {
  int prec = 1;
  for (; prec < 17; prec++) {
    snprintf(buf, size, "%.*e", prec - 1, v);
    if (strtod(buf, NULL) == v)
      break;
  }
  /* Fixed notation for exponents -5..5 (10, not 1e1), as %g would. */
  int x = atoi(strchr(buf, 'e') + 1);
  snprintf(buf, size, "%.*g", x >= prec && x < 6 ? x + 1 : prec, v);
  char *e = strchr(buf, 'e');
  if (!e)
    return;
  char *d = e + 1, *q = e + 1;
  if (*q == '+')
    q++;
  else if (*q == '-')
    *d++ = *q++;
  while (*q == '0' && q[1])
    q++;
  memmove(d, q, strlen(q) + 1);
}

/* Input i's impulse area when it acts at exactly t; 0 with *on = 0 else. */
static double impulse_at(const deco_env *env, int i, double t, int *on) {
  double area = 0.0, t0 = 0.0;
  *on = i >= 0 && i < env->n && deco_signal_impulse_of(env->sig[i], &area, &t0) && t0 == t;
  return *on ? area : 0.0;
}

int deco_env_jumps_at(const deco_env *env, double t) {
  int count = 0, on = 0;
  for (int i = 0; i < env->n; i++) {
    impulse_at(env, i, t, &on);
    count += on;
  }
  return count;
}

int deco_env_jump(const deco_env *env, const deco_system *sys, double t, size_t first, size_t n,
                  double *dx) {
  for (size_t i = 0; i < n; i++)
    dx[i] = 0.0;
  int count = deco_env_jumps_at(env, t);
  if (count == 0)
    return 0;
  /* B's rows hold every path from an input to a state's derivative,
   * through gains, sums and the feed-through of blocks in front of it: the
   * delta's area moves the state by exactly that column. */
  deco_csr B = deco_system_B(sys);
  if (!B.rowptr)
    return count;
  for (size_t i = 0; i < n; i++) {
    double acc = 0.0;
    int on = 0;
    for (size_t k = B.rowptr[first + i]; k < B.rowptr[first + i + 1]; k++) {
      double area = impulse_at(env, B.col[k], t, &on);
      if (on)
        acc += B.val[k] * area;
    }
    dx[i] = acc;
  }
  return count;
}

static const char *input_label(const deco_env *env, int i, char *buf, size_t size) {
  if (env->name[i])
    return env->name[i];
  snprintf(buf, size, "input %d", i + 1);
  return buf;
}

int deco_env_check_impulses(deco_ctx *ctx, const deco_env *env, const deco_system *sys,
                            double t_end) {
  deco_csr D = deco_system_D(sys);
  int p = deco_system_noutputs(sys);
  for (int j = 0; j < env->n; j++) {
    double area = 0.0, t0 = 0.0;
    if (!deco_signal_impulse_of(env->sig[j], &area, &t0))
      continue;
    char label[32], dv[32], ts[32], te[32];
    for (int i = 0; D.rowptr && i < p; i++)
      for (size_t k = D.rowptr[i]; k < D.rowptr[i + 1]; k++) {
        if (D.col[k] != j || D.val[k] == 0.0)
          continue;
        shortest(dv, sizeof dv, D.val[k]);
        return DECO_RAISE_AT(ctx, DECO_EMODEL, env->at[j],
                             "impulse %s reaches output %s through a direct feed-through "
                             "(D = %s): its response would contain a Dirac delta",
                             input_label(env, j, label, sizeof label),
                             deco_system_output_name(sys, i), dv);
      }
    /* One at t_end is still in the last sample (from the right); one
     * after it is never reached. */
    if (t_end > 0.0 && t0 > t_end) {
      shortest(ts, sizeof ts, t0);
      shortest(te, sizeof te, t_end);
      deco_ctx_warn(ctx, env->at[j],
                    "impulse %s at t0 = %s comes after t_end = %s: it has no effect on this run",
                    input_label(env, j, label, sizeof label), ts, te);
    }
  }
  return DECO_OK;
}

int deco_env_check_resolution(deco_ctx *ctx, const deco_env *env, double h) {
  int count = 0;
  if (!(h > 0.0) || !isfinite(h))
    return 0;
  for (int i = 0; i < env->n; i++) {
    const deco_signal *sig = env->sig[i];
    /* Below two steps per period (Nyquist) the steps sample the sine at
     * points that alias it to a slower wave, or to noise. */
    if (!sig || sig->kind != SIG_SINE || !(fabs(sig->freq) * h > 0.5))
      continue;
    char f[32], hs[32], hmax[32], label[64];
    shortest(f, sizeof f, fabs(sig->freq));
    shortest(hs, sizeof hs, h);
    shortest(hmax, sizeof hmax, 0.5 / fabs(sig->freq));
    if (env->name[i])
      snprintf(label, sizeof label, "%.48s", env->name[i]);
    else
      snprintf(label, sizeof label, "input %d", i + 1);
    deco_ctx_warn(ctx, env->at[i],
                  "sine %s at %s Hz is not resolved by h = %s: a period needs at least two "
                  "steps (h below %s s)",
                  label, f, hs, hmax);
    count++;
  }
  return count;
}
