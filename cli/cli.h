/* The decosim command: what its parts share.  main.c dispatches commands,
 * args.c parses the options of `run` and `check`, run.c runs, check.c
 * analyses, summary.c prints the human summary of a run, json_out.c its JSON,
 * diag.c the diagnostics. */
#ifndef DECO_CLI_H
#define DECO_CLI_H

#include <stdio.h>

#include "decosim/core.h"
#include "decosim/experiment.h"
#include "decosim/model.h"

/* Exit status (DESIGN section 4). */
enum cli_exit {
  CLI_OK = 0,          /* success */
  CLI_FAILED = 1,      /* the run failed: divergence, LAPACK, memory, a write */
  CLI_USAGE = 2,       /* bad input or usage */
  CLI_INTERRUPT = 130, /* SIGINT (128 + 2, the shell's convention) */
  CLI_CONTINUE = -1    /* parsing succeeded: go on */
};

/* The options of `run`.  over holds the settings given by flags: the fields
 * and the `given` bits of enum deco_key (locs are not used). */
typedef struct cli_run_opts {
  const char *model;  /* MODEL, borrowed from argv */
  deco_settings over;
  const char *output; /* -o FILE, or NULL */
  const char *json;   /* --json FILE or "-", or NULL */
  int quiet;
} cli_run_opts;

/* The options of `check`. */
typedef struct cli_check_opts {
  const char *model; /* MODEL, borrowed from argv */
  double t_end;      /* --t-end, when has_t_end */
  int has_t_end;
  const char *json;  /* --json FILE or "-", or NULL */
  int quiet;
} cli_check_opts;

/* Print "decosim: MESSAGE" and "Try 'decosim --help'." to stderr; returns
 * CLI_USAGE. */
int cli_usage_error(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* Parse argv[1..argc-1] (argv[0] is "run").  Returns CLI_CONTINUE with o
 * filled, CLI_OK after printing help or the version, or CLI_USAGE after
 * printing a usage error. */
int cli_parse_run(int argc, char **argv, cli_run_opts *o);

/* Parse argv[1..argc-1] (argv[0] is "check"): MODEL, --t-end, --json,
 * --quiet, --help, --version; the options of run are refused by name.
 * Returns as cli_parse_run. */
int cli_parse_check(int argc, char **argv, cli_check_opts *o);

void cli_print_help(FILE *out);
void cli_print_run_help(FILE *out);
void cli_print_check_help(FILE *out);
void cli_print_version(FILE *out);

/* `decosim run`: the whole command; returns the exit status. */
int cli_run(int argc, char **argv);
/* `decosim check`: the whole command (cli/check.c); returns the exit status. */
int cli_check(int argc, char **argv);

/* Name of a reference mode (enum deco_reference) as the JSON writes it. */
const char *cli_reference_name(int ref);

/* The human summary of a finished run (model path as given, settings after
 * resolve, the result, the system for output names and units). */
void cli_print_summary(FILE *out, const char *model, const deco_settings *s,
                       const deco_result *r, const deco_system *sys);

/* The run object of DESIGN section 4 as JSON, written to f.  Returns 0, or -1
 * when out of memory or the write fails (errno set by the write). */
int cli_write_json(FILE *f, const char *model, const deco_settings *s, const deco_result *r,
                   const deco_system *sys);

#endif
