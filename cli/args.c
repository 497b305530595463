/* Options of `decosim run`: one table, one loop.  Every option of DESIGN
 * section 4 is recognised; those whose capability this build lacks are
 * refused by name, saying what is missing, rather than rejected as unknown
 * (a user who read the design should learn it is not there yet, not that
 * they mistyped).  Numbers are parsed strictly: the whole argument, decimal,
 * finite.  An option that takes a value may be given once: a second -o would
 * otherwise silently replace the first. */
#include "cli.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/exec.h"
#include "decosim/integrate.h"

/* ARG_REPEATED: needs a value and may be given again (for an option
 * documented as repeatable, such as --set NAME=VALUE); every other option
 * with a value is refused the second time. */
enum arg_kind { ARG_NONE, ARG_NEEDED, ARG_OPTIONAL, ARG_REPEATED };

typedef struct opt_def opt_def;
/* Handle one option with its value (NULL when it has none).  Returns
 * CLI_CONTINUE, or an exit status (help printed, usage error). */
typedef int (*opt_fn)(cli_run_opts *o, const opt_def *d, const char *val);

/* A word option whose default is its only choice in this build. */
typedef struct choice_def {
  const char *const *ok;     /* the values accepted now, NULL-terminated */
  const char *const *later;  /* values of later issues, NULL-terminated */
  const char *why;           /* the missing capability */
} choice_def;

struct opt_def {
  const char *name;  /* "--step" */
  const char *alias; /* "-o", or NULL */
  int arg;           /* enum arg_kind */
  int key;           /* enum deco_key it sets, or -1 */
  opt_fn fn;
  const void *data;  /* a choice_def, or the refusal text of a later option */
};

int cli_usage_error(const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  fputs("decosim: ", stderr);
  vfprintf(stderr, fmt, ap);
  fputs("\nTry 'decosim --help'.\n", stderr);
  va_end(ap);
  return CLI_USAGE;
}

/* The whole string is one decimal number (deco_number_read: no blanks, no
 * hex, inf or nan, nothing that overflows or underflows to 0), or a usage
 * error naming the option; a subnormal value is read with a warning. */
static int parse_number(const opt_def *d, const char *s, double *v) {
  int kind = deco_number_read(s, strlen(s), v);
  if (kind == DECO_NUMBER_SYNTAX) return cli_usage_error("%s needs a number, not '%s'", d->name, s);
  if (kind == DECO_NUMBER_SUBNORMAL)
    fprintf(stderr, "decosim: warning: %s '%s' %s\n", d->name, s, deco_number_problem(kind));
  else if (kind != DECO_NUMBER_OK)
    return cli_usage_error("%s: '%s' %s", d->name, s, deco_number_problem(kind));
  return CLI_CONTINUE;
}

static void set_given(cli_run_opts *o, int key) { o->over.given |= 1u << key; }

static int opt_number(cli_run_opts *o, const opt_def *d, const char *val) {
  double v;
  int rc = parse_number(d, val, &v);
  if (rc != CLI_CONTINUE) return rc;
  if (!(v > 0.0)) return cli_usage_error("%s must be positive, not '%s'", d->name, val);
  switch (d->key) {
  case DECO_KEY_T_END: o->over.t_end = v; break;
  case DECO_KEY_H: o->over.h = v; break;
  case DECO_KEY_DT_OUT: o->over.dt_out = v; break;
  case DECO_KEY_RTOL: o->over.rtol = v; break;
  case DECO_KEY_ATOL: o->over.atol = v; break;
  case DECO_KEY_TARGET: o->over.target = v; break;
  case DECO_KEY_COUPLING_STEP: o->over.coupling_step = v; break;
  default: return cli_usage_error("%s: internal error (no field)", d->name);
  }
  set_given(o, d->key);
  return CLI_CONTINUE;
}

/* Copies a word value into a settings field of DECO_WORD_MAX bytes. */
static int set_word(cli_run_opts *o, const opt_def *d, char *field, const char *val) {
  if (!val[0]) return cli_usage_error("%s needs a value", d->name);
  if (strlen(val) >= DECO_WORD_MAX)
    return cli_usage_error("%s: '%.40s...' is too long", d->name, val);
  strcpy(field, val);
  set_given(o, d->key);
  return CLI_CONTINUE;
}

static int opt_method(cli_run_opts *o, const opt_def *d, const char *val) {
  return set_word(o, d, o->over.method, val);
}

static int opt_reference(cli_run_opts *o, const opt_def *d, const char *val) {
  if (strcmp(val, "exact") && strcmp(val, "estimate") && strcmp(val, "none"))
    return cli_usage_error("unknown %s '%s' (known: exact, estimate, none)", d->name, val);
  return set_word(o, d, o->over.reference, val);
}

