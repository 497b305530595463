/* `decosim compare`: run one model on every backend this decosim has, in
 * each precision, and print the seed paper's Table 1 for it (each output's
 * value at t_end per backend, the exact value, the largest differences) with
 * the check the paper could not make: whether every backend's run is
 * serial's, bit for bit, over every sample.
 *
 * Each run is `decosim run` of this very binary (child.c: /proc/self/exe,
 * never PATH), started as a child process with posix_spawn; mpi and hybrid
 * go through the mpirun found on PATH.  Running the real command, rather
 * than calling the library here, is the point: mpi and hybrid need a job of
 * their own (MPI_Init, one process per rank), and the bits compared are the
 * bits `decosim run` writes, CSV against CSV, byte for byte.  Every run
 * writes its CSV, JSON and output into a private directory (mkdtemp), which
 * is removed at the end whatever happens, a caught signal included: the
 * child's process group is killed first (child_run).
 *
 * The model is read, built, assembled and its settings resolved here first,
 * as run does it, so that bad input is reported once, with its place, before
 * any child starts (exit 2); the children then see the same flags and
 * resolve the same settings.  The subsystem count fits the default worker
 * counts (--threads 2 on a one-block model would be refused by openmp); a
 * count given that cannot fit is a usage error.
 *
 * Options are parsed here, in the manner of args.c and decompose.c (a value
 * as '--opt VALUE' or '--opt=VALUE', each valued option once, "--" ending the
 * options, one MODEL), because compare shares only a few of run's: the
 * numbers are parsed as run parses them and passed on to each child as
 * written. */
#include "compare.h"
#include "child.h"
#include "cli.h"
#include "load.h"

#include <errno.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "decosim/exec.h"
#include "decosim/observe.h"
#include "decosim/partition.h"

#define MAX_COUNT 9999 /* --threads and --ranks, as run's --threads */
#define DEFAULT_THREADS 2
#define DEFAULT_RANKS 3

/* ---- Options ---- */

const char *const compare_opt_names[NOPTS] = {
    "--method",         "--step",    "--t-end", "--dt-out",       "--precision",
    "--coupling",       "--coupling-step", "--threads", "--ranks", "--hybrid-ranks",
    "--hybrid-threads", "--json",    "--quiet", "--help",         "--version"};

/* Options of run that compare does not take: named as such, not as unknown. */
static const char *const run_only[] = {
    "--rtol",     "--atol",     "--target",        "--reference", "--fixed-step", "--output",
    "-o",         "--plot",     "--live",    "--live-hold", "--realtime", "--overrun",
    "--workers",  "--csv-exact", "--progress"};

void cli_print_compare_help(FILE *out) {
  fputs("Usage: decosim compare MODEL [options]\n"
        "\n"
        "Run MODEL on every computing environment this decosim has (serial, openmp,\n"
        "mpi, hybrid), in double and in single precision, and print each output's\n"
        "value at t_end on each, the exact value, the largest differences from\n"
        "serial and from the exact value, and whether each backend's run is\n"
        "bitwise identical to serial's (every sample of every output, the CSV files\n"
        "compared byte for byte).  Each run is 'decosim run' of this decosim as a\n"
        "child process; mpi and hybrid run through the mpirun found on PATH (without\n"
        "one they are skipped, with the reason).\n"
        "\n"
        "  --method M           integration method (default: the model's, else rk4)\n"
        "  --step H             step in seconds (default: the model's, else dt_out)\n"
        "  --t-end T            end time in seconds (needed unless the model gives it)\n"
        "  --dt-out T           output interval in seconds (default t_end/1000)\n"
        "  --precision P        double or single (default: both, double first; also\n"
        "                       the model's precision = when it gives one)\n"
        "  --coupling C         stage (default) or jacobi, as for run: with jacobi\n"
        "                       every backend runs every method, and each is\n"
        "                       compared with serial jacobi\n"
        "  --coupling-step H    the macro step of jacobi (default: the step)\n"
        "  --threads T          openmp threads (default 2)\n"
        "  --ranks P            mpi ranks: rank 0 gathers, P - 1 compute (default 3,\n"
        "                       at least 2)\n"
        "  --hybrid-ranks P     hybrid ranks, as --ranks (default 3)\n"
        "  --hybrid-threads T   threads of each computing hybrid rank (default 2)\n"
        "  --set NAME=VALUE     replace the model's let NAME by VALUE in every run\n"
        "                       (repeat it for other names)\n"
        "  --json FILE          write the comparison as JSON to FILE ('-': standard\n"
        "                       output; the tables then go to standard error)\n"
        "  --quiet              print no tables (warnings and errors still appear)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "A backend runs at most one worker per subsystem: a default that would need\n"
        "more is lowered to fit the model, a count given that does not fit is an\n"
        "error.  mpirun gets --oversubscribe when the job's processes (ranks; ranks x\n"
        "threads for hybrid) exceed the cores.  Open MPI's mpirun refuses to run as\n"
        "root unless OMPI_ALLOW_RUN_AS_ROOT=1 and OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 are\n"
        "in the environment.  Threads run on small models only with\n"
        "DECOSIM_OMP_MIN_STATES=0 (else on fewer, with a warning; the bits are the\n"
        "same either way).\n"
        "The JSON file is written as the run's is (see 'decosim run --help').\n"
        "Exit status: 0 success (a backend that differs from serial is reported, not a\n"
        "failure), 1 a run failed, 2 bad input or usage (also mpirun refusing to run as\n"
        "root); a signal stops the run in progress and ends decosim by that signal\n"
        "(130, 143, 129 in a shell).\n",
        out);
}

