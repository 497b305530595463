/* decosim core: status codes, source locations, the context (errors, warnings,
 * allocation with fault injection).
 *
 * Every library function that can fail takes a deco_ctx and returns a status
 * (DECO_OK = 0, errors negative) or NULL; the error is recorded in the context
 * through one function, deco_ctx_raise().  The library never prints, exits or
 * aborts: the CLI reads the context and reports. */
#ifndef DECOSIM_CORE_H
#define DECOSIM_CORE_H

#include <signal.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* One list, one enum, one string table (X-macro). */
#define DECO_STATUS_LIST(X)                                              \
  X(DECO_OK, 0, "success")                                               \
  X(DECO_ENOMEM, -1, "out of memory")                                    \
  X(DECO_EINVAL, -2, "invalid argument")                                 \
  X(DECO_ESYNTAX, -3, "syntax error")                                    \
  X(DECO_EMODEL, -4, "model error")                                      \
  X(DECO_ELIMIT, -5, "limit exceeded")                                   \
  X(DECO_EVALUE, -6, "value not finite or out of range")                 \
  X(DECO_EIO, -7, "input/output error")                                  \
  X(DECO_ELAPACK, -8, "LAPACK failure")                                  \
  X(DECO_EDIVERGE, -9, "the run diverged")                               \
  X(DECO_EUNSUPPORTED, -10, "not supported")                             \
  X(DECO_EINTERRUPT, -11, "interrupted")

enum deco_status {
#define DECO_STATUS_ENUM(name, value, text) name = value,
  DECO_STATUS_LIST(DECO_STATUS_ENUM)
#undef DECO_STATUS_ENUM
};

/* Text of a status code; never NULL ("unknown status" for others). */
const char *deco_strerror(int status);

/* A place in a source file.  file is borrowed (NULL: no place); line and col
 * are 1-based, col counts bytes; 0 means unknown.  deco_ctx_raise() copies the
 * file name, so a loc may point at short-lived storage when raised. */
typedef struct deco_loc {
  const char *file;
  int line;
  int col;
} deco_loc;

#define DECO_NOLOC ((deco_loc){NULL, 0, 0})

typedef struct deco_ctx deco_ctx;

/* Allocate a context; NULL only when malloc itself fails. */
deco_ctx *deco_ctx_alloc(void);
/* Free a context; NULL is a no-op. */
void deco_ctx_free(deco_ctx *ctx);

/* Record an error (replacing any earlier one, and clearing its notes) and
 * return code.  fmt is printf-style; the message has no trailing newline.
 * src_file/src_line are the C source place, for debugging (DECO_RAISE fills
 * them).  Never allocates beyond the context's fixed buffers: a message or
 * file name longer than those (about 1 KB) keeps its start and its end, with
 * "..." in place of the middle. */
