/* `decosim study`: the error against step of each method, its fitted order
 * and the largest step meeting a target accuracy (DESIGN section 4; the
 * numerics are src/experiment/study.c).
 *
 * Loading follows run.c and check.c (cli/load.h: same errors, exit 2 for bad
 * input); a failure of the study itself (memory, LAPACK) exits 1.  A method
 * whose runs diverge is not a failure: its points have a null error.
 *
 * Both precisions are studied unless --precision (or precision = in the
 * model) names one: the double table first, then the single one. */
#include "cli.h"
#include "diag.h"
#include "json_util.h"
#include "load.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <string.h>

#include "decosim/integrate.h"

typedef struct study_state {
  const cli_study_opts *o;
  deco_ctx *ctx;
  cli_model mf;
  deco_system *sys;
  deco_study *study;
  double target;
  int nmethods;
  const char *names[CLI_STUDY_MAX_METHODS];
  int nprec;
  int prec[2]; /* enum deco_precision, in table order */
  deco_study_entry entries[2][CLI_STUDY_MAX_METHODS];
  cli_outputs outs;
  deco_outfile *json_out; /* --json, borrowed from outs */
  int running;            /* the study's runs have started (exit codes) */
} study_state;

/* Through the one exit mapping (cli_exit_status). */
static int report(study_state *c, int about_model) {
  if (!cli_signal_caught() && deco_ctx_status(c->ctx) != DECO_EINTERRUPT)
    cli_model_report(&c->mf, about_model);
  return cli_exit_status(deco_ctx_status(c->ctx), c->running);
}

/* Flags over the model's simulate line, then the defaults and checks. */
static int settings(study_state *c) {
  deco_settings *s = &c->mf.settings;
  const deco_settings *f = &c->o->over;
  static const int keys[] = {DECO_KEY_T_END, DECO_KEY_DT_OUT, DECO_KEY_TARGET,
                             DECO_KEY_PRECISION};
  for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
    int k = keys[i];
    if (!((f->given >> k) & 1u)) continue;
    if (k == DECO_KEY_T_END) s->t_end = f->t_end;
    if (k == DECO_KEY_DT_OUT) s->dt_out = f->dt_out;
    if (k == DECO_KEY_TARGET) s->target = f->target;
    if (k == DECO_KEY_PRECISION) memcpy(s->precision, f->precision, sizeof s->precision);
    s->given |= 1u << k;
    s->loc[k] = DECO_NOLOC;
  }
  if (deco_settings_resolve(c->ctx, s) != DECO_OK) {
    if (deco_ctx_loc(c->ctx).file) return report(c, 1);
    cli_model_warnings(&c->mf);
    return cli_usage_error("%s", deco_ctx_message(c->ctx));
  }
  /* The study measures each method's own error against its step. */
  if (strcmp(s->coupling, "jacobi") == 0)
    deco_ctx_warn(c->ctx, s->loc[DECO_KEY_COUPLING],
                  "study measures the methods with coupling = stage; the model's coupling = "
                  "jacobi is not studied (its error is the 'coupling error' of 'decosim run')");
  c->target = (s->given & (1u << DECO_KEY_TARGET)) ? s->target : DECO_STUDY_DEFAULT_TARGET;
  if (s->given & (1u << DECO_KEY_PRECISION)) {
    c->nprec = 1;
    c->prec[0] = strcmp(s->precision, "single") == 0 ? DECO_PRECISION_SINGLE
                                                     : DECO_PRECISION_DOUBLE;
  } else {
    c->nprec = 2;
    c->prec[0] = DECO_PRECISION_DOUBLE;
    c->prec[1] = DECO_PRECISION_SINGLE;
  }
  if (c->o->nmethods > 0) {
    c->nmethods = c->o->nmethods;
    memcpy(c->names, c->o->methods, sizeof c->names);
  } else {
    c->nmethods = deco_study_methods(c->names, CLI_STUDY_MAX_METHODS);
  }
  return CLI_OK;
}

