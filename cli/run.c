/* `decosim run`: read the model, load it, apply the flags, resolve the
 * settings, assemble, create the sinks, choose the step for a target
 * accuracy (when one is given), run, print.  Each stage returns an
 * exit status; every failure is reported once, where it is found, and
 * everything built so far is freed on the way out.
 *
 * Output files are planned before the model is read and created before the
 * run starts (cli/outputs.c), so that a path that cannot be written is a
 * usage error (exit 2) found in a second, not after an hour of simulation; a
 * write that fails once the run has started is a failed run (exit 1), and its
 * temporary, cut to whole lines, is left and named. */
#include "cli.h"
#include "diag.h"
#include "load.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "decosim/analysis.h"
#include "decosim/exec.h"
#include "decosim/integrate.h"
#include "decosim/lang.h"
#include "decosim/observe.h"

typedef struct run_state {
  const cli_run_opts *o;
  deco_ctx *ctx;
  cli_model m; /* the model file and what was built from it */
  deco_system *sys;
  cli_outputs outs;
  deco_outfile *csv_out;  /* -o, borrowed from outs */
  deco_outfile *json_out; /* --json, borrowed from outs */
  deco_outfile *plot_out; /* --plot, borrowed from outs */
  /* Every sink of the run (CSV, figure, live view), in the order the
   * experiment drives them; live is the live view among them, or NULL. */
  deco_sink *sinks[CLI_MAX_SINKS];
  int nsinks;
  deco_sink *live;
  int running;            /* the work has started (exit codes) */
  deco_result *result;
  int has_target;          /* --target or `target =`: the step (and method) were chosen */
  int target_met;
  deco_study_entry choice; /* what the search found */
  int auto_method;         /* the method was chosen too */
  int large;               /* above the dense limit: planned from the extreme poles */
  double rho;              /* large: the spectral radius the taylor step came from */
  int rho_bound;           /* large: rho is the row-sum bound, not from the poles */
  int pilot;               /* large, a named method: the step came from a pilot run */
  int cheb;                /* large: chebyshev planned from the spectrum's segment */
  double pilot_error;      /* its estimated error over the pilot span */
  int mpi;                 /* under mpirun with --backend mpi or hybrid (rank 0 here) */
} run_state;

static void print_warnings(run_state *r) {
  cli_model_warnings(&r->m);
}

/* Reports the context's error (with the model line when it has a place). */
static int report(run_state *r, int about_model, int running) {
  cli_model_report(&r->m, about_model);
  return cli_exit_status(deco_ctx_status(r->ctx), running);
}

/* The outputs are planned first: a directory, a missing directory or two
 * outputs that are one file are refused before anything is read. */
static int plan_outputs(run_state *r) {
  int rc = cli_outputs_plan(&r->outs, r->ctx, r->o->output, "-o", DECO_OUTFILE_LINES,
                            &r->csv_out);
  if (rc == CLI_OK)
    rc = cli_outputs_plan(&r->outs, r->ctx, r->o->json, "--json", DECO_OUTFILE_WHOLE,
                          &r->json_out);
  if (rc == CLI_OK)
    rc = cli_outputs_plan(&r->outs, r->ctx, r->o->plot, "--plot", DECO_OUTFILE_WHOLE,
                          &r->plot_out);
  return rc;
}

static int read_model(run_state *r) {
  deco_ctx_set_phase(r->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&r->m, r->ctx, r->o->model);
  /* Under mpirun the other ranks get the bytes, or word that there are
   * none. */
  if (r->mpi) cli_mpi_share_model(&r->m.buf, &r->m.len, rc != CLI_OK);
  return rc == CLI_OK ? cli_outputs_check_inputs(&r->outs, r->ctx) : rc;
}

/* Loading reads the tables and Matrix Market files, which are inputs too. */
static int load(run_state *r) {
  r->m.sets = &r->o->sets;
  int rc = cli_model_load(&r->m);
  return rc == CLI_OK ? cli_outputs_check_inputs(&r->outs, r->ctx) : rc;
}

