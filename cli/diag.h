/* Diagnostics of the decosim command: errors, notes and warnings from a
 * deco_ctx, printed as DESIGN section 3 gives them:
 *
 *     FILE:LINE:COL: error: MESSAGE
 *     <the source line>
 *     <a caret under COL>
 *     FILE:LINE:COL: note: MESSAGE        (each with its own line and caret)
 *
 * The source line comes from the model buffer when FILE is the model's path,
 * else from reading FILE (omitted when it cannot be read or has no such
 * line).  Bytes below 0x20 other than TAB, 0x7F and bytes that are not part of
 * valid UTF-8 are shown as '?'.  The caret line has a TAB where the source
 * has a TAB before COL, else a space, one per byte.  A line longer than
 * DIAG_WIDTH bytes is shown as a window of DIAG_WIDTH bytes around COL, with
 * "..." at each cut end (and the caret moved to match).
 *
 * Internal to cli/ (and its unit test, which includes diag.c). */
#ifndef DECO_CLI_DIAG_H
#define DECO_CLI_DIAG_H

#include <stddef.h>
#include <stdio.h>

#include "decosim/core.h"

#define DIAG_WIDTH 160

/* The model file as read: its name as given on the command line and its
 * bytes.  Borrowed.  path NULL or buf NULL: no model buffer. */
typedef struct diag_source {
  const char *path;
  const char *buf;
  size_t len;
} diag_source;

/* Print one diagnostic of the given kind ("error", "note", "warning") at loc,
 * with the source line and caret when show_line is set and loc has a line.
 * Without a file: "PREFIX: KIND: MSG", PREFIX being src->path when
 * about_model is set, else "decosim". */
void diag_print(FILE *out, const diag_source *src, const char *kind, deco_loc loc,
                const char *msg, int about_model, int show_line);
/* Called before each diagnostic is printed (NULL: nothing): the progress
 * line clears itself there (cli/progress.c). */
extern void (*diag_before_print)(void);

/* Print the current error of ctx and all its notes. */
void diag_print_error(FILE *out, const diag_source *src, const deco_ctx *ctx, int about_model);

/* Print the warnings of ctx from index first on (one line each: "FILE:LINE:COL:
 * warning: MSG" or "decosim: warning: MSG") and return the index after the
 * last one, so that a caller printing after each phase prints each once. */
int diag_print_warnings(FILE *out, const diag_source *src, const deco_ctx *ctx, int first);

/* Print line (len bytes, no newline) and the caret line for column col
 * (1-based, in bytes; clamped to just past the end; col <= 0: no caret line).
 * Used by diag_print and tested on its own. */
void diag_show_line(FILE *out, const char *line, size_t len, int col);

#endif
