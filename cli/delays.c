/* The Pade delays of a model, as run and check present them: run says that
 * its reference is of the approximated model; check says what the
 * approximation costs, the step response's largest difference from the
 * true delay's over the run (deco_analysis_delay_error). */
#include "cli.h"
#include "json_util.h"

#include <jansson.h>
#include <math.h>

#include "decosim/analysis.h"

void cli_print_delays(FILE *out, const deco_model *m) {
  for (int b = 0; b < deco_model_nblocks(m); b++) {
    int n = 0;
    const deco_model_delay *d = deco_model_block_delays(m, b, &n);
    for (int i = 0; i < n; i++)
      fprintf(out, "delay      block %s: dead time %.15g s as its order-%d Pad\u00e9 approximant; "
                   "the reference is of that model\n",
              deco_model_block_name(m, b), d[i].T, d[i].order);
  }
}

/* The step error of block b over [0, t_end], or NaN with *why set. */
static double block_error(deco_ctx *ctx, const deco_model *m, int b, double t_end,
                          const char **why) {
  int n = 0;
  const deco_model_delay *d = deco_model_block_delays(m, b, &n);
  const double *rn, *rd, *a, *bn;
  int rnd, rdd;
  double T = 0.0, dd;
  for (int i = 0; i < n; i++)
    T += d[i].T;
  *why = NULL;
  if (!deco_model_block_delay_free(m, b, &rn, &rnd, &rd, &rdd)) {
    *why = "the delay is not a factor of the block (it sits in a loop or a sum), so there is "
           "no shifted response to compare with";
    return NAN;
  }
  int order = deco_model_block_tf(m, b, &a, &bn, &dd);
  if (order < 0) {
    *why = "not a transfer function block";
    return NAN;
  }
  /* The block's monic form: s^n + a[n-1] s^(n-1) + ... with numerator
   * b[0..n-1] + d s^n. */
  double *num = deco_alloc(ctx, (size_t)order + 1, sizeof *num);
  double *den = deco_alloc(ctx, (size_t)order + 1, sizeof *den);
  double err = NAN;
  if (num && den) {
    for (int k = 0; k < order; k++) {
      den[k] = a[k];
      num[k] = bn[k] + dd * a[k];
    }
    den[order] = 1.0;
    num[order] = dd;
    if (deco_analysis_delay_error(ctx, num, order, den, order, rn, rnd, rd, rdd, T, t_end, &err)) {
      *why = "not computed: the step responses could not be evaluated";
      deco_ctx_forget_error(ctx);
      err = NAN;
    }
  } else {
    deco_ctx_forget_error(ctx);
    *why = "not computed: out of memory";
  }
  deco_free(num);
  deco_free(den);
  return err;
}

void cli_delay_errors(deco_ctx *ctx, const deco_model *m, double t_end, cli_delay_error *errs) {
  for (int b = 0; b < deco_model_nblocks(m); b++) {
    int n = 0;
    deco_model_block_delays(m, b, &n);
    if (n > 0)
      errs[b].err = block_error(ctx, m, b, t_end, &errs[b].why);
  }
}

void cli_print_check_delays(FILE *out, const deco_model *m, double t_end,
                            const cli_delay_error *errs) {
  int any = 0;
  for (int b = 0; b < deco_model_nblocks(m); b++) {
    int n = 0;
    const deco_model_delay *d = deco_model_block_delays(m, b, &n);
    if (n == 0)
      continue;
    if (!any)
      fprintf(out, "\ndead times (Pad\u00e9 approximants)\n");
    any = 1;
    for (int i = 0; i < n; i++) {
      fprintf(out, "  %s  %.15g s, Pad\u00e9 order %d", deco_model_block_name(m, b), d[i].T,
              d[i].order);
      if (i + 1 < n)
        fputc('\n', out);
    }
    double e = errs[b].err;
    if (isfinite(e))
      fprintf(out, ": step error against the true delay %.3g over [0, %g] s%s\n", e, t_end,
              n > 1 ? " (the block's delays together)" : "");
    else
      fprintf(out, ": step error -  (%s)\n", errs[b].why ? errs[b].why : "not computed");
  }
}

json_t *cli_delays_json(const deco_model *m, const cli_delay_error *errs) {
  json_t *arr = json_array();
  int ok = arr != NULL;
  for (int b = 0; ok && m && b < deco_model_nblocks(m); b++) {
    int n = 0;
    const deco_model_delay *d = deco_model_block_delays(m, b, &n);
    for (int i = 0; ok && i < n; i++) {
      json_t *o = json_object();
      append(arr, o, &ok);
      if (!ok)
        break;
      put(o, "block", json_string(deco_model_block_name(m, b)), &ok);
      put(o, "dead_time_s", real_or_null(d[i].T), &ok);
      put(o, "pade_order", json_integer(d[i].order), &ok);
      if (errs) {
        put(o, "step_error", real_or_null(errs[b].err), &ok);
        put(o, "step_error_note", errs[b].why ? json_string(errs[b].why) : json_null(), &ok);
      }
    }
  }
  if (!ok) {
    json_decref(arr);
    return NULL;
  }
  return arr;
}