static int opt_choice(cli_run_opts *o, const opt_def *d, const char *val) {
  const choice_def *c = d->data;
  char known[128];
  int n = 0;
  for (int i = 0; c->ok[i]; i++) {
    if (strcmp(val, c->ok[i]) == 0) {
      if (d->key == DECO_KEY_PRECISION) return set_word(o, d, o->over.precision, val);
      if (d->key == DECO_KEY_COUPLING) return set_word(o, d, o->over.coupling, val);
      return cli_usage_error("%s: internal error (no field)", d->name);
    }
    if (n >= 0 && (size_t)n < sizeof known)
      n += snprintf(known + n, sizeof known - (size_t)n, "%s%s", i ? ", " : "", c->ok[i]);
  }
  for (int i = 0; c->later[i]; i++) {
    if (strcmp(val, c->later[i]) == 0)
      return cli_usage_error("%s %s is not available yet: %s", d->name, val, c->why);
    if (n > 0 && (size_t)n < sizeof known)
      n += snprintf(known + n, sizeof known - (size_t)n, ", %s", c->later[i]);
  }
  return cli_usage_error("unknown %s '%s' (known: %s)", d->name, val, known);
}

/* An option of a later issue: recognised, refused, naming what is missing. */
static int opt_later(cli_run_opts *o, const opt_def *d, const char *val) {
  (void)o;
  (void)val;
  return cli_usage_error("%s is not available yet: %s", d->name, (const char *)d->data);
}

/* The backends come from the registry (deco_backend_types): what this build
 * has.  The others of the design are named as not built. */
static int opt_backend(cli_run_opts *o, const opt_def *d, const char *val) {
  static const char *const later[] = {"mpi", "hybrid", NULL};
  if (deco_backend_type_lookup(val)) {
    if (strlen(val) >= DECO_WORD_MAX) return cli_usage_error("%s: name too long", d->name);
    strcpy(o->over.backend, val);
    return CLI_CONTINUE;
  }
  int n = 0;
  const deco_backend_type *const *t = deco_backend_types(&n);
  char known[128];
  size_t len = 0;
  known[0] = '\0';
  for (int i = 0; i < n && len < sizeof known; i++)
    len += (size_t)snprintf(known + len, sizeof known - len, "%s%s", i ? ", " : "",
                            deco_backend_type_name(t[i]));
  for (int i = 0; later[i]; i++)
    if (strcmp(val, later[i]) == 0)
      return cli_usage_error("%s %s is not built in this decosim (built: %s)", d->name, val,
                             known);
  return cli_usage_error("unknown %s '%s' (built: %s)", d->name, val, known);
}

/* A whole positive decimal integer of at most 4 digits (no sign, no
 * blanks): thread counts. */
static int opt_threads(cli_run_opts *o, const opt_def *d, const char *val) {
  size_t len = strlen(val);
  int ok = len >= 1 && len <= 4;
  for (size_t i = 0; ok && i < len; i++) ok = val[i] >= '0' && val[i] <= '9';
  int v = ok ? atoi(val) : 0;
  if (!ok || v < 1)
    return cli_usage_error("%s needs a whole number from 1 to 9999, not '%s'", d->name, val);
  o->over.threads = v;
  return CLI_CONTINUE;
}

static int opt_output(cli_run_opts *o, const opt_def *d, const char *val) {
  if (!val[0]) return cli_usage_error("%s needs a file name", d->name);
  o->output = val; /* "-": standard output, the summary then goes to standard error */
  return CLI_CONTINUE;
}

static int opt_json(cli_run_opts *o, const opt_def *d, const char *val) {
  if (!val[0]) return cli_usage_error("%s needs a file name or '-'", d->name);
  o->json = val;
  return CLI_CONTINUE;
}

int cli_check_figure(const char *what, const char *path) {
  if (!deco_sink_plot_format(path))
    return cli_usage_error("%s '%s': the figure's format comes from its name, which must end "
                           "in .png, .svg or .pdf",
                           what, path);
  return CLI_CONTINUE;
}

static int opt_plot(cli_run_opts *o, const opt_def *d, const char *val) {
  int rc = cli_check_figure(d->name, val);
  if (rc == CLI_CONTINUE) o->plot = val;
  return rc;
}

/* --realtime[=FACTOR]: 1 when no factor is given. */
static int opt_realtime(cli_run_opts *o, const opt_def *d, const char *val) {
  double v = 1.0;
  if (val) {
    int rc = parse_number(d, val, &v);
    if (rc != CLI_CONTINUE) return rc;
    if (!(v > 0.0)) return cli_usage_error("%s must be positive, not '%s'", d->name, val);
  }
  o->over.realtime = v;
  return CLI_CONTINUE;
}

/* Adds NAME=VALUE to sets: NAME a name of the language's shape, VALUE a
 * strict number; a name given twice is refused. */
