/* `decosim check`: read the model, assemble it, analyse it, print.
 *
 * The analysis (DESIGN sections 4 and 5): the poles (eigenvalues of A) with
 * their error bounds, whether they are accurate, and the stability they
 * give, the zeros and poles of each transfer function, the largest stable
 * step of each method, the DC gain from each input to each
 * output, and the step metrics of each output driven by step inputs over
 * [0, t_end].  Above the dense limit the poles are the extreme ones (largest
 * magnitude and rightmost) by ARPACK (deco_analysis_poles_extreme), and the
 * stability and the stable steps are estimated from them: a pole that is
 * neither may limit a method's step more (the chain benchmark: rk4's limit is
 * set by the fast pole nearest the axis, 1 % below the estimate).
 *
 * Loading follows run.c (same errors, same exit status: 2 for bad input);
 * a failure of the analysis itself (memory, LAPACK) exits 1. */
#include "cli.h"
#include "diag.h"
#include "load.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/partition.h"
#include "decosim/integrate.h"

#define MAX_METHODS 16
#define POLES_SHOWN 40
/* Extreme poles asked of ARPACK per set (largest magnitude, rightmost). */
#define EXTREME_NEV 8

/* The zeros and poles of one tf or zpk block. */
typedef struct block_roots {
  int block, nz, np;
  deco_root *z, *p;
} block_roots;

typedef struct check_state {
  const cli_check_opts *o;
  deco_ctx *ctx;
  cli_model mf; /* the model file and what was built from it */
  deco_system *sys;
  size_t n;
  int p, m;
  int dense;        /* the poles are all of them, by LAPACK */
  int extreme;      /* the poles are the extreme ones, by ARPACK */
  int complete;     /* ARPACK converged fully (1 for dense) */
  deco_root *poles; /* npoles: n (dense) or at most 2 EXTREME_NEV + 2 */
  double *err;      /* npoles, in the poles' allocation: bounds (dense), residuals (ARPACK) */
  size_t npoles;
  int accurate;     /* every bound within 1e-6 of its pole (dense only) */
  double anorm;     /* ||A||_F, the scale of that test */
  int stability;
  int nmethods;
  const deco_stepper_type *const *methods;
  double steps[MAX_METHODS];
  block_roots *blocks;
  int nblocks;
  double *G;            /* p * m */
  int *note;            /* p * m */
  double t_end;         /* 0: none given */
  deco_step_info *info; /* p, or NULL without t_end */
  cli_outputs outs;
  deco_outfile *json_out; /* --json, borrowed from outs */
  int running;            /* the analysis has started (exit codes) */
  /* The subsystems (deco_partition) and the eigenvalues of each one's own
   * diagonal block of A, without the coupling: NULL poles above the dense
   * limit. */
  int nsub;
  char **sub_name;
  size_t *sub_states;
  deco_root **sub_poles;
} check_state;


static void print_warnings(check_state *c) {
  cli_model_warnings(&c->mf);
}

static int report(check_state *c, int about_model) {
  cli_model_report(&c->mf, about_model);
  return cli_exit_status(deco_ctx_status(c->ctx), c->running);
}

/* ---- Loading ---- */

/* The JSON output is planned first (a directory is refused before anything
 * is read), checked against every input the model reads, and created before
 * the analysis. */
static int plan_json(check_state *c) {
  return cli_outputs_plan(&c->outs, c->ctx, c->o->json, "--json", DECO_OUTFILE_WHOLE,
                          &c->json_out);
}

static int read_model(check_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&c->mf, c->ctx, c->o->model);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static int load(check_state *c) {
  int rc = cli_model_load(&c->mf);
  if (rc == CLI_OK)
    rc = cli_outputs_check_inputs(&c->outs, c->ctx);
  if (rc != CLI_OK)
    return rc;
  const deco_settings *s = &c->mf.settings;
  c->t_end = c->o->has_t_end                   ? c->o->t_end
             : (s->given & (1u << DECO_KEY_T_END)) ? s->t_end
                                                   : 0.0;
  if (!(c->sys = deco_system_assemble(c->ctx, c->mf.model))) {
    cli_model_report(&c->mf, 1);
    return cli_exit_status(deco_ctx_status(c->ctx), c->running);
  }
  print_warnings(c);
  return CLI_OK;
}

static int open_json(check_state *c) {
  int rc = cli_outputs_create(&c->outs, c->ctx);
  if (rc == CLI_OK) {
    c->running = 1;
    deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  }
  return rc;
}