/* Copies one key given by a flag into the settings, marking it given at no
 * place (the command line). */
static void apply_key(deco_settings *s, const deco_settings *f, int key) {
  switch (key) {
  case DECO_KEY_T_END: s->t_end = f->t_end; break;
  case DECO_KEY_H: s->h = f->h; break;
  case DECO_KEY_DT_OUT: s->dt_out = f->dt_out; break;
  case DECO_KEY_COUPLING_STEP: s->coupling_step = f->coupling_step; break;
  case DECO_KEY_TARGET: s->target = f->target; break;
  case DECO_KEY_RTOL: s->rtol = f->rtol; break;
  case DECO_KEY_ATOL: s->atol = f->atol; break;
  case DECO_KEY_METHOD: memcpy(s->method, f->method, sizeof s->method); break;
  case DECO_KEY_PRECISION: memcpy(s->precision, f->precision, sizeof s->precision); break;
  case DECO_KEY_COUPLING: memcpy(s->coupling, f->coupling, sizeof s->coupling); break;
  case DECO_KEY_REFERENCE: memcpy(s->reference, f->reference, sizeof s->reference); break;
  default: return;
  }
  s->given |= 1u << key;
  s->loc[key] = DECO_NOLOC;
}

/* Flags over the model's simulate line, then DESIGN's defaults and checks.
 * An error at no place concerns a flag (or a key nobody gave): a usage error. */
static int settings(run_state *r) {
  const deco_settings *f = &r->o->over;
  for (int k = 0; k < DECO_NKEYS; k++)
    if ((f->given >> k) & 1u) apply_key(&r->m.settings, f, k);
  if (f->fixed_step) r->m.settings.fixed_step = 1;
  if (f->backend[0]) memcpy(r->m.settings.backend, f->backend, sizeof f->backend);
  if (f->threads) r->m.settings.threads = f->threads;
  r->m.settings.realtime = f->realtime;
  r->m.settings.realtime_skip = f->realtime_skip;
  if (deco_settings_resolve(r->ctx, &r->m.settings) == DECO_OK) {
    print_warnings(r);
    return CLI_OK;
  }
  if (deco_ctx_loc(r->ctx).file) return report(r, 1, 0);
  print_warnings(r);
  int rc = cli_exit_status(deco_ctx_status(r->ctx), 0);
  if (rc != CLI_USAGE) return report(r, 0, 0);
  return cli_usage_error("%s", deco_ctx_message(r->ctx));
}

static int assemble(run_state *r) {
  r->sys = deco_system_assemble(r->ctx, r->m.model);
  if (!r->sys) return report(r, 1, 0);
  print_warnings(r);
  return CLI_OK;
}

/* Adds s (NULL: the constructor failed, reported) to the run's sinks. */
static int add_sink(run_state *r, deco_sink *s) {
  if (!s) return report(r, 0, 0);
  r->sinks[r->nsinks++] = s;
  return CLI_OK;
}

/* The live view listens before the run (a busy port is exit 2 now, not
 * after the analysis), and says where, also with --quiet: without the
 * address the view cannot be found. */
static int create_sinks(run_state *r) {
  int rc = cli_outputs_create(&r->outs, r->ctx);
  if (rc == CLI_OK && r->csv_out)
    rc = add_sink(r, r->o->csv_exact ? deco_sink_csv_alloc_exact(r->ctx, r->csv_out)
                                     : deco_sink_csv_alloc_file(r->ctx, r->csv_out));
  if (rc == CLI_OK && r->plot_out)
    rc = add_sink(r, deco_sink_plot_alloc_file(r->ctx, r->plot_out));
  if (rc == CLI_OK && r->o->live) {
    rc = add_sink(r, deco_sink_live_alloc(r->ctx, r->o->live_addr));
    if (rc == CLI_OK) {
      r->live = r->sinks[r->nsinks - 1];
      cli_progress_clear();
      fprintf(stderr, "decosim: live view at %s\n", deco_sink_live_url(r->live));
    }
  }
  if (rc == CLI_OK) r->running = 1;
  return rc;
}