static int sets_add(cli_sets *sets, const opt_def *d, const char *val) {
  const char *eq = strchr(val, '=');
  size_t n = eq ? (size_t)(eq - val) : 0;
  int ok = n > 0 && (isalpha((unsigned char)val[0]) || val[0] == '_');
  for (size_t i = 1; ok && i < n; i++) ok = isalnum((unsigned char)val[i]) || val[i] == '_';
  if (!ok) return cli_usage_error("%s needs NAME=VALUE (a let of the model), not '%s'", d->name,
                                  val);
  double v;
  int rc = parse_number(d, eq + 1, &v);
  if (rc != CLI_CONTINUE) return rc;
  if (n > DECO_LANG_MAX_NAME)
    return cli_usage_error("%s: a name of at most %d bytes", d->name, DECO_LANG_MAX_NAME);
  for (int i = 0; i < sets->n; i++)
    if (strlen(sets->name[i]) == n && strncmp(sets->name[i], val, n) == 0)
      return cli_usage_error("%s %.*s is given twice", d->name, (int)n, val);
  if (sets->n == CLI_MAX_SETS)
    return cli_usage_error("%s: at most %d of them", d->name, CLI_MAX_SETS);
  memcpy(sets->name[sets->n], val, n);
  sets->name[sets->n][n] = '\0';
  sets->value[sets->n] = v;
  sets->n++;
  return CLI_CONTINUE;
}

int cli_sets_merge(cli_sets *a, const cli_sets *b) {
  for (int j = 0; j < b->n; j++) {
    for (int i = 0; i < a->n; i++)
      if (strcmp(a->name[i], b->name[j]) == 0)
        return cli_usage_error("--set %s is given twice", b->name[j]);
    if (a->n == CLI_MAX_SETS) return cli_usage_error("--set: at most %d of them", CLI_MAX_SETS);
    memcpy(a->name[a->n], b->name[j], sizeof a->name[0]);
    a->value[a->n++] = b->value[j];
  }
  return CLI_CONTINUE;
}

static int opt_set(cli_run_opts *o, const opt_def *d, const char *val) {
  return sets_add(&o->sets, d, val);
}

int cli_sets_add(cli_sets *sets, const char *val) {
  static const opt_def set_def = {"--set", NULL, ARG_REPEATED, -1, opt_set, NULL};
  return sets_add(sets, &set_def, val);
}

/* --live[=ADDR:PORT]: the address is checked when the server binds it. */
static int opt_live(cli_run_opts *o, const opt_def *d, const char *val) {
  if (val && !val[0]) return cli_usage_error("%s= needs ADDR:PORT (127.0.0.1:8088)", d->name);
  o->live = 1;
  o->live_addr = val;
  return CLI_CONTINUE;
}

static int opt_live_hold(cli_run_opts *o, const opt_def *d, const char *val) {
  int rc = parse_number(d, val, &o->live_hold);
  if (rc != CLI_CONTINUE) return rc;
  if (!(o->live_hold >= 0.0) || o->live_hold > 86400.0)
    return cli_usage_error("%s is seconds from 0 to 86400, not '%s'", d->name, val);
  return CLI_CONTINUE;
}

static int opt_overrun(cli_run_opts *o, const opt_def *d, const char *val) {
  if (strcmp(val, "catchup") != 0 && strcmp(val, "skip") != 0)
    return cli_usage_error("unknown %s '%s' (known: catchup, skip)", d->name, val);
  o->over.realtime_skip = strcmp(val, "skip") == 0;
  o->overrun = val;
  return CLI_CONTINUE;
}

static int opt_flag(cli_run_opts *o, const opt_def *d, const char *val) {
  (void)val;
  if (strcmp(d->name, "--quiet") == 0) o->quiet = 1;
  else if (strcmp(d->name, "--csv-exact") == 0) o->csv_exact = 1;
  else if (strcmp(d->name, "--progress") == 0) o->progress = 1;
  else o->over.fixed_step = 1;
  return CLI_CONTINUE;
}

static int opt_help(cli_run_opts *o, const opt_def *d, const char *val) {
  (void)o;
  (void)d;
  (void)val;
  cli_print_run_help(stdout);
  return CLI_OK;
}

static int opt_version(cli_run_opts *o, const opt_def *d, const char *val) {
  (void)o;
  (void)d;
  (void)val;
  cli_print_version(stdout);
  return CLI_OK;
}

static const char *const ok_precision[] = {"double", "single", NULL};
static const char *const ok_coupling[] = {"stage", "jacobi", NULL};
static const char *const later_none[] = {NULL};
static const choice_def precision_choice = {ok_precision, later_none, ""};
static const choice_def coupling_choice = {
    ok_coupling, later_none, ""};

#define LATER(name, arg, why) {name, NULL, arg, -1, opt_later, why}

