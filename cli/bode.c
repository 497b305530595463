/* `decosim bode`: the frequency response of the model's input-output pairs,
 * with the gain and phase margins of each pair taken as an open loop and its
 * -3 dB bandwidth (docs/bode.md; the numerics in src/analysis/freq.c).
 *
 * Loading is check's (cli/load.h: the same errors, --set, exit 2 for bad
 * input); the JSON and the figure go through the output module
 * (cli/outputs.c), planned before the model is read.  The options are parsed
 * here, in the manner of args.c ('--opt VALUE' or '--opt=VALUE', each once
 * but --set, "--" before a MODEL that starts with '-'), because bode shares
 * none of run's settings. */
#include "cli.h"
#include "json_util.h"
#include "load.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/freq.h"
#include "decosim/observe.h"

/* The crossovers are sought this many decades beyond the default range on
 * each side (and over any range asked for). */
#define SEARCH_DECADES 2.0

typedef struct bode_opts {
  const char *model;
  const char *from, *to; /* names, or NULL */
  const char *plot, *json;
  double w_min, w_max; /* NaN: the default */
  size_t points;       /* 0: the default grid */
  int quiet;
  cli_sets sets;
} bode_opts;

typedef struct bode_pair {
  int in, out;
  deco_freq *f;
  double *w, *db, *ph;
  size_t n;
  deco_freq_margins m;
} bode_pair;

typedef struct bode_state {
  const bode_opts *o;
  deco_ctx *ctx;
  cli_model mf;
  deco_system *sys;
  cli_outputs outs;
  deco_outfile *json_out, *plot_out;
  bode_pair *pairs;
  int npairs;
  int running;
} bode_state;

void cli_print_bode_help(FILE *out) {
  fputs("Usage: decosim bode MODEL [options]\n"
        "\n"
        "The frequency response G(jw) = C (jwI - A)^-1 B + D of MODEL's input-output\n"
        "pairs: magnitude in dB and phase in degrees over a log grid of w in rad/s, with\n"
        "each pair's gain and phase margins taken as an open loop (every crossover),\n"
        "its DC gain and its -3 dB bandwidth (Octave's bode, margin, bandwidth).\n"
        "\n"
        "  --from IN            the input (default: the only one; else every input)\n"
        "  --to OUT             the output (default: the only one; else every output)\n"
        "  --w-min W            the lowest frequency in rad/s (default: from the poles\n"
        "                       and zeros, as Octave chooses it)\n"
        "  --w-max W            the highest frequency in rad/s (default: likewise)\n"
        "  --points N           N log-spaced frequencies (default: 100 a decade), plus\n"
        "                       each |pole| and |zero| and the peaks of lightly damped\n"
        "                       poles\n"
        "  --plot FILE          draw the Bode diagram with the crossovers marked into\n"
        "                       FILE: .png (1600x1200), .svg or .pdf\n"
        "  --json FILE          write the response and margins as JSON to FILE ('-':\n"
        "                       standard output; the tables then go to standard error)\n"
        "  --set NAME=VALUE     replace the model's let NAME by VALUE (repeatable)\n"
        "  --quiet              print no tables (warnings and errors still appear)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "Exit status: 0 success, 1 the analysis failed, 2 bad input or usage; a signal\n"
        "ends decosim by that signal (130, 143, 129 in a shell).\n",
        out);
}

/* ---- Options ---- */

enum {
  O_FROM,
  O_TO,
  O_PLOT,
  O_JSON,
  O_WMIN,
  O_WMAX,
  O_POINTS,
  O_SET,
  O_QUIET,
  O_HELP,
  O_VERSION,
  NOPTS
};
static const char *const opt_names[NOPTS] = {"--from",  "--to",    "--plot",   "--json",
                                             "--w-min", "--w-max", "--points", "--set",
                                             "--quiet", "--help",  "--version"};

