/* Internal layout of a signal, shared by the files of src/signal. */
#ifndef DECO_SIGNAL_IMPL_H
#define DECO_SIGNAL_IMPL_H

#include <stddef.h>

#include "decosim/signal.h"

enum sig_kind { SIG_STEP, SIG_RAMP, SIG_SINE, SIG_PULSE, SIG_TABLE, SIG_IMPULSE };

struct deco_signal {
  int kind;         /* enum sig_kind */
  double amp;       /* step, sine and pulse amplitude; ramp slope; impulse area */
  double t0;        /* step, ramp and pulse start; impulse time */
  double t1;        /* pulse end, t0 + width */
  double freq;      /* sine: f in Hz, as given */
  double omega;     /* sine: 2 pi f */
  double phase;     /* sine phase in radians */
  size_t n;         /* table points */
  double *t;        /* table times (owned), strictly increasing */
  double *v;        /* table values (owned) */
  double *slope;    /* table: slope of piece i on [t[i], t[i+1]), n - 1 entries (owned) */
  size_t nbp;       /* breakpoints in (0, inf) */
  const double *bp; /* points into edge[] or into t[] (tables) */
  double edge[2];   /* step, ramp, pulse and impulse breakpoints */
};

/* A table from arrays allocated with deco_alloc: takes ownership of t and v
 * (also on failure, when they are freed).  Checks them as deco_signal_table
 * does. */
deco_signal *deco_signal_table_take(deco_ctx *ctx, double *t, double *v, size_t n);

#endif