static const opt_def options[] = {
    {"--method", NULL, ARG_NEEDED, DECO_KEY_METHOD, opt_method, NULL},
    {"--step", NULL, ARG_NEEDED, DECO_KEY_H, opt_number, NULL},
    {"--t-end", NULL, ARG_NEEDED, DECO_KEY_T_END, opt_number, NULL},
    {"--dt-out", NULL, ARG_NEEDED, DECO_KEY_DT_OUT, opt_number, NULL},
    {"--rtol", NULL, ARG_NEEDED, DECO_KEY_RTOL, opt_number, NULL},
    {"--atol", NULL, ARG_NEEDED, DECO_KEY_ATOL, opt_number, NULL},
    {"--target", NULL, ARG_NEEDED, DECO_KEY_TARGET, opt_number, NULL},
    {"--reference", NULL, ARG_NEEDED, DECO_KEY_REFERENCE, opt_reference, NULL},
    {"--fixed-step", NULL, ARG_NONE, -1, opt_flag, NULL},
    {"--output", "-o", ARG_NEEDED, -1, opt_output, NULL},
    {"--json", NULL, ARG_NEEDED, -1, opt_json, NULL},
    {"--quiet", NULL, ARG_NONE, -1, opt_flag, NULL},
    {"--csv-exact", NULL, ARG_NONE, -1, opt_flag, NULL},
    {"--progress", NULL, ARG_NONE, -1, opt_flag, NULL},
    {"--help", "-h", ARG_NONE, -1, opt_help, NULL},
    {"--version", NULL, ARG_NONE, -1, opt_version, NULL},
    {"--precision", NULL, ARG_NEEDED, DECO_KEY_PRECISION, opt_choice, &precision_choice},
    {"--backend", NULL, ARG_NEEDED, -1, opt_backend, NULL},
    {"--coupling", NULL, ARG_NEEDED, DECO_KEY_COUPLING, opt_choice, &coupling_choice},
    {"--threads", NULL, ARG_NEEDED, -1, opt_threads, NULL},
    {"--coupling-step", NULL, ARG_NEEDED, DECO_KEY_COUPLING_STEP, opt_number, NULL},
    {"--plot", NULL, ARG_NEEDED, -1, opt_plot, NULL},
    {"--set", NULL, ARG_REPEATED, -1, opt_set, NULL},
    {"--live", NULL, ARG_OPTIONAL, -1, opt_live, NULL},
    {"--live-hold", NULL, ARG_NEEDED, -1, opt_live_hold, NULL},
    {"--realtime", NULL, ARG_OPTIONAL, -1, opt_realtime, NULL},
    {"--overrun", NULL, ARG_NEEDED, -1, opt_overrun, NULL},
    LATER("--workers", ARG_NEEDED, "it is an option of 'decompose' in this version"),
};

/* The option named by arg (up to '=' for long options), or NULL. */
static const opt_def *find_option(const char *arg, const char **eq) {
  *eq = arg[0] == '-' && arg[1] == '-' ? strchr(arg, '=') : NULL;
  size_t n = *eq ? (size_t)(*eq - arg) : strlen(arg);
  for (size_t i = 0; i < sizeof options / sizeof options[0]; i++) {
    const opt_def *d = &options[i];
    if ((strlen(d->name) == n && strncmp(d->name, arg, n) == 0) ||
        (d->alias && !*eq && strcmp(d->alias, arg) == 0))
      return d;
  }
  return NULL;
}

/* Handles the option at argv[*i], taking its value from "=VALUE" or from the
 * next argument. */
static int one_option(int argc, char **argv, int *i, cli_run_opts *o) {
  const char *arg = argv[*i], *eq;
  const opt_def *d = find_option(arg, &eq);
  if (!d) return cli_usage_error("unknown option '%s'", arg);
  const char *val = eq ? eq + 1 : NULL;
  if (d->arg == ARG_NONE && val) return cli_usage_error("%s takes no value", d->name);
  if ((d->arg == ARG_NEEDED || d->arg == ARG_REPEATED) && !val) {
    if (*i + 1 >= argc) return cli_usage_error("%s needs a value", d->name);
    val = argv[++*i];
  }
  return d->fn(o, d, val);
}

/* The argument loop every command shares: options (through option, which
 * gets the command's own options struct) until "--", and exactly one MODEL. */
typedef int (*option_fn)(int argc, char **argv, int *i, void *o);

#define NOPTIONS (sizeof options / sizeof options[0])

/* Refuses a second use of an option that takes a value: seen has a slot per
 * table row and one more for study's --methods.  Unknown options pass, for
 * the command to name. */
static int given_once(const char *arg, unsigned char *seen) {
  const char *eq;
  const opt_def *d = find_option(arg, &eq);
  size_t slot;
  const char *name;
  if (strncmp(arg, "--methods", 9) == 0 && (arg[9] == '\0' || arg[9] == '=')) {
    slot = NOPTIONS;
    name = "--methods";
  } else if (d && (d->arg == ARG_NEEDED || d->arg == ARG_OPTIONAL)) {
    slot = (size_t)(d - options);
    name = d->name;
  } else {
    return CLI_CONTINUE;
  }
  if (seen[slot]++)
    return cli_usage_error("%s%s%s%s is given twice: it takes one value", name,
                           d && d->alias ? " (" : "", d && d->alias ? d->alias : "",
                           d && d->alias ? ")" : "");
  return CLI_CONTINUE;
}