/* --step, --t-end, --dt-out: as run reads them (the whole argument one
 * decimal number, finite, positive). */
static int parse_number(const char *name, const char *val, double *v) {
  int kind = deco_number_read(val, strlen(val), v);
  if (kind == DECO_NUMBER_SYNTAX)
    return cli_usage_error("%s needs a number, not '%s'", name, val);
  if (kind == DECO_NUMBER_SUBNORMAL)
    fprintf(stderr, "decosim: warning: %s '%s' %s\n", name, val, deco_number_problem(kind));
  else if (kind != DECO_NUMBER_OK)
    return cli_usage_error("%s: '%s' %s", name, val, deco_number_problem(kind));
  if (!(*v > 0.0))
    return cli_usage_error("%s must be positive, not '%s'", name, val);
  return CLI_CONTINUE;
}

/* Threads and ranks: a whole decimal number, least..MAX_COUNT. */
static int parse_count(const char *name, const char *val, int least, int *out) {
  size_t n = strlen(val);
  int ok = n >= 1 && n <= 4;
  for (size_t i = 0; ok && i < n; i++)
    ok = val[i] >= '0' && val[i] <= '9';
  int v = ok ? atoi(val) : 0;
  if (ok && v >= 1 && v < least)
    return cli_usage_error("%s needs at least %d (rank 0 gathers, the others compute), not '%s'",
                           name, least, val);
  if (!ok || v < least)
    return cli_usage_error("%s needs a whole number from %d to %d, not '%s'", name, least,
                           MAX_COUNT, val);
  *out = v;
  return CLI_CONTINUE;
}

static int parse_value(compare_opts *o, int k, const char *val) {
  const char *name = compare_opt_names[k];
  o->text[k] = val;
  switch (k) {
  case OPT_STEP:
  case OPT_T_END:
  case OPT_DT_OUT:
  case OPT_COUPLING_STEP:
    return parse_number(name, val, &o->number[k]);
  case OPT_COUPLING:
    if (strcmp(val, "stage") != 0 && strcmp(val, "jacobi") != 0)
      return cli_usage_error("unknown --coupling '%s' (known: stage, jacobi)", val);
    return CLI_CONTINUE;
  case OPT_THREADS:
  case OPT_HYBRID_THREADS:
    return parse_count(name, val, 1, &o->count[k]);
  case OPT_RANKS:
  case OPT_HYBRID_RANKS:
    return parse_count(name, val, 2, &o->count[k]);
  case OPT_PRECISION:
    if (strcmp(val, "double") != 0 && strcmp(val, "single") != 0)
      return cli_usage_error("unknown --precision '%s' (known: double, single)", val);
    return CLI_CONTINUE;
  case OPT_METHOD:
    if (!val[0])
      return cli_usage_error("--method needs a value");
    if (strlen(val) >= DECO_WORD_MAX)
      return cli_usage_error("--method: '%.40s...' is too long", val);
    return CLI_CONTINUE; /* known or not: the settings say (as for run) */
  default:
    if (!val[0])
      return cli_usage_error("--json needs a file name or '-'");
    return CLI_CONTINUE;
  }
}

static int refuse_run_option(const char *arg, size_t n) {
  for (size_t i = 0; i < sizeof run_only / sizeof *run_only; i++)
    if (strlen(run_only[i]) == n && strncmp(run_only[i], arg, n) == 0)
      return cli_usage_error("%s is an option of run, not of compare", run_only[i]);
  if (n == 9 && strncmp(arg, "--backend", n) == 0)
    return cli_usage_error("--backend is an option of run: compare runs every backend");
  return cli_usage_error("unknown option '%s'", arg);
}