static int positive(const char *name, const char *val, double *v) {
  size_t n = strlen(val);
  int kind = n ? deco_number_read(val, n, v) : DECO_NUMBER_SYNTAX;
  if (kind != DECO_NUMBER_OK && kind != DECO_NUMBER_SUBNORMAL)
    return cli_usage_error("%s needs a number of rad/s, not '%s'", name, val);
  if (!(*v > 0.0 && isfinite(*v)))
    return cli_usage_error("%s must be a positive frequency in rad/s, not '%s'", name, val);
  return CLI_CONTINUE;
}

static int points(const char *val, size_t *n) {
  char *end = NULL;
  errno = 0;
  long long v = strtoll(val, &end, 10);
  if (!val[0] || *end || errno || val[0] == '+' || val[0] == ' ' || v < 2 ||
      v > DECO_FREQ_MAX_POINTS)
    return cli_usage_error("--points needs a whole number from 2 to %d, not '%s'",
                           DECO_FREQ_MAX_POINTS, val);
  *n = (size_t)v;
  return CLI_CONTINUE;
}

typedef struct bode_parse {
  bode_opts *o;
  int seen[NOPTS];
} bode_parse;

static int value_option(bode_opts *o, int k, const char *val) {
  switch (k) {
  case O_FROM:
    o->from = val;
    break;
  case O_TO:
    o->to = val;
    break;
  case O_PLOT:
    if (cli_check_figure("--plot", val) != CLI_CONTINUE)
      return CLI_USAGE;
    o->plot = val;
    break;
  case O_JSON:
    if (!val[0])
      return cli_usage_error("--json needs a file name or '-'");
    o->json = val;
    break;
  case O_WMIN:
    return positive("--w-min", val, &o->w_min);
  case O_WMAX:
    return positive("--w-max", val, &o->w_max);
  case O_POINTS:
    return points(val, &o->points);
  default:
    return cli_sets_add(&o->sets, val);
  }
  if ((k == O_FROM || k == O_TO) && !val[0])
    return cli_usage_error("%s needs a name", opt_names[k]);
  return CLI_CONTINUE;
}

static int option(int argc, char **argv, int *i, void *p) {
  bode_parse *w = p;
  const char *arg = argv[*i];
  const char *eq = arg[1] == '-' ? strchr(arg, '=') : NULL;
  size_t n = eq ? (size_t)(eq - arg) : strlen(arg);
  int k = -1;
  for (int j = 0; j < NOPTS; j++)
    if (strlen(opt_names[j]) == n && strncmp(opt_names[j], arg, n) == 0)
      k = j;
  if (k < 0 && strcmp(arg, "-h") == 0)
    k = O_HELP;
  if (k < 0)
    return cli_usage_error("unknown option '%s' (decosim bode --help)", arg);
  if (k >= O_QUIET) {
    if (eq)
      return cli_usage_error("%s takes no value", opt_names[k]);
    if (k == O_QUIET) {
      w->o->quiet = 1;
      return CLI_CONTINUE;
    }
    if (k == O_HELP)
      cli_print_bode_help(stdout);
    else
      cli_print_version(stdout);
    return CLI_OK;
  }
  if (k != O_SET && w->seen[k]++)
    return cli_usage_error("%s is given twice: it takes one value", opt_names[k]);
  const char *val = eq ? eq + 1 : NULL;
  if (!val) {
    if (*i + 1 >= argc)
      return cli_usage_error("%s needs a value", opt_names[k]);
    val = argv[++*i];
  }
  return value_option(w->o, k, val);
}

static int parse(int argc, char **argv, bode_opts *o) {
  memset(o, 0, sizeof *o);
  o->w_min = o->w_max = NAN;
  bode_parse w;
  memset(&w, 0, sizeof w);
  w.o = o;
  int rc = cli_parse_command(argc, argv, "bode", option, &w, &o->model);
  if (rc == CLI_CONTINUE && o->w_min >= o->w_max)
    return cli_usage_error("--w-min %g must be below --w-max %g", o->w_min, o->w_max);
  return rc;
}

/* ---- Loading ---- */

static int report(bode_state *c, int about_model) {
  cli_model_report(&c->mf, about_model);
  return cli_exit_status(deco_ctx_status(c->ctx), c->running);
}