int cli_parse_command(int argc, char **argv, const char *cmd, cli_option_fn option, void *o,
                      const char **model) {
  int only_positional = 0;
  for (int i = 1; i < argc; i++) {
    const char *arg = argv[i];
    if (!only_positional && strcmp(arg, "--") == 0) {
      only_positional = 1;
    } else if (!only_positional && arg[0] == '-' && arg[1] != '\0') {
      int rc = option(argc, argv, &i, o);
      if (rc != CLI_CONTINUE) return rc;
    } else if (*model) {
      return cli_usage_error("unexpected argument '%s' (%s takes one MODEL)", arg, cmd);
    } else {
      *model = arg;
    }
  }
  if (!*model)
    return cli_usage_error("%s needs a MODEL file (decosim %s MODEL [options])", cmd, cmd);
  return CLI_CONTINUE;
}

/* run, check and study: each option of the table at most once. */
typedef struct once_opts {
  option_fn option;
  void *o;
  unsigned char seen[NOPTIONS + 1];
} once_opts;

static int once_option(int argc, char **argv, int *i, void *p) {
  once_opts *w = p;
  int rc = given_once(argv[*i], w->seen);
  return rc == CLI_CONTINUE ? w->option(argc, argv, i, w->o) : rc;
}

static int parse_command(int argc, char **argv, const char *cmd, option_fn option, void *o,
                         const char **model) {
  once_opts w;
  memset(&w, 0, sizeof w);
  w.option = option;
  w.o = o;
  return cli_parse_command(argc, argv, cmd, once_option, &w, model);
}

static int run_option(int argc, char **argv, int *i, void *o) {
  return one_option(argc, argv, i, o);
}

int cli_parse_run(int argc, char **argv, cli_run_opts *o) {
  memset(o, 0, sizeof *o);
  deco_settings_init(&o->over);
  int rc = parse_command(argc, argv, "run", run_option, o, &o->model);
  if (rc == CLI_CONTINUE && o->csv_exact && !o->output)
    return cli_usage_error("--csv-exact adds columns to the CSV: it needs -o FILE");
  if (rc == CLI_CONTINUE && o->live_hold > 0.0 && !o->live)
    return cli_usage_error("--live-hold keeps the live view up after the run: it needs --live");
  if (rc == CLI_CONTINUE && o->overrun && !(o->over.realtime > 0.0))
    return cli_usage_error("--overrun says what a late frame of --realtime does: it needs "
                           "--realtime");
  return rc;
}

/* The options check accepts; every other option of the table belongs to run. */
static int check_accepts(const opt_def *d) {
  static const char *const names[] = {"--t-end", "--method", "--step",    "--plot", "--json",
                                      "--quiet", "--help",   "--version", "--set"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcmp(d->name, names[i]) == 0) return 1;
  return 0;
}

/* One option of check: parsed by the table into a scratch cli_run_opts. */
static int check_option(int argc, char **argv, int *i, void *opts) {
  cli_check_opts *o = opts;
  const char *eq;
  const opt_def *d = find_option(argv[*i], &eq);
  if (!d) return cli_usage_error("unknown option '%s'", argv[*i]);
  if (!check_accepts(d))
    return cli_usage_error("%s is an option of run, not of check", d->name);
  if (strcmp(d->name, "--help") == 0) {
    if (eq) return cli_usage_error("%s takes no value", d->name);
    cli_print_check_help(stdout);
    return CLI_OK;
  }
  cli_run_opts r;
  memset(&r, 0, sizeof r);
  deco_settings_init(&r.over);
  int rc = one_option(argc, argv, i, &r);
  if (rc != CLI_CONTINUE) return rc;
  if (r.over.given & (1u << DECO_KEY_T_END)) {
    o->t_end = r.over.t_end;
    o->has_t_end = 1;
  }
  if (r.over.given & (1u << DECO_KEY_METHOD)) memcpy(o->method, r.over.method, sizeof o->method);
  if (r.over.given & (1u << DECO_KEY_H)) {
    o->h = r.over.h;
    o->has_h = 1;
  }
  if (r.plot) o->plot = r.plot;
  if (r.json) o->json = r.json;
  if (r.quiet) o->quiet = 1;
  return cli_sets_merge(&o->sets, &r.sets);
}

int cli_parse_check(int argc, char **argv, cli_check_opts *o) {
  memset(o, 0, sizeof *o);
  return parse_command(argc, argv, "check", check_option, o, &o->model);
}

/* The options study accepts besides --methods (parsed by study_option). */
static int study_accepts(const opt_def *d) {
  static const char *const names[] = {"--target", "--t-end", "--dt-out",  "--precision",
                                      "--json",   "--quiet", "--version", "--set"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcmp(d->name, names[i]) == 0) return 1;
  return 0;
}

