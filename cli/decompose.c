/* `decosim decompose`: read the model, assemble it, partition it into
 * subsystems, print them, their coupling and their placement on workers.
 *
 * Loading follows check.c (cli/load.h: the same errors, exit 2 for bad
 * input); the JSON goes through the output module (cli/outputs.c) as every
 * command's does.  The partition counts as set-up, before any work: more
 * workers than subsystems is bad usage (exit 2), memory is a failure (1).
 *
 * The options are parsed here, in the manner of args.c (a value as
 * '--opt VALUE' or '--opt=VALUE', an option with a value given once, "--"
 * ending the options, one MODEL), because decompose shares none of run's
 * settings: its options are --workers, --json and --quiet. */
#include "cli.h"
#include "diag.h"
#include "json_util.h"
#include "load.h"

#include <jansson.h>
#include <string.h>

#include "decosim/observe.h"
#include "decosim/partition.h"

/* The largest --workers accepted (a bound on the placement's arrays, far
 * above any machine decosim runs on). */
#define MAX_WORKERS 1000000
/* Models up to this many states get the pattern of A. */
#define PATTERN_MAX 64

typedef struct decompose_opts {
  const char *model; /* MODEL, borrowed from argv */
  int workers;       /* --workers, default 1 */
  const char *json;  /* --json FILE or "-", or NULL */
  int quiet;
} decompose_opts;

typedef struct decompose_state {
  const decompose_opts *o;
  deco_ctx *ctx;
  cli_model mf;
  deco_system *sys;  /* as assembled */
  deco_system *psys; /* in subsystem order */
  deco_partition *p;
  cli_outputs outs;
  deco_outfile *json_out; /* --json, borrowed from outs */
} decompose_state;

/* ---- Options ---- */

void cli_print_decompose_help(FILE *out) {
  fputs("Usage: decosim decompose MODEL [options]\n"
        "\n"
        "Assemble MODEL and show its subsystems, the units a parallel run distributes:\n"
        "one per block with states, and N per block named in `decompose BLOCK into N`\n"
        "(split by METIS, balancing states and nonzeros, cutting the fewest entries).\n"
        "Prints each subsystem (states, nonzeros of A in its rows, worker, whether it\n"
        "is independent, one-way coupled or in a feedback loop), the couplings\n"
        "between subsystems (entries of A from one to another), the placement on the\n"
        "workers (contiguous runs of subsystems, the largest load as small as it can\n"
        "be), and up to 64 states the pattern of A in subsystem order.\n"
        "\n"
        "  --workers P          workers to place the subsystems on (default 1; at most\n"
        "                       the number of subsystems)\n"
        "  --json FILE          write the decomposition as JSON to FILE ('-': standard\n"
        "                       output; the tables then go to standard error)\n"
        "  --quiet              print no tables (warnings and errors still appear)\n"
        "  -h, --help           show this help\n"
        "  --version            show the version\n"
        "\n"
        "The JSON file is written as the run's is (see 'decosim run --help').\n"
        "Exit status: 0 success, 1 out of memory or a failed write, 2 bad input or usage\n"
        "(also more workers than subsystems); a signal ends decosim by that signal (130,\n"
        "143, 129 in a shell).\n",
        out);
}

/* --workers: the whole argument a decimal whole number in 1..MAX_WORKERS. */
static int parse_workers(const char *val, int *out) {
  long v = 0;
  size_t n = strlen(val);
  for (size_t i = 0; i < n; i++) {
    if (val[i] < '0' || val[i] > '9')
      return cli_usage_error("--workers needs a whole number of at least 1, not '%s'", val);
    if (v <= MAX_WORKERS) /* past it, the value only has to stay above it */
      v = 10 * v + (val[i] - '0');
  }
  if (n == 0 || v < 1)
    return cli_usage_error("--workers needs a whole number of at least 1, not '%s'", val);
  if (v > MAX_WORKERS)
    return cli_usage_error("--workers: '%s' is more than %d", val, MAX_WORKERS);
  *out = (int)v;
  return CLI_CONTINUE;
}