static int plan_outputs(bode_state *c) {
  int rc =
      cli_outputs_plan(&c->outs, c->ctx, c->o->json, "--json", DECO_OUTFILE_WHOLE, &c->json_out);
  if (rc == CLI_OK)
    rc = cli_outputs_plan(&c->outs, c->ctx, c->o->plot, "--plot", DECO_OUTFILE_WHOLE, &c->plot_out);
  return rc;
}

static int read_model(bode_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&c->mf, c->ctx, c->o->model);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static int load(bode_state *c) {
  c->mf.sets = &c->o->sets;
  int rc = cli_model_load(&c->mf);
  if (rc == CLI_OK && !(c->sys = deco_system_assemble(c->ctx, c->mf.model)))
    rc = report(c, 1);
  if (rc == CLI_OK)
    cli_model_warnings(&c->mf);
  return rc;
}

/* "fuel, elevator": the names of the inputs (outputs 0) or outputs (1). */
static void name_list(const deco_system *s, int outputs, char *buf, size_t size) {
  int n = outputs ? deco_system_noutputs(s) : deco_system_ninputs(s);
  size_t used = 0;
  buf[0] = '\0';
  for (int i = 0; i < n && used < size; i++)
    used +=
        (size_t)snprintf(buf + used, size - used, "%s%s", i ? ", " : "",
                         outputs ? deco_system_output_name(s, i) : deco_system_input_name(s, i));
}

/* The index of name among the inputs or outputs, every one (-1) when name
 * is NULL, or a usage error naming the valid ones. */
static int find_name(bode_state *c, const char *name, int outputs, int *index) {
  const deco_system *s = c->sys;
  int n = outputs ? deco_system_noutputs(s) : deco_system_ninputs(s);
  const char *what = outputs ? "output" : "input";
  char list[1024];
  name_list(s, outputs, list, sizeof list);
  if (n == 0)
    return cli_usage_error("%s has no %ss: no frequency response", c->o->model, what);
  *index = -1;
  if (!name)
    return CLI_OK;
  for (int i = 0; i < n; i++)
    if (strcmp(outputs ? deco_system_output_name(s, i) : deco_system_input_name(s, i), name) == 0)
      *index = i;
  if (*index < 0)
    return cli_usage_error("%s has no %s '%s' (its %ss: %s)", c->o->model, what, name, what, list);
  return CLI_OK;
}

static int choose_pairs(bode_state *c) {
  int in, out;
  int rc = find_name(c, c->o->from, 0, &in);
  if (rc == CLI_OK)
    rc = find_name(c, c->o->to, 1, &out);
  if (rc != CLI_OK)
    return rc;
  int m = deco_system_ninputs(c->sys), p = deco_system_noutputs(c->sys);
  int i0 = in >= 0 ? in : 0, i1 = in >= 0 ? in + 1 : m;
  int o0 = out >= 0 ? out : 0, o1 = out >= 0 ? out + 1 : p;
  c->pairs = deco_alloc(c->ctx, (size_t)((i1 - i0) * (o1 - o0)), sizeof *c->pairs);
  if (!c->pairs)
    return report(c, 0);
  for (int j = i0; j < i1; j++)
    for (int i = o0; i < o1; i++) {
      c->pairs[c->npairs].in = j;
      c->pairs[c->npairs++].out = i;
    }
  return CLI_OK;
}

static int open_outputs(bode_state *c) {
  int rc = cli_outputs_create(&c->outs, c->ctx);
  if (rc == CLI_OK) {
    c->running = 1;
    deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  }
  return rc;
}

/* ---- The analysis ---- */