/* --methods a,b,...: each a known method other than exact (the reference). */
static int study_methods(cli_study_opts *o, const char *val) {
  o->nmethods = 0;
  const char *p = val;
  for (;;) {
    const char *comma = strchr(p, ',');
    size_t n = comma ? (size_t)(comma - p) : strlen(p);
    char name[DECO_WORD_MAX];
    if (n == 0 || n >= sizeof name)
      return cli_usage_error("--methods needs a comma-separated list of methods, not '%s'", val);
    memcpy(name, p, n);
    name[n] = '\0';
    const deco_stepper_type *t = deco_stepper_type_lookup(name);
    if (!t) return cli_usage_error("--methods: unknown method '%s'", name);
    if (deco_stepper_type_flags(t) & DECO_STEPPER_EXACT)
      return cli_usage_error("--methods: %s is the reference, not a method to study", name);
    if (o->nmethods >= CLI_STUDY_MAX_METHODS)
      return cli_usage_error("--methods: too many methods");
    o->methods[o->nmethods++] = deco_stepper_type_name(t);
    if (!comma) return CLI_CONTINUE;
    p = comma + 1;
  }
}

/* One option of study: --methods and --help here, the others by the table
 * into a scratch cli_run_opts whose settings are merged into o. */
static int study_option(int argc, char **argv, int *i, void *opts) {
  cli_study_opts *o = opts;
  const char *arg = argv[*i], *eq;
  if (strncmp(arg, "--methods", 9) == 0 && (arg[9] == '\0' || arg[9] == '=')) {
    if (arg[9] == '=') return study_methods(o, arg + 10);
    if (*i + 1 >= argc) return cli_usage_error("--methods needs a value");
    return study_methods(o, argv[++*i]);
  }
  const opt_def *d = find_option(arg, &eq);
  if (!d) return cli_usage_error("unknown option '%s'", arg);
  if (strcmp(d->name, "--help") == 0) {
    if (eq) return cli_usage_error("%s takes no value", d->name);
    cli_print_study_help(stdout);
    return CLI_OK;
  }
  if (!study_accepts(d)) return cli_usage_error("%s is an option of run, not of study", d->name);
  cli_run_opts r;
  memset(&r, 0, sizeof r);
  r.over = o->over;
  int rc = one_option(argc, argv, i, &r);
  if (rc != CLI_CONTINUE) return rc;
  o->over = r.over;
  if (r.json) o->json = r.json;
  if (r.quiet) o->quiet = 1;
  if ((rc = cli_sets_merge(&o->sets, &r.sets)) != CLI_CONTINUE) return rc;
  return CLI_CONTINUE;
}

int cli_parse_study(int argc, char **argv, cli_study_opts *o) {
  memset(o, 0, sizeof *o);
  deco_settings_init(&o->over);
  return parse_command(argc, argv, "study", study_option, o, &o->model);
}

void cli_print_version(FILE *out) { fprintf(out, "decosim %s\n", deco_version()); }

void cli_print_help(FILE *out) {
  fputs("Usage: decosim COMMAND [options]\n"
        "\n"
        "Simulate continuous-time linear models (transfer functions, state space,\n"
        "gains, sums) and report the error against the exact solution.\n"
        "\n"
        "Commands:\n"
        "  run MODEL [options]  simulate MODEL (a .deco file), print a summary and\n"
        "                       write the outputs\n"
        "  check MODEL          analyse MODEL: poles, stability, the largest stable\n"
        "                       step of each method, DC gains, step response metrics\n"
        "  study MODEL          error against step for each method, the fitted order\n"
        "                       and the largest step meeting a target accuracy\n"
        "  decompose MODEL      the subsystems of MODEL, their coupling and their\n"
        "                       placement on workers (--workers P)\n"
        "  compare MODEL        every backend of this build in both precisions: the\n"
        "                       values at t_end beside the exact ones, and whether\n"
        "                       each run is bitwise serial's\n"
        "  plot RUN.csv -o FILE the figure of a saved run (the CSV of 'run -o')\n"
        "  bode MODEL           the frequency response of each input-output pair, its\n"
        "                       gain and phase margins and its bandwidth\n"
        "\n"
        "Options:\n"
        "  -h, --help           show this help ('decosim run --help', 'decosim check\n"
        "                       --help', 'decosim study --help': the options of each\n"
        "                       command)\n"
        "  --version            show the version\n"
        "\n"
        "Exit status: 0 success, 1 the run failed, 2 bad input or usage; a signal\n"
        "(SIGINT, SIGTERM, SIGHUP) ends decosim by that signal (130, 143, 129 in a shell).\n",
        out);
}

