/* `decosim check`: read the model, assemble it, analyse it, print.
 *
 * The analysis (DESIGN sections 4 and 5): the poles (eigenvalues of A) with
 * their error bounds, whether they are accurate, and the stability they
 * give, the zeros and poles of each transfer function, the largest stable
 * step of each method, the DC gain from each input to each
 * output, and the step metrics of each output driven by step inputs over
 * [0, t_end].  Above the dense limit the poles are the extreme ones (largest
 * magnitude and rightmost) by ARPACK (deco_analysis_poles_extreme), and the
 * stability and the stable steps are estimated from them: a pole that is
 * neither may limit a method's step more (the chain benchmark: rk4's limit is
 * set by the fast pole nearest the axis, 1 % below the estimate).
 *
 * The method and step checked are a run's: the flags (--method, --step,
 * --t-end) over the model's simulate line, resolved as run resolves them
 * (deco_settings_resolve: the default h is dt_out, the default method rk4),
 * and h lambda of every pole is tested against the method's region: h at
 * most the largest stable step, and the growth factor of one step at each
 * h lambda (deco_stepper_type_growth).  A model without t_end has no
 * default step; then only a given h is checked.  --plot draws the exact
 * responses and h lambda over the regions (src/observe/checkfig.c).
 *
 * Loading follows run.c (same errors, same exit status: 2 for bad input);
 * a failure of the analysis itself (memory, LAPACK) exits 1. */
#include "check.h"
#include "diag.h"

#include <ctype.h>
#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/integrate.h"
#include "decosim/observe.h"
#include "decosim/partition.h"


static void print_warnings(check_state *c) {
  cli_model_warnings(&c->mf);
}

static int report(check_state *c, int about_model) {
  cli_model_report(&c->mf, about_model);
  return cli_exit_status(deco_ctx_status(c->ctx), c->running);
}

/* ---- Loading ---- */

/* The outputs are planned first (a directory is refused before anything is
 * read), checked against every input the model reads, and created before
 * the analysis. */
static int plan_outputs(check_state *c) {
  int rc =
      cli_outputs_plan(&c->outs, c->ctx, c->o->json, "--json", DECO_OUTFILE_WHOLE, &c->json_out);
  if (rc == CLI_OK)
    rc = cli_outputs_plan(&c->outs, c->ctx, c->o->plot, "--plot", DECO_OUTFILE_WHOLE, &c->plot_out);
  return rc;
}

