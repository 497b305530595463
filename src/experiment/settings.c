/* Experiment settings: DESIGN section 3's defaults and the checks on every
 * value, raised at the place the value was written (a `simulate` key in the
 * model file, or NOLOC for a command-line flag). */
#include "decosim/experiment.h"
#include "decosim/analysis.h"
#include "decosim/integrate.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const key_names[DECO_NKEYS] = {
    "t_end", "h", "method", "dt_out", "precision", "coupling",
    "coupling_step", "reference", "target", "rtol", "atol",
};

/* Beyond these a run would take days or exhaust memory: refuse it up front
 * rather than hang (DESIGN section 3: never a hang). */
#define MAX_STEPS 1e10
#define MAX_SAMPLES 1e8

const char *deco_key_name(int key) {
  return key >= 0 && key < DECO_NKEYS ? key_names[key] : NULL;
}

int deco_key_lookup(const char *name) {
  for (int k = 0; k < DECO_NKEYS; k++)
    if (strcmp(key_names[k], name) == 0) return k;
  return -1;
}

void deco_settings_init(deco_settings *s) {
  memset(s, 0, sizeof *s);
}

static int given(const deco_settings *s, int key) { return (s->given >> key) & 1u; }

/* A positive finite number, or an error at the key's place. */
static int check_positive(deco_ctx *ctx, const deco_settings *s, int key, double v) {
  if (isfinite(v) && v > 0.0) return DECO_OK;
  return DECO_RAISE_AT(ctx, DECO_EVALUE, s->loc[key], "%s must be a positive number (got %.17g)",
                       key_names[key], v);
}

static int check_word(deco_ctx *ctx, const deco_settings *s, int key, const char *value,
                      const char *const *allowed, const char *const *later) {
  for (int i = 0; allowed[i]; i++)
    if (strcmp(value, allowed[i]) == 0) return DECO_OK;
  for (int i = 0; later && later[i]; i++)
    if (strcmp(value, later[i]) == 0)
      return DECO_RAISE_AT(ctx, DECO_EUNSUPPORTED, s->loc[key],
                           "%s = %s is not available in this version", key_names[key], value);
  return DECO_RAISE_AT(ctx, DECO_EVALUE, s->loc[key], "unknown %s '%s'", key_names[key], value);
}

static int check_method(deco_ctx *ctx, const deco_settings *s) {
  if (deco_stepper_type_lookup(s->method)) return DECO_OK;
  if (strcmp(s->method, "auto") == 0) {
    if (given(s, DECO_KEY_TARGET)) return DECO_OK;
    return DECO_RAISE_AT(ctx, DECO_EVALUE, s->loc[DECO_KEY_METHOD],
                         "method = auto chooses the method for a target accuracy: give a "
                         "target (target = X, or --target X)");
  }
  int n = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  char list[512] = "";
  size_t used = 0;
  for (int i = 0; i < n && used < sizeof list; i++) {
    int w = snprintf(list + used, sizeof list - used, "%s%s", i ? ", " : "",
                     deco_stepper_type_name(all[i]));
    if (w < 0) break;
    used += (size_t)w;
  }
  return DECO_RAISE_AT(ctx, DECO_EVALUE, s->loc[DECO_KEY_METHOD],
                       "unknown method '%s' (known: %s)", s->method, list);
}

int deco_settings_resolve(deco_ctx *ctx, deco_settings *s) {
  static const char *const precisions[] = {"double", "single", NULL},
                           *const precisions_later[] = {NULL};
  static const char *const couplings[] = {"stage", "jacobi", NULL}, *const couplings_later[] = {NULL};
  static const char *const references[] = {"exact", "estimate", "none", NULL};
  int rc;
  if (!given(s, DECO_KEY_T_END))
    return DECO_RAISE(ctx, DECO_EVALUE,
                      "no end time: give t_end in a simulate line or --t-end on the command line");
  if ((rc = check_positive(ctx, s, DECO_KEY_T_END, s->t_end))) return rc;
  /* A default derived from t_end that fails is t_end's fault: name it, not
   * a dt_out the user never wrote. */
  if (!given(s, DECO_KEY_DT_OUT)) {
    s->dt_out = s->t_end / 1000.0;
    if (!(s->dt_out > 0.0))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, s->loc[DECO_KEY_T_END],
                           "t_end is too small: its default dt_out = t_end/1000 underflows to 0 "
                           "(give dt_out, or a larger t_end)");
  }
  if ((rc = check_positive(ctx, s, DECO_KEY_DT_OUT, s->dt_out))) return rc;
  if (!given(s, DECO_KEY_H)) s->h = s->dt_out;
  if ((rc = check_positive(ctx, s, DECO_KEY_H, s->h))) return rc;
  /* A target with no method named anywhere lets the study choose it
   * (DESIGN section 4: `--target` alone means `--method auto`). */
  if (!given(s, DECO_KEY_METHOD)) strcpy(s->method, given(s, DECO_KEY_TARGET) ? "auto" : "rk4");
  if ((rc = check_method(ctx, s))) return rc;
  if (!given(s, DECO_KEY_PRECISION)) strcpy(s->precision, "double");
  if ((rc = check_word(ctx, s, DECO_KEY_PRECISION, s->precision, precisions, precisions_later)))
    return rc;
  if (!given(s, DECO_KEY_COUPLING)) strcpy(s->coupling, "stage");
  if ((rc = check_word(ctx, s, DECO_KEY_COUPLING, s->coupling, couplings, couplings_later)))
    return rc;
  if (!given(s, DECO_KEY_COUPLING_STEP)) s->coupling_step = s->h;
  if ((rc = check_positive(ctx, s, DECO_KEY_COUPLING_STEP, s->coupling_step))) return rc;
  if (given(s, DECO_KEY_REFERENCE) &&
      (rc = check_word(ctx, s, DECO_KEY_REFERENCE, s->reference, references, NULL)))
    return rc;
  if (given(s, DECO_KEY_TARGET) &&
      (rc = check_positive(ctx, s, DECO_KEY_TARGET, s->target)))
    return rc;
  if (!given(s, DECO_KEY_RTOL)) s->rtol = 1e-6;
  if ((rc = check_positive(ctx, s, DECO_KEY_RTOL, s->rtol))) return rc;
  if (!given(s, DECO_KEY_ATOL)) s->atol = 1e-9;
  if ((rc = check_positive(ctx, s, DECO_KEY_ATOL, s->atol))) return rc;
  if (!(s->t_end / s->dt_out <= MAX_SAMPLES))
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, s->loc[DECO_KEY_DT_OUT],
                         "dt_out = %g is too small: over t_end = %g it gives more than %.0e output "
                         "samples",
                         s->dt_out, s->t_end, MAX_SAMPLES);
  if (!(s->t_end / fmin(s->h, s->dt_out) <= MAX_STEPS))
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, s->loc[DECO_KEY_H],
                         "h = %g is too small: over t_end = %g it gives more than %.0e steps", s->h,
                         s->t_end, MAX_STEPS);
  return DECO_OK;
}
