/* decosim experiment: what to simulate (settings), and one run end to end:
 * backend + driver + sinks + exact reference + errors.
 *
 * deco_settings is a plain parameter struct: the language fills it from
 * `simulate` lines (marking each key it set in `given`, with its loc), the CLI
 * overrides fields from flags, and deco_settings_resolve applies DESIGN's
 * defaults and checks the values. */
#ifndef DECOSIM_EXPERIMENT_H
#define DECOSIM_EXPERIMENT_H

#include <signal.h>
#include <stddef.h>
#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "decosim/observe.h"

#ifdef __cplusplus
extern "C" {
#endif

enum deco_key {
  DECO_KEY_T_END, DECO_KEY_H, DECO_KEY_METHOD, DECO_KEY_DT_OUT, DECO_KEY_PRECISION,
  DECO_KEY_COUPLING, DECO_KEY_COUPLING_STEP, DECO_KEY_REFERENCE, DECO_KEY_TARGET,
  DECO_KEY_RTOL, DECO_KEY_ATOL, DECO_NKEYS
};

/* Key names as written in `simulate` ("t_end", "h", ...); NULL out of range. */
const char *deco_key_name(int key);
/* Key by name, or -1. */
int deco_key_lookup(const char *name);

enum deco_reference { DECO_REF_DEFAULT = 0, DECO_REF_EXACT, DECO_REF_ESTIMATE, DECO_REF_NONE };

#define DECO_WORD_MAX 64

typedef struct deco_settings {
  double t_end, h, dt_out, coupling_step, target, rtol, atol;
  char method[DECO_WORD_MAX];    /* "rk4", "backward-euler", ... */
  char precision[DECO_WORD_MAX]; /* "double" | "single" */
  char coupling[DECO_WORD_MAX];  /* "stage" | "jacobi" */
  char reference[DECO_WORD_MAX]; /* "exact" | "estimate" | "none" | "" */
  int fixed_step;
  /* Set to nonzero (e.g. by a SIGINT handler) to stop the run at the next
   * sample with DECO_EINTERRUPT; NULL: never.  Borrowed. */
  volatile sig_atomic_t *interrupt;
  unsigned given;                /* bit (1u << key) set for each key given */
  deco_loc loc[DECO_NKEYS];      /* where each key was given (file), or NOLOC (flag) */
} deco_settings;

/* All zero/empty, nothing given. */
void deco_settings_init(deco_settings *s);
/* Fill defaults (method rk4, dt_out = t_end/1000, h = dt_out, precision
 * double, coupling stage, coupling_step = h, rtol 1e-6, atol 1e-9) and check
 * every value: t_end given and > 0, h, dt_out > 0, finite; a known method;
 * precision/coupling/target other than the default refused until their issue
 * lands (DECO_EUNSUPPORTED).  Errors are raised at the key's loc (a model file
 * place, or NOLOC for a flag, which the CLI reports as a usage error). */
int deco_settings_resolve(deco_ctx *ctx, deco_settings *s);

/* ---- One run ---- */

typedef struct deco_result deco_result;

/* Run sys driven by env with resolved settings s, writing every sample to
 * each sink (borrowed; opened and committed here, aborted on failure).
 * Computes the exact reference on the output grid unless reference is "none"
 * (or the method is exact, which is its own reference); above DECO_DENSE_MAX
 * states the reference is a step-halving estimate and a warning says so.
 * Returns NULL on failure with the error in ctx (DECO_EDIVERGE, ...). */
deco_result *deco_experiment_run(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                 const deco_settings *s, deco_sink *const *sinks, int nsinks);
void deco_result_free(deco_result *r);

/* What was run: method, the step actually used (after grid adjustment), and
 * whether it was adjusted; reference mode actually used (enum deco_reference). */
const char *deco_result_method(const deco_result *r);
double deco_result_h(const deco_result *r);
int deco_result_h_adjusted(const deco_result *r);
int deco_result_reference(const deco_result *r);
const char *deco_result_backend(const deco_result *r);
int deco_result_workers(const deco_result *r);
long deco_result_steps(const deco_result *r);
long deco_result_rejected(const deco_result *r);
double deco_result_wall_s(const deco_result *r);
size_t deco_result_nsamples(const deco_result *r);
/* Per output i: value at t_end, exact value at t_end, largest |y - y_exact|
 * over the samples, and that over the largest |y_exact| (DESIGN section 4).
 * NaN stands for null (no reference, or exact output identically 0). */
int deco_result_noutputs(const deco_result *r);
double deco_result_final(const deco_result *r, int i);
double deco_result_exact_final(const deco_result *r, int i);
double deco_result_max_abs_error(const deco_result *r, int i);
double deco_result_max_rel_error(const deco_result *r, int i);

#ifdef __cplusplus
}
#endif
#endif