/* The option at argv[*i] (name up to '=' for long options). */
static int one_option(int argc, char **argv, int *i, decompose_opts *o, int *seen) {
  const char *arg = argv[*i];
  const char *eq = arg[1] == '-' ? strchr(arg, '=') : NULL;
  size_t n = eq ? (size_t)(eq - arg) : strlen(arg);
  static const char *const names[] = {"--workers", "--json", "--quiet", "--help", "--version"};
  int k = -1;
  for (int j = 0; j < 5; j++)
    if (strlen(names[j]) == n && strncmp(names[j], arg, n) == 0)
      k = j;
  if (k < 0 && strcmp(arg, "-h") == 0)
    k = 3;
  if (k < 0)
    return cli_usage_error("unknown option '%s'", arg);
  if (k >= 2) {
    if (eq)
      return cli_usage_error("%s takes no value", names[k]);
    if (k == 2) {
      o->quiet = 1;
      return CLI_CONTINUE;
    }
    if (k == 3)
      cli_print_decompose_help(stdout);
    else
      cli_print_version(stdout);
    return CLI_OK;
  }
  if (seen[k]++)
    return cli_usage_error("%s is given twice: it takes one value", names[k]);
  const char *val = eq ? eq + 1 : NULL;
  if (!val) {
    if (*i + 1 >= argc)
      return cli_usage_error("%s needs a value", names[k]);
    val = argv[++*i];
  }
  if (k == 0)
    return parse_workers(val, &o->workers);
  if (!val[0])
    return cli_usage_error("--json needs a file name or '-'");
  o->json = val;
  return CLI_CONTINUE;
}

typedef struct decompose_parse {
  decompose_opts *o;
  int seen[2];
} decompose_parse;

static int option(int argc, char **argv, int *i, void *p) {
  decompose_parse *w = p;
  return one_option(argc, argv, i, w->o, w->seen);
}

static int parse(int argc, char **argv, decompose_opts *o) {
  memset(o, 0, sizeof *o);
  o->workers = 1;
  decompose_parse w = {o, {0, 0}};
  return cli_parse_command(argc, argv, "decompose", option, &w, &o->model);
}

/* ---- Stages ---- */

static int plan_json(decompose_state *c) {
  return cli_outputs_plan(&c->outs, c->ctx, c->o->json, "--json", DECO_OUTFILE_WHOLE, &c->json_out);
}

static int read_model(decompose_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&c->mf, c->ctx, c->o->model);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static int load(decompose_state *c) {
  int rc = cli_model_load(&c->mf);
  if (rc == CLI_OK)
    rc = cli_outputs_check_inputs(&c->outs, c->ctx);
  if (rc != CLI_OK)
    return rc;
  if (!(c->sys = deco_system_assemble(c->ctx, c->mf.model))) {
    cli_model_report(&c->mf, 1);
    return cli_exit_status(deco_ctx_status(c->ctx), 0);
  }
  cli_model_warnings(&c->mf);
  return CLI_OK;
}

/* A placeless error of the partition ("4 workers but only 2 subsystems")
 * is about the model: "MODEL: error: ...". */
static int partition(decompose_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  c->p = deco_partition_build(c->ctx, c->sys, c->o->workers);
  if (c->p)
    c->psys = deco_partition_system(c->ctx, c->p, c->sys);
  if (!c->psys) {
    /* A signal is said once, by main (cli_signal_finish). */
    if (!cli_signal_caught() && deco_ctx_status(c->ctx) != DECO_EINTERRUPT)
      cli_model_report(&c->mf, 1);
    return cli_exit_status(deco_ctx_status(c->ctx), 0);
  }
  cli_model_warnings(&c->mf);
  return cli_outputs_create(&c->outs, c->ctx);
}

/* ---- The human tables ---- */

static const char *coupling_word(int kind) {
  switch (kind) {
  case DECO_SUB_INDEPENDENT:
    return "independent";
  case DECO_SUB_ONE_WAY:
    return "one-way";
  default:
    return "loop";
  }
}