/* ---- A target accuracy (DESIGN section 4: --target) ----
 *
 * The study's search (src/experiment/study.c) on this model picks the
 * largest step dt_out / m meeting the target, for the named method or, with
 * method auto, for the cheapest method (fewest right-hand-side evaluations);
 * the run then uses it, and its own error decides whether the target was met. */

static int target_refused(const char *why) {
  return cli_usage_error("--target: %s", why);
}

/* The flags of the method of that name (0 for auto or an unknown name):
 * methods are told apart by what they are, not by their names. */
static unsigned method_flags(const char *name) {
  const deco_stepper_type *t = deco_stepper_type_lookup(name);
  return t ? deco_stepper_type_flags(t) : 0u;
}

static int is_series(const char *name) { return (method_flags(name) & DECO_STEPPER_SERIES) != 0; }
/* taylor: the series without a segment. */
static int is_taylor(const char *name) {
  unsigned f = method_flags(name);
  return (f & DECO_STEPPER_SERIES) && !(f & DECO_STEPPER_SEGMENT);
}
static int needs_segment(const char *name) {
  return (method_flags(name) & DECO_STEPPER_SEGMENT) != 0;
}

/* A model above the dense limit has no exact reference to search against:
 * method auto (or taylor) takes the taylor plan from the extreme poles
 * (deco_plan_taylor), and the run's estimate says whether it met the
 * target.  The fixed-step methods' search needs the exact reference. */
static int choose_large(run_state *r) {
  deco_settings *s = &r->m.settings;
  if (strcmp(s->reference, "exact") == 0 || strcmp(s->reference, "none") == 0)
    return target_refused("above the dense limit a target is checked against the estimate: "
                          "use reference = estimate or the default");
  r->large = 1;
  if (!r->auto_method && !is_series(s->method)) {
    /* A named fixed-step method: the pilot run with step halving. */
    double h = 0.0, e = 0.0;
    int free_steps = 0;
    if (deco_plan_pilot(r->ctx, r->sys, r->m.env, s, s->target, &h, &free_steps, &e) != DECO_OK)
      return report(r, 0, 1);
    r->pilot = 1;
    r->pilot_error = e;
    deco_study_entry *c = &r->choice;
    memset(c, 0, sizeof *c);
    snprintf(c->method, sizeof c->method, "%s", s->method);
    c->found = 1;
    c->step_for_target = h;
    c->rtol_for_target = NAN;
    c->nruns = 2;
    s->h = h;
    s->fixed_step = 1;
    s->free_steps = free_steps;
    return CLI_OK;
  }
  double h = 0.0, rtol = 0.0;
  const char *method = "taylor";
  if (!is_taylor(s->method)) {
    /* auto or chebyshev: chebyshev when the extreme poles say the spectrum
     * is oscillatory (beta h products a step against taylor's e rho h). */
    int cheb = 0;
    if (deco_plan_chebyshev(r->ctx, r->sys, r->m.env, s->t_end, s->target, &h, &rtol,
                            &s->spectrum_center, &s->spectrum_halfwidth, &cheb) != DECO_OK)
      return report(r, 0, 1);
    if (cheb || needs_segment(s->method)) method = "chebyshev";
  }
  if (is_taylor(method) &&
      deco_plan_taylor(r->ctx, r->sys, s->t_end, s->target, &h, &rtol, &r->rho,
                       &r->rho_bound) != DECO_OK)
    return report(r, 0, 1);
  r->cheb = needs_segment(method);
  deco_study_entry *e = &r->choice;
  memset(e, 0, sizeof *e);
  snprintf(e->method, sizeof e->method, "%s", method);
  e->found = 1;
  e->step_for_target = h;
  e->rtol_for_target = rtol;
  snprintf(s->method, sizeof s->method, "%s", method);
  s->h = h;
  s->rtol = rtol;
  return CLI_OK;
}

