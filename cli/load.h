/* Loading a model for a command: read the file, parse and build it, and
 * report what goes wrong the same way for every command (run, check).
 * Internal to cli/. */
#ifndef DECO_CLI_LOAD_H
#define DECO_CLI_LOAD_H

#include <stddef.h>

#include "decosim/core.h"
#include "decosim/experiment.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "diag.h"

/* A model file and what was built from it.  Zero-initialise, then
 * cli_model_read and cli_model_load; cli_model_clear frees everything but the
 * context (borrowed). */
typedef struct cli_model {
  deco_ctx *ctx;
  const char *path; /* as given on the command line */
  char *buf;        /* the file's bytes */
  size_t len;
  char *base_dir;   /* the model's directory (NULL: the current one) */
  diag_source src;  /* for diagnostics */
  int nwarned;      /* warnings of ctx printed so far */
  deco_model *model;
  deco_env *env;
  deco_settings settings;
  const struct cli_sets *sets; /* --set overrides (borrowed), or NULL */
} cli_model;

/* Read path whole into m (refusing a directory or a file over 256 MiB).
 * Returns CLI_OK or an exit status after printing the error. */
int cli_model_read(cli_model *m, deco_ctx *ctx, const char *path);
/* Parse and build m's buffer (deco_lang_load, files relative to the model's
 * directory).  Returns CLI_OK or an exit status after printing the error. */
int cli_model_load(cli_model *m);
/* Print the context's warnings not printed yet. */
void cli_model_warnings(cli_model *m);
/* Print the context's error (with its source line when it has a place;
 * about_model: a placeless error is "MODEL: error: ..."), after any pending
 * warnings. */
void cli_model_report(cli_model *m, int about_model);
void cli_model_clear(cli_model *m);

#endif
