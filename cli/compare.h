/* `decosim compare`: what its three files share.  compare.c parses the
 * options, loads the model and plans the backends; compare_run.c runs each
 * backend in each precision as a child process and reads its result;
 * compare_out.c prints the tables and writes the JSON.
 *
 * Internal to cli/. */
#ifndef DECO_CLI_COMPARE_H
#define DECO_CLI_COMPARE_H

#include <jansson.h>
#include <limits.h>
#include <stdio.h>

#include "cli.h"
#include "load.h"

#define COMPARE_MAX_BACKENDS 8
#define COMPARE_MAX_RUNS (2 * COMPARE_MAX_BACKENDS)
#define COMPARE_MAX_RELAYED 64

enum compare_opt {
  OPT_METHOD,
  OPT_STEP,
  OPT_T_END,
  OPT_DT_OUT,
  OPT_PRECISION,
  OPT_COUPLING,
  OPT_COUPLING_STEP,
  OPT_THREADS,
  OPT_RANKS,
  OPT_HYBRID_RANKS,
  OPT_HYBRID_THREADS,
  OPT_JSON,
  NVALUED, /* the options above take a value */
  OPT_QUIET = NVALUED,
  OPT_HELP,
  OPT_VERSION,
  NOPTS
};

/* "--method", ...: the name of each option, in enum order. */
extern const char *const compare_opt_names[NOPTS];

typedef struct compare_opts {
  const char *model;         /* MODEL, borrowed from argv */
  const char *text[NVALUED]; /* each valued option's argument as given, or NULL */
  double number[NVALUED];    /* --step, --t-end, --dt-out, --coupling-step */
  int count[NVALUED];        /* --threads ... --hybrid-threads; 0: not given */
  cli_sets sets;             /* --set NAME=VALUE, passed to every run */
  const char *set_text[CLI_MAX_SETS]; /* each as given, borrowed from argv */
  int quiet;
} compare_opts;

/* How compare runs a backend: the options that set its ranks (under mpirun)
 * and its threads. */
typedef struct compare_recipe {
  const char *name;
  int ranks_opt;   /* enum compare_opt, or -1 */
  int threads_opt; /* enum compare_opt, or -1: no --threads */
} compare_recipe;

/* One backend as it will run. */
typedef struct compare_lane {
  const char *name;        /* from the registry */
  const compare_recipe *r; /* NULL: none listed */
  int mpi;                 /* through mpirun */
  int ranks;               /* mpirun -np (mpi) */
  int threads;             /* --threads, 0: not passed */
  int oversubscribe;       /* mpirun --oversubscribe */
  const char *skip;        /* why it does not run, or NULL */
  char refusal[256];       /* the error of a run it refused, which skip then names */
} compare_lane;

/* One run: a backend in a precision. */
typedef struct compare_run {
  compare_lane *lane;
  int prec;      /* index into compare_state.prec */
  json_t *doc;   /* its JSON summary (`decosim run --json`), owned */
  int identical; /* its CSV is serial's, byte for byte */
} compare_run;

typedef struct compare_state {
  const compare_opts *o;
  deco_ctx *ctx;
  cli_model mf;
  deco_system *sys;
  int nsub; /* subsystems of the system a run uses */
  int nprec;
  const char *prec[2];                      /* "double", "single", in run order */
  compare_lane lanes[COMPARE_MAX_BACKENDS]; /* serial first */
  int nlanes;
  compare_run runs[COMPARE_MAX_RUNS]; /* in run order */
  int nruns;
  char exe[PATH_MAX];                 /* this binary */
  char mpirun[PATH_MAX];              /* found on PATH */
  char dir[PATH_MAX];                 /* the private directory, "" until made */
  char *relayed[COMPARE_MAX_RELAYED]; /* the children's warnings printed so far */
  int nrelayed;
  cli_outputs outs;
  deco_outfile *json_out; /* --json, borrowed from outs */
} compare_state;

/* ---- compare_run.c ---- */

/* Every lane not skipped, per precision, serial first.  A backend that
 * refuses what serial ran (exit status 2: an implicit method on mpi) is
 * skipped from then on, with its message as the reason.  Returns CLI_OK or
 * an exit status after printing the error. */
int compare_run_all(compare_state *c);

/* ---- compare_out.c ---- */

/* The workers a lane was planned with, and a phrase for them ("2 threads",
 * "2 computing ranks x 2 threads"). */
int compare_lane_workers(const compare_lane *l);
void compare_describe_workers(const compare_lane *l, char *buf, size_t size);

/* A run's summary, read (the fields are checked when it is taken). */
int compare_noutputs(const compare_run *r);
const char *compare_output_name(const compare_run *r, int i);
/* A real field of output i ("final", "exact_final"); NaN when null. */
double compare_output_real(const compare_run *r, int i, const char *key);
/* The serial run of precision q, or NULL (not run yet). */
const compare_run *compare_serial_of(const compare_state *c, int q);

/* The header and one table per precision. */
void compare_print_tables(FILE *out, const compare_state *c);
/* The compare object as JSON (arg: the compare_state), for
 * cli_outputs_write_json. */
int compare_write_json(FILE *f, const void *arg);

#endif