/* Replaces method auto and h by the search's choice. */
static int choose_step(run_state *r) {
  deco_settings *s = &r->m.settings;
  if (!((s->given >> DECO_KEY_TARGET) & 1u)) return CLI_OK;
  r->has_target = 1;
  if (method_flags(s->method) & DECO_STEPPER_EXACT)
    return target_refused("method exact is the exact solution itself: it has no step to choose");
  r->auto_method = strcmp(s->method, "auto") == 0;
  size_t dim = deco_system_nstates(r->sys) + (size_t)deco_env_exo_dim(r->m.env);
  if (dim > DECO_DENSE_MAX) return choose_large(r);
  if (strcmp(s->reference, "none") == 0 || strcmp(s->reference, "estimate") == 0)
    return target_refused("a target needs the exact reference (reference = exact or the "
                          "default), not an estimate or none");
  deco_study *st = deco_study_alloc(r->ctx, r->sys, r->m.env, s);
  if (!st) return report(r, 0, 0);
  deco_study_set_precision(st, strcmp(s->precision, "single") == 0 ? DECO_PRECISION_SINGLE
                                                                    : DECO_PRECISION_DOUBLE);
  int series = is_series(s->method);
  int rc = r->auto_method ? deco_study_choose(r->ctx, st, s->target, &r->choice)
           : series ? deco_study_series(r->ctx, st, s->method, s->target, &r->choice)
                    : deco_study_method(r->ctx, st, s->method, s->target, DECO_STUDY_TO_TARGET,
                                        &r->choice);
  deco_study_free(st);
  if (rc != DECO_OK) return report(r, 0, 1);
  const deco_study_entry *e = &r->choice;
  if (!e->found && !isfinite(e->best_h)) {
    fprintf(stderr, "decosim: error: every run of %s diverged at the steps tried (down to h = "
                    "%g): no step meets the target %g\n",
            e->method, e->npoints ? e->points[e->npoints - 1].h : s->dt_out, s->target);
    return CLI_FAILED;
  }
  snprintf(s->method, sizeof s->method, "%s", e->method);
  s->h = e->found ? e->step_for_target : e->best_h;
  if (isfinite(e->rtol_for_target)) s->rtol = e->rtol_for_target;
  s->fixed_step = 1; /* dopri5 runs its tableau at the chosen step */
  /* A step above dt_out: free steps, samples from the Hermite interpolant. */
  s->free_steps = e->found && e->m_for_target == 0 && !isfinite(e->rtol_for_target);
  if (!e->found)
    fprintf(stderr,
            "decosim: warning: no step dt_out/m of %s meets the target %g (the smallest error "
            "found is %.3g, at h = %g, where the search stopped); running at that step\n",
            e->method, s->target, e->best_error, e->best_h);
  return CLI_OK;
}

/* Whether every output's max rel error (null ones aside) is within target. */
static int met_target(const deco_result *res, double target) {
  for (int i = 0; i < deco_result_noutputs(res); i++) {
    double e = deco_result_max_rel_error(res, i);
    if (isnan(e)) continue;
    if (!(e <= target)) return 0;
  }
  return 1;
}

static double worst_error(const deco_result *res) {
  double w = 0.0;
  for (int i = 0; i < deco_result_noutputs(res); i++) {
    double e = deco_result_max_rel_error(res, i);
    if (!isnan(e) && !(e <= w)) w = e;
  }
  return w;
}

