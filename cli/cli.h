/* The decosim command: what its parts share.  main.c dispatches commands,
 * args.c parses the options of `run`, `check` and `study`, run.c runs, check.c
 * analyses, study.c studies the error against step, summary.c prints the human summary of a run, json_out.c its JSON,
 * diag.c the diagnostics. */
#ifndef DECO_CLI_H
#define DECO_CLI_H

#include <stdio.h>

#include "decosim/core.h"
#include "decosim/experiment.h"
#include "decosim/lang.h"
#include "decosim/model.h"

/* Exit status (DESIGN section 4). */
enum cli_exit {
  CLI_OK = 0,          /* success */
  CLI_FAILED = 1,      /* the run failed: divergence, LAPACK, memory, a write */
  CLI_USAGE = 2,       /* bad input or usage */
  CLI_INTERRUPT = 130, /* SIGINT (128 + 2, the shell's convention) */
  CLI_CONTINUE = -1    /* parsing succeeded: go on */
};

/* --set NAME=VALUE, repeated for different names: `let` constants replaced
 * (deco_lang_load_set).  The names are copies (the struct may be copied). */
#define CLI_MAX_SETS 32
typedef struct cli_sets {
  char name[CLI_MAX_SETS][DECO_LANG_MAX_NAME + 1];
  double value[CLI_MAX_SETS];
  int n;
} cli_sets;
/* Adds b's overrides to a (a name in both is a usage error). */
int cli_sets_merge(cli_sets *a, const cli_sets *b);
/* Adds one "NAME=VALUE" (VALUE a strict number): CLI_CONTINUE, or the usage
 * error printed (CLI_USAGE). */
int cli_sets_add(cli_sets *sets, const char *val);

/* The options of `run`.  over holds the settings given by flags: the fields
 * and the `given` bits of enum deco_key (locs are not used). */
typedef struct cli_run_opts {
  const char *model;  /* MODEL, borrowed from argv */
  deco_settings over;
  const char *output; /* -o FILE, or NULL */
  const char *json;   /* --json FILE or "-", or NULL */
  const char *plot;   /* --plot FILE (.png, .svg, .pdf), or NULL */
  int csv_exact;      /* --csv-exact: the CSV has the exact columns too */
  const char *overrun; /* --overrun as given, or NULL */
  int progress;        /* --progress: the progress line even without a terminal */
  int live;            /* --live given */
  const char *live_addr; /* --live=ADDR:PORT, or NULL: the default */
  double live_hold;    /* --live-hold S: seconds the page stays up after the run */
  cli_sets sets;       /* --set NAME=VALUE */
  int quiet;
} cli_run_opts;

/* The options of `check`.  method and h override the model's simulate
 * line as run's flags do. */
typedef struct cli_check_opts {
  const char *model; /* MODEL, borrowed from argv */
  double t_end;      /* --t-end, when has_t_end */
  int has_t_end;
  char method[DECO_WORD_MAX]; /* --method M, or "": the model's */
  double h;                   /* --step H, when has_h */
  int has_h;
  const char *plot;  /* --plot FILE (.png, .svg, .pdf), or NULL */
  const char *json;  /* --json FILE or "-", or NULL */
  int quiet;
  cli_sets sets; /* --set NAME=VALUE */
} cli_check_opts;

/* The options of `study`.  over holds the settings given by flags (t_end,
 * dt_out, target, precision), as in cli_run_opts. */
#define CLI_STUDY_MAX_METHODS 16
typedef struct cli_study_opts {
  const char *model; /* MODEL, borrowed from argv */
  deco_settings over;
  const char *methods[CLI_STUDY_MAX_METHODS]; /* --methods a,b: names (static strings) */
  int nmethods;                               /* 0: every fixed-step method */
  const char *json;                           /* --json FILE or "-", or NULL */
  int quiet;
  cli_sets sets;                              /* --set NAME=VALUE */
} cli_study_opts;

/* ---- Signals (cli/signals.c) ----
 * One watch for the process; the handler for SIGINT, SIGTERM and SIGHUP
 * sets its stop flag (the signal number).  SIGPIPE is ignored. */
deco_watch *cli_watch(void);
void cli_signals_install(void);
/* The signal caught, or 0. */
int cli_signal_caught(void);
/* The exit status of a failure: CLI_INTERRUPT when a signal was caught
 * (what it interrupted, an open(2) of a FIFO or a read, fails with EINTR),
 * else cli_exit_code(status, during).  Every command maps through this. */
int cli_exit_status(int status, int during);
/* When a signal was caught: print one line naming it and the phase, and
 * re-raise it with the default action (does not return).  Else nothing. */
void cli_signal_finish(void);
/* Whether standard output is a pipe whose reader has gone (poll: POLLERR). */
int cli_stdout_broken(void);
/* When it is: end quietly, as by SIGPIPE's default action (coreutils'
 * behaviour for `... | head -1`); else nothing. */
void cli_end_if_stdout_broken(void);
/* Register an output file's temporary (borrowed until unregistered) for the
 * handler to clean up when it must end the process itself; returns a slot,
 * or -1 (nothing to register: written in place). */