/* The feedback loops numbered 1, 2, ... in component order: loop[k] for
 * component k, 0 when it is not a loop.  Returns the number of loops. */
static int number_loops(const deco_partition *p, int *loop) {
  int nl = 0;
  for (int k = 0; k < deco_partition_ncomponents(p); k++)
    loop[k] = deco_partition_component_size(p, k) > 1 ? ++nl : 0;
  return nl;
}

static const char *block_of(const decompose_state *c, int i) {
  return deco_system_group_name(c->sys, deco_partition_sub_block_group(c->p, i));
}

static int name_width(const deco_partition *p, int least) {
  int w = least;
  for (int i = 0; i < deco_partition_nsub(p); i++) {
    int n = (int)strlen(deco_partition_sub_name(p, i));
    w = n > w ? n : w;
  }
  return w;
}

static void print_header(FILE *out, const decompose_state *c, int nloops) {
  const deco_partition *p = c->p;
  int ns = deco_partition_nsub(p), nind = 0;
  for (int i = 0; i < ns; i++)
    nind += deco_partition_sub_independent(p, i);
  fprintf(out, "model       %s\n", c->o->model);
  fprintf(out, "states      %zu\n", deco_partition_nstates(p));
  fprintf(out, "subsystems  %d (%d independent, %d coupled; %d feedback loop%s)\n", ns, nind,
          ns - nind, nloops, nloops == 1 ? "" : "s");
  fprintf(out, "workers     %d\n", deco_partition_workers(p));
}

static void print_subsystems(FILE *out, const decompose_state *c, const int *loop) {
  const deco_partition *p = c->p;
  int w = name_width(p, 4), bw = 5;
  for (int i = 0; i < deco_partition_nsub(p); i++)
    if ((int)strlen(block_of(c, i)) > bw)
      bw = (int)strlen(block_of(c, i));
  fprintf(out, "\nsubsystem  %-*s  %-*s  states      nnz  worker  coupling\n", w, "name", bw,
          "block");
  for (int i = 0; i < deco_partition_nsub(p); i++) {
    int kind = deco_partition_sub_coupling(p, i);
    fprintf(out, "%9d  %-*s  %-*s  %6zu  %7zu  %6d  %s", i + 1, w, deco_partition_sub_name(p, i),
            bw, block_of(c, i), deco_partition_sub_count(p, i), deco_partition_sub_nnz(p, i),
            deco_partition_sub_worker(p, i) + 1, coupling_word(kind));
    if (kind == DECO_SUB_LOOP)
      fprintf(out, " %d", loop[deco_partition_sub_component(p, i)]);
    fputc('\n', out);
  }
}

static void print_couplings(FILE *out, const deco_partition *p) {
  int nc = deco_partition_ncouplings(p);
  if (nc == 0) {
    fputs("\ncouplings   none: no subsystem reads another's states\n", out);
    return;
  }
  fprintf(out,
          "\ncouplings   %d (from -> to: entries of A in the rows of `to` and the columns "
          "of `from`)\n",
          nc);
  for (int k = 0; k < nc; k++) {
    int f = deco_partition_coupling_from(p, k), t = deco_partition_coupling_to(p, k);
    fprintf(out, "  %d %s -> %d %s: %zu\n", f + 1, deco_partition_sub_name(p, f), t + 1,
            deco_partition_sub_name(p, t), deco_partition_coupling_entries(p, k));
  }
}

static void print_placement(FILE *out, const deco_partition *p) {
  int nw = deco_partition_workers(p);
  size_t largest = 0;
  for (int w = 0; w < nw; w++) {
    size_t l = deco_partition_worker_load(p, w);
    largest = l > largest ? l : largest;
  }
  fputs("\nplacement (load = nnz + states: the work of one product with A)\n"
        "worker  subsystems     states      nnz     load  share of the largest\n",
        out);
  for (int w = 0; w < nw; w++) {
    int a = deco_partition_worker_sub_first(p, w) + 1;
    int b = a + deco_partition_worker_nsub(p, w) - 1;
    char range[32];
    if (a == b)
      snprintf(range, sizeof range, "%d", a);
    else
      snprintf(range, sizeof range, "%d-%d", a, b);
    size_t l = deco_partition_worker_load(p, w);
    fprintf(out, "%6d  %-11s  %8zu  %7zu  %7zu  %5.1f %%\n", w + 1, range,
            deco_partition_worker_count(p, w), deco_partition_worker_nnz(p, w), l,
            largest ? 100.0 * (double)l / (double)largest : 100.0);
  }
}

