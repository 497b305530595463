/* decosim: the command line.  Commands are a table; those of later issues
 * are recognised and refused by name, so that help lists only what exists
 * while a user who knows the design learns the command is not there yet. */
#include "cli.h"

#include <errno.h>
#include <signal.h>
#include <string.h>

typedef struct command {
  const char *name;
  int (*fn)(int argc, char **argv); /* NULL: not in this version */
} command;

static const command commands[] = {
    {"run", cli_run},      {"check", cli_check}, {"study", cli_study},
    {"compare", cli_compare}, {"decompose", cli_decompose}, {"plot", cli_plot},
    {"bode", cli_bode},
};

static const command *find_command(const char *name) {
  for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
    if (strcmp(commands[i].name, name) == 0) return &commands[i];
  return NULL;
}

/* `decosim help [COMMAND]`. */
static int help(int argc, char **argv) {
  if (argc < 3) {
    cli_print_help(stdout);
    return CLI_OK;
  }
  const command *c = find_command(argv[2]);
  if (!c) return cli_usage_error("unknown command '%s'", argv[2]);
  if (!c->fn) return cli_usage_error("'%s' is not available in this version", c->name);
  if (c->fn == cli_check) cli_print_check_help(stdout);
  else if (c->fn == cli_study) cli_print_study_help(stdout);
  else if (c->fn == cli_decompose) cli_print_decompose_help(stdout);
  else if (c->fn == cli_compare) cli_print_compare_help(stdout);
  else if (c->fn == cli_plot) cli_print_plot_help(stdout);
  else if (c->fn == cli_bode) cli_print_bode_help(stdout);
  else cli_print_run_help(stdout);
  return CLI_OK;
}

/* Flushes standard output: a summary that could not be written is a failed
 * run, not a silent success.  A reader that closed the pipe early
 * (`decosim run m.deco | head -1`) ends the command quietly, as coreutils
 * do: SIGPIPE's default action, once everything else is done.  A caught
 * signal ends the process by that signal (cli/signals.c). */
static int finish(int rc) {
  cli_signal_finish();
  cli_end_if_stdout_broken();
  errno = 0;
  if (fflush(stdout) != 0 || ferror(stdout)) {
    cli_end_if_stdout_broken();
    int err = errno ? errno : EIO;
    fprintf(stderr, "decosim: error: cannot write to standard output: %s\n", strerror(err));
    if (rc == CLI_OK) rc = CLI_FAILED;
  }
  return rc;
}

int main(int argc, char **argv) {
  /* Past a file size limit a write should fail (EFBIG) and be reported as a
   * failed run naming the partial file, not kill the process. */
  signal(SIGXFSZ, SIG_IGN);
  cli_signals_install();
  if (argc < 2) return cli_usage_error("missing command (decosim run MODEL [options])");
  const char *arg = argv[1];
  if (strcmp(arg, "-h") == 0 || strcmp(arg, "--help") == 0) {
    cli_print_help(stdout);
    return finish(CLI_OK);
  }
  if (strcmp(arg, "--version") == 0) {
    cli_print_version(stdout);
    return finish(CLI_OK);
  }
  if (strcmp(arg, "help") == 0) return finish(help(argc, argv));
  if (arg[0] == '-') return cli_usage_error("unknown option '%s' (the command comes first)", arg);
  const command *c = find_command(arg);
  if (!c) return cli_usage_error("unknown command '%s'", arg);
  if (!c->fn) return cli_usage_error("'%s' is not available in this version", c->name);
  return finish(c->fn(argc - 1, argv + 1));
}
