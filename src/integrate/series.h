/* What the two series methods (taylor.c, chebyshev.c) share: the signals'
 * exosystems as the series see them (S and c per input, the state w at a
 * step's start), and the outputs of a term (C v, kept for dense output).
 * Compiled once per precision with them (real.h renames these). */
#ifndef DECOSIM_SERIES_H
#define DECOSIM_SERIES_H

#include "integrate/stepper_impl.h"

/* The largest exosystem of a built-in signal is 2; room for 4. */
#define DECO_EXO_MAX 4

typedef struct deco_series_exo {
  int m;      /* inputs */
  int *kdim;  /* per input: its exosystem's dimension */
  double *S;  /* per input: DECO_EXO_MAX^2, column-major kdim-by-kdim */
  double *c;  /* per input: DECO_EXO_MAX */
} deco_series_exo;

/* For the inputs of sys driven by env; DECO_EUNSUPPORTED (naming method)
 * for an exosystem above DECO_EXO_MAX.  On failure frees what it took. */
int deco_series_exo_init(deco_ctx *ctx, deco_series_exo *e, const deco_system *sys,
                         const deco_env *env, const char *method);
void deco_series_exo_clear(deco_series_exo *e);
/* S and c of every input, and its state at t from the right into w
 * (m * DECO_EXO_MAX). */
void deco_series_exo_at(deco_series_exo *e, const deco_env *env, double t, double *w);
/* u_i = c_i' w_i (u NULL: not kept); returns max |u_i|. */
double deco_series_exo_inputs(const deco_series_exo *e, const double *w, deco_real *u);

#endif