/* Whether a subsystem starts at state j (j > 0): a boundary line goes
 * before it. */
static int starts_sub(const deco_partition *p, size_t j) {
  for (int i = 1; i < deco_partition_nsub(p); i++)
    if (deco_partition_sub_first(p, i) == j)
      return 1;
  return 0;
}

/* One row of the pattern: 'x' for a stored entry, '.' for none, '|' before
 * each subsystem's first column. */
static void pattern_row(FILE *out, const decompose_state *c, size_t r) {
  deco_csr A = deco_system_A(c->psys);
  size_t n = (size_t)A.rows, q = A.rowptr[r];
  fputs("  ", out);
  for (size_t j = 0; j < n; j++) {
    if (j > 0 && starts_sub(c->p, j))
      fputc('|', out);
    int hit = q < A.rowptr[r + 1] && (size_t)A.col[q] == j;
    if (hit)
      q++;
    fputc(hit ? 'x' : '.', out);
  }
  fputc('\n', out);
}

static void print_pattern(FILE *out, const decompose_state *c) {
  size_t n = deco_system_nstates(c->psys);
  if (n > PATTERN_MAX) {
    fprintf(out, "\npattern of A: not shown above %d states\n", PATTERN_MAX);
    return;
  }
  fputs("\npattern of A in subsystem order (x: an entry, .: none; lines between subsystems)\n",
        out);
  for (size_t r = 0; r < n; r++) {
    if (r > 0 && starts_sub(c->p, r)) {
      fputs("  ", out);
      for (size_t j = 0; j < n; j++) {
        if (j > 0 && starts_sub(c->p, j))
          fputc('+', out);
        fputc('-', out);
      }
      fputc('\n', out);
    }
    pattern_row(out, c, r);
  }
}

static int print_tables(FILE *out, const decompose_state *c) {
  int *loop = deco_alloc(c->ctx, (size_t)deco_partition_ncomponents(c->p) + 1, sizeof(int));
  if (!loop)
    return DECO_ENOMEM;
  int nloops = number_loops(c->p, loop);
  print_header(out, c, nloops);
  if (deco_partition_nsub(c->p) == 0) {
    fputs("\nno subsystems: the model has no states (only gains and sums)\n", out);
    deco_free(loop);
    return DECO_OK;
  }
  print_subsystems(out, c, loop);
  print_couplings(out, c->p);
  print_placement(out, c->p);
  print_pattern(out, c);
  deco_free(loop);
  return DECO_OK;
}

/* ---- JSON ---- */

static json_t *size_json(size_t v) {
  return json_integer((json_int_t)v);
}

static json_t *subsystem_object(const decompose_state *c, int i, int *ok) {
  const deco_partition *p = c->p;
  json_t *o = json_object(), *blocks = json_array();
  if (!o || !blocks) {
    json_decref(o);
    json_decref(blocks);
    *ok = 0;
    return NULL;
  }
  append(blocks, json_string(block_of(c, i)), ok);
  put(o, "index", json_integer(i + 1), ok);
  put(o, "name", json_string(deco_partition_sub_name(p, i)), ok);
  put(o, "blocks", blocks, ok);
  put(o, "states", size_json(deco_partition_sub_count(p, i)), ok);
  put(o, "nnz", size_json(deco_partition_sub_nnz(p, i)), ok);
  put(o, "worker", json_integer(deco_partition_sub_worker(p, i) + 1), ok);
  put(o, "independent", json_boolean(deco_partition_sub_independent(p, i)), ok);
  put(o, "coupling", json_string(coupling_word(deco_partition_sub_coupling(p, i))), ok);
  put(o, "component", json_integer(deco_partition_sub_component(p, i) + 1), ok);
  put(o, "first_state", size_json(deco_partition_sub_first(p, i) + 1), ok);
  return o;
}

