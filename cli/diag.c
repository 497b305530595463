/* Diagnostics: the error, its notes and the warnings of a context, with the
 * offending source line and a caret, the way compilers print them (the GNU
 * Coding Standards' "file:line:column: message" form).  Lines are shown
 * safely: a control byte or broken UTF-8 in the model must not garble the
 * terminal, and a one-megabyte line must not flood it. */
#include "diag.h"

#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

/* Length of the well-formed UTF-8 sequence at p (at most avail bytes), or 0.
 * The ranges are the Unicode Standard's Table 3-7 (no overlong forms, no
 * surrogates, nothing above U+10FFFF). */
static size_t utf8_len(const unsigned char *p, size_t avail) {
  unsigned char c = p[0];
  size_t n;
  unsigned char lo = 0x80, hi = 0xBF;
  if (c >= 0xC2 && c <= 0xDF) n = 2;
  else if (c >= 0xE0 && c <= 0xEF) n = 3;
  else if (c >= 0xF0 && c <= 0xF4) n = 4;
  else return 0;
  if (c == 0xE0) lo = 0xA0;
  if (c == 0xED) hi = 0x9F;
  if (c == 0xF0) lo = 0x90;
  if (c == 0xF4) hi = 0x8F;
  if (avail < n || p[1] < lo || p[1] > hi) return 0;
  for (size_t i = 2; i < n; i++)
    if (p[i] < 0x80 || p[i] > 0xBF) return 0;
  return n;
}

/* Writes bytes [0, len) of s with unsafe bytes replaced by '?', one output
 * byte per replaced input byte so the caret line still lines up. */
static void put_safe(FILE *out, const char *s, size_t len) {
  const unsigned char *p = (const unsigned char *)s;
  for (size_t i = 0; i < len;) {
    unsigned char c = p[i];
    if (c == '\t' || (c >= 0x20 && c < 0x7F)) {
      fputc(c, out);
      i++;
    } else if (c >= 0x80) {
      size_t n = utf8_len(p + i, len - i);
      if (n) fwrite(p + i, 1, n, out);
      else fputc('?', out);
      i += n ? n : 1;
    } else {
      fputc('?', out);
      i++;
    }
  }
}

void diag_show_line(FILE *out, const char *line, size_t len, int col) {
  size_t c0 = col > 0 ? (size_t)col - 1 : 0;
  if (c0 > len) c0 = len;
  size_t start = 0, end = len;
  if (len > DIAG_WIDTH) {
    start = c0 > DIAG_WIDTH / 2 ? c0 - DIAG_WIDTH / 2 : 0;
    if (start > len - DIAG_WIDTH) start = len - DIAG_WIDTH;
    end = start + DIAG_WIDTH;
  }
  if (start > 0) fputs("...", out);
  put_safe(out, line + start, end - start);
  if (end < len) fputs("...", out);
  fputc('\n', out);
  if (col <= 0) return; /* the column is unknown: no caret */
  if (start > 0) fputs("   ", out);
  for (size_t i = start; i < c0; i++) fputc(line[i] == '\t' ? '\t' : ' ', out);
  fputs("^\n", out);
}

/* Finds line number `line` (1-based) in buf: its start and length without the
 * line end (LF or CRLF).  Returns 0 when the buffer has fewer lines. */
static int find_line(const char *buf, size_t len, int line, const char **start, size_t *n) {
  size_t i = 0;
  for (int l = 1; l < line; l++) {
    const char *nl = memchr(buf + i, '\n', len - i);
    if (!nl) return 0;
    i = (size_t)(nl - buf) + 1;
  }
  const char *nl = memchr(buf + i, '\n', len - i);
  size_t e = nl ? (size_t)(nl - buf) : len;
  if (e > i && buf[e - 1] == '\r' && nl) e--;
  *start = buf + i;
  *n = e - i;
  return 1;
}

/* Shows line `line` of the file at path, read from disk; nothing when the
 * file cannot be read or is shorter.  getline allocates with malloc, so its
 * buffer is released with free (not deco_free): the one libc allocation here. */
static void show_file_line(FILE *out, const char *path, int line, int col) {
  FILE *f = fopen(path, "rb");
  if (!f) return;
  char *text = NULL;
  size_t cap = 0;
  ssize_t got = -1;
  for (int l = 1; l <= line; l++)
    if ((got = getline(&text, &cap, f)) < 0) break;
  if (got >= 0) {
    size_t n = (size_t)got;
    if (n > 0 && text[n - 1] == '\n') {
      n--;
      if (n > 0 && text[n - 1] == '\r') n--;
    }
    diag_show_line(out, text, n, col);
  }
  free(text);
  fclose(f);
}

static int is_model(const diag_source *src, const char *file) {
  return src && src->path && src->buf && strcmp(src->path, file) == 0;
}

void (*diag_before_print)(void) = NULL;

void diag_print(FILE *out, const diag_source *src, const char *kind, deco_loc loc,
                const char *msg, int about_model, int show_line) {
  if (diag_before_print) diag_before_print();
  if (!loc.file) {
    const char *prefix = about_model && src && src->path ? src->path : "decosim";
    fprintf(out, "%s: %s: %s\n", prefix, kind, msg);
    return;
  }
  if (loc.line <= 0) {
    fprintf(out, "%s: %s: %s\n", loc.file, kind, msg);
    return;
  }
  if (loc.col > 0) fprintf(out, "%s:%d:%d: %s: %s\n", loc.file, loc.line, loc.col, kind, msg);
  else fprintf(out, "%s:%d: %s: %s\n", loc.file, loc.line, kind, msg);
  if (!show_line) return;
  if (is_model(src, loc.file)) {
    const char *start;
    size_t n;
    if (find_line(src->buf, src->len, loc.line, &start, &n)) diag_show_line(out, start, n, loc.col);
  } else {
    show_file_line(out, loc.file, loc.line, loc.col);
  }
}

void diag_print_error(FILE *out, const diag_source *src, const deco_ctx *ctx, int about_model) {
  diag_print(out, src, "error", deco_ctx_loc(ctx), deco_ctx_message(ctx), about_model, 1);
  for (int i = 0; i < deco_ctx_nnotes(ctx); i++)
    diag_print(out, src, "note", deco_ctx_note_loc(ctx, i), deco_ctx_note_message(ctx, i),
               about_model, 1);
}

int diag_print_warnings(FILE *out, const diag_source *src, const deco_ctx *ctx, int first) {
  int n = deco_ctx_nwarnings(ctx);
  for (int i = first < 0 ? 0 : first; i < n; i++)
    diag_print(out, src, "warning", deco_ctx_warning_loc(ctx, i),
               deco_ctx_warning_message(ctx, i), 0, 0);
  return n;
}
