/* The context: one place where errors, notes and warnings are recorded, and
 * the allocator with its fault-injection hook (SQLite's approach to testing
 * out-of-memory paths: fail the N-th allocation and check nothing leaks). */
#include "decosim/core.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MSG_MAX 1024
#define FILE_MAX 1024

typedef struct entry {
  char file[FILE_MAX];
  int line, col;
  char msg[MSG_MAX];
} entry;

struct deco_ctx {
  int status;
  entry err;
  const char *src_file;
  int src_line;
  entry notes[DECO_MAX_NOTES];
  int nnotes;
  entry warnings[DECO_MAX_WARNINGS];
  int nwarnings;
  long fail_at;    /* allocation number that fails (0: never) */
  long allocs;     /* allocations made */
  deco_watch *watch; /* borrowed, or NULL */
  struct input *inputs; /* files read as model inputs */
  int ninputs, cap_inputs;
};

struct input {
  char *path;
  unsigned long long dev, ino;
};

static const struct {
  int code;
  const char *text;
} status_text[] = {
#define DECO_STATUS_TEXT(name, value, text) {value, text},
    DECO_STATUS_LIST(DECO_STATUS_TEXT)
#undef DECO_STATUS_TEXT
};

const char *deco_strerror(int status) {
  for (size_t i = 0; i < sizeof status_text / sizeof status_text[0]; i++)
    if (status_text[i].code == status) return status_text[i].text;
  return "unknown status";
}

const char *deco_version(void) {
#ifdef DECO_VERSION
  return DECO_VERSION;
#else
  return "0.1.0";
#endif
}

deco_ctx *deco_ctx_alloc(void) {
  return calloc(1, sizeof(deco_ctx));
}

void deco_ctx_free(deco_ctx *ctx) {
  if (!ctx) return;
  for (int i = 0; i < ctx->ninputs; i++) free(ctx->inputs[i].path);
  free(ctx->inputs);
  free(ctx);
}

/* Copies text (len bytes) into out (size bytes), eliding its middle when it
 * does not fit: the start and the end are kept, with "..." between them, so
 * that a long path keeps its file name and the message its reason ("cannot
 * open '/very/.../x.csv': File name too long").  Cuts fall between UTF-8
 * sequences. */
static void fit(char *out, size_t size, const char *text, size_t len) {
  if (len < size) {
    memcpy(out, text, len);
    out[len] = '\0';
    return;
  }
  size_t room = size - 1 - 3, head = room / 2, tail = room - head;
  while (head > 0 && ((unsigned char)text[head] & 0xC0) == 0x80) head--;
  size_t from = len - tail;
  while (from < len && ((unsigned char)text[from] & 0xC0) == 0x80) from++;
  memcpy(out, text, head);
  memcpy(out + head, "...", 3);
  memcpy(out + head + 3, text + from, len - from);
  out[head + 3 + (len - from)] = '\0';
}

/* Formats into e->msg, in full first on the stack (no allocation: an error
 * must be recordable when memory is gone), then fitted.  A message beyond
 * even that buffer (only a huge quoted text can be) keeps its start, with
 * "..." at the end. */
static void set_message(entry *e, const char *fmt, va_list ap) {
  char local[16 * MSG_MAX];
  int n = vsnprintf(local, sizeof local, fmt, ap);
  if (n < 0) {
    snprintf(e->msg, sizeof e->msg, "(message could not be formatted)");
  } else if ((size_t)n < sizeof local) {
    fit(e->msg, sizeof e->msg, local, (size_t)n);
  } else {
    size_t head = sizeof e->msg - 4;
    while (head > 0 && ((unsigned char)local[head] & 0xC0) == 0x80) head--;
    memcpy(e->msg, local, head);
    memcpy(e->msg + head, "...", 4);
  }
}

static void set_entry(entry *e, deco_loc loc, const char *fmt, va_list ap) {
  e->file[0] = '\0';
  if (loc.file) fit(e->file, sizeof e->file, loc.file, strlen(loc.file));
  e->line = loc.file ? loc.line : 0;
  e->col = loc.file ? loc.col : 0;
  set_message(e, fmt, ap);
}

static deco_loc entry_loc(const entry *e) {
  deco_loc loc = {e->file[0] ? e->file : NULL, e->line, e->col};
  return loc;
}

