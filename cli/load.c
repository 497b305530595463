/* Loading a model for a command (see load.h). */
#include "load.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "decosim/lang.h"

/* A model file larger than this is refused before reading it. */
#define MODEL_MAX ((size_t)256 * 1024 * 1024)
#define READ_CHUNK ((size_t)64 * 1024)


void cli_model_warnings(cli_model *m) {
  m->nwarned = diag_print_warnings(stderr, &m->src, m->ctx, m->nwarned);
}

void cli_model_report(cli_model *m, int about_model) {
  cli_model_warnings(m);
  diag_print_error(stderr, &m->src, m->ctx, about_model);
}

int cli_model_read(cli_model *m, deco_ctx *ctx, const char *path) {
  m->ctx = ctx;
  m->path = path;
  /* A FIFO model blocks in open(2) until a writer comes; a signal then
   * fails it with EINTR, which is the signal's to report, not a bad path. */
  FILE *f = fopen(path, "rb");
  struct stat st;
  if (!f) {
    if (cli_signal_caught()) return CLI_INTERRUPT;
    fprintf(stderr, "decosim: cannot open '%s': %s\n", path, strerror(errno));
    return CLI_USAGE;
  }
  int rc = CLI_OK, have_st = fstat(fileno(f), &st) == 0;
  if (have_st && deco_ctx_add_input(ctx, path, (unsigned long long)st.st_dev,
                                    (unsigned long long)st.st_ino) != DECO_OK) {
    fclose(f);
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  if (have_st && S_ISDIR(st.st_mode)) {
    fprintf(stderr, "decosim: cannot read '%s': %s\n", path, strerror(EISDIR));
    rc = CLI_USAGE;
  } else if (have_st && S_ISREG(st.st_mode) && (unsigned long long)st.st_size > MODEL_MAX) {
    fprintf(stderr, "decosim: '%s' is too large (%lld bytes; the limit is 256 MiB)\n", path,
            (long long)st.st_size);
    rc = CLI_USAGE;
  }
  /* A regular file is read into one buffer of its size (plus one byte to see
   * the end); a pipe or device grows its buffer by doubling. */
  size_t cap = 0, got = 1;
  size_t want = have_st && S_ISREG(st.st_mode) ? (size_t)st.st_size + 1 : READ_CHUNK;
  while (rc == CLI_OK && got > 0 && !cli_signal_caught()) {
    if (m->len == cap) {
      size_t next = cap ? 2 * cap : (want > READ_CHUNK ? want : READ_CHUNK);
      char *b = deco_realloc(ctx, m->buf, next, 1);
      if (!b) {
        cli_model_report(m, 0);
        rc = CLI_FAILED;
        break;
      }
      m->buf = b;
      cap = next;
    }
    got = fread(m->buf + m->len, 1, cap - m->len, f);
    m->len += got;
    if (m->len > MODEL_MAX) {
      fprintf(stderr, "decosim: '%s' is too large (the limit is 256 MiB)\n", path);
      rc = CLI_USAGE;
    }
  }
  if (cli_signal_caught()) {
    rc = CLI_INTERRUPT;
  } else if (rc == CLI_OK && ferror(f)) {
    fprintf(stderr, "decosim: cannot read '%s': %s\n", path, strerror(errno));
    rc = CLI_USAGE;
  }
  fclose(f);
  m->src.path = path;
  m->src.buf = m->buf;
  m->src.len = m->len;
  return rc;
}

/* The directory of the model file, for the files it names; NULL for the
 * current directory. */
static int set_base_dir(cli_model *m) {
  const char *slash = strrchr(m->path, '/');
  if (!slash) return CLI_OK;
  size_t n = slash == m->path ? 1 : (size_t)(slash - m->path);
  m->base_dir = deco_alloc(m->ctx, n + 1, 1);
  if (!m->base_dir) {
    cli_model_report(m, 0);
    return CLI_FAILED;
  }
  memcpy(m->base_dir, m->path, n);
  return CLI_OK;
}

int cli_model_load(cli_model *m) {
  int rc = set_base_dir(m);
  if (rc != CLI_OK) return rc;
  deco_lang_set set[CLI_MAX_SETS];
  int nset = m->sets ? m->sets->n : 0;
  for (int i = 0; i < nset; i++) {
    set[i].name = m->sets->name[i];
    set[i].value = m->sets->value[i];
  }
  if (deco_lang_load_set(m->ctx, m->path, m->buf, m->len, m->base_dir, set, nset, &m->model,
                         &m->env, &m->settings) != DECO_OK) {
    cli_model_report(m, 1);
    return cli_exit_status(deco_ctx_status(m->ctx), 0);
  }
  cli_model_warnings(m);
  return CLI_OK;
}

void cli_model_clear(cli_model *m) {
  deco_env_free(m->env);
  deco_model_free(m->model);
  deco_free(m->base_dir);
  deco_free(m->buf);
  m->env = NULL;
  m->model = NULL;
  m->base_dir = NULL;
  m->buf = NULL;
}
