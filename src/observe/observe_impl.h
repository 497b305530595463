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
  /* Optional: one sample with the exact outputs beside it (yexact NULL: no
   * reference); NULL: write, the exact values unused. */
  int (*write_exact)(deco_ctx *ctx, void *self, double t, const double *y,
                     const double *yexact);
} deco_sink_ops;

/* Wrap self in a sink.  Takes ownership of self: on failure (an ops entry
 * missing: DECO_EINVAL; out of memory) ops->abort(self, 0) and ops->free(self) are called and NULL
 * returned. */
deco_sink *deco_sink_wrap(deco_ctx *ctx, const deco_sink_ops *ops, void *self);

#endif