int deco_ctx_raise(deco_ctx *ctx, int code, deco_loc loc, const char *src_file,
                   int src_line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;

#define DECO_RAISE(ctx, code, ...) \
  deco_ctx_raise((ctx), (code), DECO_NOLOC, __FILE__, __LINE__, __VA_ARGS__)
#define DECO_RAISE_AT(ctx, code, loc, ...) \
  deco_ctx_raise((ctx), (code), (loc), __FILE__, __LINE__, __VA_ARGS__)

/* Attach a note ("where the bracket opened", "the other block of the loop")
 * to the current error.  At most DECO_MAX_NOTES are kept; others are dropped. */
#define DECO_MAX_NOTES 16
void deco_ctx_note(deco_ctx *ctx, deco_loc loc, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Record a warning (kept in order, at most DECO_MAX_WARNINGS; the rest are
 * counted).  Warnings never change the status. */
#define DECO_MAX_WARNINGS 64
void deco_ctx_warn(deco_ctx *ctx, deco_loc loc, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* The current error: status (DECO_OK when none), message ("" when none),
 * place, and notes.  Strings are owned by the context and valid until the next
 * raise or clear. */
int deco_ctx_status(const deco_ctx *ctx);
const char *deco_ctx_message(const deco_ctx *ctx);
deco_loc deco_ctx_loc(const deco_ctx *ctx);
int deco_ctx_nnotes(const deco_ctx *ctx);
deco_loc deco_ctx_note_loc(const deco_ctx *ctx, int i);
const char *deco_ctx_note_message(const deco_ctx *ctx, int i);
int deco_ctx_nwarnings(const deco_ctx *ctx);
deco_loc deco_ctx_warning_loc(const deco_ctx *ctx, int i);
const char *deco_ctx_warning_message(const deco_ctx *ctx, int i);
/* Forget the error, its notes and the warnings. */
void deco_ctx_clear(deco_ctx *ctx);
/* Forget the error and its notes, keeping the warnings (a failure the
 * caller has handled). */
void deco_ctx_forget_error(deco_ctx *ctx);
/* Keep only the first keep warnings (those of a trial run a caller repeats,
 * such as a pilot, are dropped so that they are said once). */
void deco_ctx_drop_warnings(deco_ctx *ctx, int keep);

/* ---- Phases and interruption ----
 * Long work says which phase it is in and polls a stop flag that the caller
 * owns, so that a signal handler (in the program, never in the library) can
 * stop it within one loop iteration: every loop whose iteration can last over
 * about 10 ms polls (each step, each ARPACK iteration, each reference chunk,
 * the step-metric and DC-gain loops).  A call that cannot poll (a dense
 * eigenvalue solve, an exponential) is bracketed by deco_ctx_block_begin and
 * _end, so that the handler knows the library will not come back soon and may
 * clean up and end the process itself (async-signal-safely).  The watch is
 * also what a progress display reads. */
enum deco_phase {
  DECO_PHASE_IDLE = 0,
  DECO_PHASE_READING,     /* reading the model and its files */
  DECO_PHASE_ANALYSIS,    /* poles, stability, step metrics, DC gains */
  DECO_PHASE_REFERENCE,   /* the exact or estimate reference */
  DECO_PHASE_INTEGRATION, /* the run itself */
  DECO_PHASE_WRITING,     /* committing the outputs */
  DECO_NPHASES
};

/* Name of a phase ("integration"); "?" for others. */
const char *deco_phase_name(int phase);

/* What the caller watches.  stop is written by the caller (nonzero: stop, for
 * example the signal number); phase and blocking are written by the library. */
typedef struct deco_watch {
  volatile sig_atomic_t stop;
  volatile sig_atomic_t phase;    /* enum deco_phase */
  volatile sig_atomic_t blocking; /* > 0 inside a call that cannot poll */
  volatile sig_atomic_t permille; /* the phase's progress in 1/1000, -1: not known */
} deco_watch;

/* Attach w (borrowed; it must outlive its use by ctx; NULL detaches).  A
 * context without a watch never stops and has no phase. */
void deco_ctx_watch(deco_ctx *ctx, deco_watch *w);
/* The attached watch, or NULL. */
deco_watch *deco_ctx_watched(const deco_ctx *ctx);
/* Set the phase; returns the previous one (to restore it). */
int deco_ctx_set_phase(deco_ctx *ctx, int phase);
int deco_ctx_phase(const deco_ctx *ctx);
/* The current phase's fraction done (0 to 1), for a progress display: kept
 * in the watch (permille); set_phase makes it unknown again.  One store. */
void deco_ctx_set_progress(deco_ctx *ctx, double fraction);
/* DECO_OK, or, when the watch's stop flag is set, raises DECO_EINTERRUPT
 * ("interrupted during <phase>") and returns it.  One load when not set. */
int deco_ctx_poll(deco_ctx *ctx);
/* Whether the stop flag is set (no raise). */
int deco_ctx_stopping(const deco_ctx *ctx);
/* Bracket a call that cannot poll.  Nested pairs count. */
void deco_ctx_block_begin(deco_ctx *ctx);
void deco_ctx_block_end(deco_ctx *ctx);

/* Allocation.  deco_alloc returns zeroed memory for n elements of size bytes,
 * checks n*size for overflow, and raises DECO_ENOMEM (returning NULL) on
 * failure.  deco_realloc keeps p on failure.  deco_free(NULL) is a no-op. */
void *deco_alloc(deco_ctx *ctx, size_t n, size_t size);
void *deco_realloc(deco_ctx *ctx, void *p, size_t n, size_t size);
void deco_free(void *p);
/* Duplicate a string (NULL gives NULL without error). */
char *deco_strdup(deco_ctx *ctx, const char *s);

/* Fault injection for tests: the n-th allocation through this context from
 * now (1-based) and every later one fail; n <= 0 turns it off.
 * deco_ctx_alloc_count() counts allocations made through the context. */
void deco_ctx_fail_after(deco_ctx *ctx, long n);
long deco_ctx_alloc_count(const deco_ctx *ctx);

/* Read the whole file at path into a new NUL-terminated buffer (*out, caller
 * frees with deco_free; *len bytes before the NUL).  what names the kind of
 * file in messages ("matrix", "table").  Errors are raised at `from` (there is
 * no place inside a file that cannot be read): DECO_EIO when it cannot be
 * opened or read, DECO_ELIMIT beyond max_bytes, DECO_ENOMEM. */
int deco_file_read(deco_ctx *ctx, const char *path, const char *what, deco_loc from,
                   size_t max_bytes, char **out, size_t *len);

/* ---- Numbers in text ----
 * The one syntax of numbers in tables, Matrix Market files and command-line
 * options, decimal only:
 *     [ "+" | "-" ] ( digit { digit } [ "." { digit } ] | "." digit { digit } )
 *     [ ( "e" | "E" ) [ "+" | "-" ] digit { digit } ]
 * deco_number_read reads the n bytes at s; the byte s[n] must be readable and
 * unable to continue a number (a NUL, a blank, ',', '"' or a line end), as in
 * every buffer decosim reads.  *v gets the nearest double (0 unless the
 * result is OK or SUBNORMAL).  Returns an enum deco_number; raises nothing,
 * allocates nothing.  deco_number_problem gives the phrase for a result, to
 * follow the quoted text ("'0x10' is not a decimal number (...)"). */
enum deco_number {
  DECO_NUMBER_OK = 0,
  DECO_NUMBER_SUBNORMAL,   /* nonzero and below DBL_MIN: read, with fewer digits */
  DECO_NUMBER_SYNTAX,      /* not a number */
  DECO_NUMBER_NOT_DECIMAL, /* hex, hex float, inf, infinity or nan */
  DECO_NUMBER_OVERFLOW,    /* beyond the largest double */
  DECO_NUMBER_UNDERFLOW    /* nonzero digits that round to 0 */
};
int deco_number_read(const char *s, size_t n, double *v);
const char *deco_number_problem(int kind);

/* Writes v in the fewest significant digits that read back as v (the
 * shortest round trip: Loitsch's Grisu3 with double-conversion's bignum
 * fallback when Grisu cannot decide, F. Loitsch, "Printing Floating-Point
 * Numbers Quickly and Accurately with Integers", PLDI 2010), laid out as %g
 * lays out 17 digits: 0.1, 31.011071419991595, 1e-05, 1.5e+300, into buf
 * (at least DECO_SHORTEST_MAX bytes, NUL-terminated); returns the length.
 * About 3 times faster than glibc's printf("%.17g"), which was most of a
 * wide CSV's cost.  Thread-safe; does not allocate. */
#define DECO_SHORTEST_MAX 32
int deco_format_shortest(double v, char *buf);
/* v >= 0 (finite) as digits x 10^exp10 with the fewest digits that read
 * back as v (0.01: 1 and -2); 0, or -1 for a negative or non-finite v. */
int deco_decimal_of(double v, unsigned long long *digits, int *exp10);
/* The exact decimal k x digits x 10^exp10 (the output grid's time k dt_out
 * from dt_out's decimal: 0.03, never 0.030000000000000002), laid out as
 * deco_format_shortest does; trailing zeros dropped.  buf: at least
 * DECO_DECIMAL_MAX bytes (a product has up to 39 digits). */
#define DECO_DECIMAL_MAX 64
int deco_format_decimal_product(unsigned long long k, unsigned long long digits, int exp10,
                                char *buf);

/* Model inputs: every file the model reads (the model itself, its tables and
 * Matrix Market files) is recorded in the context by deco_file_read or by
 * the program that read it, so that an output that would overwrite one can
 * be refused (deco_outfile_check_inputs).  dev and ino are st_dev and st_ino.
 * Returns DECO_OK or DECO_ENOMEM.  Inputs are kept until the context is freed. */
int deco_ctx_add_input(deco_ctx *ctx, const char *path, unsigned long long dev,
                       unsigned long long ino);
int deco_ctx_ninputs(const deco_ctx *ctx);
/* Input i (0-based): its path as read (owned by the context) and identity. */
const char *deco_ctx_input(const deco_ctx *ctx, int i, unsigned long long *dev,
                           unsigned long long *ino);

/* ---- The output grid ----
 * Output times are t_k = k * dt_out, computed as a product (never
 * accumulated), for k = 0 .. count-2, and the last sample is always t_end.
 * count = K + 1 where K = ceil(t_end / dt_out), except that a ratio within
 * 1e-9 (relative) of an integer is taken as that integer, so 25 / 0.01 gives
 * 2501 samples and not 2502. */
size_t deco_grid_count(double t_end, double dt_out);
double deco_grid_time(size_t k, size_t count, double t_end, double dt_out);
/* The regular step a fixed-step run takes for the asked h: dt_out / m with
 * m = ceil(dt_out / h), so that every output interval is a whole number of
 * steps (a ratio within 1e-9 of an integer is taken as it is).  dt_out is
 * the interval the run samples (min(dt_out, t_end)). */
double deco_grid_step(double dt_out, double h);

/* In v[0 .. n-1], increasing: the position of the last entry <= key (0
 * when n <= 1 or when none is; a binary search, O(log n)).  For finding a
 * state among sorted lists of states (ghosts, held states, ranks' first
 * states). */
size_t deco_sorted_find(const size_t *v, size_t n, size_t key);

/* Version string, e.g. "0.1.0". */
const char *deco_version(void);

#ifdef __cplusplus
}
#endif
#endif