/* ---- The analysis ---- */

static int analyse_poles(check_state *c) {
  c->methods = deco_stepper_types(&c->nmethods);
  if (c->nmethods > MAX_METHODS)
    c->nmethods = MAX_METHODS;
  int rc;
  /* The error estimates share the poles' allocation (one free). */
  size_t room = (c->n > DECO_DENSE_MAX ? 2 * EXTREME_NEV + 2 : c->n) + 1;
  c->poles = deco_alloc(c->ctx, room, sizeof *c->poles + sizeof *c->err);
  if (!c->poles)
    return DECO_ENOMEM;
  c->err = (double *)(c->poles + room);
  if (c->n > DECO_DENSE_MAX) {
    rc = deco_analysis_poles_extreme_residuals(c->ctx, c->sys, EXTREME_NEV, c->poles, c->err,
                                               &c->npoles, &c->complete);
    if (rc != DECO_OK)
      return rc;
    c->extreme = 1;
    /* A residual is a backward error: no bound to decide by. */
    c->stability = deco_analysis_stability(c->poles, c->npoles);
  } else {
    rc = deco_analysis_poles_bounded(c->ctx, c->sys, c->poles, c->err, &c->anorm);
    if (rc != DECO_OK)
      return rc;
    c->dense = c->complete = 1;
    c->npoles = c->n;
    c->accurate = deco_analysis_poles_accurate(c->poles, c->err, c->npoles, c->anorm);
    c->stability = deco_analysis_stability_bounded(c->poles, c->err, c->npoles);
  }
  for (int k = 0; k < c->nmethods; k++) {
    rc = deco_stepper_type_stable_step(c->ctx, c->methods[k], c->poles, c->npoles, &c->steps[k]);
    if (rc == DECO_EUNSUPPORTED)
      c->steps[k] = NAN;
    else if (rc != DECO_OK)
      return rc;
  }
  return DECO_OK;
}

static int analyse_blocks(check_state *c) {
  int nb = deco_model_nblocks(c->mf.model);
  c->blocks = deco_alloc(c->ctx, (size_t)nb + 1, sizeof *c->blocks);
  if (!c->blocks)
    return DECO_ENOMEM;
  for (int b = 0; b < nb; b++) {
    int kind = deco_model_block_kind(c->mf.model, b);
    if (kind != DECO_BLOCK_TF && kind != DECO_BLOCK_ZPK)
      continue;
    block_roots *br = &c->blocks[c->nblocks++];
    size_t k = (size_t)deco_model_block_nstates(c->mf.model, b) + 1;
    br->block = b;
    br->z = deco_alloc(c->ctx, k, sizeof *br->z);
    br->p = deco_alloc(c->ctx, k, sizeof *br->p);
    if (!br->z || !br->p)
      return DECO_ENOMEM;
    int rc = deco_analysis_block_roots(c->ctx, c->mf.model, b, br->z, &br->nz, br->p, &br->np);
    if (rc != DECO_OK)
      return rc;
  }
  return DECO_OK;
}

/* Each subsystem's own poles: the eigenvalues of its diagonal block of A
 * (in the renumbered system when a block is split). */
static int analyse_subsystems(check_state *c) {
  deco_partition *part = deco_partition_build(c->ctx, c->sys, 1);
  if (!part)
    return deco_ctx_status(c->ctx);
  deco_system *ps = deco_partition_system(c->ctx, part, c->sys);
  int rc = ps ? DECO_OK : deco_ctx_status(c->ctx);
  int nsub = deco_partition_nsub(part);
  size_t ns = nsub > 0 ? (size_t)nsub : 1;
  c->sub_name = deco_alloc(c->ctx, ns, sizeof *c->sub_name);
  c->sub_states = deco_alloc(c->ctx, ns, sizeof *c->sub_states);
  c->sub_poles = deco_alloc(c->ctx, ns, sizeof *c->sub_poles);
  if (rc == DECO_OK && (!c->sub_name || !c->sub_states || !c->sub_poles))
    rc = DECO_ENOMEM;
  if (rc == DECO_OK)
    c->nsub = nsub;
  deco_csr A = ps ? deco_system_A(ps) : (deco_csr){0};
  for (int i = 0; rc == DECO_OK && i < nsub; i++) {
    const char *name = deco_partition_sub_name(part, i);
    size_t len = strlen(name), first = deco_partition_sub_first(part, i);
    size_t cnt = deco_partition_sub_count(part, i);
    c->sub_name[i] = deco_alloc(c->ctx, len + 1, 1);
    if (!c->sub_name[i]) {
      rc = DECO_ENOMEM;
      break;
    }
    memcpy(c->sub_name[i], name, len + 1);
    c->sub_states[i] = cnt;
    if (cnt == 0 || cnt > DECO_DENSE_MAX)
      continue;
    double *a = deco_alloc(c->ctx, cnt * cnt, sizeof *a);
    c->sub_poles[i] = deco_alloc(c->ctx, cnt, sizeof **c->sub_poles);
    if (!a || !c->sub_poles[i]) {
      deco_free(a);
      rc = DECO_ENOMEM;
      break;
    }
    for (size_t r = 0; r < cnt; r++)
      for (size_t k = A.rowptr[first + r]; k < A.rowptr[first + r + 1]; k++) {
        size_t j = (size_t)A.col[k];
        if (j >= first && j < first + cnt)
          a[(j - first) * cnt + r] = A.val[k];
      }
    rc = deco_analysis_eig(c->ctx, (int)cnt, a, c->sub_poles[i]);
    deco_free(a);
  }
  deco_system_free(ps);
  deco_partition_free(part);
  return rc;
}