static int analyse_pair(bode_state *c, bode_pair *b) {
  if (!(b->f = deco_freq_alloc(c->ctx, c->sys, b->in, b->out)))
    return deco_ctx_status(c->ctx);
  double lo, hi;
  deco_freq_range(b->f, &lo, &hi);
  double w0 = isnan(c->o->w_min) ? lo : c->o->w_min, w1 = isnan(c->o->w_max) ? hi : c->o->w_max;
  if (!(w0 < w1))
    return DECO_RAISE(c->ctx, DECO_EINVAL,
                      "the pair %s -> %s: --w-min %g must be below the highest frequency %g "
                      "(--w-max %g must be above the lowest %g)",
                      deco_system_input_name(c->sys, b->in),
                      deco_system_output_name(c->sys, b->out), w0, w1, w1, w0);
  int rc = deco_freq_grid(c->ctx, b->f, w0, w1, c->o->points, &b->w, &b->n);
  if (rc == DECO_OK) {
    b->db = deco_alloc(c->ctx, b->n, sizeof *b->db);
    b->ph = deco_alloc(c->ctx, b->n, sizeof *b->ph);
    rc = b->db && b->ph ? deco_freq_response(c->ctx, b->f, b->w, b->n, b->db, b->ph) : DECO_ENOMEM;
  }
  double f = pow(10.0, SEARCH_DECADES);
  if (rc == DECO_OK)
    rc = deco_freq_margins_find(c->ctx, b->f, fmin(w0, lo / f), fmax(w1, hi * f), &b->m);
  return rc;
}

static int analyse(bode_state *c) {
  for (int k = 0; k < c->npairs; k++) {
    int rc = analyse_pair(c, &c->pairs[k]);
    if (rc != DECO_OK) {
      /* A range that does not fit the default is the user's: usage. */
      if (rc == DECO_EINVAL) {
        cli_model_warnings(&c->mf);
        return cli_usage_error("%s", deco_ctx_message(c->ctx));
      }
      return report(c, rc == DECO_ELIMIT); /* the limit is about the model */
    }
  }
  cli_model_warnings(&c->mf);
  return CLI_OK;
}

/* ---- The text ---- */

static void fmt(char *buf, size_t size, double v) {
  if (isfinite(v))
    snprintf(buf, size, "%.6g", v);
  else
    snprintf(buf, size, "-");
}

static void print_pair(FILE *out, const bode_state *c, const bode_pair *b) {
  const deco_freq_margins *m = &b->m;
  char v[32], x[32], y[32];
  fprintf(out, "\npair       %s -> %s\n", deco_system_input_name(c->sys, b->in),
          deco_system_output_name(c->sys, b->out));
  fprintf(out, "states     %zu\n", deco_freq_nstates(b->f));
  fmt(v, sizeof v, b->w[0]);
  fmt(x, sizeof x, b->w[b->n - 1]);
  fprintf(out, "grid       %zu frequencies, %s to %s rad/s\n", b->n, v, x);
  fmt(v, sizeof v, m->dc_gain);
  const char *t = deco_freq_note_text(m->dc_note);
  fprintf(out, t ? "DC gain    %s (%s)\n" : "DC gain    %s\n", v, t);
  fmt(v, sizeof v, m->bandwidth);
  t = deco_freq_note_text(m->bw_note);
  fprintf(out, t ? "bandwidth  %s (%s)\n" : "bandwidth  %s rad/s\n", v, t);
  fprintf(out, "\n  %-14s %14s %14s %14s\n", "gain margin", "w [rad/s]", "GM [dB]", "GM factor");
  if (!m->ngm)
    fprintf(out, "  none (%s)\n", deco_freq_note_text(m->gm_note));
  for (size_t i = 0; i < m->ngm; i++) {
    fmt(v, sizeof v, m->gm[i].w);
    fmt(x, sizeof x, m->gm[i].db);
    fmt(y, sizeof y, m->gm[i].factor);
    fprintf(out, "  %-14s %14s %14s %14s\n", i ? "" : "(first)", v, x, y);
  }
  fprintf(out, "\n  %-14s %14s %14s\n", "phase margin", "w [rad/s]", "PM [deg]");
  if (!m->npm)
    fprintf(out, "  none (%s)\n", deco_freq_note_text(m->pm_note));
  for (size_t i = 0; i < m->npm; i++) {
    fmt(v, sizeof v, m->pm[i].w);
    fmt(x, sizeof x, m->pm[i].deg);
    fprintf(out, "  %-14s %14s %14s\n", i ? "" : "(first)", v, x);
  }
}