static int read_model(check_state *c) {
  deco_ctx_set_phase(c->ctx, DECO_PHASE_READING);
  int rc = cli_model_read(&c->mf, c->ctx, c->o->model);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

static int load(check_state *c) {
  c->mf.sets = &c->o->sets;
  int rc = cli_model_load(&c->mf);
  return rc == CLI_OK ? cli_outputs_check_inputs(&c->outs, c->ctx) : rc;
}

/* ---- The method and step (as cli/run.c's settings) ---- */

static int given(const deco_settings *s, int key) {
  return (s->given >> key) & 1u;
}

static void set_given(deco_settings *s, int key) {
  s->given |= 1u << key;
  s->loc[key] = DECO_NOLOC;
}

/* A failed resolution: at the model's place, or a usage error for a flag. */
static int settings_failed(check_state *c) {
  if (deco_ctx_loc(c->ctx).file)
    return report(c, 1);
  print_warnings(c);
  int rc = cli_exit_status(deco_ctx_status(c->ctx), 0);
  if (rc != CLI_USAGE)
    return report(c, 0);
  return cli_usage_error("%s", deco_ctx_message(c->ctx));
}

/* Without t_end there is no default step (h defaults to dt_out = t_end /
 * 1000) and deco_settings_resolve refuses the settings; the method and a
 * given h are checked here with its messages. */
static int resolve_without_t_end(check_state *c) {
  deco_settings *s = &c->mf.settings;
  if (!given(s, DECO_KEY_METHOD))
    strcpy(s->method, given(s, DECO_KEY_TARGET) ? "auto" : "rk4");
  int is_auto = strcmp(s->method, "auto") == 0;
  if (is_auto && !given(s, DECO_KEY_TARGET)) {
    DECO_RAISE_AT(c->ctx, DECO_EVALUE, s->loc[DECO_KEY_METHOD],
                  "method = auto chooses the method for a target accuracy: give a target "
                  "(target = X, or --target X)");
    return settings_failed(c);
  }
  if (!is_auto && !deco_stepper_type_lookup(s->method)) {
    char list[512] = "";
    size_t used = 0;
    for (int k = 0; k < c->nmethods && used < sizeof list; k++)
      used += (size_t)snprintf(list + used, sizeof list - used, "%s%s", k ? ", " : "",
                               deco_stepper_type_name(c->methods[k]));
    DECO_RAISE_AT(c->ctx, DECO_EVALUE, s->loc[DECO_KEY_METHOD], "unknown method '%s' (known: %s)",
                  s->method, list);
    return settings_failed(c);
  }
  if (given(s, DECO_KEY_H) && !(isfinite(s->h) && s->h > 0.0)) {
    DECO_RAISE_AT(c->ctx, DECO_EVALUE, s->loc[DECO_KEY_H],
                  "h must be a positive number (got %.17g)", s->h);
    return settings_failed(c);
  }
  return CLI_OK;
}


static int settings(check_state *c) {
  c->methods = deco_stepper_types(&c->nmethods);
  if (c->nmethods > MAX_METHODS)
    c->nmethods = MAX_METHODS;
  deco_settings *s = &c->mf.settings;
  const cli_check_opts *o = c->o;
  c->h_source = o->has_h ? "option" : given(s, DECO_KEY_H) ? "model" : "default";
  if (o->method[0]) {
    memcpy(s->method, o->method, sizeof s->method);
    set_given(s, DECO_KEY_METHOD);
  }
  if (o->has_h) {
    s->h = o->h;
    set_given(s, DECO_KEY_H);
  }
  if (o->has_t_end) {
    s->t_end = o->t_end;
    set_given(s, DECO_KEY_T_END);
  }
  c->resolved = given(s, DECO_KEY_T_END);
  int rc = c->resolved ? (deco_settings_resolve(c->ctx, s) == DECO_OK ? CLI_OK : settings_failed(c))
                       : resolve_without_t_end(c);
  if (rc != CLI_OK)
    return rc;
  print_warnings(c);
  c->t_end = c->resolved ? s->t_end : 0.0;
  c->mtype = deco_stepper_type_lookup(s->method);
  c->h = c->resolved || given(s, DECO_KEY_H) ? s->h : NAN;
  /* The step run takes: h shortened so that an output interval (or the
   * span, when shorter) is a whole number of steps. */
  c->run_h = c->resolved ? deco_grid_step(fmin(s->dt_out, s->t_end), s->h) : NAN;
  c->limit = c->growth = NAN;
  if (o->plot && isnan(c->h))
    return cli_usage_error("--plot draws h times each pole at the step to check: %s has no h "
                           "and no t_end (give --step H)",
                           o->model);
  return CLI_OK;
}

static int assemble(check_state *c) {
  if (!(c->sys = deco_system_assemble(c->ctx, c->mf.model)) ||
      deco_env_check_impulses(c->ctx, c->mf.env, c->sys, 0.0) != DECO_OK) {
    cli_model_report(&c->mf, 1);
    return cli_exit_status(deco_ctx_status(c->ctx), c->running);
  }
  print_warnings(c);
  return CLI_OK;
}

static int open_outputs(check_state *c) {
  int rc = cli_outputs_create(&c->outs, c->ctx);
  if (rc == CLI_OK) {
    c->running = 1;
    deco_ctx_set_phase(c->ctx, DECO_PHASE_ANALYSIS);
  }
  return rc;
}

/* ---- The analysis ---- */

/* A multiple pole's first-order bound is huge (a Jordan block's eigenvalue
 * moves as eps^(1/k)), so tf(1/(s + 2)^2) would be "undetermined".  When no
 * matrix within 1e-8 ||A||_F of A has an eigenvalue on the imaginary axis,
 * A is on the side its computed poles are (deco_analysis_robustly_stable). */
static int robust_stability(check_state *c) {
  int robust = 0;
  int rc = deco_analysis_robustly_stable(c->ctx, c->sys, ROBUST_REL, &robust, &c->robust_tau);
  if (rc != DECO_OK || !robust)
    return rc;
  int unstable = 0;
  for (size_t i = 0; i < c->npoles; i++)
    unstable |= c->poles[i].re > 0.0;
  c->stability = unstable ? DECO_UNSTABLE : DECO_STABLE;
  c->robust = 1;
  return DECO_OK;
}

static int analyse_poles(check_state *c) {
  int rc;
  /* The error estimates share the poles' allocation (one free). */
  size_t room = (c->n > DECO_DENSE_MAX ? 2 * EXTREME_NEV + 2 : c->n) + 1;
  c->poles = deco_alloc(c->ctx, room, sizeof *c->poles + sizeof *c->err);
  if (!c->poles)
    return DECO_ENOMEM;
  c->err = (double *)(c->poles + room);
  if (c->n > DECO_DENSE_MAX) {
    rc = deco_analysis_poles_extreme_residuals(c->ctx, c->sys, EXTREME_NEV, c->poles, c->err,
                                               &c->npoles, &c->complete);
    if (rc != DECO_OK)
      return rc;
    c->extreme = 1;
    /* A residual is a backward error: no bound to decide by. */
    c->stability = deco_analysis_stability(c->poles, c->npoles);
  } else {
    rc = deco_analysis_poles_bounded(c->ctx, c->sys, c->poles, c->err, &c->anorm);
    if (rc != DECO_OK)
      return rc;
    c->dense = c->complete = 1;
    c->npoles = c->n;
    c->accurate = deco_analysis_poles_accurate(c->poles, c->err, c->npoles, c->anorm);
    c->stability = deco_analysis_stability_bounded(c->poles, c->err, c->npoles);
    if (c->stability == DECO_UNDETERMINED && (rc = robust_stability(c)) != DECO_OK)
      return rc;
  }
  for (int k = 0; k < c->nmethods; k++) {
    rc = deco_stepper_type_stable_step(c->ctx, c->methods[k], c->poles, c->npoles, &c->steps[k]);
    if (rc == DECO_EUNSUPPORTED)
      c->steps[k] = NAN;
    else if (rc != DECO_OK)
      return rc;
  }
  return DECO_OK;
}

/* Each mode v[k] replaced by the nearest of ref (n entries) not yet taken,
 * when within 1e-6 of the scale max(1, largest |ref|): a hidden mode is an
 * eigenvalue of A, found from a split-off block of the staircase, where a
 * multiple pole at 0 comes out at about sqrt(eps) from 0; the poles of A
 * (exact for 1-by-1 and modal blocks) are the same values, better. */
static void snap_modes(const deco_root *ref, size_t n, deco_root *v, int nv) {
  double scale = 1.0;
  for (size_t a = 0; a < n; a++)
    scale = fmax(scale, hypot(ref[a].re, ref[a].im));
  unsigned char taken[POLES_SNAP];
  size_t nt = n < POLES_SNAP ? n : POLES_SNAP;
  memset(taken, 0, sizeof taken);
  for (int k = 0; k < nv; k++) {
    size_t best = nt;
    double dist = 1e-6 * scale;
    for (size_t a = 0; a < nt; a++) {
      double d = hypot(ref[a].re - v[k].re, ref[a].im - v[k].im);
      if (!taken[a] && d <= dist) {
        dist = d;
        best = a;
      }
    }
    if (best < nt) {
      taken[best] = 1;
      v[k] = ref[best];
    }
  }
}

/* An ss block's own poles, transmission zeros and hidden modes, from its
 * matrices as written (deco_analysis_block_ss; above DECO_DENSE_MAX states
 * they are left out). */
static int analyse_ss_block(check_state *c, block_roots *br) {
  size_t n = (size_t)deco_model_block_nstates(c->mf.model, br->block);
  if (n > DECO_DENSE_MAX)
    return DECO_OK;
  size_t k = n + 1;
  br->z = deco_alloc(c->ctx, 2 * k, sizeof *br->z);
  br->p = deco_alloc(c->ctx, 2 * k, sizeof *br->p);
  if (!br->z || !br->p)
    return DECO_ENOMEM;
  br->hu = br->z + k;
  br->ho = br->p + k;
  br->np = (int)n;
  int rc = deco_analysis_block_ss(c->ctx, c->mf.model, br->block, br->p, br->z, &br->nz, br->hu,
                                  &br->nhu, br->ho, &br->nho);
  if (rc != DECO_OK)
    return rc;
  br->ss_done = 1;
  br->hidden_done = 1;
  snap_modes(br->p, (size_t)br->np, br->hu, br->nhu);
  snap_modes(br->p, (size_t)br->np, br->ho, br->nho);
  return DECO_OK;
}

static int analyse_blocks(check_state *c) {
  int nb = deco_model_nblocks(c->mf.model);
  c->blocks = deco_alloc(c->ctx, (size_t)nb + 1, sizeof *c->blocks);
  if (!c->blocks)
    return DECO_ENOMEM;
  for (int b = 0; b < nb; b++) {
    int kind = deco_model_block_kind(c->mf.model, b);
    if (kind != DECO_BLOCK_TF && kind != DECO_BLOCK_ZPK && kind != DECO_BLOCK_SS)
      continue;
    block_roots *br = &c->blocks[c->nblocks++];
    br->block = b;
    br->kind = kind;
    if (kind == DECO_BLOCK_SS) {
      int rc = analyse_ss_block(c, br);
      if (rc != DECO_OK)
        return rc;
      continue;
    }
    size_t k = (size_t)deco_model_block_nstates(c->mf.model, b) + 1;
    br->z = deco_alloc(c->ctx, 2 * k, sizeof *br->z);
    br->p = deco_alloc(c->ctx, 2 * k, sizeof *br->p);
    if (!br->z || !br->p)
      return DECO_ENOMEM;
    br->hu = br->z + k;
    br->ho = br->p + k;
    int rc = deco_analysis_block_roots(c->ctx, c->mf.model, b, br->z, &br->nz, br->p, &br->np);
    if (rc != DECO_OK)
      return rc;
    /* The hidden modes above the dense limit are not computed (the block's
     * poles still are, as roots). */
    if (k - 1 > DECO_DENSE_MAX)
      continue;
    rc = deco_analysis_block_hidden(c->ctx, c->mf.model, b, br->hu, &br->nhu, br->ho, &br->nho);
    if (rc != DECO_OK)
      return rc;
    br->hidden_done = 1;
    /* Shown as the block's own poles they are (the roots of its
     * denominator, computed alone, are the more accurate values). */
    snap_modes(br->p, (size_t)br->np, br->hu, br->nhu);
    snap_modes(br->p, (size_t)br->np, br->ho, br->nho);
  }
  return DECO_OK;
}

/* Each subsystem's own poles: the eigenvalues of its diagonal block of A
 * (in the renumbered system when a block is split). */
static int analyse_subsystems(check_state *c) {
  deco_partition *part = deco_partition_build(c->ctx, c->sys, 1);
  if (!part)
    return deco_ctx_status(c->ctx);
  deco_system *ps = deco_partition_system(c->ctx, part, c->sys);
  int rc = ps ? DECO_OK : deco_ctx_status(c->ctx);
  int nsub = deco_partition_nsub(part);
  size_t ns = nsub > 0 ? (size_t)nsub : 1;
  c->sub_name = deco_alloc(c->ctx, ns, sizeof *c->sub_name);
  c->sub_states = deco_alloc(c->ctx, ns, sizeof *c->sub_states);
  c->sub_poles = deco_alloc(c->ctx, ns, sizeof *c->sub_poles);
  if (rc == DECO_OK && (!c->sub_name || !c->sub_states || !c->sub_poles))
    rc = DECO_ENOMEM;
  if (rc == DECO_OK)
    c->nsub = nsub;
  deco_csr A = ps ? deco_system_A(ps) : (deco_csr){0};
  for (int i = 0; rc == DECO_OK && i < nsub; i++) {
    const char *name = deco_partition_sub_name(part, i);
    size_t len = strlen(name), first = deco_partition_sub_first(part, i);
    size_t cnt = deco_partition_sub_count(part, i);
    c->sub_name[i] = deco_alloc(c->ctx, len + 1, 1);
    if (!c->sub_name[i]) {
      rc = DECO_ENOMEM;
      break;
    }
    memcpy(c->sub_name[i], name, len + 1);
    c->sub_states[i] = cnt;
    if (cnt == 0 || cnt > DECO_DENSE_MAX)
      continue;
    double *a = deco_alloc(c->ctx, cnt * cnt, sizeof *a);
    c->sub_poles[i] = deco_alloc(c->ctx, cnt, sizeof **c->sub_poles);
    if (!a || !c->sub_poles[i]) {
      deco_free(a);
      rc = DECO_ENOMEM;
      break;
    }
    for (size_t r = 0; r < cnt; r++)
      for (size_t k = A.rowptr[first + r]; k < A.rowptr[first + r + 1]; k++) {
        size_t j = (size_t)A.col[k];
        if (j >= first && j < first + cnt)
          a[(j - first) * cnt + r] = A.val[k];
      }
    rc = deco_analysis_eig(c->ctx, (int)cnt, a, c->sub_poles[i]);
    deco_free(a);
  }
  deco_system_free(ps);
  deco_partition_free(part);
  return rc;
}

/* The method's largest stable step (from analyse_poles), and the growth of
 * one step at h lambda for each pole that limits a step: as
 * deco_stepper_type_stable_step takes them, not those at 0 or with re > tol
 * (their growth is the model's), those within tol of the axis on it. */
static int analyse_step(check_state *c) {
  if (!c->mtype || isnan(c->h))
    return DECO_OK;
  c->step_done = 1;
  for (int k = 0; k < c->nmethods; k++)
    if (c->methods[k] == c->mtype)
      c->limit = c->steps[k];
  if (c->npoles == 0)
    return DECO_OK;
  deco_root *z = deco_alloc(c->ctx, c->npoles, sizeof *z);
  double *g = deco_alloc(c->ctx, c->npoles, sizeof *g);
  int rc = z && g ? DECO_OK : DECO_ENOMEM;
  double tol = deco_analysis_axis_tol(c->poles, c->npoles);
  for (size_t i = 0; rc == DECO_OK && i < c->npoles; i++) {
    z[i].re = fabs(c->poles[i].re) <= tol ? 0.0 : c->h * c->poles[i].re;
    z[i].im = c->h * c->poles[i].im;
  }
  if (rc == DECO_OK)
    rc = deco_stepper_type_growth(c->ctx, c->mtype, z, c->npoles, g);
  for (size_t i = 0; rc == DECO_OK && i < c->npoles; i++) {
    const deco_root *p = &c->poles[i];
    if (!(hypot(p->re, p->im) > tol) || p->re > tol)
      continue;
    if (isnan(c->growth) || g[i] > c->growth) {
      c->growth = g[i];
      c->worst = i;
    }
    c->outside += g[i] > 1.0 + STEP_RTOL;
  }
  if (rc == DECO_EUNSUPPORTED) {
    deco_ctx_forget_error(c->ctx); /* the verdict is "unknown" */
    rc = DECO_OK;
  }
  deco_free(z);
  deco_free(g);
  return rc;
}

/* The hidden modes of the whole system and its input-output poles (dense
 * up to DECO_DENSE_MAX states; above, hidden_skip says so). */
static int analyse_hidden(check_state *c) {
  if (c->n > DECO_DENSE_MAX) {
    snprintf(c->hidden_skip, sizeof c->hidden_skip, "not computed: %zu states > %d", c->n,
             DECO_DENSE_MAX);
    return DECO_OK;
  }
  size_t k = c->n + 1;
  if (!(c->unc = deco_alloc(c->ctx, 4 * k, sizeof *c->unc)))
    return DECO_ENOMEM;
  c->unobs = c->unc + k;
  c->minpoles = c->unobs + k;
  c->tzeros = c->minpoles + k;
  int rc = deco_analysis_hidden(c->ctx, c->sys, c->unc, &c->nunc, c->unobs, &c->nunobs,
                                c->minpoles, &c->nmin, c->tzeros, &c->ntz);
  if (rc != DECO_OK)
    return rc;
  c->hidden_done = 1;
  snap_modes(c->poles, c->npoles, c->unc, c->nunc);
  snap_modes(c->poles, c->npoles, c->unobs, c->nunobs);
  c->stability_io = deco_analysis_stability(c->minpoles, (size_t)c->nmin);
  return DECO_OK;
}

/* A pair whose output is a structural zero: its steady state is 0 for that
 * reason, and the percentages of it are not defined (what
 * deco_analysis_step_info_pairs computed from a gain of a few ulps, when
 * the round-off bound did not catch it, is replaced). */
static void structural_steps(check_state *c) {
  static const char *const pct = "the steady state is 0: a percentage of it is not defined";
  static const char *const pk = "the steady state is 0: the peak is taken on the side of the "
                                "steady state, which 0 does not have";
  for (int i = 0; c->pinfo && i < c->p; i++) {
    if (!c->dc_why[(size_t)i * DECO_DC_WHY_LEN])
      continue;
    for (int j = 0; j < c->m; j++) {
      deco_step_info *s = &c->pinfo[(size_t)i * c->m + j];
      if (!s->available)
        continue;
      s->steady_state = 0.0;
      s->rise_time = s->settling_time = s->overshoot_pct = s->peak = s->peak_time = NAN;
      s->steady_state_note = c->dc_why + (size_t)i * DECO_DC_WHY_LEN;
      s->rise_time_note = s->settling_time_note = s->overshoot_pct_note = pct;
      s->peak_note = pk;
      s->rise_text[0] = s->settling_text[0] = '\0';
    }
  }
}

static int analyse(check_state *c) {
  c->n = deco_system_nstates(c->sys);
  c->p = deco_system_noutputs(c->sys);
  c->m = deco_system_ninputs(c->sys);
  size_t pm = (size_t)c->p * (size_t)c->m + 1;
  int rc = analyse_poles(c);
  if (rc == DECO_OK)
    rc = analyse_step(c);
  if (rc == DECO_OK)
    rc = analyse_blocks(c);
  if (rc == DECO_OK)
    rc = analyse_subsystems(c);
  if (rc == DECO_OK)
    rc = analyse_hidden(c);
  if (rc == DECO_OK && c->t_end > 0.0) {
    /* The delays' step errors, once for the text and the JSON. */
    c->derr = deco_alloc(c->ctx, (size_t)deco_model_nblocks(c->mf.model) + 1, sizeof *c->derr);
    if (c->derr)
      cli_delay_errors(c->ctx, c->mf.model, c->t_end, c->derr);
    else
      rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK) {
    c->G = deco_alloc(c->ctx, pm, sizeof *c->G);
    c->note = deco_alloc(c->ctx, pm, sizeof *c->note);
    c->dc_why = deco_alloc(c->ctx, (size_t)c->p * DECO_DC_WHY_LEN + 1, 1);
    rc = c->G && c->note && c->dc_why ? deco_analysis_dc_gain(c->ctx, c->sys, c->G, c->note)
                                      : DECO_ENOMEM;
  }
  if (rc == DECO_OK)
    rc = deco_analysis_dc_structural(c->ctx, c->mf.model, c->sys, c->G, c->note, c->dc_why);
  if (rc == DECO_OK && c->t_end > 0.0) {
    c->pinfo = deco_alloc(c->ctx, pm, sizeof *c->pinfo);
    rc = c->pinfo ? deco_analysis_step_info_pairs(c->ctx, c->sys, c->t_end, c->pinfo)
                  : DECO_ENOMEM;
    structural_steps(c);
  }
  /* The figure draws the responses to the model's own signals, and marks
   * their metrics: those of each output as driven by them. */
  if (rc == DECO_OK && c->t_end > 0.0 && c->plot_out) {
    c->info = deco_alloc(c->ctx, (size_t)c->p + 1, sizeof *c->info);
    rc = c->info ? deco_analysis_step_info(c->ctx, c->sys, c->mf.env, c->t_end, c->info)
                 : DECO_ENOMEM;
  }
  if (rc != DECO_OK)
    return report(c, 0);
  print_warnings(c);
  return CLI_OK;
}

/* The note of output i: the strongest over its inputs. */
int check_output_note(const check_state *c, int i) {
  int best = DECO_DC_OK;
  for (int j = 0; j < c->m; j++)
    if (c->note[(size_t)i * c->m + j] > best)
      best = c->note[(size_t)i * c->m + j];
  return best;
}

const char *check_output_note_text(const check_state *c, int i) {
  int note = check_output_note(c, i);
  if (note == DECO_DC_STRUCTURAL && c->dc_why[(size_t)i * DECO_DC_WHY_LEN])
    return c->dc_why + (size_t)i * DECO_DC_WHY_LEN;
  return deco_analysis_dc_note_text(note);
}

const deco_step_info *check_pair_info(const check_state *c, int i, int j) {
  return c->pinfo ? &c->pinfo[(size_t)i * c->m + j] : NULL;
}

/* ---- The figure (--plot) ---- */

/* The exact responses of the outputs to the model's inputs over [0, t_end]
 * (those of the step information when the inputs are steps), on a grid of
 * *nt times into *ts, output i's values at (*ys)[i * nt ...]; *nt 0 and
 * *why when there are none. */
static int sample_responses(check_state *c, double **ts, double **ys, size_t *nt,
                            const char **why) {
  *ts = *ys = NULL;
  *nt = 0;
  *why = NULL;
  if (!(c->t_end > 0.0)) {
    *why = "no t_end: no step responses (give --t-end T, or t_end in the simulate line)";
    return DECO_OK;
  }
  size_t dim = c->n + (size_t)deco_env_exo_dim(c->mf.env), p = (size_t)c->p;
  if (dim > DECO_DENSE_MAX) {
    *why = "above 2000 states (model and inputs): no exact responses";
    return DECO_OK;
  }
  if (p == 0)
    return DECO_OK;
  double max_im = 0.0;
  for (size_t i = 0; i < c->npoles; i++)
    max_im = fmax(max_im, fabs(c->poles[i].im));
  double nint = ceil(64.0 * c->t_end * max_im / 6.28318530717958647692);
  double cap =
      fmin(FIG_SAMPLES_MAX, fmax(FIG_SAMPLES_MIN, FIG_WORK / ((double)dim * (double)dim + 1.0)));
  nint = fmin(cap, fmax(FIG_SAMPLES_MIN, nint));
  double dt = c->t_end / nint;
  size_t count = deco_grid_count(c->t_end, dt);
  double *Y = deco_alloc(c->ctx, count * p, sizeof *Y);
  *ts = deco_alloc(c->ctx, count, sizeof **ts);
  *ys = deco_alloc(c->ctx, count * p, sizeof **ys);
  int rc = Y && *ts && *ys ? DECO_OK : DECO_ENOMEM;
  if (rc == DECO_OK)
    rc = deco_exact_reference(c->ctx, c->sys, c->mf.env, c->t_end, dt, Y, NULL);
  for (size_t k = 0; rc == DECO_OK && k < count; k++) {
    (*ts)[k] = deco_grid_time(k, count, c->t_end, dt);
    for (size_t i = 0; i < p; i++)
      (*ys)[i * count + k] = Y[k * p + i];
  }
  deco_free(Y);
  if (rc == DECO_OK)
    *nt = count;
  return rc;
}

static int draw_figure(check_state *c) {
  if (!c->plot_out)
    return CLI_OK;
  deco_ctx_set_phase(c->ctx, DECO_PHASE_WRITING);
  double *t = NULL, *y = NULL;
  size_t nt = 0;
  const char *why = NULL;
  int rc = sample_responses(c, &t, &y, &nt, &why);
  deco_checkfig_output *outs = NULL;
  if (rc == DECO_OK && !(outs = deco_alloc(c->ctx, (size_t)c->p + 1, sizeof *outs)))
    rc = DECO_ENOMEM;
  if (rc == DECO_OK) {
    for (int i = 0; i < c->p; i++) {
      outs[i].name = deco_system_output_name(c->sys, i);
      outs[i].unit = deco_system_output_unit(c->sys, i);
      outs[i].y = nt ? y + (size_t)i * nt : NULL;
      outs[i].info = c->info ? &c->info[i] : NULL;
    }
    char title[512];
    snprintf(title, sizeof title,
             "%s: the exact step responses, and the poles over the stability "
             "regions",
             c->o->model);
    deco_checkfig f = {
        title,
        c->t_end,
        nt,
        t,
        c->p,
        outs,
        why,
        c->mtype,
        c->h,
        c->poles,
        c->npoles,
        c->extreme ? "the extreme poles only (largest magnitude and rightmost, by ARPACK)" : NULL};
    rc = deco_checkfig_write(c->ctx, &f, c->plot_out);
  }
  deco_free(t);
  deco_free(y);
  deco_free(outs);
  if (rc != DECO_OK)
    return report(c, 0);
  print_warnings(c);
  return CLI_OK;
}

static int present(check_state *c) {
  FILE *out = deco_outfile_is_stdout(c->json_out) ? stderr : stdout;
  if (!c->o->quiet)
    check_print_text(out, c);
  int rc = draw_figure(c);
  return rc == CLI_OK ? check_write_json(c) : rc;
}

static void cleanup(check_state *c) {
  cli_outputs_free(&c->outs);
  for (int k = 0; c->blocks && k < c->nblocks; k++) {
    deco_free(c->blocks[k].z);
    deco_free(c->blocks[k].p);
  }
  deco_free(c->blocks);
  for (int i = 0; i < c->nsub; i++) {
    deco_free(c->sub_name[i]);
    deco_free(c->sub_poles[i]);
  }
  deco_free(c->sub_name);
  deco_free(c->sub_states);
  deco_free(c->sub_poles);
  deco_free(c->poles);
  deco_free(c->G);
  deco_free(c->note);
  deco_free(c->info);
  deco_free(c->pinfo);
  deco_free(c->dc_why);
  deco_free(c->unc);
  deco_free(c->derr);
  deco_system_free(c->sys);
  cli_model_clear(&c->mf);
  deco_ctx_free(c->ctx);
}

int cli_check(int argc, char **argv) {
  cli_check_opts o;
  int rc = cli_parse_check(argc, argv, &o);
  if (rc != CLI_CONTINUE)
    return rc;
  check_state c;
  memset(&c, 0, sizeof c);
  c.o = &o;
  if (!(c.ctx = deco_ctx_alloc())) {
    fputs("decosim: error: out of memory\n", stderr);
    return CLI_FAILED;
  }
  deco_ctx_watch(c.ctx, cli_watch());
  int (*const stages[])(check_state *) = {plan_outputs, read_model,   load,    settings,
                                          assemble,     open_outputs, analyse, present};
  rc = CLI_OK;
  for (size_t i = 0; rc == CLI_OK && i < sizeof stages / sizeof *stages; i++) {
    rc = stages[i](&c);
    if (rc == CLI_OK && cli_signal_caught())
      rc = CLI_INTERRUPT;
  }
  cleanup(&c);
  return rc;
}
