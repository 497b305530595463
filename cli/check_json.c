/* `decosim check`'s JSON summary (docs/json.md, `decosim check`). */
#include "check.h"
#include "json_util.h"

#include <math.h>
#include <string.h>

#include "decosim/partition.h"

/* ---- JSON (DESIGN section 4) ---- */

static json_t *root_object(deco_root r, int *ok) {
  json_t *o = json_object();
  if (o) {
    put(o, "re", json_real(r.re), ok);
    put(o, "im", json_real(r.im), ok);
  }
  return o;
}

/* Roots as {"re", "im"}, and err[a] under key beside each when err is not
 * NULL (a bound or a residual; null when not finite). */
static json_t *roots_array(const deco_root *r, size_t n, const double *err, const char *key,
                           int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (size_t a = 0; arr && a < n; a++) {
    json_t *o = root_object(r[a], ok);
    if (o && err)
      put(o, key, real_or_null(err[a]), ok);
    append(arr, o, ok);
  }
  return arr;
}

/* {"uncontrollable": [...], "unobservable": [...]}. */
static json_t *hidden_object(const deco_root *u, int nu, const deco_root *o, int no, int *ok) {
  json_t *h = json_object();
  if (!h) {
    *ok = 0;
    return NULL;
  }
  put(h, "uncontrollable", roots_array(u, (size_t)nu, NULL, NULL, ok), ok);
  put(h, "unobservable", roots_array(o, (size_t)no, NULL, NULL, ok), ok);
  return h;
}

static const char *kind_name(int kind) {
  return kind == DECO_BLOCK_TF ? "tf" : kind == DECO_BLOCK_ZPK ? "zpk" : "ss";
}