static void print_text(FILE *out, const bode_state *c) {
  fprintf(out, "model      %s\n", c->o->model);
  cli_print_sets(out, &c->o->sets);
  for (int k = 0; k < c->npairs; k++)
    print_pair(out, c, &c->pairs[k]);
}

/* ---- The JSON (docs/bode.md) ---- */

static json_t *reals(const double *v, size_t n, int *ok) {
  json_t *a = json_array();
  if (!a)
    *ok = 0;
  for (size_t i = 0; a && i < n; i++)
    append(a, real_or_null(v[i]), ok);
  return a;
}

static json_t *note(int n) {
  const char *t = deco_freq_note_text(n);
  return t ? json_string(t) : json_null();
}

static json_t *pair_object(const bode_state *c, const bode_pair *b, int *ok) {
  const deco_freq_margins *m = &b->m;
  json_t *o = json_object(), *gm = json_array(), *pm = json_array();
  if (!o || !gm || !pm) {
    json_decref(o);
    json_decref(gm);
    json_decref(pm);
    *ok = 0;
    return NULL;
  }
  for (size_t i = 0; i < m->ngm; i++) {
    json_t *g = json_object();
    if (g) {
      put(g, "w_rad_s", real_or_null(m->gm[i].w), ok);
      put(g, "db", real_or_null(m->gm[i].db), ok);
      put(g, "factor", real_or_null(m->gm[i].factor), ok);
    }
    append(gm, g, ok);
  }
  for (size_t i = 0; i < m->npm; i++) {
    json_t *g = json_object();
    if (g) {
      put(g, "w_rad_s", real_or_null(m->pm[i].w), ok);
      put(g, "deg", real_or_null(m->pm[i].deg), ok);
    }
    append(pm, g, ok);
  }
  put(o, "from", json_string(deco_system_input_name(c->sys, b->in)), ok);
  put(o, "to", json_string(deco_system_output_name(c->sys, b->out)), ok);
  put(o, "states", json_integer((json_int_t)deco_freq_nstates(b->f)), ok);
  put(o, "w_rad_s", reals(b->w, b->n, ok), ok);
  put(o, "mag_db", reals(b->db, b->n, ok), ok);
  put(o, "phase_deg", reals(b->ph, b->n, ok), ok);
  put(o, "dc_gain", real_or_null(m->dc_gain), ok);
  put(o, "dc_gain_note", note(m->dc_note), ok);
  put(o, "gain_margins", gm, ok);
  put(o, "gain_margin_db", m->ngm ? real_or_null(m->gm[0].db) : json_null(), ok);
  put(o, "gain_margin_note", note(m->gm_note), ok);
  put(o, "phase_margins", pm, ok);
  put(o, "phase_margin_deg", m->npm ? real_or_null(m->pm[0].deg) : json_null(), ok);
  put(o, "phase_margin_note", note(m->pm_note), ok);
  put(o, "bandwidth_rad_s", real_or_null(m->bandwidth), ok);
  put(o, "bandwidth_note", note(m->bw_note), ok);
  put(o, "margin_search_rad_s", reals((double[2]){m->search_min, m->search_max}, 2, ok), ok);
  return o;
}

static int write_json_to(FILE *f, const void *arg) {
  const bode_state *c = arg;
  int ok = 1;
  json_t *o = json_object(), *pairs = json_array();
  if (!o || !pairs)
    ok = 0;
  for (int k = 0; ok && k < c->npairs; k++)
    append(pairs, pair_object(c, &c->pairs[k], &ok), &ok);
  if (o) {
    put(o, "model", json_string(c->o->model), &ok);
    put(o, "set", cli_sets_json(&c->o->sets), &ok);
    put(o, "pairs", pairs, &ok);
  } else {
    json_decref(pairs);
  }
  int rc = ok ? cli_json_dump(o, f) : -1;
  json_decref(o);
  return rc;
}

/* ---- The figure ---- */