static int analyse(check_state *c) {
  c->n = deco_system_nstates(c->sys);
  c->p = deco_system_noutputs(c->sys);
  c->m = deco_system_ninputs(c->sys);
  size_t pm = (size_t)c->p * (size_t)c->m + 1;
  int rc = analyse_poles(c);
  if (rc == DECO_OK)
    rc = analyse_blocks(c);
  if (rc == DECO_OK)
    rc = analyse_subsystems(c);
  if (rc == DECO_OK) {
    c->G = deco_alloc(c->ctx, pm, sizeof *c->G);
    c->note = deco_alloc(c->ctx, pm, sizeof *c->note);
    rc = c->G && c->note ? deco_analysis_dc_gain(c->ctx, c->sys, c->G, c->note) : DECO_ENOMEM;
  }
  if (rc == DECO_OK && c->t_end > 0.0) {
    c->info = deco_alloc(c->ctx, (size_t)c->p + 1, sizeof *c->info);
    rc = c->info ? deco_analysis_step_info(c->ctx, c->sys, c->mf.env, c->t_end, c->info) : DECO_ENOMEM;
  }
  if (rc != DECO_OK)
    return report(c, 0);
  print_warnings(c);
  return CLI_OK;
}

/* The note of output i: the strongest over its inputs. */
static int output_note(const check_state *c, int i) {
  int best = DECO_DC_OK;
  for (int j = 0; j < c->m; j++)
    if (c->note[(size_t)i * c->m + j] > best)
      best = c->note[(size_t)i * c->m + j];
  return best;
}

/* ---- The human tables ---- */

static void fmt(char *buf, size_t size, double v) {
  if (isfinite(v))
    snprintf(buf, size, "%.6g", v);
  else
    snprintf(buf, size, "-");
}

/* "a", "a + bj" or "a +- bj" for a conjugate pair (im > 0). */
static void fmt_root(char *buf, size_t size, deco_root r, int pair) {
  if (r.im == 0.0)
    snprintf(buf, size, "%.6g", r.re);
  else if (pair)
    snprintf(buf, size, "%.6g +- %.6gj", r.re, fabs(r.im));
  else
    snprintf(buf, size, "%.6g %c %.6gj", r.re, r.im < 0 ? '-' : '+', fabs(r.im));
}

/* Roots as a list: pairs once, repeated roots with their multiplicity. */
static void print_roots(FILE *out, const deco_root *r, size_t n, size_t limit, const char *sep) {
  double tol = 1e-9 * (1.0 + sqrt(deco_analysis_axis_tol(r, n) / DECO_AXIS_RTOL));
  size_t shown = 0;
  for (size_t a = 0; a < n; a++) {
    if (r[a].im < 0.0)
      continue;
    int mult = 0, dup = 0;
    for (size_t b = 0; b < n; b++)
      if (fabs(r[b].re - r[a].re) <= tol && fabs(r[b].im - r[a].im) <= tol) {
        if (b < a)
          dup = 1;
        mult++;
      }
    if (dup)
      continue;
    if (shown == limit) {
      fprintf(out, "%s... (more in --json)", sep);
      return;
    }
    char buf[96];
    fmt_root(buf, sizeof buf, r[a], r[a].im > 0.0);
    fprintf(out, "%s%s", shown ? sep : "", buf);
    if (mult > 1)
      fprintf(out, " (x%d)", mult);
    shown++;
  }
  if (!shown)
    fputs("none", out);
}

