/* The CSV sink.  The file goes through the output module (outfile.c): a
 * regular file is written to a unique temporary renamed onto it only when
 * complete, so a reader never mistakes a cut run for a whole one, and a
 * device, FIFO or link target is written in place.  The sink is handed a
 * created output file, so that an uncreatable path is reported before the
 * run starts.  Samples are formatted into a line buffer allocated by open and
 * handed to stdio, whose buffer is also ours (allocated up front): writing a
 * sample never allocates.  Quoting follows RFC 4180, section 2, rules 5-7.
 *
 * Limits that count what matters, checked at open (before the run), since a
 * run of 1000 outputs x 1e8 samples used to end in "out of memory
 * (800000008000 bytes)" or in a full disk: more than 1e9 cells (samples x
 * columns) is refused, and so is an estimated size above the free space of
 * the target's file system when the target is a regular file.
 *
 * Numbers are written for a person as well as for a program: each value in
 * the fewest digits that read back as the same double (core.h,
 * deco_format_shortest: 0.1, not 0.10000000000000001), and the time column
 * from the decimal grid: sample k is k x dt_out computed in decimal from
 * dt_out's own digits (0.03, where the double k * 0.01 prints as
 * 0.030000000000000002), the last sample t_end.  A time stamp is then the
 * decimal the user would write; read back it is the double nearest that
 * decimal, which may differ from the run's k * dt_out in the last bit. */
#include "observe_impl.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/statvfs.h>

#define IOBUF_SIZE (64u * 1024u)
/* A double's shortest decimal takes at most 24 bytes ("-2.2250738585072014e-308"). */
#define CELL_MAX 32

/* The most cells (samples x columns) a CSV may have. */
#define CELLS_MAX 1e9
/* Bytes a cell takes, for the free-space estimate: a typical value needs 16
 * or 17 digits, 18 to 23 characters with its comma; the time column is
 * shorter. */
#define CELL_BYTES 20.0

typedef struct csv_sink {
  deco_outfile *out; /* owned when owns_out, else borrowed */
  int owns_out;
  int may_block;     /* writes may wait for a reader (a FIFO, a pipe) */
  const char *name;  /* the temporary, or the path when written in place */
  FILE *f;
  char *iobuf;   /* stdio buffer, IOBUF_SIZE bytes */
  char *line;    /* one sample line */
  size_t line_cap;
  int noutputs;
  int exact; /* the exact columns follow the outputs (deco_sink_csv_alloc_exact) */
  deco_stamp stamp; /* the time column */
} csv_sink;

static int raise_io(deco_ctx *ctx, const char *verb, const char *path, int err) {
  return DECO_RAISE(ctx, DECO_EIO, "cannot %s '%s': %s", verb, path, strerror(err));
}

static int needs_quotes(const char *s) { return strpbrk(s, ",\"\r\n") != NULL; }

/* Writes text, doubling quotes when the cell is quoted. */
static void put_text(FILE *f, const char *s, int quoted) {
  for (; *s; s++) {
    if (quoted && *s == '"') fputc('"', f);
    fputc(*s, f);
  }
}

/* One header cell "name [unit]" (or "name" for no unit), quoted as a whole
 * when any part needs it. */
static void put_header_cell(FILE *f, const char *name, const char *suffix, const char *unit) {
  int quoted = needs_quotes(name) || needs_quotes(unit);
  if (quoted) fputc('"', f);
  put_text(f, name, quoted);
  fputs(suffix, f);
  if (unit[0]) {
    fputs(" [", f);
    put_text(f, unit, quoted);
    fputc(']', f);
  }
  if (quoted) fputc('"', f);
}

/* Refuses, before the run, a CSV above CELLS_MAX cells or one that would
 * not fit on its file system. */
static int check_size(deco_ctx *ctx, csv_sink *c, const deco_sink_header *h) {
  double cells = (double)h->nsamples * ((double)h->noutputs * (c->exact ? 2.0 : 1.0) + 1.0);
  if (cells > CELLS_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "the CSV output '%s' would have %.4g cells (%zu samples x %d columns); "
                      "the limit is %.0e: use a larger dt_out or fewer outputs",
                      deco_outfile_path(c->out), cells, h->nsamples, h->noutputs + 1, CELLS_MAX);
  struct statvfs vfs;
  if (!deco_outfile_regular(c->out) || fstatvfs(fileno(c->f), &vfs) != 0) return DECO_OK;
  double need = cells * CELL_BYTES, avail = (double)vfs.f_bavail * (double)vfs.f_frsize;
  if (need > avail)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "the CSV output '%s' needs about %.3g bytes (%zu samples x %d columns, "
                      "about %.0f bytes a cell), but its file system has %.3g bytes free",
                      deco_outfile_path(c->out), need, h->nsamples, h->noutputs + 1, CELL_BYTES,
                      avail);
  return DECO_OK;
}

static int csv_open(deco_ctx *ctx, void *self, const deco_sink_header *h) {
  csv_sink *c = self;
  int rc = check_size(ctx, c, h);
  if (rc != DECO_OK) return rc;
  c->noutputs = h->noutputs;
  deco_stamp_init(&c->stamp, h);
  c->line_cap =
      ((size_t)h->noutputs * (c->exact ? 2 : 1) + 1) * (CELL_MAX + 1) + 2 + DECO_DECIMAL_MAX;
  c->line = deco_alloc(ctx, c->line_cap, 1);
  if (!c->line) return DECO_ENOMEM;
  fputs("t [s]", c->f);
  for (int i = 0; i < h->noutputs; i++) {
    fputc(',', c->f);
    put_header_cell(c->f, h->names[i] ? h->names[i] : "", "", h->units[i] ? h->units[i] : "");
  }
  /* "NAME exact [unit]": names have no spaces, so the suffix is unambiguous. */
  for (int i = 0; c->exact && i < h->noutputs; i++) {
    fputc(',', c->f);
    put_header_cell(c->f, h->names[i] ? h->names[i] : "", " exact",
                    h->units[i] ? h->units[i] : "");
  }
  fputc('\n', c->f);
  if (ferror(c->f)) return raise_io(ctx, "write", c->name, errno ? errno : EIO);
  long at = ftell(c->f);
  deco_outfile_set_header(c->out, at > 0 ? at : 0);
  return DECO_OK;
}