static int draw_figure(bode_state *c) {
  if (!c->plot_out)
    return CLI_OK;
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  deco_bodefig_pair *fp = deco_alloc(c->ctx, (size_t)c->npairs, sizeof *fp);
  double *buf = NULL;
  size_t total = 0;
  for (int k = 0; k < c->npairs; k++)
    total += c->pairs[k].m.ngm * 2 + c->pairs[k].m.npm * 2;
  if (fp)
    buf = deco_alloc(c->ctx, total + 1, sizeof *buf);
  int rc = fp && buf ? DECO_OK : DECO_ENOMEM;
  for (int k = 0, at = 0; rc == DECO_OK && k < c->npairs; k++) {
    const bode_pair *b = &c->pairs[k];
    deco_bodefig_pair *p = &fp[k];
    p->from = deco_system_input_name(c->sys, b->in);
    p->to = deco_system_output_name(c->sys, b->out);
    p->n = b->n;
    p->w = b->w;
    p->mag_db = b->db;
    p->phase_deg = b->ph;
    p->bandwidth = b->m.bandwidth;
    p->ngm = b->m.ngm;
    p->gm_w = buf + at;
    p->gm_db = buf + at + b->m.ngm;
    for (size_t i = 0; i < b->m.ngm; i++) {
      buf[at + i] = b->m.gm[i].w;
      buf[at + b->m.ngm + i] = b->m.gm[i].db;
    }
    at += (int)(2 * b->m.ngm);
    p->npm = b->m.npm;
    p->pm_w = buf + at;
    p->pm_deg = buf + at + b->m.npm;
    for (size_t i = 0; i < b->m.npm; i++) {
      buf[at + i] = b->m.pm[i].w;
      buf[at + b->m.npm + i] = b->m.pm[i].deg;
    }
    at += (int)(2 * b->m.npm);
  }
  if (rc == DECO_OK) {
    /* The --set overrides belong in the title: the same model file draws a
     * different diagram with each. */
    char title[512], sets[256];
    cli_sets_text(&c->o->sets, sets, sizeof sets);
    snprintf(title, sizeof title, "%s%s%s%s: Bode diagram%s", c->o->model, sets[0] ? " (" : "",
             sets, sets[0] ? ")" : "", c->npairs > 1 ? " of each input-output pair" : "");
    deco_bodefig f = {title, c->npairs, fp};
    rc = deco_bodefig_write(c->ctx, &f, c->plot_out);
  }
  deco_free(fp);
  deco_free(buf);
  if (rc != DECO_OK)
    return report(c, 0);
  cli_model_warnings(&c->mf);
  return CLI_OK;
}

static int present(bode_state *c) {
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet)
    print_text(out, c);
  int rc = draw_figure(c);
  if (rc == CLI_OK) {
    deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
    rc = cli_outputs_write_json(c->ctx, c->json_out, write_json_to, c);
  }
  return rc;
}

static void cleanup(bode_state *c) {
  cli_outputs_free(&c->outs);
  for (int k = 0; c->pairs && k < c->npairs; k++) {
    bode_pair *b = &c->pairs[k];
    deco_freq_free(b->f);
    deco_free(b->w);
    deco_free(b->db);
    deco_free(b->ph);
    deco_freq_margins_clear(&b->m);
  }
  deco_free(c->pairs);
  deco_system_free(c->sys);
  cli_model_clear(&c->mf);
  deco_ctx_free(c->ctx);
}

int cli_bode(int argc, char **argv) {
  bode_opts o;
  int rc = parse(argc, argv, &o);
  if (rc != CLI_CONTINUE)
    return rc;
  bode_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  int (*const stages[])(bode_state *) = {plan_outputs, read_model, load,   choose_pairs,
                                         open_outputs, analyse,    present};
  rc = CLI_OK;
  for (size_t i = 0; rc == CLI_OK && i < sizeof stages / sizeof *stages; i++) {
    rc = stages[i](&c);
    if (rc == CLI_OK && cli_signal_caught())
      rc = CLI_INTERRUPT;
  }
  cleanup(&c);
  return rc;
}