static void print_target(FILE *out, const run_state *r) {
  const deco_settings *s = &r->m.settings;
  const deco_study_entry *e = &r->choice;
  fprintf(out, "\ntarget     %g: %s (max rel error %.3g, worst output%s)\n", s->target,
          r->target_met ? "met" : "MISSED", worst_error(r->result),
          r->large ? ", estimated" : "");
  const char *why = r->auto_method ? " (method auto: fewest right-hand-side evaluations)" : "";
  if (r->pilot)
    fprintf(out, "chosen     %s, h = %g%s, from a pilot run over the first eighth of the span "
                 "(estimated error %.3g, taken to grow linearly)\n",
            s->method, s->h, s->free_steps ? " (above dt_out: Hermite samples)" : "",
            r->pilot_error);
  else if (r->large && r->cheb)
    fprintf(out, "chosen     chebyshev%s, h = %g (100 / the imaginary half-width %g of the "
                 "extreme poles, centre %g), rtol %g\n",
            r->auto_method ? " (method auto, above the dense limit: an oscillatory spectrum)"
                           : "",
            s->h, s->spectrum_halfwidth, s->spectrum_center, s->rtol);
  else if (r->large)
    fprintf(out, "chosen     taylor%s, h = %g (8 / spectral radius %g%s), rtol %g\n",
            r->auto_method ? " (method auto, above the dense limit)" : "", s->h, r->rho,
            r->rho_bound ? ", a row-sum bound" : ", from the extreme poles and a power iteration",
            s->rtol);
  else if (isfinite(e->rtol_for_target))
    fprintf(out, "chosen     %s%s, h = %g (%s), rtol %g, from %d search runs\n", e->method, why,
            s->h,
            needs_segment(e->method) ? "100 / the spectrum's imaginary half-width"
                                                : "8 / spectral radius",
            s->rtol, e->nruns);
  else if (s->free_steps)
    fprintf(out, "chosen     %s%s, h = %g (above dt_out: samples from the cubic Hermite "
                 "interpolant), from %d search runs\n",
            e->method, why, s->h, e->nruns);
  else
    fprintf(out, "chosen     %s%s, h = dt_out/%ld%s, from %d search runs\n", e->method, why,
            e->found ? e->m_for_target : (long)nearbyint(s->dt_out / s->h),
            e->found && e->limited_by_dt_out ? " (the step is limited by dt_out)" : "",
            e->nruns);
}

/* Names the partial file a failed run leaves (the JSON is never partial). */
static void name_partials(run_state *r) {
  cli_progress_stop();
  for (int i = 0; i < r->nsinks; i++) {
    const char *p = deco_sink_abort(r->sinks[i]);
    if (p) fprintf(stderr, "decosim: partial output left in %s\n", p);
  }
  /* An output whose sink was never made (a failure before the run). */
  const char *p = deco_outfile_abort(r->csv_out);
  if (p) fprintf(stderr, "decosim: partial output left in %s\n", p);
  deco_outfile_abort(r->plot_out);
  deco_outfile_abort(r->json_out);
}

static int simulate(run_state *r) {
  r->result =
      deco_experiment_run(r->ctx, r->sys, r->m.env, &r->m.settings, r->sinks, r->nsinks);
  if (r->result) {
    if (r->has_target) r->target_met = met_target(r->result, r->m.settings.target);
    return CLI_OK;
  }
  int status = deco_ctx_status(r->ctx);
  print_warnings(r);
  /* -o - into `| head -1`: the reader's leaving ends the command quietly
   * (main re-raises SIGPIPE), as coreutils do. */
  int to_stdout = deco_outfile_is_stdout(r->csv_out) || deco_outfile_is_stdout(r->json_out);
  if (status != DECO_EINTERRUPT && !cli_signal_caught() && !(to_stdout && cli_stdout_broken()))
    diag_print_error(stderr, &r->m.src, r->ctx, 0);
  name_partials(r);
  if (r->live && !cli_signal_caught()) {
    deco_sink_live_summary(r->ctx, r->live, NULL);
    deco_sink_live_hold(r->ctx, r->live, r->o->live_hold);
  }
  return cli_exit_status(status, r->running);
}

static int json_doc(FILE *f, const void *arg) {
  const run_state *r = arg;
  cli_target_json t = {r->m.settings.target, r->target_met, r->auto_method,
                       r->choice.found && r->choice.limited_by_dt_out, r->choice.nruns};
  return cli_write_json(f, r->o->model, &r->o->sets, &r->m.settings, r->result, r->sys,
                        r->has_target ? &t : NULL, r->m.model);
}

/* The JSON summary, to standard output or to its file (committed: renamed
 * onto the target when that is a regular file). */
static int write_json(run_state *r) {
  deco_ctx_set_phase(r->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(r->ctx, r->json_out, json_doc, r);
}

/* One file of the "written" line: its path, or "standard output". */
static void written_one(FILE *out, const deco_outfile *f, const char *what, int *n) {
  if (!f) return;
  fputs(*n ? ", " : "\nwritten    ", out);
  if (deco_outfile_is_stdout(f)) fprintf(out, "standard output (%s)", what);
  else fprintf(out, "%s (%s)", deco_outfile_path(f), what);
  (*n)++;
}

/* The files the run wrote, complete under their names, after the summary. */
static void print_written(FILE *out, const run_state *r) {
  int n = 0;
  char what[96];
  snprintf(what, sizeof what, "CSV, %zu samples", deco_result_nsamples(r->result));
  written_one(out, r->csv_out, what, &n);
  written_one(out, r->plot_out, "figure", &n);
  written_one(out, r->json_out, "JSON", &n);
  if (n) fputc('\n', out);
}

/* The live view's /summary is the JSON summary; the page then stays up for
 * --live-hold seconds (a signal ends the wait). */
static void serve_summary(run_state *r) {
  char *doc = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&doc, &len);
  int ok = f && json_doc(f, r) == 0;
  if (f && fclose(f) != 0) ok = 0;
  deco_sink_live_summary(r->ctx, r->live, ok ? doc : NULL);
  free(doc);
  deco_sink_live_hold(r->ctx, r->live, r->o->live_hold);
}

static int present(run_state *r) {
  print_warnings(r);
  /* Standard output carries the CSV or the JSON alone when one goes there. */
  int taken = deco_outfile_is_stdout(r->csv_out) || deco_outfile_is_stdout(r->json_out);
  FILE *out = taken ? stderr : stdout;
  if (!r->o->quiet) {
    cli_print_summary(out, r->o->model, &r->o->sets, &r->m.settings, r->result, r->sys);
    cli_print_delays(out, r->m.model);
    if (r->has_target) print_target(out, r);
  }
  int rc = write_json(r);
  if (rc == CLI_OK && !r->o->quiet) print_written(out, r);
  if (r->live) serve_summary(r);
  if (rc != CLI_OK || !r->has_target || r->target_met) return rc;
  fprintf(stderr, "decosim: error: the run missed its target: max rel error %.3g > %g (%s, h = "
                  "%g)\n",
          worst_error(r->result), r->m.settings.target, deco_result_method(r->result),
          deco_result_h(r->result));
  return CLI_FAILED;
}

/* Frees everything; an output not committed is aborted by its rule (an
 * unfinished JSON is removed, never the device or link itself). */
static void cleanup(run_state *r) {
  cli_progress_stop();
  deco_result_free(r->result);
  for (int i = 0; i < r->nsinks; i++) deco_sink_free(r->sinks[i]);
  cli_outputs_free(&r->outs);
  deco_system_free(r->sys);
  cli_model_clear(&r->m);
  deco_ctx_free(r->ctx);
}

static int stages(run_state *r) {
  int (*const steps[])(run_state *) = {plan_outputs, read_model, load, settings, assemble,
                                       create_sinks, choose_step, simulate, present};
  if (cli_progress_wanted(r->o->progress, r->o->quiet, r->mpi)) cli_progress_start();
  for (size_t i = 0; i < sizeof steps / sizeof steps[0]; i++) {
    /* The summary goes where the line was. */
    if (steps[i] == present) cli_progress_stop();
    int rc = steps[i](r);
    if (rc != CLI_OK) return rc;
    /* A signal between stages (while a large model loads) stops here; one
     * during the run is the experiment's to report. */
    if (cli_signal_caught()) {
      print_warnings(r);
      name_partials(r);
      return CLI_INTERRUPT;
    }
  }
  return CLI_OK;
}

/* A computing rank (rank > 0 under mpirun): the model from rank 0, built as
 * rank 0 builds it, then the runs rank 0 sends.  Prints nothing (only rank
 * 0 does); returns the status rank 0 ends with, or its own failure. */