int deco_ctx_raise(deco_ctx *ctx, int code, deco_loc loc, const char *src_file, int src_line,
                   const char *fmt, ...) {
  if (!ctx) return code;
  va_list ap;
  va_start(ap, fmt);
  set_entry(&ctx->err, loc, fmt, ap);
  va_end(ap);
  ctx->status = code;
  ctx->src_file = src_file;
  ctx->src_line = src_line;
  ctx->nnotes = 0;
  return code;
}

void deco_ctx_note(deco_ctx *ctx, deco_loc loc, const char *fmt, ...) {
  if (!ctx || ctx->nnotes >= DECO_MAX_NOTES) return;
  va_list ap;
  va_start(ap, fmt);
  set_entry(&ctx->notes[ctx->nnotes++], loc, fmt, ap);
  va_end(ap);
}

void deco_ctx_warn(deco_ctx *ctx, deco_loc loc, const char *fmt, ...) {
  if (!ctx || ctx->nwarnings >= DECO_MAX_WARNINGS) return;
  va_list ap;
  va_start(ap, fmt);
  set_entry(&ctx->warnings[ctx->nwarnings++], loc, fmt, ap);
  va_end(ap);
}

int deco_ctx_status(const deco_ctx *ctx) { return ctx ? ctx->status : DECO_OK; }
const char *deco_ctx_message(const deco_ctx *ctx) { return ctx ? ctx->err.msg : ""; }
deco_loc deco_ctx_loc(const deco_ctx *ctx) { return entry_loc(&ctx->err); }
int deco_ctx_nnotes(const deco_ctx *ctx) { return ctx->nnotes; }
deco_loc deco_ctx_note_loc(const deco_ctx *ctx, int i) { return entry_loc(&ctx->notes[i]); }
const char *deco_ctx_note_message(const deco_ctx *ctx, int i) { return ctx->notes[i].msg; }
int deco_ctx_nwarnings(const deco_ctx *ctx) { return ctx->nwarnings; }
deco_loc deco_ctx_warning_loc(const deco_ctx *ctx, int i) { return entry_loc(&ctx->warnings[i]); }
const char *deco_ctx_warning_message(const deco_ctx *ctx, int i) {
  return ctx->warnings[i].msg;
}

void deco_ctx_clear(deco_ctx *ctx) {
  deco_ctx_forget_error(ctx);
  ctx->nwarnings = 0;
}

void deco_ctx_drop_warnings(deco_ctx *ctx, int keep) {
  if (keep >= 0 && keep < ctx->nwarnings) ctx->nwarnings = keep;
}

void deco_ctx_forget_error(deco_ctx *ctx) {
  ctx->status = DECO_OK;
  ctx->err.msg[0] = '\0';
  ctx->err.file[0] = '\0';
  ctx->nnotes = 0;
}

void deco_ctx_fail_after(deco_ctx *ctx, long n) {
  ctx->fail_at = n > 0 ? ctx->allocs + n : 0;
}

long deco_ctx_alloc_count(const deco_ctx *ctx) { return ctx->allocs; }

/* Counts the allocation and says whether fault injection makes it fail. */
static int injected_failure(deco_ctx *ctx) {
  if (!ctx) return 0;
  ctx->allocs++;
  return ctx->fail_at > 0 && ctx->allocs >= ctx->fail_at;
}

void *deco_alloc(deco_ctx *ctx, size_t n, size_t size) {
  if (size && n > SIZE_MAX / size) {
    DECO_RAISE(ctx, DECO_ENOMEM, "out of memory: %zu elements of %zu bytes", n, size);
    return NULL;
  }
  void *p = injected_failure(ctx) ? NULL : calloc(n ? n : 1, size ? size : 1);
  if (!p) DECO_RAISE(ctx, DECO_ENOMEM, "out of memory (%zu bytes)", n * size);
  return p;
}

void *deco_realloc(deco_ctx *ctx, void *p, size_t n, size_t size) {
  if (size && n > SIZE_MAX / size) {
    DECO_RAISE(ctx, DECO_ENOMEM, "out of memory: %zu elements of %zu bytes", n, size);
    return NULL;
  }
  void *q = injected_failure(ctx) ? NULL : realloc(p, (n * size) != 0 ? n * size : 1);
  if (!q) DECO_RAISE(ctx, DECO_ENOMEM, "out of memory (%zu bytes)", n * size);
  return q;
}

void deco_free(void *p) { free(p); }

char *deco_strdup(deco_ctx *ctx, const char *s) {
  if (!s) return NULL;
  size_t n = strlen(s) + 1;
  char *d = deco_alloc(ctx, n, 1);
  if (d) memcpy(d, s, n);
  return d;
}