struct deco_outfile;
int cli_partial_register(const struct deco_outfile *f);
void cli_partial_unregister(int slot);

/* The exit status for a library status, before the work starts (during = 0:
 * reading, loading, settings, creating outputs) or during it (cli/exit.c). */
int cli_exit_code(int status, int during);

/* ---- Output files (cli/outputs.c) ----
 * Every file a command writes, planned before the model is read (a
 * directory, a missing directory and two outputs that are one file are
 * refused), checked against the model's inputs after loading, created before
 * the work starts.  Each failing call prints the error and returns its exit
 * status (2); CLI_OK otherwise.  Zero-initialise; cli_outputs_free aborts
 * and frees whatever was not committed. */
#define CLI_MAX_OUTPUTS 4
#define CLI_MAX_SINKS 4 /* -o, --plot, --live */
typedef struct cli_outputs {
  struct deco_outfile *f[CLI_MAX_OUTPUTS];
  int slot[CLI_MAX_OUTPUTS]; /* signal registry slots */
  int n;
} cli_outputs;
/* Plans path (NULL: nothing, *out NULL) as an output of kind
 * (enum deco_outfile_kind) for option what; *out is borrowed from o. */
int cli_outputs_plan(cli_outputs *o, deco_ctx *ctx, const char *path, const char *what,
                     int kind, struct deco_outfile **out);
int cli_outputs_check_inputs(cli_outputs *o, deco_ctx *ctx);
int cli_outputs_create(cli_outputs *o, deco_ctx *ctx);
/* Writes one JSON document to f (NULL: nothing) with write(stream, arg),
 * which returns 0 or -1 (errno set by the failed write), then commits f.
 * Prints the error; returns CLI_OK or CLI_FAILED (the document is never left
 * partial). */
int cli_outputs_write_json(deco_ctx *ctx, struct deco_outfile *f,
                           int (*write)(FILE *, const void *), const void *arg);
void cli_outputs_free(cli_outputs *o);

/* ---- Tables (cli/text.c) ----
 * The display width of UTF-8 text (code points; East Asian wide 2,
 * combining marks 0; from a built-in table, whatever the locale), and s
 * padded with spaces to width columns (right: aligned right). */
size_t cli_text_width(const char *s);
void cli_text_pad(FILE *out, const char *s, size_t width, int right);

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

/* Parse argv[1..argc-1] (argv[0] is "check"): MODEL, --t-end, --method,
 * --step, --plot, --json, --quiet, --help, --version; the other options of
 * run are refused by name.
 * Returns as cli_parse_run. */
int cli_parse_check(int argc, char **argv, cli_check_opts *o);

/* Parse argv[1..argc-1] (argv[0] is "study"): MODEL, --target, --methods,
 * --t-end, --dt-out, --precision, --json, --quiet, --help, --version; the
 * other options of run are refused by name.  Returns as cli_parse_run. */
int cli_parse_study(int argc, char **argv, cli_study_opts *o);

void cli_print_help(FILE *out);
void cli_print_study_help(FILE *out);
void cli_print_run_help(FILE *out);
void cli_print_check_help(FILE *out);
void cli_print_version(FILE *out);

/* `decosim run`: the whole command; returns the exit status. */
int cli_run(int argc, char **argv);

/* The argument loop every command shares: the one MODEL, options (each
 * handed to option with *i at it; it may consume the next argument), and
 * "--" before a MODEL that starts with '-'.  Returns CLI_CONTINUE or an exit
 * status (a usage error printed). */
typedef int (*cli_option_fn)(int argc, char **argv, int *i, void *o);
int cli_parse_command(int argc, char **argv, const char *cmd, cli_option_fn option, void *o,
                      const char **model);

/* ---- Under mpirun (cli/mpi.c) ---- */
/* Started by an MPI launcher (its environment says so). */
int cli_mpi_launched(void);
/* The launcher's rank of this process (0 when none). */
int cli_mpi_env_rank(void);
/* The backend runs on MPI ranks (mpi, hybrid). */
int cli_mpi_backend(const char *name);
/* MPI_Init_thread (funneled); ranks > 0 print nothing and take signals by
 * their default action.  CLI_CONTINUE, or an exit status. */
int cli_mpi_start(int *rank, int *size);
/* The model's bytes from rank 0 to every rank (a rank > 0 gets a buffer
 * from malloc); fail (rank 0): it could not read them.  Returns 1 when
 * rank 0 had none to send. */
int cli_mpi_share_model(char **buf, size_t *len, int fail);
/* The end of the command on every rank (rank 0 releases the others with
 * rc); returns rc. */
int cli_mpi_end(int rc);
/* A computing rank after a signal: about 2 s of sleep, in which mpirun
 * (which sent the signal to every rank) kills it, before it ends by the
 * signal itself. */
void cli_mpi_linger(void);
/* `decosim check`: the whole command (cli/check.c); returns the exit status. */
int cli_check(int argc, char **argv);