/* The option at argv[*i] (name up to '=' for long options). */
static int one_option(int argc, char **argv, int *i, compare_opts *o, unsigned char *seen) {
  const char *arg = argv[*i];
  const char *eq = arg[1] == '-' ? strchr(arg, '=') : NULL;
  size_t n = eq ? (size_t)(eq - arg) : strlen(arg);
  if (n == 5 && strncmp(arg, "--set", 5) == 0) {
    /* Repeatable, for different names: checked here, passed to each run. */
    const char *val = eq ? eq + 1 : NULL;
    if (!val) {
      if (*i + 1 >= argc)
        return cli_usage_error("--set needs a value");
      val = argv[++*i];
    }
    int rc = cli_sets_add(&o->sets, val);
    if (rc == CLI_CONTINUE)
      o->set_text[o->sets.n - 1] = val;
    return rc;
  }
  int k = -1;
  for (int j = 0; j < NOPTS; j++)
    if (strlen(compare_opt_names[j]) == n && strncmp(compare_opt_names[j], arg, n) == 0)
      k = j;
  if (k < 0 && strcmp(arg, "-h") == 0)
    k = OPT_HELP;
  if (k < 0)
    return refuse_run_option(arg, n);
  if (k >= NVALUED) {
    if (eq)
      return cli_usage_error("%s takes no value", compare_opt_names[k]);
    if (k == OPT_QUIET) {
      o->quiet = 1;
      return CLI_CONTINUE;
    }
    if (k == OPT_HELP)
      cli_print_compare_help(stdout);
    else
      cli_print_version(stdout);
    return CLI_OK;
  }
  if (seen[k]++)
    return cli_usage_error("%s is given twice: it takes one value", compare_opt_names[k]);
  const char *val = eq ? eq + 1 : NULL;
  if (!val) {
    if (*i + 1 >= argc)
      return cli_usage_error("%s needs a value", compare_opt_names[k]);
    val = argv[++*i];
  }
  return parse_value(o, k, val);
}

typedef struct compare_parse {
  compare_opts *o;
  unsigned char seen[NVALUED];
} compare_parse;

static int option(int argc, char **argv, int *i, void *p) {
  compare_parse *w = p;
  return one_option(argc, argv, i, w->o, w->seen);
}

static int parse(int argc, char **argv, compare_opts *o) {
  memset(o, 0, sizeof *o);
  compare_parse w;
  memset(&w, 0, sizeof w);
  w.o = o;
  return cli_parse_command(argc, argv, "compare", option, &w, &o->model);
}

/* ---- The backends ---- */

/* How each backend runs (the options that set its ranks under mpirun and
 * its threads).  A backend of the registry that is not listed runs as
 * serial does, or under mpirun with the default ranks when it is an MPI one
 * (cli_mpi_backend). */
static const compare_recipe recipes[] = {
    {"serial", -1, -1},
    {"openmp", -1, OPT_THREADS},
    {"mpi", OPT_RANKS, -1},
    {"hybrid", OPT_HYBRID_RANKS, OPT_HYBRID_THREADS},
};

static const compare_recipe *recipe_of(const char *name) {
  for (size_t i = 0; i < sizeof recipes / sizeof *recipes; i++)
    if (strcmp(recipes[i].name, name) == 0)
      return &recipes[i];
  return NULL;
}

/* The counts of l from the options, the defaults lowered to the model's
 * subsystems (threads first, then ranks); a count given that cannot fit is a
 * usage error naming it. */
static int fit_lane(compare_state *c, compare_lane *l) {
  const compare_opts *o = c->o;
  int ro = l->r ? l->r->ranks_opt : -1, to = l->r ? l->r->threads_opt : -1;
  int ranks_given = ro >= 0 && o->count[ro] > 0, threads_given = to >= 0 && o->count[to] > 0;
  if (l->mpi)
    l->ranks = ranks_given ? o->count[ro] : DEFAULT_RANKS;
  if (to >= 0)
    l->threads = threads_given ? o->count[to] : DEFAULT_THREADS;
  if (c->nsub == 0) {
    /* No states: nothing to place on a worker.  openmp runs it on one. */
    if (l->mpi)
      l->skip = "the model has no states: nothing to place on computing ranks";
    else if (l->threads > 0)
      l->threads = 1;
    return CLI_OK;
  }
  int computing = l->mpi ? l->ranks - 1 : 1;
  if (compare_lane_workers(l) > c->nsub && to >= 0 && !threads_given)
    l->threads = c->nsub / computing > 1 ? c->nsub / computing : 1;
  if (compare_lane_workers(l) > c->nsub && l->mpi && !ranks_given)
    l->ranks = c->nsub / (l->threads > 0 ? l->threads : 1) + 1;
  if (compare_lane_workers(l) <= c->nsub)
    return CLI_OK;
  char what[64];
  compare_describe_workers(l, what, sizeof what);
  const char *given = ranks_given && threads_given ? "fewer ranks or threads"
                      : ranks_given                ? "fewer ranks"
                                                   : "fewer threads";
  char workers[96];
  if (l->mpi)
    snprintf(workers, sizeof workers, "%d workers (%s)", compare_lane_workers(l), what);
  else
    snprintf(workers, sizeof workers, "%s", what);
  return cli_usage_error("%s would run %s but %s has only %d subsystem%s: give %s (at most one "
                         "worker a subsystem)",
                         l->name, workers, o->model, c->nsub, c->nsub == 1 ? "" : "s", given);
}