/* The method names, from the integrator's own table. */
/* The method names, wrapped at 79 columns under the option's text. */
static void print_methods(FILE *out) {
  int n = 0, col = 23;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  fputs("                       ", out);
  for (int i = 0; i < n; i++) {
    const char *name = deco_stepper_type_name(all[i]);
    int w = (int)strlen(name) + 1;
    if (i > 0 && col + 1 + w > 79) {
      fputs(",\n                       ", out);
      col = 23;
    } else if (i > 0) {
      fputs(", ", out);
      col += 2;
    }
    fputs(name, out);
    col += w - 1;
  }
  fputs(n == 0 ? "(none)\n" : "\n", out);
}

/* The backends this build has (deco_backend_types), on the --backend line. */
static void print_backends(FILE *out) {
  int n = 0;
  const deco_backend_type *const *t = deco_backend_types(&n);
  fputs("  --backend B          ", out);
  for (int i = 0; i < n; i++)
    fprintf(out, "%s%s%s", i ? (i + 1 == n ? " or " : ", ") : "", deco_backend_type_name(t[i]),
            i == 0 ? " (default)" : "");
  fputs("; every backend gives\n"
        "                       serial's bits; mpi and hybrid run under mpirun (rank 0\n"
        "                       gathers, the others compute)\n",
        out);
}

void cli_print_run_help(FILE *out) {
  fputs("Usage: decosim run MODEL [options]\n"
        "\n"
        "Simulate MODEL, print the run and its error against the exact solution,\n"
        "and write the outputs.  Options override the model's simulate line and\n"
        "take their value as '--opt VALUE' or '--opt=VALUE'.\n"
        "\n"
        "  --method M           integration method (default rk4), one of\n",
        out);
  print_methods(out);
  fputs("                       or auto (with --target: the cheapest method meeting it)\n"
        "  --step H             step in seconds (default dt_out)\n"
        "  --target X           largest max rel error allowed: pick the largest step\n"
        "                       meeting X (and the method, with --method auto or no\n"
        "                       method given); steps above dt_out take their samples\n"
        "                       from the cubic Hermite interpolant; above 2000 states\n"
        "                       the choice comes from the extreme poles (auto:\n"
        "                       chebyshev or taylor) or a pilot run; exit 1 when the\n"
        "                       run misses it\n"
        "  --t-end T            end time in seconds (needed unless the model gives it)\n"
        "  --dt-out T           output interval in seconds (default t_end/1000)\n"
        "  --rtol X, --atol X   tolerances of dopri5 (default 1e-6, 1e-9); rtol is also\n"
        "                       the series tolerance of taylor and chebyshev\n"
        "  --fixed-step         run dopri5 at the fixed step H\n"
        "  --reference R        exact, estimate or none (default exact where feasible)\n"
        "  --precision P        double (default) or single: the state's type and its\n"
        "                       arithmetic; a single run also shows its round-off\n"
        , out);
  print_backends(out);
  fputs("  --threads T          openmp: threads (default: cores, at most one per\n"
        "                       subsystem); hybrid: threads per computing rank\n"
        "                       (default 2)\n"
        "  --coupling C         stage (default): coupling values exchanged at every\n"
        "                       stage, serial's bits on every backend; jacobi: each\n"
        "                       subsystem on its own over a macro step, reading the\n"
        "                       others as they were at its start (co-simulation)\n"
        "  --coupling-step H    jacobi: the macro step (default: the step)\n"
        "  -o, --output FILE    write every sample to FILE as CSV ('-': standard output;\n"
        "                       the summary then goes to standard error)\n"
        "  --json FILE          write the run summary as JSON to FILE ('-': standard\n"
        "                       output; the summary then goes to standard error)\n"
        "  --realtime[=F]       release each output sample at its time on the wall\n"
        "                       clock (F: that many times faster; default 1)\n"
        "  --overrun M          catchup (default) or skip: a late frame of --realtime\n"
        "                       is released at once either way; skip lets a live view\n"
        "                       drop it (files never lose one)\n"
        "  --set NAME=VALUE     replace the model's let NAME (a constant) by VALUE, for\n"
        "                       parameter sweeps; repeat it for other names\n"
        "  --live[=ADDR:PORT]   serve the run to a browser while it goes on (default\n"
        "                       127.0.0.1:8088; port 0 picks a free one): every output\n"
        "                       and its error charted live; the address goes to\n"
        "                       standard error\n"
        "  --live-hold S        keep the live view up S seconds after the run\n"
        "  --csv-exact          with -o: a column NAME exact [unit] after the outputs\n"
        "                       for each, the exact solution ('decosim plot' draws it)\n"
        "  --plot FILE          draw every output (the first 16) over t into FILE,\n"
        "                       .png (1600x1200), .svg or .pdf: the exact solution\n"
        "                       dashed under the run, the error below each panel\n"
        "  --quiet              print no summary (warnings and errors still appear)\n"
        "  --progress           the phase and its percentage on standard error from\n"
        "                       1 s on, also when it is not a terminal (on a terminal\n"
        "                       it is shown anyway, unless --quiet)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "An option that takes a value is given at most once.  Numbers are decimal\n"
        "(hex, inf and nan are refused).\n"
        "Output files: a regular file is written to a temporary FILE.XXXXXX.partial in\n"
        "its directory and renamed onto FILE when complete; a device or FIFO is written\n"
        "in place; a symbolic link's target is replaced.  A directory, two outputs that\n"
        "are one file, and an output that is one of the model's files are refused.\n"
        "After a failure the temporary is cut to whole lines and named, or removed\n"
        "when it holds no sample.\n"
        "Exit status: 0 success, 1 the run failed (divergence, a write failing mid-run,\n"
        "out of memory, a missed --target), 2 bad input or usage; SIGINT, SIGTERM and\n"
        "SIGHUP end the process by that signal (130, 143, 129 in a shell).\n",
        out);
}