/* `decosim study`: the whole command (cli/study.c); returns the exit status. */
int cli_study(int argc, char **argv);

/* `decosim decompose`: the whole command, its options and its help
 * (cli/decompose.c); returns the exit status. */
int cli_decompose(int argc, char **argv);
void cli_print_decompose_help(FILE *out);
/* ---- The progress line (cli/progress.c) ---- */
/* Whether to show it: not with --quiet; with --progress (forced); else when
 * stderr is a terminal, or under mpirun (mpi) stdout. */
int cli_progress_wanted(int forced, int quiet, int mpi);
/* Start the thread that draws it from 1 s on; stop it and clear the line;
 * clear the line before printing a diagnostic (diag_print does). */
void cli_progress_start(void);
void cli_progress_stop(void);
void cli_progress_clear(void);

/* CLI_CONTINUE when path names a figure format (.png, .svg, .pdf), else a
 * usage error naming the option what (cli/args.c). */
int cli_check_figure(const char *what, const char *path);
/* `decosim plot`: a saved run's figure (cli/plot.c). */
int cli_plot(int argc, char **argv);
void cli_print_plot_help(FILE *out);

/* `decosim compare`: the whole command, its options and its help
 * (cli/compare.c, its child processes through cli/child.c); returns the exit
 * status. */
int cli_compare(int argc, char **argv);
void cli_print_compare_help(FILE *out);

/* `decosim bode`: the whole command, its options and its help (cli/bode.c);
 * returns the exit status. */
int cli_bode(int argc, char **argv);
void cli_print_bode_help(FILE *out);

/* Name of a reference mode (enum deco_reference) as the JSON writes it. */
const char *cli_reference_name(int ref);

/* The human summary of a finished run (model path as given, settings after
 * resolve, the result, the system for output names and units). */
/* The round-off share of output i of a single run: roundoff_error over
 * max_abs_error, at most 1; NaN when either is unknown. */
double cli_roundoff_share(const deco_result *r, int i);
/* cli/delays.c.  One line per Pade delay of the model (run's summary): the
 * reference is of the approximated model, not of the true dead time. */
void cli_print_delays(FILE *out, const deco_model *m);
/* check's step error of each block's delays together against the true
 * delay over [0, t_end] (deco_analysis_delay_error), or NaN and why there is
 * none; computed once, for the text and the JSON. */
typedef struct cli_delay_error {
  double err;
  const char *why;
} cli_delay_error;
/* errs[b] for every block b with delays (deco_model_nblocks entries, the
 * caller's storage; the others are left alone). */
void cli_delay_errors(deco_ctx *ctx, const deco_model *m, double t_end, cli_delay_error *errs);
/* check's section on the delays: each with its order, and its block's step
 * error from errs.  Nothing when the model has no delay. */
void cli_print_check_delays(FILE *out, const deco_model *m, double t_end,
                            const cli_delay_error *errs);
/* The delays as a JSON array [{block, dead_time_s, pade_order}] (run's),
 * with step_error and step_error_note from errs when not NULL (check's).
 * NULL when out of memory. */
struct json_t *cli_delays_json(const deco_model *m, const cli_delay_error *errs);
void cli_print_summary(FILE *out, const char *model, const cli_sets *sets,
                       const deco_settings *s, const deco_result *r, const deco_system *sys);

/* What a run with a target accuracy adds to its JSON (`run --target`). */
typedef struct cli_target_json {
  double target;
  int met;               /* the run's max_rel_error stayed below target */
  int method_chosen;     /* the method was chosen (auto), not named */
  int limited_by_dt_out; /* the step is dt_out itself: a larger one was not tried */
  long search_runs;      /* runs the step search made */
} cli_target_json;

/* The run object of DESIGN section 4 as JSON, written to f, with the target
 * fields when target is not NULL and the model's Pade delays from mdl (may
 * be NULL: none).  Returns 0, or -1 when out of memory or the write fails
 * (errno set by the write). */
int cli_write_json(FILE *f, const char *model, const cli_sets *sets, const deco_settings *s,
                   const deco_result *r, const deco_system *sys, const cli_target_json *target,
                   const deco_model *mdl);
/* The --set overrides as a JSON object {NAME: VALUE}, or null when there
 * are none (NULL when out of memory). */
struct json_t;
/* Every JSON document decosim writes: o indented, its reals in the shortest
 * decimal that reads back as the same double, then a newline.  0, or -1
 * (out of memory, or the write failed with errno set). */
int cli_json_dump(struct json_t *o, FILE *f);
struct json_t *cli_sets_json(const cli_sets *sets);
/* The overrides as text, "Kp = 3, Ki = 0.5" (values shortest round-trip;
 * empty without overrides; sets may be NULL), cut to size bytes. */
void cli_sets_text(const cli_sets *sets, char *buf, size_t size);
/* The summaries' line "set        Kp = 3, Ki = 0.5" (nothing without
 * overrides; sets may be NULL). */
void cli_print_sets(FILE *out, const cli_sets *sets);

#endif
