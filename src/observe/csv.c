/* The CSV sink.  The file is written as FILE.partial and renamed to FILE only
 * when complete, so a reader never mistakes a cut run for a whole one.  The
 * partial file is created by the constructor so that an uncreatable path is
 * reported before the run starts.  Samples are formatted into a line buffer
 * allocated by open and handed to stdio, whose buffer is also ours (allocated
 * up front): writing a sample never allocates.  Quoting follows RFC 4180,
 * section 2, rules 5-7.
 *
 * A path that names something other than a regular file is never renamed
 * over: a directory is refused at once, and an existing device, FIFO, socket
 * or symbolic link (-o /dev/stdout, -o /dev/full) is written through
 * directly, with no partial file, because renaming FILE.partial onto it
 * would replace the link or the device node (as root, `-o /dev/full` used to
 * turn /dev/full into a regular file, and `-o /dev/stdout` the link). */
#include "observe_impl.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define IOBUF_SIZE (64u * 1024u)
/* "%.17g" of a double takes at most 24 bytes ("-2.2250738585072014e-308"). */
#define CELL_MAX 32

typedef struct csv_sink {
  char *path;    /* the final name */
  char *partial; /* path + ".partial"; path itself when direct */
  int direct;    /* writing straight to a device or FIFO: no partial file */
  FILE *f;
  char *iobuf;   /* stdio buffer, IOBUF_SIZE bytes */
  char *line;    /* one sample line */
  size_t line_cap;
  int noutputs;
} csv_sink;

static int raise_io(deco_ctx *ctx, const char *verb, const char *path, int err) {
  return DECO_RAISE(ctx, DECO_EIO, "cannot %s '%s': %s", verb, path, strerror(err));
}

/* Closes the file if open and returns the errno of a failed close, else 0. */
static int close_file(csv_sink *c) {
  int err = 0;
  if (c->f) {
    errno = 0;
    if (fclose(c->f) != 0) err = errno ? errno : EIO;
    c->f = NULL;
  }
  return err;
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
static void put_header_cell(FILE *f, const char *name, const char *unit) {
  int quoted = needs_quotes(name) || needs_quotes(unit);
  if (quoted) fputc('"', f);
  put_text(f, name, quoted);
  if (unit[0]) {
    fputs(" [", f);
    put_text(f, unit, quoted);
    fputc(']', f);
  }
  if (quoted) fputc('"', f);
}

static int csv_open(deco_ctx *ctx, void *self, const deco_sink_header *h) {
  csv_sink *c = self;
  c->noutputs = h->noutputs;
  c->line_cap = ((size_t)h->noutputs + 1) * (CELL_MAX + 1) + 2;
  c->line = deco_alloc(ctx, c->line_cap, 1);
  if (!c->line) return DECO_ENOMEM;
  fputs("t [s]", c->f);
  for (int i = 0; i < h->noutputs; i++) {
    fputc(',', c->f);
    put_header_cell(c->f, h->names[i] ? h->names[i] : "", h->units[i] ? h->units[i] : "");
  }
  fputc('\n', c->f);
  if (ferror(c->f)) return raise_io(ctx, "write", c->partial, errno ? errno : EIO);
  return DECO_OK;
}

/* Appends one cell to the line at *pos; an empty cell for a non-finite value. */
static void put_cell(csv_sink *c, size_t *pos, double v, int first) {
  if (!first) c->line[(*pos)++] = ',';
  if (isfinite(v)) {
    int n = snprintf(c->line + *pos, CELL_MAX, "%.17g", v);
    *pos += (size_t)(n > 0 ? n : 0);
  }
}

static int csv_write(deco_ctx *ctx, void *self, double t, const double *y) {
  csv_sink *c = self;
  size_t pos = 0;
  put_cell(c, &pos, t, 1);
  for (int i = 0; i < c->noutputs; i++) put_cell(c, &pos, y[i], 0);
  c->line[pos++] = '\n';
  errno = 0;
  if (fwrite(c->line, 1, pos, c->f) != pos)
    return raise_io(ctx, "write", c->partial, errno ? errno : EIO);
  return DECO_OK;
}

static int csv_commit(deco_ctx *ctx, void *self) {
  csv_sink *c = self;
  errno = 0;
  int err = fflush(c->f) != 0 || ferror(c->f) ? (errno ? errno : EIO) : 0;
  int cerr = close_file(c);
  if (err || cerr) return raise_io(ctx, "write", c->partial, err ? err : cerr);
  if (c->direct) return DECO_OK;
  if (rename(c->partial, c->path) != 0) {
    int e = errno;
    return DECO_RAISE(ctx, DECO_EIO, "cannot rename '%s' to '%s': %s", c->partial, c->path,
                      strerror(e));
  }
  return DECO_OK;
}

static const char *csv_abort(void *self, int opened) {
  csv_sink *c = self;
  int was_open = c->f != NULL;
  close_file(c);
  if (c->direct) return NULL; /* no partial file to remove or to name */
  /* Never opened: nothing was written, so the empty partial file is removed
   * rather than left behind to be mistaken for output. */
  if (!opened) {
    if (was_open) remove(c->partial);
    return NULL;
  }
  return c->partial;
}

static void csv_free(void *self) {
  csv_sink *c = self;
  if (!c) return;
  close_file(c);
  deco_free(c->line);
  deco_free(c->iobuf);
  deco_free(c->partial);
  deco_free(c->path);
  deco_free(c);
}

static const deco_sink_ops csv_ops = {
    "csv", DECO_SINK_FILE | DECO_SINK_LOSSLESS, csv_open, csv_write, csv_commit, csv_abort,
    csv_free,
};

/* Opens an existing device, FIFO or link for writing (creating the target
 * of a dangling link, as fopen would).  Non-blocking, so that a
 * FIFO nobody reads fails at once (ENXIO) instead of hanging in open(2);
 * blocking again afterwards, so that writes wait for a slow reader. */
static FILE *open_direct(const char *path) {
  int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC | O_NONBLOCK, 0666);
  if (fd < 0) return NULL;
  int fl = fcntl(fd, F_GETFL);
  FILE *f = fl >= 0 && fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) == 0 ? fdopen(fd, "w") : NULL;
  if (!f) {
    int e = errno;
    close(fd);
    errno = e;
  }
  return f;
}