/* ---- Phases and interruption ---- */

static const char *const phase_names[DECO_NPHASES] = {
    "idle", "reading", "analysis", "reference", "integration", "writing",
};

const char *deco_phase_name(int phase) {
  return phase >= 0 && phase < DECO_NPHASES ? phase_names[phase] : "?";
}

void deco_ctx_watch(deco_ctx *ctx, deco_watch *w) {
  if (ctx) ctx->watch = w;
}

deco_watch *deco_ctx_watched(const deco_ctx *ctx) { return ctx ? ctx->watch : NULL; }

int deco_ctx_set_phase(deco_ctx *ctx, int phase) {
  if (!ctx || !ctx->watch) return DECO_PHASE_IDLE;
  int old = (int)ctx->watch->phase;
  ctx->watch->phase = (sig_atomic_t)phase;
  ctx->watch->permille = -1;
  return old;
}

void deco_ctx_set_progress(deco_ctx *ctx, double fraction) {
  if (!ctx || !ctx->watch) return;
  int m = fraction > 0.0 ? (fraction < 1.0 ? (int)(1000.0 * fraction) : 1000) : 0;
  ctx->watch->permille = (sig_atomic_t)m;
}

int deco_ctx_phase(const deco_ctx *ctx) {
  return ctx && ctx->watch ? (int)ctx->watch->phase : DECO_PHASE_IDLE;
}

int deco_ctx_stopping(const deco_ctx *ctx) { return ctx && ctx->watch && ctx->watch->stop; }

int deco_ctx_poll(deco_ctx *ctx) {
  if (!ctx || !ctx->watch || !ctx->watch->stop) return DECO_OK;
  return DECO_RAISE(ctx, DECO_EINTERRUPT, "interrupted during %s",
                    deco_phase_name((int)ctx->watch->phase));
}

/* Atomic: the sink thread's context shares the program's watch (feed.c),
 * so two threads may bracket calls at once; a lost update would leave the
 * handler believing a blocked write will come back. */
void deco_ctx_block_begin(deco_ctx *ctx) {
  if (ctx && ctx->watch) __atomic_add_fetch(&ctx->watch->blocking, 1, __ATOMIC_SEQ_CST);
}

void deco_ctx_block_end(deco_ctx *ctx) {
  if (ctx && ctx->watch && ctx->watch->blocking > 0)
    __atomic_sub_fetch(&ctx->watch->blocking, 1, __ATOMIC_SEQ_CST);
}

/* ---- Model inputs ----
 * Plain malloc, outside the fault injection: the list is bookkeeping for the
 * program, not part of any constructor a test fails allocation by allocation. */

int deco_ctx_add_input(deco_ctx *ctx, const char *path, unsigned long long dev,
                       unsigned long long ino) {
  if (!ctx || !path) return DECO_OK;
  for (int i = 0; i < ctx->ninputs; i++)
    if (ctx->inputs[i].dev == dev && ctx->inputs[i].ino == ino) return DECO_OK;
  if (ctx->ninputs == ctx->cap_inputs) {
    int cap = ctx->cap_inputs ? 2 * ctx->cap_inputs : 8;
    struct input *in = realloc(ctx->inputs, (size_t)cap * sizeof *in);
    if (!in) return DECO_RAISE(ctx, DECO_ENOMEM, "out of memory");
    ctx->inputs = in;
    ctx->cap_inputs = cap;
  }
  size_t n = strlen(path) + 1;
  char *copy = malloc(n);
  if (!copy) return DECO_RAISE(ctx, DECO_ENOMEM, "out of memory");
  memcpy(copy, path, n);
  ctx->inputs[ctx->ninputs].path = copy;
  ctx->inputs[ctx->ninputs].dev = dev;
  ctx->inputs[ctx->ninputs].ino = ino;
  ctx->ninputs++;
  return DECO_OK;
}

int deco_ctx_ninputs(const deco_ctx *ctx) { return ctx ? ctx->ninputs : 0; }

const char *deco_ctx_input(const deco_ctx *ctx, int i, unsigned long long *dev,
                           unsigned long long *ino) {
  if (!ctx || i < 0 || i >= ctx->ninputs) return NULL;
  if (dev) *dev = ctx->inputs[i].dev;
  if (ino) *ino = ctx->inputs[i].ino;
  return ctx->inputs[i].path;
}