static int open_json(study_state *c) {
  return cli_outputs_create(&c->outs, c->ctx);
}

static int analyse(study_state *c) {
  if (!(c->sys = deco_system_assemble(c->ctx, c->mf.model))) return report(c, 1);
  cli_model_warnings(&c->mf);
  c->running = 1;
  deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  if (!(c->study = deco_study_alloc(c->ctx, c->sys, c->mf.env, &c->mf.settings)))
    return report(c, 0);
  for (int q = 0; q < c->nprec; q++) {
    deco_study_set_precision(c->study, c->prec[q]);
    for (int i = 0; i < c->nmethods; i++)
      if (deco_study_method(c->ctx, c->study, c->names[i], c->target, DECO_STUDY_FULL,
                            &c->entries[q][i]) != DECO_OK)
        return report(c, 0);
  }
  return CLI_OK;
}

/* ---- The tables ---- */

static void fmt(char *buf, size_t size, const char *f, double v) {
  if (isfinite(v)) snprintf(buf, size, f, v);
  else snprintf(buf, size, "-");
}

static void print_step(FILE *out, const deco_study_entry *e) {
  char b[40];
  if (!e->found) {
    fprintf(out, "  %-14s", "not met");
    return;
  }
  fmt(b, sizeof b, "%.6g", e->step_for_target);
  if (e->limited_by_dt_out) fprintf(out, "  >= %-11s", b);
  else fprintf(out, "  %-14s", b);
}

static const char *prec_name(int p) { return p == DECO_PRECISION_SINGLE ? "single" : "double"; }

static void print_table(FILE *out, const study_state *c, int q) {
  char a[40], b[40];
  fprintf(out, "precision  %s\n", prec_name(c->prec[q]));
  fprintf(out, "%-15s  %-13s  %-14s  %-13s  %s\n", "method", "order (theory)", "step for target",
          "error there", "stable step");
  for (int i = 0; i < c->nmethods; i++) {
    const deco_study_entry *e = &c->entries[q][i];
    fmt(a, sizeof a, "%.3f", e->order);
    fprintf(out, "%-15s  %6s (%d)    ", e->method, a, e->theory_order);
    print_step(out, e);
    fmt(a, sizeof a, "%.3g", e->found ? e->error_at_step : NAN);
    if (isinf(e->stable_step)) snprintf(b, sizeof b, "no limit");
    else fmt(b, sizeof b, "%.6g", e->stable_step);
    fprintf(out, "   %-13s  %s\n", a, b);
  }
}

static void print_tables(FILE *out, const study_state *c) {
  const deco_settings *s = &c->mf.settings;
  char a[40];
  fprintf(out, "model      %s\n", c->o->model);
  cli_print_sets(out, &c->o->sets);
  fprintf(out, "t_end      %.10g\ndt_out     %.10g (the largest step tested)\n", s->t_end,
          s->dt_out);
  fprintf(out, "target     %g (max rel error, worst output)\n", c->target);
  fprintf(out, "reference  exact (computed once, in double)\n");
  for (int q = 0; q < c->nprec; q++) {
    fputc('\n', out);
    print_table(out, c, q);
  }
  for (int q = 0; q < c->nprec; q++)
  for (int i = 0; i < c->nmethods; i++) {
    const deco_study_entry *e = &c->entries[q][i];
    fprintf(out, "\n%s, %s: h, max rel error (* in the order fit)\n", e->method,
            prec_name(e->precision));
    for (int k = 0; k < e->npoints; k++) {
      const deco_study_point *pt = &e->points[k];
      fmt(a, sizeof a, "%.6e", pt->max_rel_error);
      fprintf(out, "  %-14.6g %-14s%s\n", pt->h, isfinite(pt->max_rel_error) ? a : "diverged",
              pt->in_fit ? " *" : "");
    }
  }
}

/* ---- JSON (DESIGN section 4, plus the fields named in docs/accuracy.md) ---- */