/* Which dense poles are known only loosely, in words (nothing when all are
 * accurate). */
static void print_accuracy(FILE *out, const check_state *c) {
  if (!c->dense || c->accurate)
    return;
  size_t loose = 0;
  double worst = 0.0;
  for (size_t i = 0; i < c->npoles; i++)
    if (!deco_analysis_poles_accurate(&c->poles[i], &c->err[i], 1, c->anorm)) {
      loose++;
      worst = isnan(c->err[i]) || c->err[i] > worst ? c->err[i] : worst;
    }
  fprintf(out,
          "accuracy   %zu of the %zu poles are not accurate: their error bounds exceed 1e-6 of "
          "their size (the largest %.2g); \"bound\" in --json gives each\n",
          loose, c->npoles, worst);
}

static void print_poles(FILE *out, const check_state *c) {
  fprintf(out, "model      %s\n", c->o->model);
  fprintf(out, "states     %zu\n", c->n);
  if (c->extreme) {
    if (c->npoles)
      fprintf(out, "stability  %s (from the rightmost poles found)\n",
              deco_analysis_stability_name(c->stability));
    else
      fputs("stability  unknown (no extreme pole converged)\n", out);
    fprintf(out, "poles      (extreme, by ARPACK: %zu of %zu%s)\n           ", c->npoles, c->n,
            c->complete ? "" : "; not fully converged, accurate to a few digits");
  } else if (c->stability == DECO_UNDETERMINED) {
    fputs("stability  undetermined (a pole's error bound does not tell on which side of the "
          "imaginary axis it lies)\npoles      ",
          out);
  } else {
    fprintf(out, "stability  %s\n", deco_analysis_stability_name(c->stability));
    fputs("poles      ", out);
  }
  print_roots(out, c->poles, c->npoles, POLES_SHOWN, "\n           ");
  fputc('\n', out);
  print_accuracy(out, c);
}

static void print_blocks(FILE *out, const check_state *c) {
  if (!c->nblocks)
    return;
  fputs("\nblock zeros and poles\n", out);
  for (int k = 0; k < c->nblocks; k++) {
    const block_roots *b = &c->blocks[k];
    fprintf(out, "  %s\n    zeros  ", deco_model_block_name(c->mf.model, b->block));
    print_roots(out, b->z, (size_t)b->nz, POLES_SHOWN, ", ");
    fputs("\n    poles  ", out);
    print_roots(out, b->p, (size_t)b->np, POLES_SHOWN, ", ");
    fputc('\n', out);
  }
}

static void print_steps(FILE *out, const check_state *c) {
  if (c->extreme && !c->npoles)
    return;
  fputs(c->extreme ? "\nlargest stable step (estimated from the extreme poles)\n"
                   : "\nlargest stable step\n",
        out);
  for (int k = 0; k < c->nmethods; k++) {
    double h = c->steps[k];
    const char *name = deco_stepper_type_name(c->methods[k]);
    if (isnan(h))
      fprintf(out, "  %-15s unknown\n", name);
    else if (isinf(h))
      fprintf(out, "  %-15s no limit\n", name);
    else if (h == 0.0)
      fprintf(out, "  %-15s 0 (no positive step is stable)\n", name);
    else
      fprintf(out, "  %-15s %.6g s\n", name, h);
  }
}

static size_t name_width(const check_state *c, const char *head) {
  size_t w = strlen(head);
  for (int i = 0; i < c->p; i++)
    if (strlen(deco_system_output_name(c->sys, i)) > w)
      w = strlen(deco_system_output_name(c->sys, i));
  return w;
}

static void print_gains(FILE *out, const check_state *c) {
  if (c->p == 0 || c->m == 0)
    return;
  int w = (int)name_width(c, "DC gain");
  fprintf(out, "\n%-*s", w, "DC gain");
  for (int j = 0; j < c->m; j++)
    fprintf(out, "  %12s", deco_system_input_name(c->sys, j));
  fputc('\n', out);
  for (int i = 0; i < c->p; i++) {
    fprintf(out, "%-*s", w, deco_system_output_name(c->sys, i));
    for (int j = 0; j < c->m; j++) {
      char buf[32];
      fmt(buf, sizeof buf, c->G[(size_t)i * c->m + j]);
      fprintf(out, "  %12s", buf);
    }
    const char *t = deco_analysis_dc_note_text(output_note(c, i));
    fprintf(out, t ? "  (%s)\n" : "\n", t);
  }
}