static json_t *couplings_array(const deco_partition *p, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int k = 0; arr && k < deco_partition_ncouplings(p); k++) {
    json_t *o = json_object();
    if (o) {
      put(o, "from", json_integer(deco_partition_coupling_from(p, k) + 1), ok);
      put(o, "to", json_integer(deco_partition_coupling_to(p, k) + 1), ok);
      put(o, "entries", size_json(deco_partition_coupling_entries(p, k)), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *placement_array(const deco_partition *p, int *ok) {
  json_t *arr = json_array();
  size_t largest = 0;
  if (!arr)
    *ok = 0;
  for (int w = 0; w < deco_partition_workers(p); w++)
    if (deco_partition_worker_load(p, w) > largest)
      largest = deco_partition_worker_load(p, w);
  /* Without subsystems (a model of gains and sums) there is nothing placed. */
  for (int w = 0; arr && deco_partition_nsub(p) > 0 && w < deco_partition_workers(p); w++) {
    json_t *o = json_object();
    int a = deco_partition_worker_sub_first(p, w);
    size_t l = deco_partition_worker_load(p, w);
    if (o) {
      put(o, "worker", json_integer(w + 1), ok);
      put(o, "first_subsystem", json_integer(a + 1), ok);
      put(o, "last_subsystem", json_integer(a + deco_partition_worker_nsub(p, w)), ok);
      put(o, "states", size_json(deco_partition_worker_count(p, w)), ok);
      put(o, "nnz", size_json(deco_partition_worker_nnz(p, w)), ok);
      put(o, "load", size_json(l), ok);
      put(o, "share", json_real(largest ? (double)l / (double)largest : 1.0), ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *decompose_object(const decompose_state *c) {
  json_t *o = json_object(), *subs = json_array();
  int ok = o && subs;
  if (!ok) {
    json_decref(o);
    json_decref(subs);
    return NULL;
  }
  for (int i = 0; i < deco_partition_nsub(c->p); i++)
    append(subs, subsystem_object(c, i, &ok), &ok);
  put(o, "model", json_string(c->o->model), &ok);
  put(o, "states", size_json(deco_partition_nstates(c->p)), &ok);
  put(o, "subsystems", subs, &ok);
  put(o, "couplings", couplings_array(c->p, &ok), &ok);
  put(o, "workers", json_integer(deco_partition_workers(c->p)), &ok);
  put(o, "placement", placement_array(c->p, &ok), &ok);
  if (!ok) {
    json_decref(o);
    return NULL;
  }
  return o;
}

static int write_json_to(FILE *f, const void *arg) {
  json_t *o = decompose_object(arg);
  if (!o)
    return -1;
  int rc = cli_json_dump(o, f);
  json_decref(o);
  return rc;
}

static int present(decompose_state *c) {
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet && print_tables(out, c) != DECO_OK) {
    cli_model_report(&c->mf, 0);
    return CLI_FAILED;
  }
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(c->ctx, c->json_out, write_json_to, c);
}

static void cleanup(decompose_state *c) {
  cli_outputs_free(&c->outs);
  deco_partition_free(c->p);
  deco_system_free(c->psys);
  deco_system_free(c->sys);
  cli_model_clear(&c->mf);
  deco_ctx_free(c->ctx);
}

int cli_decompose(int argc, char **argv) {
  decompose_opts o;
  int rc = parse(argc, argv, &o);
  if (rc != CLI_CONTINUE)
    return rc;
  decompose_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  int (*const stages[])(decompose_state *) = {plan_json, read_model, load, partition, present};
  rc = CLI_OK;
  for (size_t i = 0; rc == CLI_OK && i < sizeof stages / sizeof *stages; i++) {
    rc = stages[i](&c);
    if (rc == CLI_OK && cli_signal_caught())
      rc = CLI_INTERRUPT;
  }
  cleanup(&c);
  return rc;
}