static json_t *entry_object(const deco_study_entry *e, int *ok) {
  json_t *o = json_object(), *pts = json_array();
  if (!o || !pts) {
    json_decref(o);
    json_decref(pts);
    *ok = 0;
    return NULL;
  }
  put(o, "method", json_string(e->method), ok);
  put(o, "precision", json_string(prec_name(e->precision)), ok);
  put(o, "order", real_or_null(e->order), ok);
  put(o, "theory_order", json_integer(e->theory_order), ok);
  put(o, "step_for_target", real_or_null(e->found ? e->step_for_target : NAN), ok);
  put(o, "limited_by_dt_out", json_boolean(e->found && e->limited_by_dt_out), ok);
  put(o, "error_at_step", real_or_null(e->found ? e->error_at_step : NAN), ok);
  put(o, "stable_step", real_or_null(e->stable_step), ok);
  put(o, "runs", json_integer(e->nruns), ok);
  for (int k = 0; k < e->npoints; k++) {
    json_t *p = json_object();
    if (!p || json_array_append_new(pts, p) != 0) {
      *ok = 0;
      break;
    }
    put(p, "h", json_real(e->points[k].h), ok);
    put(p, "max_rel_error", real_or_null(e->points[k].max_rel_error), ok);
    put(p, "in_fit", json_boolean(e->points[k].in_fit), ok);
  }
  put(o, "points", pts, ok);
  return o;
}

static int json_doc(FILE *f, const void *arg) {
  const study_state *c = arg;
  json_t *root = json_object(), *arr = json_array();
  int ok = root && arr;
  if (ok) {
    put(root, "model", json_string(c->o->model), &ok);
    put(root, "set", cli_sets_json(&c->o->sets), &ok);
    put(root, "t_end", json_real(c->mf.settings.t_end), &ok);
    put(root, "dt_out", json_real(c->mf.settings.dt_out), &ok);
    put(root, "target", json_real(c->target), &ok);
    for (int q = 0; q < c->nprec; q++)
      for (int i = 0; i < c->nmethods && ok; i++) {
        json_t *e = entry_object(&c->entries[q][i], &ok);
        if (e && json_array_append_new(arr, e) != 0) ok = 0;
      }
    put(root, "methods", arr, &ok);
    arr = NULL;
  }
  int rc = !ok || cli_json_dump(root, f) != 0 ? -1 : 0;
  json_decref(root);
  json_decref(arr);
  return rc;
}

static int write_json(study_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(c->ctx, c->json_out, json_doc, c);
}

static int present(study_state *c) {
  cli_model_warnings(&c->mf);
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet) print_tables(out, c);
  return write_json(c);
}

int cli_study(int argc, char **argv) {
  cli_study_opts o;
  int rc = cli_parse_study(argc, argv, &o);
  if (rc != CLI_CONTINUE) return rc;
  study_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  /* As run and check: the output planned before anything is read, checked
   * against every input, created before the work. */
  rc = cli_outputs_plan(&c.outs, c.ctx, o.json, "--json", DECO_OUTFILE_WHOLE, &c.json_out);
  if (rc == CLI_OK) {
    deco_ctx_set_phase(c.ctx, DECO_PHASE_READING);
    rc = cli_model_read(&c.mf, c.ctx, o.model);
  }
  if (rc == CLI_OK) rc = cli_outputs_check_inputs(&c.outs, c.ctx);
  c.mf.sets = &o.sets;
  if (rc == CLI_OK) rc = cli_model_load(&c.mf);
  if (rc == CLI_OK) rc = cli_outputs_check_inputs(&c.outs, c.ctx);
  if (rc == CLI_OK) rc = settings(&c);
  if (rc == CLI_OK) rc = open_json(&c);
  if (rc == CLI_OK) rc = analyse(&c);
  if (rc == CLI_OK) rc = present(&c);
  if (cli_signal_caught()) rc = CLI_INTERRUPT;
  cli_outputs_free(&c.outs);
  deco_study_free(c.study);
  deco_system_free(c.sys);
  cli_model_clear(&c.mf);
  deco_ctx_free(c.ctx);
  return rc;
}
