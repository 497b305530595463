/* Internal to src/observe: the sink ops table and the generic wrapper.
 *
 * A sink kind is a const ops table (STYLE rule 7) plus its private state.
 * The wrapper (sink.c) keeps the call order and the failure state, so every
 * kind implements only the work itself.  Required entries are checked once,
 * in deco_sink_wrap. */
#ifndef DECO_OBSERVE_IMPL_H
#define DECO_OBSERVE_IMPL_H

#include "decosim/observe.h"

typedef struct deco_sink_ops {
  const char *kind; /* "csv", later "json", "plot", "live" */
  unsigned caps;    /* enum deco_sink_caps */
  /* Required.  open: prepare for h (allocation allowed). */
  int (*open)(deco_ctx *ctx, void *self, const deco_sink_header *h);
  /* Required.  One sample; must not allocate. */
  int (*write)(deco_ctx *ctx, void *self, double t, const double *y);
  /* Required.  Complete the output. */
  int (*commit)(deco_ctx *ctx, void *self);
  /* Required.  Stop; return the partial path or NULL.  opened says whether
   * open was ever called (if not, nothing was written and nothing should be
   * left behind).  Called at most once, never after a successful commit. */
  const char *(*abort)(void *self, int opened);
  /* Required.  Release memory only: the wrapper has committed or aborted. */
  void (*free)(void *self);
  /* Optional: sample k of the output grid, with the exact outputs beside
   * it (yexact NULL: none for this sample); when present it is called for
   * every sample instead of write.  k increases, with gaps where the sink
   * thread withheld a late frame from a thinnable sink. */
  int (*write_exact)(deco_ctx *ctx, void *self, size_t k, double t, const double *y,
                     const double *yexact);
} deco_sink_ops;

/* The output grid's time stamps as text, for the sinks that write them
 * (csv.c, and live.c, whose events must match the CSV): sample k <
 * nsamples - 1 is k x dt_out computed in decimal from dt_out's shortest
 * digits (0.03, not 0.030000000000000002), the last t_end; without a grid
 * (a header with dt_out 0) the sample's own t, as its shortest decimal. */
typedef struct deco_stamp {
  int grid;
  unsigned long long digits; /* dt_out = digits x 10^exp10 */
  int exp10;
  size_t nsamples;
  double t_end;
} deco_stamp;
void deco_stamp_init(deco_stamp *st, const deco_sink_header *h);
/* The stamp of sample k (at t) into buf (DECO_DECIMAL_MAX bytes,
 * NUL-terminated); returns its length, 0 (an empty text) for a non-finite t
 * without a grid. */
int deco_stamp_format(const deco_stamp *st, size_t k, double t, char *buf);

/* Wrap self in a sink.  Takes ownership of self: on failure (an ops entry
 * missing: DECO_EINVAL; out of memory) ops->abort(self, 0) and ops->free(self) are called and NULL
 * returned. */
deco_sink *deco_sink_wrap(deco_ctx *ctx, const deco_sink_ops *ops, void *self);
/* The state a sink of that kind was wrapped with (borrowed), or NULL when s
 * is of another kind: for the calls particular to one kind (the live view's
 * URL, summary and hold). */
void *deco_sink_self(const deco_sink *s, const deco_sink_ops *ops);

/* ---- Figures (plot.c): what the run figure and the check figure share ----
 * Pixel size of a PNG (SVG and PDF take the same aspect), the most panels a
 * figure shows, and the character scale of PLplot's labels (about 17 px at
 * 1600x1200). */
#define DECO_FIG_W 1600
#define DECO_FIG_H 1200
#define DECO_FIG_PANELS 16
#define DECO_FIG_CHR 0.62

/* The PLplot device of a figure's name: "pngcairo" (.png), "svgcairo"
 * (.svg), "pdfcairo" (.pdf), or NULL. */
const char *deco_fig_device(const char *path);
/* Start a page of device dev into the file path: DECO_FIG_W x DECO_FIG_H,
 * white background, colour 1 black, labels at DECO_FIG_CHR; after plinit and
 * pladv(0).  The caller sets its other colours and ends with plend. */
void deco_fig_begin(const char *dev, const char *path);
/* Draw a figure with draw_fn(ctx, arg, path) into a private temporary (PLplot
 * opens and closes its file itself), copy its bytes into out's stream, remove
 * the temporary, and commit out.  draw_fn returns DECO_OK or an error (then
 * nothing is copied).  DECO_EIO when the temporary cannot be made or read
 * back, or PLplot wrote nothing; the errors of deco_outfile_commit. */
int deco_fig_render(deco_ctx *ctx, deco_outfile *out,
                    int (*draw_fn)(deco_ctx *ctx, const void *arg, const char *path),
                    const void *arg);

#endif