/* Every backend of the registry, serial first (deco_backend_types). */
static int plan_lanes(compare_state *c) {
  int n = 0;
  const deco_backend_type *const *types = deco_backend_types(&n);
  int have_mpirun = child_find_on_path("mpirun", c->mpirun, sizeof c->mpirun);
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  if (cores < 1)
    cores = 1;
  for (int i = 0; i < n && c->nlanes < COMPARE_MAX_BACKENDS; i++) {
    compare_lane *l = &c->lanes[c->nlanes++];
    memset(l, 0, sizeof *l);
    l->name = deco_backend_type_name(types[i]);
    l->r = recipe_of(l->name);
    l->mpi = cli_mpi_backend(l->name);
    int rc = fit_lane(c, l);
    if (rc != CLI_OK)
      return rc;
    if (l->mpi && !l->skip && !have_mpirun)
      l->skip = "mpirun is not on PATH";
    /* Open MPI refuses more ranks than slots (cores) unless told; a hybrid
     * job's threads count too, as they want cores of their own. */
    long procs = (long)l->ranks * (l->threads > 0 ? l->threads : 1);
    l->oversubscribe = l->mpi && procs > cores;
  }
  return CLI_OK;
}

/* ---- Stages before the runs ---- */

static int report(compare_state *c, int about_model) {
  if (!cli_signal_caught() && deco_ctx_status(c->ctx) != DECO_EINTERRUPT)
    cli_model_report(&c->mf, about_model);
  return cli_exit_status(deco_ctx_status(c->ctx), 0);
}

static int plan_json(compare_state *c) {
  return cli_outputs_plan(&c->outs, c->ctx, c->o->text[OPT_JSON], "--json", DECO_OUTFILE_WHOLE,
                          &c->json_out);
}

/* Each run reads the model again: a pipe or a device would give the first
 * its bytes and the others nothing. */
