/* decosim observation: sinks that receive output samples.  Each sink is an
 * ops table; the experiment opens every sink before the run, writes every
 * sample, and commits at the end, or aborts after a failure.
 *
 * CSV: written to FILE.partial as the run goes and renamed to FILE by
 * commit; abort leaves FILE.partial in place (the message names it).  Header
 * `t [s],<name> [<unit>],...` (a unit-less output has no bracket), RFC 4180
 * quoting of header cells with a comma or a quote, values %.17g, non-finite
 * values written as empty cells are never produced: a run stops first. */
#ifndef DECOSIM_OBSERVE_H
#define DECOSIM_OBSERVE_H

#include <stddef.h>
#include "decosim/core.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct deco_sink deco_sink;

/* What a sink is told before the first sample.  Borrowed for the call. */
typedef struct deco_sink_header {
  int noutputs;
  const char *const *names;
  const char *const *units; /* "" for none */
  size_t nsamples;          /* expected number of samples */
} deco_sink_header;

/* A CSV sink for path.  The path is checked (its FILE.partial created) by
 * open, so an uncreatable path is found before the run starts (DECO_EIO). */
deco_sink *deco_sink_csv_alloc(deco_ctx *ctx, const char *path);

int deco_sink_open(deco_ctx *ctx, deco_sink *s, const deco_sink_header *h);
/* One sample: time t and noutputs values. */
int deco_sink_write(deco_ctx *ctx, deco_sink *s, double t, const double *y);
/* Complete the output (flush, close, rename). */
int deco_sink_commit(deco_ctx *ctx, deco_sink *s);
/* Stop after a failure; files are left as .partial.  Returns the partial
 * path or NULL (owned by the sink). */
const char *deco_sink_abort(deco_sink *s);
void deco_sink_free(deco_sink *s);

#ifdef __cplusplus
}
#endif
#endif