/* Appends one cell to the line at *pos; an empty cell for a non-finite value. */
static void put_cell(csv_sink *c, size_t *pos, double v, int first) {
  if (!first) c->line[(*pos)++] = ',';
  if (isfinite(v)) *pos += (size_t)deco_format_shortest(v, c->line + *pos);
}

static int csv_write_exact(deco_ctx *ctx, void *self, size_t k, double t, const double *y,
                           const double *yexact) {
  csv_sink *c = self;
  size_t pos = (size_t)deco_stamp_format(&c->stamp, k, t, c->line);
  for (int i = 0; i < c->noutputs; i++) put_cell(c, &pos, y[i], 0);
  for (int i = 0; c->exact && i < c->noutputs; i++) put_cell(c, &pos, yexact ? yexact[i] : NAN, 0);
  c->line[pos++] = '\n';
  errno = 0;
  /* A write into a FIFO whose reader is slow waits in write(2), and stdio
   * retries a write that a signal cut short: a signal must not wait for the
   * reader (it did, 2 s for a reader of 20 KiB/s), so such a write is a call
   * that cannot poll. */
  if (c->may_block) deco_ctx_block_begin(ctx);
  size_t put = fwrite(c->line, 1, pos, c->f);
  if (c->may_block) deco_ctx_block_end(ctx);
  if (put != pos) return raise_io(ctx, "write", c->name, errno ? errno : EIO);
  return DECO_OK;
}

static int csv_write(deco_ctx *ctx, void *self, double t, const double *y) {
  return csv_write_exact(ctx, self, 0, t, y, NULL);
}

static int csv_commit(deco_ctx *ctx, void *self) {
  csv_sink *c = self;
  c->f = NULL;
  return deco_outfile_commit(ctx, c->out);
}

/* The output module's rule: the temporary is cut to whole lines and kept
 * when it holds a sample (a sink never opened has written nothing). */
static const char *csv_abort(void *self, int opened) {
  csv_sink *c = self;
  (void)opened;
  c->f = NULL;
  return deco_outfile_abort(c->out);
}

static void csv_free(void *self) {
  csv_sink *c = self;
  if (!c) return;
  /* The stream must be closed before its buffer goes. */
  if (c->owns_out) deco_outfile_free(c->out);
  else deco_outfile_abort(c->out);
  deco_free(c->line);
  deco_free(c->iobuf);
  deco_free(c);
}

static const deco_sink_ops csv_ops = {
    "csv", DECO_SINK_FILE | DECO_SINK_LOSSLESS, csv_open, csv_write, csv_commit, csv_abort,
    csv_free, csv_write_exact,
};
static const deco_sink_ops csv_exact_ops = {
    "csv", DECO_SINK_FILE | DECO_SINK_LOSSLESS | DECO_SINK_EXACT, csv_open, csv_write,
    csv_commit, csv_abort, csv_free, csv_write_exact,
};

static deco_sink *csv_on(deco_ctx *ctx, deco_outfile *out, int owns, int exact) {
  FILE *f = deco_outfile_stream(out);
  if (!f) {
    DECO_RAISE(ctx, DECO_EINVAL, "a CSV sink needs a created output file");
    if (owns) deco_outfile_free(out);
    return NULL;
  }
  csv_sink *c = deco_alloc(ctx, 1, sizeof *c);
  if (!c) {
    if (owns) deco_outfile_free(out);
    return NULL;
  }
  c->out = out;
  c->owns_out = owns;
  c->exact = exact;
  c->may_block = deco_outfile_may_block(out);
  c->f = f;
  c->name = deco_outfile_temp(out) ? deco_outfile_temp(out) : deco_outfile_path(out);
  c->iobuf = deco_alloc(ctx, IOBUF_SIZE, 1);
  if (!c->iobuf || setvbuf(f, c->iobuf, _IOFBF, IOBUF_SIZE) != 0) {
    if (c->iobuf) raise_io(ctx, "create", deco_outfile_path(out), EIO);
    csv_free(c);
    return NULL;
  }
  return deco_sink_wrap(ctx, exact ? &csv_exact_ops : &csv_ops, c);
}

deco_sink *deco_sink_csv_alloc_file(deco_ctx *ctx, deco_outfile *out) {
  return csv_on(ctx, out, 0, 0);
}

deco_sink *deco_sink_csv_alloc_exact(deco_ctx *ctx, deco_outfile *out) {
  return csv_on(ctx, out, 0, 1);
}

deco_sink *deco_sink_csv_alloc(deco_ctx *ctx, const char *path) {
  if (!path || !path[0]) {
    DECO_RAISE(ctx, DECO_EINVAL, "a CSV sink needs a file name");
    return NULL;
  }
  deco_outfile *out = deco_outfile_plan(ctx, path, "-o", DECO_OUTFILE_LINES);
  if (!out) return NULL;
  if (deco_outfile_create(ctx, out) != DECO_OK) {
    deco_outfile_free(out);
    return NULL;
  }
  return csv_on(ctx, out, 1, 0);
}