static int read_model(compare_state *c) {
  struct stat st;
  if (stat(c->o->model, &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
    fprintf(stderr,
            "decosim: '%s' is not a regular file: compare runs the model once for every "
            "backend and precision, so it must be a file that can be read again\n",
            c->o->model);
    return CLI_USAGE;
  }
  deco_ctx_set_phase(c->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&c->mf, c->ctx, c->o->model);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static int load(compare_state *c) {
  c->mf.sets = &c->o->sets;
  int rc = cli_model_load(&c->mf);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static void give(deco_settings *s, int key) {
  s->given |= 1u << key;
  s->loc[key] = DECO_NOLOC;
}

/* The flags over the model's simulate line, resolved as run resolves them;
 * an error at no place is about a flag (a usage error). */
static int settings(compare_state *c) {
  deco_settings *s = &c->mf.settings;
  const compare_opts *o = c->o;
  if (o->text[OPT_T_END]) {
    s->t_end = o->number[OPT_T_END];
    give(s, DECO_KEY_T_END);
  }
  if (o->text[OPT_STEP]) {
    s->h = o->number[OPT_STEP];
    give(s, DECO_KEY_H);
  }
  if (o->text[OPT_DT_OUT]) {
    s->dt_out = o->number[OPT_DT_OUT];
    give(s, DECO_KEY_DT_OUT);
  }
  if (o->text[OPT_METHOD]) {
    snprintf(s->method, sizeof s->method, "%s", o->text[OPT_METHOD]);
    give(s, DECO_KEY_METHOD);
  }
  if (o->text[OPT_PRECISION]) {
    snprintf(s->precision, sizeof s->precision, "%s", o->text[OPT_PRECISION]);
    give(s, DECO_KEY_PRECISION);
  }
  if (o->text[OPT_COUPLING]) {
    snprintf(s->coupling, sizeof s->coupling, "%s", o->text[OPT_COUPLING]);
    give(s, DECO_KEY_COUPLING);
  }
  if (o->text[OPT_COUPLING_STEP]) {
    s->coupling_step = o->number[OPT_COUPLING_STEP];
    give(s, DECO_KEY_COUPLING_STEP);
  }
  if (deco_settings_resolve(c->ctx, s) != DECO_OK) {
    if (deco_ctx_loc(c->ctx).file)
      return report(c, 1);
    cli_model_warnings(&c->mf);
    return cli_usage_error("%s", deco_ctx_message(c->ctx));
  }
  cli_model_warnings(&c->mf);
  /* As study: both precisions unless a flag or the model names one. */
  if (s->given & (1u << DECO_KEY_PRECISION)) {
    c->nprec = 1;
    c->prec[0] = strcmp(s->precision, "single") == 0 ? "single" : "double";
  } else {
    c->nprec = 2;
    c->prec[0] = "double";
    c->prec[1] = "single";
  }
  return CLI_OK;
}

/* The system as a run splits it (decompose BLOCK into N), for its
 * subsystems: the workers a backend may have. */
static int assemble(compare_state *c) {
  if (!(c->sys = deco_system_assemble(c->ctx, c->mf.model)))
    return report(c, 1);
  cli_model_warnings(&c->mf);
  deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  deco_system *split = deco_experiment_split(c->ctx, c->sys);
  if (!split && deco_ctx_status(c->ctx) != DECO_OK)
    return report(c, 1);
  deco_partition *p = deco_partition_build(c->ctx, split ? split : c->sys, 1);
  deco_system_free(split);
  if (!p)
    return report(c, 1);
  c->nsub = deco_partition_nsub(p);
  deco_partition_free(p);
  return plan_lanes(c);
}

static int prepare(compare_state *c) {
  int err = child_self_exe(c->exe, sizeof c->exe);
  if (err) {
    fprintf(stderr,
            "decosim: error: cannot find this decosim's own binary to run it again "
            "(/proc/self/exe): %s\n",
            err == ENOENT ? "it was removed or replaced while it ran" : strerror(err));
    return CLI_FAILED;
  }
  int rc = cli_outputs_create(&c->outs, c->ctx);
  if (rc != CLI_OK)
    return rc;
  err = child_tmpdir_make("compare", c->dir, sizeof c->dir);
  if (err) {
    fprintf(stderr, "decosim: error: cannot make a temporary directory under %s: %s\n",
            getenv("TMPDIR") && getenv("TMPDIR")[0] ? getenv("TMPDIR") : "/tmp", strerror(err));
    c->dir[0] = '\0';
    return CLI_FAILED;
  }
  deco_ctx_set_phase(c->ctx, DECO_PHASE_INTEGRATION);
  return CLI_OK;
}

static int present(compare_state *c) {
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet)
    compare_print_tables(out, c);
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(c->ctx, c->json_out, compare_write_json, c);
}

/* ---- The command ---- */

static void cleanup(compare_state *c) {
  if (c->dir[0]) {
    int err = child_tmpdir_remove(c->dir);
    if (err)
      fprintf(stderr, "decosim: warning: cannot remove the temporary directory %s: %s\n", c->dir,
              strerror(err));
  }
  for (int i = 0; i < c->nruns; i++)
    json_decref(c->runs[i].doc);
  for (int i = 0; i < c->nrelayed; i++)
    free(c->relayed[i]);
  cli_outputs_free(&c->outs);
  deco_system_free(c->sys);
  cli_model_clear(&c->mf);
  deco_ctx_free(c->ctx);
}

int cli_compare(int argc, char **argv) {
  compare_opts o;
  int rc = parse(argc, argv, &o);
  if (rc != CLI_CONTINUE)
    return rc;
  /* Its runs start mpirun jobs of their own; inside one they would see this
   * job's environment and take themselves for its ranks. */
  if (cli_mpi_launched())
    return cli_usage_error("compare starts mpirun itself: run it without mpirun");
  compare_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  int (*const stages[])(compare_state *) = {plan_json, read_model,      load,   settings, assemble,
                                            prepare,   compare_run_all, present};
  rc = CLI_OK;
  for (size_t i = 0; rc == CLI_OK && i < sizeof stages / sizeof *stages; i++) {
    rc = stages[i](&c);
    if (rc == CLI_OK && cli_signal_caught())
      rc = CLI_INTERRUPT;
  }
  cleanup(&c);
  return rc;
}
