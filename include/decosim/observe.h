/* decosim observation: sinks that receive output samples.  Each sink is an
 * ops table; the experiment opens every sink before the run, writes every
 * sample, and commits at the end, or aborts after a failure.
 *
 * Call order: alloc, open (once), write (any number of times), then commit or
 * abort, then free.  A call out of order is DECO_EINVAL.  After a failed
 * write or commit every later write and commit fails too, and abort still
 * reports the partial file.
 *
 * CSV: deco_sink_csv_alloc creates FILE.partial at once, so an uncreatable
 * path is found before the run starts (DECO_EIO, "cannot create 'FILE': ...").
 * open writes the header, write appends one line per sample (buffered), and
 * commit flushes, closes (both checked) and renames FILE.partial to FILE.
 * abort closes and leaves FILE.partial in place (the message names it).
 * A directory (or a path ending in '/') is refused with EISDIR; an existing
 * device, FIFO, socket or symbolic link is written through directly, with
 * no partial file and no rename (abort then names nothing).
 * Header `t [s],<name> [<unit>],...` (a unit-less output has no bracket),
 * RFC 4180 quoting of a cell that contains a comma, a quote, CR or LF (the
 * cell in double quotes, each quote doubled), lines end with LF, values
 * %.17g.  A non-finite value is written as an empty cell (a run stops before
 * it would produce one, so this is a safeguard, not a format). */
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

/* Capabilities, for the producer that feeds sinks (the later ring buffer and
 * sink thread): what a sink needs and what it tolerates. */
enum deco_sink_caps {
  DECO_SINK_FILE = 1u << 0,     /* writes a file as FILE.partial, renamed at commit */
  DECO_SINK_LOSSLESS = 1u << 1, /* must see every sample: the producer waits */
  DECO_SINK_THINNABLE = 1u << 2 /* may be given a subset of the samples (live view) */
};

/* A CSV sink for path (borrowed; copied).  Creates path.partial now (truncating
 * an old one), so an uncreatable path is found before the run starts: NULL
 * with DECO_EIO "cannot create 'path': <strerror>".  Allocates its I/O buffer
 * here; open allocates the line buffer; write never allocates. */
deco_sink *deco_sink_csv_alloc(deco_ctx *ctx, const char *path);

int deco_sink_open(deco_ctx *ctx, deco_sink *s, const deco_sink_header *h);
/* One sample: time t and noutputs values.  A failing write is DECO_EIO
 * ("cannot write 'FILE.partial': ..."); the error may surface one buffer
 * later, or at commit. */
int deco_sink_write(deco_ctx *ctx, deco_sink *s, double t, const double *y);
/* Complete the output (flush, close, rename).  DECO_EIO on failure, after
 * which FILE.partial stays (deco_sink_abort names it). */
int deco_sink_commit(deco_ctx *ctx, deco_sink *s);
/* Stop after a failure; files are left as .partial.  Returns the partial
 * path or NULL (owned by the sink).  A sink that was never opened has
 * written nothing: its empty FILE.partial is removed and NULL returned.  May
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

#ifdef __cplusplus
}
#endif
#endif