/* Creates the partial file (or opens the device) with our own stdio buffer. */
static int create_partial(deco_ctx *ctx, csv_sink *c) {
  c->iobuf = deco_alloc(ctx, IOBUF_SIZE, 1);
  if (!c->iobuf) return DECO_ENOMEM;
  errno = 0;
  c->f = c->direct ? open_direct(c->path) : fopen(c->partial, "w");
  if (!c->f) return raise_io(ctx, "create", c->path, errno ? errno : EIO);
  if (setvbuf(c->f, c->iobuf, _IOFBF, IOBUF_SIZE) != 0) {
    close_file(c);
    if (!c->direct) remove(c->partial);
    return raise_io(ctx, "create", c->path, EIO);
  }
  return DECO_OK;
}

deco_sink *deco_sink_csv_alloc(deco_ctx *ctx, const char *path) {
  if (!path || !path[0]) {
    DECO_RAISE(ctx, DECO_EINVAL, "a CSV sink needs a file name");
    return NULL;
  }
  /* What the path names now: a directory (or a name ending in '/') can
   * never become the file, and anything else that is not a regular file is
   * written in place. */
  struct stat st, lst;
  int exists = stat(path, &st) == 0;
  int link = lstat(path, &lst) == 0 && !S_ISREG(lst.st_mode);
  size_t n = strlen(path);
  if ((exists && S_ISDIR(st.st_mode)) || path[n - 1] == '/') {
    raise_io(ctx, "create", path, EISDIR);
    return NULL;
  }
  csv_sink *c = deco_alloc(ctx, 1, sizeof *c);
  if (!c) return NULL;
  c->direct = link || (exists && !S_ISREG(st.st_mode));
  c->path = deco_strdup(ctx, path);
  c->partial = deco_alloc(ctx, n + sizeof ".partial", 1);
  if (!c->path || !c->partial) {
    csv_free(c);
    return NULL;
  }
  memcpy(c->partial, path, n);
  memcpy(c->partial + n, ".partial", sizeof ".partial");
  if (c->direct) c->partial[n] = '\0';
  if (create_partial(ctx, c) != DECO_OK) {
    csv_free(c);
    return NULL;
  }
  return deco_sink_wrap(ctx, &csv_ops, c);
}