static void print_step_info(FILE *out, const check_state *c) {
  if (c->p == 0)
    return;
  if (!c->info) {
    fputs("\nstep response: no t_end (give --t-end or simulate t_end = ...)\n", out);
    return;
  }
  static const char *const head[6] = {"steady state", "rise time", "settling time",
                                      "overshoot %",  "peak",      "peak time"};
  int w = (int)name_width(c, "output");
  fprintf(out, "\nstep response over [0, %.6g] s\n%-*s", c->t_end, w, "output");
  for (int k = 0; k < 6; k++)
    fprintf(out, "  %13s", head[k]);
  fputc('\n', out);
  for (int i = 0; i < c->p; i++) {
    const deco_step_info *s = &c->info[i];
    fprintf(out, "%-*s", w, deco_system_output_name(c->sys, i));
    if (!s->available) {
      fprintf(out, "  (%s)\n", s->why ? s->why : "not available");
      continue;
    }
    double v[6] = {s->steady_state,  s->rise_time, s->settling_time,
                   s->overshoot_pct, s->peak,      s->peak_time};
    for (int k = 0; k < 6; k++) {
      char buf[32];
      fmt(buf, sizeof buf, v[k]);
      fprintf(out, "  %13s", buf);
    }
    fputc('\n', out);
  }
}

/* ---- JSON (DESIGN section 4) ---- */

static json_t *real_or_null(double v) {
  return isfinite(v) ? json_real(v) : json_null();
}

static void put(json_t *obj, const char *key, json_t *value, int *ok) {
  if (!value || json_object_set_new(obj, key, value) != 0)
    *ok = 0;
}

static void append(json_t *arr, json_t *value, int *ok) {
  if (!value || json_array_append_new(arr, value) != 0)
    *ok = 0;
}

/* Roots as {"re", "im"}, and err[a] under key beside each when err is not
 * NULL (a bound or a residual; null when not finite). */
