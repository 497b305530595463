/* decosim language: .deco text -> model, environment and settings.
 * Only the CLI (and tests) use this module; nothing in src/ includes it.
 *
 * The parser reads from a buffer (not NUL-terminated; len bytes), recursive
 * descent with one function per grammar rule (docs/grammar.md), no
 * longjmp.  Errors are raised in ctx at file:line:col with notes
 * (docs/language.md); the CLI prints them with the source line and a caret. */
#ifndef DECOSIM_LANG_H
#define DECOSIM_LANG_H

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "decosim/experiment.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Limits of the language (GRAMMAR.md), each an error when passed: brackets
 * '(' and '[' open at once (DECO_ELIMIT), and the bytes of a name
 * (DECO_ELIMIT).  Exponents are 0..DECO_POLY_MAX_DEGREE. */
#define DECO_LANG_MAX_DEPTH 256
#define DECO_LANG_MAX_NAME 255

/* Parse and build.  path names the buffer in messages; files named in the
 * model (table, mtx) are relative to base_dir (NULL: current directory; an
 * absolute name is used as it is).  On success *model and *env are new
 * objects owned by the caller, and settings holds the `simulate` keys
 * (deco_settings_init'ed first, so unresolved; the loc of each given key
 * borrows path).  On failure
 * *model and *env are NULL (all freed), settings is left initialised and
 * empty, and the error is in ctx: DECO_ESYNTAX (lexical and syntax),
 * DECO_EMODEL (names and semantics), DECO_ELIMIT (nesting, names, degree),
 * DECO_EVALUE (non-finite values), DECO_EIO (files), DECO_ENOMEM.  The
 * buffer is borrowed for the call only. */
int deco_lang_load(deco_ctx *ctx, const char *path, const char *buf, size_t len,
                   const char *base_dir, deco_model **model, deco_env **env,
                   deco_settings *settings);

/* A `let` constant replaced by a value (--set NAME=VALUE), for parameter
 * sweeps: the let's expression is not evaluated, and every use of NAME
 * sees value.  name is borrowed for the call. */
typedef struct deco_lang_set {
  const char *name;
  double value;
} deco_lang_set;

/* deco_lang_load with nset overrides (set may be NULL when nset is 0).
 * Errors besides deco_lang_load's, all DECO_EMODEL: a name that is not a
 * let of the model ("--set X: the model has no let 'X'"), at no place; a
 * let whose expression has s (a transfer function, not a number), at the
 * let; a name given twice. */
int deco_lang_load_set(deco_ctx *ctx, const char *path, const char *buf, size_t len,
                       const char *base_dir, const deco_lang_set *set, int nset,
                       deco_model **model, deco_env **env, deco_settings *settings);

/* Parse only (no files opened, no model built): syntax and lexical errors,
 * the nesting and name limits, and overflowing number literals, for the fuzz
 * target and tests.  Returns DECO_OK or the error status (raised in ctx). */
int deco_lang_check_syntax(deco_ctx *ctx, const char *path, const char *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif
