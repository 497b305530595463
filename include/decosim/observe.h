/* decosim observation: sinks that receive output samples.  Each sink is an
 * ops table; the experiment opens every sink before the run, writes every
 * sample, and commits at the end, or aborts after a failure.
 *
 * Call order: alloc, open (once), write (any number of times), then commit or
 * abort, then free.  A call out of order is DECO_EINVAL.  After a failed
 * write or commit every later write and commit fails too, and abort still
 * reports the partial file.
 *
 * CSV: written through the output module (see Output files below): the
 * file is created before the run starts, so an uncreatable path is found
 * first.  open checks the size (more than 1e9 cells, or an estimate above
 * the free space of a regular file's file system: DECO_ELIMIT) and writes
 * the header, write appends one line per sample (buffered), and commit
 * flushes, fsyncs and renames the temporary onto the file; abort leaves the
 * temporary cut to whole lines when it holds a sample (and names it), or
 * removes it.
 * Header `t [s],<name> [<unit>],...` (a unit-less output has no bracket),
 * RFC 4180 quoting of a cell that contains a comma, a quote, CR or LF (the
 * cell in double quotes, each quote doubled), lines end with LF, values in
 * the shortest decimal that reads back as the same double
 * (deco_format_shortest), the time column from the decimal grid (sample k
 * is k x dt_out in decimal from the header's dt_out, the last t_end:
 * deco_format_decimal_product).  A non-finite value is written as an empty cell (a run stops before
 * it would produce one, so this is a safeguard, not a format). */
#ifndef DECOSIM_OBSERVE_H
#define DECOSIM_OBSERVE_H

#include <stddef.h>
#include <stdio.h>
#include "decosim/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Output files ----
 * Every file any command writes goes through this module, with one set of
 * rules, so that nothing is clobbered and nothing is mixed:
 * - "-" (or /dev/stdout, /dev/fd/1, /proc/self/fd/1) is standard output
 *   (written in place, never closed);
 * - a directory (or a name ending in '/') is refused when planned, before
 *   any work: DECO_EIO with the system's "Is a directory";
 * - a symbolic link chain is followed to its final target, and the rule for
 *   what the target is applies (a dangling link creates its target);
 * - a character or block device or a FIFO is written straight through (a
 *   FIFO with no reader is waited for, as `cat > fifo` does, polling the
 *   context's watch);
 * - a regular file (or a new one) is written to a temporary FILE.XXXXXX.partial,
 *   created with O_EXCL in the target's directory (unique, so that two runs
 *   to one name never share a temporary), fsynced, and renamed onto the
 *   target only when complete.  It gets the mode of the file it replaces
 *   (otherwise 0666 & ~umask) and, for root, its owner.
 * Two outputs that are the same file (st_dev/st_ino; for a file that does
 * not exist yet, the same directory and name), or an output that is one of
 * the model's inputs, are refused (DECO_EINVAL), except two outputs to one
 * character device such as /dev/null.
 *
 * Life: plan (resolve, refuse), check, create (the temporary; before the
 * run), write through the stream, then commit or abort, then free. */
typedef struct deco_outfile deco_outfile;

enum deco_outfile_kind {
  /* Lines of samples: after a failure the temporary is cut back to its last
   * whole line and kept when it holds a line past the header (the message
   * names it); otherwise it is removed. */
  DECO_OUTFILE_LINES = 0,
  /* One document (a JSON summary): after a failure the temporary is removed. */
  DECO_OUTFILE_WHOLE = 1
};

/* Resolve path (borrowed; copied) for writing; creates nothing.  what names
 * the option in messages ("-o", "--json").  NULL on failure: DECO_EIO
 * "cannot create 'PATH': <reason>" (a directory, a missing directory, a
 * link loop), DECO_ENOMEM. */
deco_outfile *deco_outfile_plan(deco_ctx *ctx, const char *path, const char *what, int kind);
/* DECO_OK, or DECO_EINVAL naming both options when a and b are the same
 * file (standard output counts as the file it is). */
int deco_outfile_check_distinct(deco_ctx *ctx, const deco_outfile *a, const deco_outfile *b);
/* DECO_OK, or DECO_EINVAL when f is one of the inputs recorded in ctx. */
int deco_outfile_check_inputs(deco_ctx *ctx, const deco_outfile *f);
/* Create the temporary, or open the device or FIFO (waiting for a reader;
 * DECO_EINTERRUPT when the watch stops it).  DECO_EIO "cannot create 'PATH':
 * <reason>". */
int deco_outfile_create(deco_ctx *ctx, deco_outfile *f);
/* The stream to write (NULL before create).  Its buffer may be set with
 * setvbuf before the first write. */
FILE *deco_outfile_stream(const deco_outfile *f);
/* The path as given; the temporary's name (NULL when written in place or not
 * created); whether the target goes through a temporary (a regular file). */
const char *deco_outfile_path(const deco_outfile *f);
const char *deco_outfile_temp(const deco_outfile *f);
int deco_outfile_regular(const deco_outfile *f);
/* Whether f is standard output ("-", /dev/stdout, /dev/fd/1, /proc/self/fd/1). */
int deco_outfile_is_stdout(const deco_outfile *f);
/* Whether a write may wait for someone else (a FIFO or pipe reader, a
 * terminal): such writes are bracketed as calls that cannot poll. */
int deco_outfile_may_block(const deco_outfile *f);
/* LINES: the first bytes bytes are the header (no sample): a temporary cut
 * back to at most this is removed. */
void deco_outfile_set_header(deco_outfile *f, long bytes);
/* Flush, check, fsync, close, rename onto the target.  DECO_EIO "cannot
 * write 'PATH': <reason>" (EPIPE: the reader closed it); after a failure
 * deco_outfile_abort says what is left. */
int deco_outfile_commit(deco_ctx *ctx, deco_outfile *f);
/* After a failure: flush what is buffered (whole lines), close, and apply
 * the kind's rule.  Returns the temporary left (owned by f) or NULL.  May be
 * called again; a no-op after a successful commit. */
const char *deco_outfile_abort(deco_outfile *f);
/* For a signal handler that must end the process: the kind's rule on what is
 * in the file now (nothing buffered is flushed), with async-signal-safe calls
 * only (pread, ftruncate, unlink).  Returns the temporary left, or NULL. */
const char *deco_outfile_emergency(const deco_outfile *f);
/* Free; aborts first when neither committed nor aborted.  NULL: no-op. */
void deco_outfile_free(deco_outfile *f);
/* Cut the file open at fd back to just after its last newline.  Returns the
 * bytes kept, or 0 when no more than header bytes are left (or on error).
 * Async-signal-safe (fstat, pread, ftruncate).  _path opens path first. */
long deco_outfile_cut_fd(int fd, long header);
long deco_outfile_cut_path(const char *path, long header);

typedef struct deco_sink deco_sink;

/* What a sink is told before the first sample.  Borrowed for the call. */
typedef struct deco_sink_header {
  int noutputs;
  const char *const *names;
  const char *const *units; /* "" for none */
  size_t nsamples;          /* expected number of samples */
  double t_end;             /* the samples' span [0, t_end] (0: not known) */
  const char *title;        /* what the run is, for a figure's head; may be NULL */
  double dt_out;            /* the grid's interval: sample k < nsamples - 1 is at
                             * k dt_out, the last at t_end (0: not a grid) */
} deco_sink_header;

/* Capabilities, for the producer that feeds sinks (the later ring buffer and
 * sink thread): what a sink needs and what it tolerates. */
enum deco_sink_caps {
  DECO_SINK_FILE = 1u << 0,     /* writes a file through the output module */
  DECO_SINK_LOSSLESS = 1u << 1, /* must see every sample: the producer waits */
  DECO_SINK_THINNABLE = 1u << 2, /* may be given a subset of the samples (live view) */
  DECO_SINK_EXACT = 1u << 3      /* needs the exact outputs of every sample */
};

/* A CSV sink writing to out, a created output file (DECO_OUTFILE_LINES);
 * borrows out, which must outlive the sink (the sink commits or aborts it;
 * the caller frees it after the sink).  Allocates its I/O buffer here;
 * open allocates the line buffer; write never allocates. */
deco_sink *deco_sink_csv_alloc_file(deco_ctx *ctx, deco_outfile *out);
/* The same for path (borrowed; copied): plans and creates the output file
 * now, so an uncreatable path is found before the run starts: NULL with
 * DECO_EIO "cannot create 'path': <strerror>". */
deco_sink *deco_sink_csv_alloc(deco_ctx *ctx, const char *path);
/* A CSV sink as deco_sink_csv_alloc_file whose lines also carry the exact
 * outputs (deco_sink_write_exact): a column "NAME exact [unit]" after the
 * outputs for each, empty where a sample came without them.  Its caps have
 * DECO_SINK_EXACT: a run without the exact reference refuses it. */
deco_sink *deco_sink_csv_alloc_exact(deco_ctx *ctx, deco_outfile *out);

/* The figure sink (PLplot's cairo drivers): one panel per output (the
 * first 16, with a warning), 1600x1200 px for PNG and the same aspect for
 * SVG and PDF, the format from out's name (.png, .svg, .pdf).  The exact
 * outputs (deco_sink_write_exact) are drawn dashed under the run, with the
 * error in a small axis under each panel; without them the figure says
 * there is no reference.  Memory O(outputs x 800), whatever the samples;
 * the figure is drawn at commit.  Borrows out as the CSV sink does.
 * Errors: DECO_EINVAL (a name without one of those endings). */
deco_sink *deco_sink_plot_alloc_file(deco_ctx *ctx, deco_outfile *out);
/* 1 when path's ending names a figure format the sink draws (.png, .svg,
 * .pdf), else 0: for checking an option before any work. */
int deco_sink_plot_format(const char *path);

int deco_sink_open(deco_ctx *ctx, deco_sink *s, const deco_sink_header *h);
/* One sample: time t and noutputs values.  A failing write is DECO_EIO
 * ("cannot write 'FILE.XXXXXX.partial': ..."); the error may surface one
 * buffer later, or at commit. */
int deco_sink_write(deco_ctx *ctx, deco_sink *s, double t, const double *y);
/* The same with the exact outputs at t beside (yexact: noutputs values, or
 * NULL when the run has no exact reference); a sink that draws them (the
 * figure) keeps them, the others ignore them. */
int deco_sink_write_exact(deco_ctx *ctx, deco_sink *s, double t, const double *y,
                          const double *yexact);
/* The same for sample k of the output grid (deco_sink_write and _exact
 * number the samples 0, 1, ... themselves): k must increase, and may skip
 * (the sink thread withholds late frames from a thinnable sink), so that a
 * sink that shows a subset (the live view) knows which samples it has.  A
 * k below the last one's is DECO_EINVAL. */
int deco_sink_write_at(deco_ctx *ctx, deco_sink *s, size_t k, double t, const double *y,
                       const double *yexact);
/* Complete the output (flush, fsync, close, rename).  DECO_EIO on failure,
 * after which the temporary stays when it holds a sample (deco_sink_abort
 * names it). */
int deco_sink_commit(deco_ctx *ctx, deco_sink *s);
/* Stop after a failure: the output module's rule (a temporary holding a
 * sample is cut to whole lines and kept, any other is removed).  Returns the
 * temporary left, or NULL (owned by the sink).  May
 * be called again (it returns the same answer), also after a failed commit;
 * after a successful commit it returns NULL and changes nothing.  NULL s
 * gives NULL. */
const char *deco_sink_abort(deco_sink *s);
/* Free the sink; NULL is a no-op.  A sink neither committed nor aborted is
 * aborted first (so a never-opened one leaves no file behind). */
void deco_sink_free(deco_sink *s);

/* The sink's capabilities (enum deco_sink_caps) and its kind ("csv"). */
unsigned deco_sink_caps(const deco_sink *s);
const char *deco_sink_kind(const deco_sink *s);

/* ---- The live view (live.c, live_serve.c) ----
 * A sink that serves the run to a browser from the central node, with
 * libmicrohttpd: GET / is the page (uPlot, embedded in the binary at build
 * time: no network needed), /events a Server-Sent-Events stream of the
 * samples, /meta what the run is (names, units, samples expected; 503
 * before open), /summary the run's JSON summary (503 until
 * deco_sink_live_summary).
 * Samples: a subset is kept (every m-th, m = ceil(nsamples / 5000), any
 * sample 20 ms of wall clock after the last kept one, and the last), the
 * first 16 outputs of each (as in the figure), each event's id its sample
 * index k; k is found from the sample's time on the output grid (t_k = k
 * dt_out, the last t_end), so that it stays right when the sink thread
 * withholds samples.  A history of the last 1e4 events serves a
 * reconnect's Last-Event-ID; an id outside it gets a `reset` event and the
 * whole history.  The page also shows the phase and its progress, read
 * from the context's watch (never from the context itself).
 * Safety: the Host header must name the bound address; at most 8
 * connections; a request over 8 KiB is refused; unknown paths get 404.
 * Caps DECO_SINK_THINNABLE (the sink thread may withhold late frames); it
 * takes the exact outputs when they come (deco_sink_write_exact) and sends
 * the error against them, null otherwise.  Threads: the sink ops may run on
 * another thread than the one that made the sink (one at a time); alloc,
 * _url, _summary, _hold and deco_sink_free on the one that made it.  open
 * allocates (the history, about 2.8 MB); write never allocates and takes
 * a mutex for about 50 ns. */

/* Listen on addr ("HOST:PORT", HOST a numeric IPv4 address or "localhost";
 * NULL: "127.0.0.1:8088"; PORT 0 picks a free port) now, before the run:
 * DECO_EVALUE for a malformed addr, DECO_EIO "cannot listen on ADDR:
 * <reason>" for a busy port.  addr is borrowed for the call; ctx's watch
 * (if any) is borrowed and must outlive the sink.  The server runs on its
 * own threads, with every signal blocked, from here until deco_sink_free,
 * which stops it. */
deco_sink *deco_sink_live_alloc(deco_ctx *ctx, const char *addr);
/* "http://127.0.0.1:PORT/" (the port bound; the loopback address when
 * bound to 0.0.0.0); owned by the sink.  NULL for a sink that is not a
 * live one. */
const char *deco_sink_live_url(const deco_sink *s);
/* The run's JSON summary (borrowed; copied) for /summary, after commit or
 * after a failure (NULL: the run failed; /summary then says
 * {"failed":true,"error":MESSAGE} with ctx's error message).  DECO_EINVAL
 * for a sink that is not a live view, DECO_ENOMEM. */
int deco_sink_live_summary(deco_ctx *ctx, deco_sink *s, const char *json);
/* Keep serving for seconds (--live-hold), polling the context's watch
 * every 50 ms and returning early when it says stop.  0: return at once.
 * DECO_OK (also when stopped: the caller reports the signal), DECO_EINVAL
 * for a sink that is not a live view. */
int deco_sink_live_hold(deco_ctx *ctx, deco_sink *s, double seconds);

/* ---- The sink thread (feed.c) ----
 * Between the producer (the simulating thread; rank 0's receive loop under
 * MPI) and the sinks: a bounded single-producer single-consumer queue of
 * samples (C11 atomics) and one thread that drives every sink, so that
 * formatting and writing overlap the integration.  Files never lose a
 * sample: a full queue makes the producer wait.  With a pacer the thread
 * releases each frame at its deadline; a late frame under skip is not given
 * to the thinnable sinks (the live view), always to the others.
 *
 * Life: alloc (after the sinks are opened; starts the thread), put per
 * sample, then finish (drains the queue, joins, returns the first sink
 * error), then free.  After a producer failure or a signal, finish still
 * writes what is queued (without pacing) so that the partial file holds
 * every sample computed before it. */
typedef struct deco_feed deco_feed;
typedef struct deco_pacer deco_pacer; /* below (pace.c) */
/* sinks: borrowed, opened; p outputs per sample; exact: samples carry the
 * exact outputs too; pace: borrowed, driven on the sink thread, or NULL.
 * capacity: samples the queue holds (0: a default of about 8 MiB, at least
 * 16 samples). */
deco_feed *deco_feed_alloc(deco_ctx *ctx, deco_sink *const *sinks, int nsinks, int p, int exact,
                           deco_pacer *pace, size_t capacity);
/* Queue sample k (t, y: p values, yexact: p values or NULL), waiting while
 * the queue is full.  Returns DECO_OK, or the sink thread's failure (its
 * message raised in ctx: the run stops at this sample). */
int deco_feed_put(deco_ctx *ctx, deco_feed *f, size_t k, double t, const double *y,
                  const double *yexact);
/* Drain and join.  stopping: the run failed or was stopped, write what is
 * queued without pacing.  Returns the first sink failure (raised in ctx) or
 * DECO_OK.  Idempotent. */
int deco_feed_finish(deco_ctx *ctx, deco_feed *f, int stopping);
/* What the producer measured: seconds it waited on a full queue, samples
 * queued. */
typedef struct deco_feed_stats {
  double wait_s;
  size_t samples;
  size_t capacity;
} deco_feed_stats;
void deco_feed_stats_get(const deco_feed *f, deco_feed_stats *st);
/* Finishes (stopping) when not finished; NULL: no-op. */
void deco_feed_free(deco_feed *f);

/* ---- The check figure (checkfig.c) ---- */
/* The figure of `decosim check --plot`: the exact response of each output
 * (the first 16, with a warning) with its step information marked, and
 * h lambda of every pole over the stability regions (PLplot, cairo; the
 * page, fonts and formats of the run figure).  Plain data, all borrowed for
 * the call. */
typedef struct deco_checkfig_output {
  const char *name;
  const char *unit;                  /* "" for none */
  const double *y;                   /* nt values at the figure's times, or NULL: none */
  const struct deco_step_info *info; /* its step information, or NULL: not computed */
} deco_checkfig_output;

typedef struct deco_checkfig {
  const char *title;         /* the figure's head, or NULL */
  double t_end;              /* the responses' span [0, t_end] (> 0 when nt > 0) */
  size_t nt;                 /* samples of each response; 0: none drawn */
  const double *t;           /* nt times, increasing, from 0 to t_end */
  int noutputs;
  const deco_checkfig_output *outputs;
  const char *no_response;   /* when nt is 0: why (written in their place), or NULL */
  /* The chosen method, its region filled (NULL: none chosen, method auto);
   * the other fixed-step methods of the registry whose region is known are
   * drawn as faint boundaries. */
  const struct deco_stepper_type *method;
  double h;                  /* the step: the maps show h lambda (> 0) */
  const struct deco_root *poles;
  size_t npoles;
  const char *map_note;      /* a line under the maps ("the extreme poles only"), or NULL */
} deco_checkfig;

/* Draw f into out, a created output file (DECO_OUTFILE_WHOLE) whose name
 * ends in .png (1600x1200 px), .svg or .pdf (the same aspect), through a
 * private temporary as the run figure does, and commit out.  Allocates its
 * grids (about 1 MB) and polylines before PLplot starts.  Errors: DECO_EINVAL
 * (missing data, h not positive, times outside [0, t_end] or decreasing, a
 * name without one of those endings), DECO_ENOMEM, DECO_EIO (the temporary,
 * the write, the commit); after a failure deco_outfile_abort removes the
 * temporary. */
int deco_checkfig_write(deco_ctx *ctx, const deco_checkfig *f, deco_outfile *out);

/* ---- Real time (pace.c) ---- */

/* A clock the pacer reads and sleeps on: now() in seconds, sleep_until(t)
 * returns at or after now() == t.  Tests inject a fake one. */
typedef struct deco_clock {
  double (*now)(void *self);
  void (*sleep_until)(void *self, double t);
  void *self;
} deco_clock;
/* CLOCK_MONOTONIC, sleeping with clock_nanosleep(TIMER_ABSTIME). */
const deco_clock *deco_clock_monotonic(void);

/* Paces output frames to the clock: frame at simulated time t is released
 * no earlier than start + t / factor (absolute deadlines: no drift), start
 * being the clock at the first frame.  factor 2: twice as fast as real
 * time.  skip: late frames may be dropped by the consumers that tolerate it
 * (DECO_SINK_THINNABLE); files never lose one. */
typedef struct deco_pacer deco_pacer;
deco_pacer *deco_pacer_alloc(deco_ctx *ctx, const deco_clock *clk, double factor, int skip);
void deco_pacer_free(deco_pacer *p);
/* Wait for the frame at t (times increasing); returns 1 when it was
 * already late (released at once), 0 otherwise.  Does not allocate. */
int deco_pacer_frame(deco_pacer *p, double t);
/* Whether late frames may be dropped (--overrun skip). */
int deco_pacer_skips(const deco_pacer *p);
/* The deadline of a frame at t (after the first frame has come). */
double deco_pacer_deadline(const deco_pacer *p, double t);

/* What a paced run reports: frames, overruns (a frame released after the
 * next frame's deadline), and the lateness (release - deadline) quantiles
 * in microseconds (p50, p99 within 1 % above; max exact; NaN without
 * frames). */
typedef struct deco_realtime {
  double factor;
  long frames, overruns;
  double lateness_p50_us, lateness_p99_us, lateness_max_us;
  int skip;
} deco_realtime;
void deco_pacer_stats(const deco_pacer *p, deco_realtime *s);


/* ---- The Bode figure (bodefig.c) ---- */
/* The figure of `decosim bode --plot`: for each input-output pair (the
 * first 16, with a warning) a magnitude panel (dB over log w) above a phase
 * panel (degrees over log w), with 0 dB and the -180 + k 360 degree lines
 * dashed and every crossover marked and labelled: each gain margin a
 * vertical from the curve up (or down) to 0 dB at its phase crossover, each
 * phase margin a vertical from the -180 line to the curve at its gain
 * crossover, their values above the panels (the first of each kind first),
 * and the bandwidth's -3 dB point.  PLplot, cairo; the page, fonts and file handling of the run
 * figure.  Plain data, all borrowed for the call. */
typedef struct deco_bodefig_pair {
  const char *from, *to;   /* the input's and the output's names */
  size_t n;                /* frequencies (>= 2) */
  const double *w;         /* n, increasing, > 0, rad/s */
  const double *mag_db;    /* n (NaN: not drawn) */
  const double *phase_deg; /* n, unwrapped (NaN: not drawn) */
  size_t ngm;
  const double *gm_w, *gm_db; /* ngm each: the gain margins (freq.h's order) */
  size_t npm;
  const double *pm_w, *pm_deg; /* npm each: the phase margins, in (0, 360] */
  double bandwidth;            /* marked at its -3 dB point; NaN: none */
} deco_bodefig_pair;

typedef struct deco_bodefig {
  const char *title; /* the figure's head, or NULL */
  int npairs;
  const deco_bodefig_pair *pairs;
} deco_bodefig;

/* Draw f into out, a created output file (DECO_OUTFILE_WHOLE) named .png
 * (1600x1200 px), .svg or .pdf, through a private temporary as the run
 * figure does, and commit out.  Errors: DECO_EINVAL (no pairs, fewer than 2
 * frequencies, frequencies not positive and increasing, a name without one
 * of those endings), DECO_ENOMEM, DECO_EIO (the temporary, the write, the
 * commit); after a failure deco_outfile_abort removes the temporary. */
int deco_bodefig_write(deco_ctx *ctx, const deco_bodefig *f, deco_outfile *out);

#ifdef __cplusplus
}
#endif
#endif