static json_t *blocks_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int k = 0; arr && k < c->nblocks; k++) {
    const block_roots *b = &c->blocks[k];
    json_t *o = json_object();
    if (o) {
      int ss = b->kind == DECO_BLOCK_SS && !b->ss_done;
      put(o, "name", json_string(deco_model_block_name(c->mf.model, b->block)), ok);
      put(o, "kind", json_string(kind_name(b->kind)), ok);
      put(o, "zeros", ss ? json_null() : roots_array(b->z, (size_t)b->nz, NULL, NULL, ok), ok);
      put(o, "poles", ss ? json_null() : roots_array(b->p, (size_t)b->np, NULL, NULL, ok), ok);
      put(o, "hidden_modes",
          b->hidden_done ? hidden_object(b->hu, b->nhu, b->ho, b->nho, ok) : json_null(), ok);
      char text[512] = "";
      if (b->kind == DECO_BLOCK_TF && b->hidden_done && b->nho + b->nhu > 0)
        check_minreal_text(c, b->block, text, sizeof text);
      put(o, "minreal", text[0] ? json_string(text) : json_null(), ok);
      put(o, "note",
          ss ? json_string("the block has more states than the dense limit: its zeros, poles "
                           "and hidden modes are not computed")
             : json_null(),
          ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *steps_object(const check_state *c, int *ok) {
  if (c->extreme && !c->npoles)
    return json_null();
  json_t *o = json_object();
  if (!o)
    *ok = 0;
  for (int k = 0; o && k < c->nmethods; k++)
    put(o, deco_stepper_type_name(c->methods[k]), real_or_null(c->steps[k]), ok);
  return o;
}

static json_t *step_info_object(const deco_step_info *s, int *ok) {
  if (!s || !s->available)
    return json_null();
  json_t *o = json_object();
  if (!o) {
    *ok = 0;
    return NULL;
  }
  put(o, "steady_state", real_or_null(s->steady_state), ok);
  put(o, "rise_time", real_or_null(s->rise_time), ok);
  put(o, "settling_time", real_or_null(s->settling_time), ok);
  put(o, "overshoot_pct", real_or_null(s->overshoot_pct), ok);
  put(o, "peak", real_or_null(s->peak), ok);
  put(o, "peak_time", real_or_null(s->peak_time), ok);
  /* Every null, and a steady state of 0 from the round-off bound, says why. */
  static const char *const keys[] = {"steady_state_note", "rise_time_note",
                                     "settling_time_note", "overshoot_pct_note", "peak_note"};
  for (int f = DECO_SI_STEADY_STATE; f <= DECO_SI_PEAK; f++) {
    const char *n = deco_step_info_note(s, f);
    put(o, keys[f], n ? json_string(n) : json_null(), ok);
  }
  return o;
}

/* step_info and step_info_note of output i: objects keyed by input. */
static void put_step_info(json_t *o, const check_state *c, int i, int *ok) {
  json_t *si = json_object(), *notes = json_object();
  if (!si || !notes) {
    json_decref(si);
    json_decref(notes);
    *ok = 0;
    return;
  }
  for (int j = 0; j < c->m; j++) {
    const char *in = deco_system_input_name(c->sys, j);
    const deco_step_info *s = check_pair_info(c, i, j);
    put(si, in, step_info_object(s, ok), ok);
    const char *why = !s ? "no t_end (give --t-end T, or t_end in the simulate line)"
                      : s->available ? NULL
                                     : s->why ? s->why : "not available";
    put(notes, in, why ? json_string(why) : json_null(), ok);
  }
  put(o, "step_info", si, ok);
  put(o, "step_info_note", notes, ok);
}

static json_t *outputs_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < c->p; i++) {
    json_t *o = json_object(), *g = json_object();
    if (!o || !g) {
      json_decref(o);
      json_decref(g);
      *ok = 0;
      break;
    }
    put(o, "name", json_string(deco_system_output_name(c->sys, i)), ok);
    for (int j = 0; j < c->m; j++)
      put(g, deco_system_input_name(c->sys, j), real_or_null(c->G[(size_t)i * c->m + j]), ok);
    put(o, "dc_gain", g, ok);
    const char *t = check_output_note_text(c, i);
    put(o, "dc_gain_note", t ? json_string(t) : json_null(), ok);
    put_step_info(o, c, i, ok);
    append(arr, o, ok);
  }
  return arr;
}

static json_t *subsystems_array(const check_state *c, int *ok) {
  json_t *arr = json_array();
  if (!arr)
    *ok = 0;
  for (int i = 0; arr && i < c->nsub; i++) {
    json_t *o = json_object();
    if (o) {
      put(o, "index", json_integer(i + 1), ok);
      put(o, "name", json_string(c->sub_name[i]), ok);
      put(o, "states", json_integer((json_int_t)c->sub_states[i]), ok);
      put(o, "poles",
          c->sub_poles[i] ? roots_array(c->sub_poles[i], c->sub_states[i], NULL, NULL, ok)
                          : json_null(),
          ok);
    }
    append(arr, o, ok);
  }
  return arr;
}

static json_t *verdict_json(int v) {
  return v < 0 ? json_null() : json_boolean(v);
}

static json_t *step_check_object(const check_state *c, int *ok) {
  if (!c->step_done)
    return json_null();
  json_t *o = json_object();
  if (!o) {
    *ok = 0;
    return NULL;
  }
  char note[512];
  check_step_note(c, note, sizeof note);
  put(o, "stable", verdict_json(check_step_verdict(c, c->h)), ok);
  put(o, "largest_stable_step", real_or_null(c->limit), ok);
  put(o, "growth", real_or_null(c->growth), ok);
  put(o, "worst_pole", isnan(c->growth) ? json_null() : root_object(c->poles[c->worst], ok), ok);
  put(o, "outside", json_integer((json_int_t)c->outside), ok);
  put(o, "run_h", real_or_null(c->run_h), ok);
  put(o, "run_stable", verdict_json(check_step_verdict(c, c->run_h)), ok);
  put(o, "note", note[0] ? json_string(note) : json_null(), ok);
  return o;
}

static json_t *check_object(const check_state *c) {
  json_t *o = json_object();
  int ok = o != NULL;
  if (!ok)
    return NULL;
  int known = c->dense || c->npoles > 0;
  put(o, "model", json_string(c->o->model), &ok);
  put(o, "set", cli_sets_json(&c->o->sets), &ok);
  put(o, "states", json_integer((json_int_t)c->n), &ok);
  put(o, "poles", roots_array(c->poles, c->npoles, c->err, c->dense ? "bound" : "residual", &ok),
      &ok);
  put(o, "poles_complete", json_boolean(c->complete), &ok);
  put(o, "poles_method", json_string(c->dense ? "dense" : "arpack"), &ok);
  put(o, "poles_accurate", c->dense ? json_boolean(c->accurate) : json_null(), &ok);
  const char *why = !c->dense ? "Ritz values from ARPACK: each residual is a backward error (the "
                                "value is an eigenvalue of a matrix that close to A), not a bound "
                                "on its error"
                    : !c->accurate ? "some poles have error bounds above 1e-6 of their size"
                                   : NULL;
  put(o, "poles_accurate_note", why ? json_string(why) : json_null(), &ok);
  put(o, "stability", known ? json_string(deco_analysis_stability_name(c->stability)) : json_null(),
      &ok);
  put(o, "stable", known ? json_boolean(c->stability == DECO_STABLE) : json_null(), &ok);
  put(o, "stability_radius", c->robust ? json_real(c->robust_tau) : json_null(), &ok);
  put(o, "stability_io",
      c->hidden_done ? json_string(deco_analysis_stability_name(c->stability_io)) : json_null(),
      &ok);
  put(o, "minimal_states", c->hidden_done ? json_integer(c->nmin) : json_null(), &ok);
  put(o, "minimal_poles",
      c->hidden_done ? roots_array(c->minpoles, (size_t)c->nmin, NULL, NULL, &ok) : json_null(),
      &ok);
  put(o, "transmission_zeros",
      c->hidden_done ? roots_array(c->tzeros, (size_t)c->ntz, NULL, NULL, &ok) : json_null(),
      &ok);
  put(o, "hidden_modes",
      c->hidden_done ? hidden_object(c->unc, c->nunc, c->unobs, c->nunobs, &ok) : json_null(),
      &ok);
  put(o, "hidden_modes_note", c->hidden_skip[0] ? json_string(c->hidden_skip) : json_null(),
      &ok);
  put(o, "blocks", blocks_array(c, &ok), &ok);
  put(o, "delays", c->derr ? cli_delays_json(c->mf.model, c->derr) : json_array(), &ok);
  put(o, "subsystems", subsystems_array(c, &ok), &ok);
  put(o, "stable_step", steps_object(c, &ok), &ok);
  put(o, "outputs", outputs_array(c, &ok), &ok);
  put(o, "method", json_string(c->mf.settings.method), &ok);
  put(o, "h", real_or_null(c->h), &ok);
  put(o, "h_source", isnan(c->h) ? json_null() : json_string(c->h_source), &ok);
  put(o, "step_check", step_check_object(c, &ok), &ok);
  if (!ok) {
    json_decref(o);
    return NULL;
  }
  return o;
}

static int write_json_to(FILE *f, const void *arg) {
  const check_state *c = arg;
  json_t *o = check_object(c);
  if (!o)
    return -1;
  int rc = cli_json_dump(o, f);
  json_decref(o);
  return rc;
}

int check_write_json(check_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  return cli_outputs_write_json(c->ctx, c->json_out, write_json_to, c);
}