static int compute_rank(run_state *r) {
  r->m.ctx = r->ctx;
  r->m.path = r->o->model;
  if (cli_mpi_share_model(&r->m.buf, &r->m.len, 0)) return CLI_USAGE;
  r->m.src.path = r->m.path;
  r->m.src.buf = r->m.buf;
  r->m.src.len = r->m.len;
  r->m.sets = &r->o->sets; /* every rank builds the model rank 0 builds */
  int rc = cli_model_load(&r->m);
  if (rc == CLI_OK) rc = settings(r);
  if (rc == CLI_OK) rc = assemble(r);
  deco_system *split = NULL, *jsys = NULL;
  deco_jacobi_map jmap;
  memset(&jmap, 0, sizeof jmap);
  deco_backend *b = NULL;
  if (rc == CLI_OK) {
    /* The system rank 0's experiment runs on: split, then with held
     * states under jacobi. */
    const deco_settings *set = &r->m.settings;
    split = deco_experiment_split(r->ctx, r->sys);
    const deco_system *run_sys = split ? split : r->sys;
    if (deco_ctx_status(r->ctx) == DECO_OK) jsys = deco_experiment_system(r->ctx, run_sys, set, &jmap);
    if (jsys) run_sys = jsys;
    if (deco_ctx_status(r->ctx) == DECO_OK)
      b = deco_experiment_backend(r->ctx, deco_backend_type_lookup(set->backend), run_sys, set,
                                  &jmap);
  }
  /* Whatever failed here fails on rank 0 too (the same model, the same
   * placement), which reports it: wait for its word rather than leave the
   * job with a rank lost. */
  int status = rc != CLI_OK ? rc : CLI_FAILED;
  if (b) {
    if (deco_backend_serve(r->ctx, b, r->m.env, &status) != DECO_OK) status = CLI_FAILED;
  } else if (deco_backend_await_release(r->ctx, &status) != DECO_OK) {
    status = CLI_FAILED;
  }
  deco_backend_free(b);
  deco_system_free(jsys);
  deco_jacobi_map_clear(&jmap);
  deco_system_free(split);
  if (cli_signal_caught()) {
    cli_mpi_linger();
    return CLI_INTERRUPT;
  }
  return status;
}

/* Under mpirun only the mpi backends run; they run only under it. */
static int mpi_start(const cli_run_opts *o, int *rank) {
  *rank = 0;
  int launched = cli_mpi_launched(), wants = cli_mpi_backend(o->over.backend);
  if (launched && !wants) {
    if (cli_mpi_env_rank() != 0) return CLI_USAGE;
    return cli_usage_error("under mpirun the backend is mpi or hybrid, not %s",
                           o->over.backend[0] ? o->over.backend : "serial (the default)");
  }
  if (!wants) return CLI_CONTINUE;
  if (!launched)
    return cli_usage_error("--backend %s runs under mpirun: mpirun -np P decosim run "
                           "--backend %s MODEL (P >= 2: rank 0 gathers, the others compute)",
                           o->over.backend, o->over.backend);
  int size = 1;
  int rc = cli_mpi_start(rank, &size);
  if (rc != CLI_CONTINUE) return rc;
  if (size < 2) {
    cli_mpi_end(CLI_USAGE);
    return cli_usage_error("--backend %s needs at least 2 ranks (rank 0 gathers, the others "
                           "compute); this job has 1",
                           o->over.backend);
  }
  return CLI_CONTINUE;
}

int cli_run(int argc, char **argv) {
  cli_run_opts o;
  int rc = cli_parse_run(argc, argv, &o);
  if (rc != CLI_CONTINUE) return rc;
  int rank = 0;
  rc = mpi_start(&o, &rank);
  if (rc != CLI_CONTINUE) return rc;
  run_state r;
  memset(&r, 0, sizeof r);
  r.o = &o;
  r.mpi = cli_mpi_backend(o.over.backend);
  r.ctx = deco_ctx_alloc();
  if (!r.ctx) {
    fputs("decosim: error: out of memory\n", stderr);
    return cli_mpi_end(CLI_FAILED);
  }
  deco_ctx_watch(r.ctx, cli_watch());
  rc = rank > 0 ? compute_rank(&r) : stages(&r);
  cleanup(&r);
  return r.mpi ? cli_mpi_end(rc) : rc;
}