/* The methods study leaves out by default, and why: those the study's
 * default set excludes by their flags (src/experiment/study.c), named from
 * the registry so that a new one is not forgotten here. */
static void print_skipped(FILE *out) {
  int n = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  for (int i = 0; i < n; i++) {
    unsigned f = deco_stepper_type_flags(all[i]);
    if (!(f & (DECO_STEPPER_EXACT | DECO_STEPPER_FREE))) continue;
    fprintf(out, "                         %-10s %s\n", deco_stepper_type_name(all[i]),
            (f & DECO_STEPPER_EXACT)     ? "the exact solution, the reference itself"
            : (f & DECO_STEPPER_SEGMENT) ? "free steps from the spectrum's segment"
                                         : "free steps from its series tolerance");
  }
}

void cli_print_study_help(FILE *out) {
  fputs("Usage: decosim study MODEL [options]\n"
        "\n"
        "For each method, run MODEL over a geometric range of steps h = dt_out/m (from\n"
        "near the largest stable step, halving, about 8-10 points), measure the max\n"
        "rel error of each run against the exact solution (computed once), fit the\n"
        "order over the asymptotic points, and find the largest step meeting the\n"
        "target by bisection, checked by running it.  Both precisions unless\n"
        "--precision names one.\n"
        "\n"
        "  --target X           target max rel error (default 0.002)\n"
        "  --methods a,b,...    methods to study (default every method with a step to\n"
        "                       vary; dopri5 runs its tableau at fixed steps); skipped:\n",
        out);
  print_skipped(out);
  fputs("  --precision P        double or single (default: both, double first)\n"
        "  --t-end T            end time in seconds (needed unless the model gives it)\n"
        "  --dt-out T           output interval: the largest step tested\n"
        "  --set NAME=VALUE     replace the model's let NAME by VALUE (repeatable)\n"
        "  --json FILE          write the study as JSON to FILE ('-': standard output;\n"
        "                       the tables then go to standard error)\n"
        "  --quiet              print no tables (warnings and errors still appear)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "The JSON file is written as the run's is (see 'decosim run --help').\n"
        "Exit status: 0 success, 1 the study failed, 2 bad input or usage; a signal\n"
        "ends decosim by that signal (130, 143, 129 in a shell).\n",
        out);
}

void cli_print_check_help(FILE *out) {
  fputs("Usage: decosim check MODEL [options]\n"
        "\n"
        "Parse and assemble MODEL, then print its poles (the eigenvalues of A) and\n"
        "stability, the zeros and poles of each transfer function, the largest\n"
        "stable step of each method, the DC gain from each input to each output,\n"
        "and the step response metrics of each output driven by step inputs\n"
        "(steady state, rise time, settling time, overshoot, peak) over [0, t_end];\n"
        "and whether the method and step a run would take are stable: h times every\n"
        "pole inside the method's stability region.\n"
        "\n"
        "  --t-end T            end time of the step metrics (default: the model's)\n"
        "  --method M           the method to check (default: the simulate line's, or\n"
        "                       rk4), one of\n",
        out);
  print_methods(out);
  fputs("  --step H             the step to check in seconds (default: the simulate\n"
        "                       line's h, or its dt_out)\n"
        "  --plot FILE          draw the exact step responses with their step\n"
        "                       information, and h times every pole over the\n"
        "                       stability regions, into FILE: .png (1600x1200),\n"
        "                       .svg or .pdf\n"
        "  --set NAME=VALUE     replace the model's let NAME by VALUE (repeatable)\n"
        "  --json FILE          write the analysis as JSON to FILE ('-': standard\n"
        "                       output; the tables then go to standard error)\n"
        "  --quiet              print no tables (warnings and errors still appear)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "The JSON file and the figure are written as the run's are (see 'decosim run\n"
        "--help').\n"
        "Exit status: 0 success, 1 the analysis failed, 2 bad input or usage; a signal\n"
        "ends decosim by that signal (130, 143, 129 in a shell).\n",
        out);
}