static json_t *roots_array(const deco_root *r, size_t n, const double *err, const char *key,
                           int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (size_t a = 0; arr && a < n; a++) {
    json_t *o = json_object();
    if (o) {
      put(o, "re", json_real(r[a].re), ok);
      put(o, "im", json_real(r[a].im), ok);
      if (err)
        put(o, key, real_or_null(err[a]), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *blocks_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int k = 0; arr && k < c->nblocks; k++) {
    const block_roots *b = &c->blocks[k];
    json_t *o = json_object();
    if (o) {
      put(o, "name", json_string(deco_model_block_name(c->mf.model, b->block)), ok);
      put(o, "zeros", roots_array(b->z, (size_t)b->nz, NULL, NULL, ok), ok);
      put(o, "poles", roots_array(b->p, (size_t)b->np, NULL, NULL, ok), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *steps_object(const check_state *c, int *ok) {
  if (c->extreme && !c->npoles)
    return json_null();
  json_t *o = json_object();
  if (!o)
    *ok = 0;
  for (int k = 0; o && k < c->nmethods; k++)
    put(o, deco_stepper_type_name(c->methods[k]), real_or_null(c->steps[k]), ok);
  return o;
}

static json_t *step_info_object(const deco_step_info *s, int *ok) {
  if (!s || !s->available)
    return json_null();
  json_t *o = json_object();
  if (!o) {
    *ok = 0;
    return NULL;
  }
  put(o, "steady_state", real_or_null(s->steady_state), ok);
  put(o, "rise_time", real_or_null(s->rise_time), ok);
  put(o, "settling_time", real_or_null(s->settling_time), ok);
  put(o, "overshoot_pct", real_or_null(s->overshoot_pct), ok);
  put(o, "peak", real_or_null(s->peak), ok);
  put(o, "peak_time", real_or_null(s->peak_time), ok);
  return o;
}

static json_t *outputs_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < c->p; i++) {
    json_t *o = json_object(), *g = json_object();
    if (!o || !g) {
      json_decref(o);
      json_decref(g);
      *ok = 0;
      break;
    }
    put(o, "name", json_string(deco_system_output_name(c->sys, i)), ok);
    for (int j = 0; j < c->m; j++)
      put(g, deco_system_input_name(c->sys, j), real_or_null(c->G[(size_t)i * c->m + j]), ok);
    put(o, "dc_gain", g, ok);
    const char *t = deco_analysis_dc_note_text(output_note(c, i));
    put(o, "dc_gain_note", t ? json_string(t) : json_null(), ok);
    put(o, "step_info", step_info_object(c->info ? &c->info[i] : NULL, ok), ok);
    append(arr, o, ok);
  }
  return arr;
}

static json_t *subsystems_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < c->nsub; i++) {
    json_t *o = json_object();
    if (o) {
      put(o, "index", json_integer(i + 1), ok);
      put(o, "name", json_string(c->sub_name[i]), ok);
      put(o, "states", json_integer((json_int_t)c->sub_states[i]), ok);
      put(o, "poles",
          c->sub_poles[i] ? roots_array(c->sub_poles[i], c->sub_states[i], NULL, NULL, ok)
                          : json_null(),
          ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *check_object(const check_state *c) {
  json_t *o = json_object();
  int ok = o != NULL;
  if (!ok)
    return NULL;
  int known = c->dense || c->npoles > 0;
  put(o, "poles", roots_array(c->poles, c->npoles, c->err, c->dense ? "bound" : "residual", &ok),
      &ok);
  put(o, "poles_complete", json_boolean(c->complete), &ok);
  put(o, "poles_method", json_string(c->dense ? "dense" : "arpack"), &ok);
  put(o, "poles_accurate", c->dense ? json_boolean(c->accurate) : json_null(), &ok);
  const char *why = !c->dense ? "Ritz values from ARPACK: each residual is a backward error (the "
                                "value is an eigenvalue of a matrix that close to A), not a bound "
                                "on its error"
                    : !c->accurate ? "some poles have error bounds above 1e-6 of their size"
                                   : NULL;
  put(o, "poles_accurate_note", why ? json_string(why) : json_null(), &ok);
  put(o, "stability", known ? json_string(deco_analysis_stability_name(c->stability)) : json_null(),
      &ok);
  put(o, "stable", known ? json_boolean(c->stability == DECO_STABLE) : json_null(), &ok);
  put(o, "blocks", blocks_array(c, &ok), &ok);
  put(o, "subsystems", subsystems_array(c, &ok), &ok);
  put(o, "stable_step", steps_object(c, &ok), &ok);
  put(o, "outputs", outputs_array(c, &ok), &ok);
  if (!ok) {
    json_decref(o);
    return NULL;
  }
  return o;
}

static int write_json_to(FILE *f, const void *arg) {
  const check_state *c = arg;
  json_t *o = check_object(c);
  if (!o)
    return -1;
  int rc = json_dumpf(o, f, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  json_decref(o);
  return rc != 0 || fputc('\n', f) == EOF ? -1 : 0;
}

static int write_json(check_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(c->ctx, c->json_out, write_json_to, c);
}

static int present(check_state *c) {
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet) {
    print_poles(out, c);
    print_blocks(out, c);
    print_steps(out, c);
    print_gains(out, c);
    print_step_info(out, c);
  }
  return write_json(c);
}

static void cleanup(check_state *c) {
  cli_outputs_free(&c->outs);
  for (int k = 0; c->blocks && k < c->nblocks; k++) {
    deco_free(c->blocks[k].z);
    deco_free(c->blocks[k].p);
  }
  deco_free(c->blocks);
  for (int i = 0; i < c->nsub; i++) {
    deco_free(c->sub_name[i]);
    deco_free(c->sub_poles[i]);
  }
  deco_free(c->sub_name);
  deco_free(c->sub_states);
  deco_free(c->sub_poles);
  deco_free(c->poles);
  deco_free(c->G);
  deco_free(c->note);
  deco_free(c->info);
  deco_system_free(c->sys);
  cli_model_clear(&c->mf);
  deco_ctx_free(c->ctx);
}

int cli_check(int argc, char **argv) {
  cli_check_opts o;
  int rc = cli_parse_check(argc, argv, &o);
  if (rc != CLI_CONTINUE)
    return rc;
  check_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  int (*const stages[])(check_state *) = {plan_json, read_model, load, open_json, analyse,
                                          present};
  rc = CLI_OK;
  for (size_t i = 0; rc == CLI_OK && i < sizeof stages / sizeof *stages; i++) {
    rc = stages[i](&c);
    if (rc == CLI_OK && cli_signal_caught())
      rc = CLI_INTERRUPT;
  }
  cleanup(&c);
  return rc;
}
