/* The generic sink: call order, sample indices and failure state around a
 * kind's ops table, so that each kind (csv, plot, live) implements only its
 * work.  The sink thread (feed.c) drives sinks through these same calls;
 * the capability flags tell it which sinks must see every sample. */
#include "observe_impl.h"

#include <math.h>

enum sink_state { SINK_NEW, SINK_OPEN, SINK_COMMITTED, SINK_FAILED, SINK_ABORTED };

struct deco_sink {
  const deco_sink_ops *ops;
  void *self;
  int state;            /* enum sink_state */
  int opened;           /* open was called (successfully or not) */
  const char *partial;  /* what abort returned, owned by the kind */
  size_t next_k;        /* the index the next sample must reach */
};

deco_sink *deco_sink_wrap(deco_ctx *ctx, const deco_sink_ops *ops, void *self) {
  if (!ops || !ops->open || !ops->write || !ops->commit || !ops->abort || !ops->free) {
    DECO_RAISE(ctx, DECO_EINVAL, "sink ops table '%s' lacks a required entry",
               ops && ops->kind ? ops->kind : "?");
    if (ops && ops->abort) ops->abort(self, 0);
    if (ops && ops->free) ops->free(self);
    return NULL;
  }
  deco_sink *s = deco_alloc(ctx, 1, sizeof *s);
  if (!s) {
    ops->abort(self, 0);
    ops->free(self);
    return NULL;
  }
  s->ops = ops;
  s->self = self;
  s->state = SINK_NEW;
  return s;
}

static int out_of_order(deco_ctx *ctx, const deco_sink *s, const char *call) {
  static const char *const names[] = {"new", "open", "committed", "failed", "aborted"};
  return DECO_RAISE(ctx, DECO_EINVAL, "%s sink: %s called while the sink is %s", s->ops->kind,
                    call, names[s->state]);
}

int deco_sink_open(deco_ctx *ctx, deco_sink *s, const deco_sink_header *h) {
  if (!s || !h || h->noutputs < 0 || (h->noutputs > 0 && (!h->names || !h->units)))
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_sink_open: bad arguments");
  if (s->state != SINK_NEW) return out_of_order(ctx, s, "open");
  s->opened = 1;
  int rc = s->ops->open(ctx, s->self, h);
  s->state = rc == DECO_OK ? SINK_OPEN : SINK_FAILED;
  return rc;
}

int deco_sink_write(deco_ctx *ctx, deco_sink *s, double t, const double *y) {
  return deco_sink_write_exact(ctx, s, t, y, NULL);
}

int deco_sink_write_exact(deco_ctx *ctx, deco_sink *s, double t, const double *y,
                          const double *yexact) {
  return deco_sink_write_at(ctx, s, s->next_k, t, y, yexact);
}

int deco_sink_write_at(deco_ctx *ctx, deco_sink *s, size_t k, double t, const double *y,
                       const double *yexact) {
  if (s->state != SINK_OPEN) return out_of_order(ctx, s, "write");
  if (k < s->next_k)
    return DECO_RAISE(ctx, DECO_EINVAL, "%s sink: sample %zu written after sample %zu",
                      s->ops->kind, k, s->next_k - 1);
  int rc = s->ops->write_exact ? s->ops->write_exact(ctx, s->self, k, t, y, yexact)
                               : s->ops->write(ctx, s->self, t, y);
  if (rc != DECO_OK) s->state = SINK_FAILED;
  s->next_k = k + 1;
  return rc;
}

int deco_sink_commit(deco_ctx *ctx, deco_sink *s) {
  if (s->state != SINK_OPEN) return out_of_order(ctx, s, "commit");
  int rc = s->ops->commit(ctx, s->self);
  s->state = rc == DECO_OK ? SINK_COMMITTED : SINK_FAILED;
  return rc;
}

const char *deco_sink_abort(deco_sink *s) {
  if (!s || s->state == SINK_COMMITTED) return NULL;
  if (s->state != SINK_ABORTED) {
    s->partial = s->ops->abort(s->self, s->opened);
    s->state = SINK_ABORTED;
  }
  return s->partial;
}

void deco_sink_free(deco_sink *s) {
  if (!s) return;
  if (s->state != SINK_COMMITTED) deco_sink_abort(s);
  s->ops->free(s->self);
  deco_free(s);
}

void *deco_sink_self(const deco_sink *s, const deco_sink_ops *ops) {
  return s && s->ops == ops ? s->self : NULL;
}

unsigned deco_sink_caps(const deco_sink *s) { return s->ops->caps; }
const char *deco_sink_kind(const deco_sink *s) { return s->ops->kind; }

void deco_stamp_init(deco_stamp *st, const deco_sink_header *h) {
  st->nsamples = h->nsamples;
  st->t_end = h->t_end;
  st->grid = h->dt_out > 0.0 && h->nsamples > 0 &&
             deco_decimal_of(h->dt_out, &st->digits, &st->exp10) == 0;
}

int deco_stamp_format(const deco_stamp *st, size_t k, double t, char *buf) {
  if (st->grid && k + 1 < st->nsamples)
    return deco_format_decimal_product(k, st->digits, st->exp10, buf);
  double v = st->grid ? st->t_end : t;
  if (!isfinite(v)) {
    buf[0] = '\0';
    return 0;
  }
  return deco_format_shortest(v, buf);
}
