/* `decosim check`'s human tables: the poles and stability, the blocks'
 * zeros, poles and hidden modes, the dead times, the largest stable steps,
 * the step checked, the DC gains and the step information, each with the
 * reasons for what it leaves out.  The analysis they print is check.c's. */
#include "check.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/integrate.h"

static void fmt(char *buf, size_t size, double v) {
  if (isfinite(v))
    snprintf(buf, size, "%.6g", v);
  else
    snprintf(buf, size, "-");
}

/* "a", "a + bj" or "a +- bj" for a conjugate pair (im > 0). */
static void fmt_root(char *buf, size_t size, deco_root r, int pair) {
  if (r.im == 0.0)
    snprintf(buf, size, "%.6g", r.re);
  else if (pair)
    snprintf(buf, size, "%.6g +- %.6gj", r.re, fabs(r.im));
  else
    snprintf(buf, size, "%.6g %c %.6gj", r.re, r.im < 0 ? '-' : '+', fabs(r.im));
}

/* Roots as a list: pairs once, repeated roots with their multiplicity. */
static void print_roots(FILE *out, const deco_root *r, size_t n, size_t limit, const char *sep) {
  double tol = 1e-9 * (1.0 + sqrt(deco_analysis_axis_tol(r, n) / DECO_AXIS_RTOL));
  size_t shown = 0;
  for (size_t a = 0; a < n; a++) {
    if (r[a].im < 0.0)
      continue;
    int mult = 0, dup = 0;
    for (size_t b = 0; b < n; b++)
      if (fabs(r[b].re - r[a].re) <= tol && fabs(r[b].im - r[a].im) <= tol) {
        if (b < a)
          dup = 1;
        mult++;
      }
    if (dup)
      continue;
    if (shown == limit) {
      fprintf(out, "%s... (more in --json)", sep);
      return;
    }
    char buf[96];
    fmt_root(buf, sizeof buf, r[a], r[a].im > 0.0);
    fprintf(out, "%s%s", shown ? sep : "", buf);
    if (mult > 1)
      fprintf(out, " (x%d)", mult);
    shown++;
  }
  if (!shown)
    fputs("none", out);
}

/* Which dense poles are known only loosely, in words (nothing when all are
 * accurate). */
static void print_accuracy(FILE *out, const check_state *c) {
  if (!c->dense || c->accurate)
    return;
  size_t loose = 0;
  double worst = 0.0;
  for (size_t i = 0; i < c->npoles; i++)
    if (!deco_analysis_poles_accurate(&c->poles[i], &c->err[i], 1, c->anorm)) {
      loose++;
      worst = isnan(c->err[i]) || c->err[i] > worst ? c->err[i] : worst;
    }
  fprintf(out,
          "accuracy   %zu of the %zu poles are not accurate: their error bounds exceed 1e-6 of "
          "their size (the largest %.2g); \"bound\" in --json gives each\n",
          loose, c->npoles, worst);
}

/* The hidden modes of the whole system and its minimal order. */
static void print_hidden(FILE *out, const check_state *c) {
  if (!c->hidden_done) {
    if (c->hidden_skip[0])
      fprintf(out, "hidden     %s\n", c->hidden_skip);
    return;
  }
  if (c->m > 0 && c->p > 0) {
    fputs("zeros      ", out);
    print_roots(out, c->tzeros, (size_t)c->ntz, POLES_SHOWN, ", ");
    fputs(" (transmission zeros, inputs to outputs)\n", out);
  }
  if (c->nmin == (int)c->n) {
    fputs("hidden     none (the realisation is minimal)\n", out);
    return;
  }
  fputs("hidden     not controllable: ", out);
  print_roots(out, c->unc, (size_t)c->nunc, POLES_SHOWN, ", ");
  fputs("\n           not observable: ", out);
  print_roots(out, c->unobs, (size_t)c->nunobs, POLES_SHOWN, ", ");
  fprintf(out, "\nminimal    %d of %zu states; input-output poles ", c->nmin, c->n);
  print_roots(out, c->minpoles, (size_t)c->nmin, POLES_SHOWN, ", ");
  fputc('\n', out);
}

static void print_poles(FILE *out, const check_state *c) {
  fprintf(out, "model      %s\n", c->o->model);
  cli_print_sets(out, &c->o->sets);
  fprintf(out, "states     %zu\n", c->n);
  if (c->extreme) {
    if (c->npoles)
      fprintf(out, "stability  %s (from the rightmost poles found)\n",
              deco_analysis_stability_name(c->stability));
    else
      fputs("stability  unknown (no extreme pole converged)\n", out);
    fprintf(out, "poles      (extreme, by ARPACK: %zu of %zu%s)\n           ", c->npoles, c->n,
            c->complete ? "" : "; not fully converged, accurate to a few digits");
  } else if (c->stability == DECO_UNDETERMINED) {
    fputs("stability  undetermined (a pole's error bound does not tell on which side of the "
          "imaginary axis it lies)\npoles      ",
          out);
  } else if (c->hidden_done && c->nmin < (int)c->n && c->stability_io != c->stability) {
    /* Hidden modes that change the verdict: both stabilities. */
    fprintf(out, "stability  %s (internal); input-output %s\n",
            deco_analysis_stability_name(c->stability),
            deco_analysis_stability_name(c->stability_io));
    fputs("poles      ", out);
  } else if (c->robust) {
    fprintf(out,
            "stability  %s (the poles' own bounds do not decide it; every matrix within %.2g of "
            "A, 1e-8 ||A||_F, is %s: Byers' test)\n",
            deco_analysis_stability_name(c->stability), c->robust_tau,
            deco_analysis_stability_name(c->stability));
    fputs("poles      ", out);
  } else {
    fprintf(out, "stability  %s\n", deco_analysis_stability_name(c->stability));
    fputs("poles      ", out);
  }
  print_roots(out, c->poles, c->npoles, POLES_SHOWN, "\n           ");
  fputc('\n', out);
  print_accuracy(out, c);
  print_hidden(out, c);
}

/* The text of block b's tf(...) call as written, with minreal( ) around
 * its first argument ("tf(minreal(L / (1 + L)), in = r)"), white space
 * runs as one space; "" when it is not found (the statement is read from
 * the block's declaration on). */
void check_minreal_text(const check_state *c, int b, char *buf, size_t size) {
  buf[0] = '\0';
  deco_loc loc = deco_model_block_loc(c->mf.model, b);
  const char *s = c->mf.buf, *end = s ? s + c->mf.len : NULL;
  for (int line = 1; s && s < end && line < loc.line; s++)
    line += *s == '\n';
  const char *call = NULL;
  for (const char *q = s; q && q + 3 <= end; q++)
    if (q[0] == 't' && q[1] == 'f' && q[2] == '(' && (q == c->mf.buf || !isalnum(q[-1]))) {
      call = q + 3;
      break;
    }
  if (!call)
    return;
  size_t n = (size_t)snprintf(buf, size, "tf(minreal(");
  int depth = 0, space = 0, closed = 0;
  for (const char *q = call; q < end && n + 4 < size; q++) {
    char ch = *q;
    if (ch == '#') { /* a comment to the end of its line */
      while (q < end && *q != '\n')
        q++;
      ch = ' ';
    }
    if (ch == '(' || ch == '[')
      depth++;
    else if ((ch == ')' || ch == ']') && depth > 0)
      depth--;
    else if (depth == 0 && (ch == ',' || ch == ')') && !closed) {
      while (n > 0 && buf[n - 1] == ' ')
        n--;
      buf[n++] = ')';
      closed = 1;
    }
    if (ch == ')' && depth == 0 && closed && (q[0] == ')')) {
      buf[n++] = ')';
      buf[n] = '\0';
      return;
    }
    if (ch == ' ' || ch == '\t' || ch == '\n' || ch == '\r') {
      space = 1;
      continue;
    }
    if (space && n > 0 && buf[n - 1] != '(')
      buf[n++] = ' ';
    space = 0;
    buf[n++] = ch;
  }
  buf[0] = '\0'; /* not closed: not shown */
}

/* The note under the blocks for each tf or zpk block whose own realisation
 * hides modes. */
static void print_block_notes(FILE *out, const check_state *c) {
  for (int k = 0; k < c->nblocks; k++) {
    const block_roots *b = &c->blocks[k];
    if (!b->hidden_done || (b->nhu == 0 && b->nho == 0))
      continue;
    const char *name = deco_model_block_name(c->mf.model, b->block);
    fprintf(out, "  block %s: ", name);
    if (b->kind == DECO_BLOCK_SS) {
      if (b->nhu > 0) {
        fprintf(out, "mode%s ", b->nhu > 1 ? "s" : "");
        print_roots(out, b->hu, (size_t)b->nhu, POLES_SHOWN, ", ");
        fprintf(out, " %s not controllable%s", b->nhu > 1 ? "are" : "is", b->nho ? ", " : "");
      }
      if (b->nho > 0) {
        fprintf(out, "mode%s ", b->nho > 1 ? "s" : "");
        print_roots(out, b->ho, (size_t)b->nho, POLES_SHOWN, ", ");
        fprintf(out, " %s not observable", b->nho > 1 ? "are" : "is");
      }
      fprintf(out, "; ss(minreal(%s), in = ...) is its minimal realisation\n", name);
      continue;
    }
    fprintf(out, "mode%s ", b->nho > 1 ? "s" : "");
    print_roots(out, b->ho, (size_t)b->nho, POLES_SHOWN, ", ");
    fprintf(out, " %s not observable", b->nho > 1 ? "are" : "is");
    char text[512];
    if (b->kind == DECO_BLOCK_TF)
      check_minreal_text(c, b->block, text, sizeof text);
    else
      text[0] = '\0';
    if (text[0])
      fprintf(out, "; write %s\n", text);
    else if (b->kind == DECO_BLOCK_TF)
      fputs("; write its transfer function as tf(minreal(...), ...)\n", out);
    else
      fputs("; leave the cancelling zero-pole pairs out of the zpk block\n", out);
  }
}

static void print_blocks(FILE *out, const check_state *c) {
  if (!c->nblocks)
    return;
  fputs("\nblock zeros and poles\n", out);
  for (int k = 0; k < c->nblocks; k++) {
    const block_roots *b = &c->blocks[k];
    fprintf(out, "  %s\n", deco_model_block_name(c->mf.model, b->block));
    if (b->kind == DECO_BLOCK_SS && !b->ss_done) {
      fputs("    (ss, above the dense limit: its states are among the system's poles above)\n",
            out);
      continue;
    }
    fputs(b->kind == DECO_BLOCK_SS ? "    transmission zeros  " : "    zeros  ", out);
    print_roots(out, b->z, (size_t)b->nz, POLES_SHOWN, ", ");
    fputs("\n    poles  ", out);
    print_roots(out, b->p, (size_t)b->np, POLES_SHOWN, ", ");
    if (b->hidden_done && b->kind == DECO_BLOCK_SS && b->nhu > 0) {
      fputs("\n    uncontrollable  ", out);
      print_roots(out, b->hu, (size_t)b->nhu, POLES_SHOWN, ", ");
    }
    if (b->hidden_done && b->kind == DECO_BLOCK_SS && b->nho > 0) {
      fputs("\n    unobservable  ", out);
      print_roots(out, b->ho, (size_t)b->nho, POLES_SHOWN, ", ");
    }
    if (b->hidden_done && b->kind != DECO_BLOCK_SS && b->nho + b->nhu > 0) {
      fputs("\n    hidden ", out);
      print_roots(out, b->ho, (size_t)b->nho, POLES_SHOWN, ", ");
      fputs(" (not observable in its own realisation)", out);
    }
    fputc('\n', out);
  }
  print_block_notes(out, c);
}

static void print_steps(FILE *out, const check_state *c) {
  if (c->extreme && !c->npoles)
    return;
  fputs(c->extreme ? "\nlargest stable step (estimated from the extreme poles)\n"
                   : "\nlargest stable step\n",
        out);
  for (int k = 0; k < c->nmethods; k++) {
    double h = c->steps[k];
    const char *name = deco_stepper_type_name(c->methods[k]);
    if (isnan(h))
      fprintf(out, "  %-15s unknown\n", name);
    else if (isinf(h))
      fprintf(out, "  %-15s no limit\n", name);
    else if (h == 0.0)
      fprintf(out, "  %-15s 0 (no positive step is stable)\n", name);
    else
      fprintf(out, "  %-15s %.6g s\n", name, h);
  }
}

/* 1 when h is within the method's largest stable step, 0 when not, -1 when
 * that is not known (no poles found, a region not known). */
int check_step_verdict(const check_state *c, double h) {
  if (!c->step_done || isnan(c->limit) || isnan(h) || (c->extreme && !c->npoles))
    return -1;
  return h <= c->limit * (1.0 + STEP_RTOL);
}

/* What qualifies the verdict, in words ("" when nothing does). */
void check_step_note(const check_state *c, char *buf, size_t size) {
  size_t n = 0;
  buf[0] = '\0';
  if (c->extreme && n < size)
    n += (size_t)snprintf(buf + n, size - n, "estimated from the extreme poles");
  if (c->stability == DECO_UNSTABLE && n < size)
    n += (size_t)snprintf(buf + n, size - n,
                          "%sthe poles in the right half plane grow at any step: the model "
                          "is unstable",
                          n ? "; " : "");
  if ((deco_stepper_type_flags(c->mtype) & DECO_STEPPER_ADAPTIVE) && n < size)
    snprintf(buf + n, size - n,
             "%s%s adapts its step from h: this is its tableau at the fixed step h "
             "(run --fixed-step)",
             n ? "; " : "", deco_stepper_type_name(c->mtype));
}

/* The limit after a verdict: "largest stable step 0.367149 s". */
static void fmt_limit(char *buf, size_t size, double limit) {
  if (isinf(limit))
    snprintf(buf, size, "no step limit");
  else if (limit == 0.0)
    snprintf(buf, size, "no positive step is stable");
  else
    snprintf(buf, size, "largest stable step %.6g s", limit);
}

static void print_step_check(FILE *out, const check_state *c) {
  const char *name = c->mf.settings.method;
  fputs("\nstep       ", out);
  if (!c->mtype) {
    fputs("method auto: run chooses the method and its step for the target accuracy; no step "
          "to check\n",
          out);
    return;
  }
  if (isnan(c->h)) {
    fprintf(out, "%s: no step to check (no h and no t_end: give --step H or --t-end T)\n", name);
    return;
  }
  static const char *const src[][2] = {
      {"option", "--step"}, {"model", "simulate line"}, {"default", "the default: dt_out"}};
  const char *from = "";
  for (size_t k = 0; k < sizeof src / sizeof *src; k++)
    if (strcmp(c->h_source, src[k][0]) == 0)
      from = src[k][1];
  fprintf(out, "%s at h = %.6g s (%s): ", name, c->h, from);
  int v = check_step_verdict(c, c->h);
  char lim[96], note[512];
  fmt_limit(lim, sizeof lim, c->limit);
  if (v < 0) {
    fprintf(out, "unknown (%s)\n",
            c->extreme && !c->npoles ? "no extreme pole converged"
                                     : "the method's stability region is not known");
    return;
  }
  if (v) {
    fprintf(out, "stable (%s)\n", lim);
  } else {
    char root[96];
    fmt_root(root, sizeof root, c->poles[c->worst], 0);
    fprintf(out, "unstable: h*lambda of pole %s lies outside %s's region\n", root, name);
    fprintf(out, "           (growth %.4g a step; %zu of the %zu poles outside); ", c->growth,
            c->outside, c->npoles);
    if (c->limit == 0.0)
      fputs("no positive step is stable\n", out);
    else
      fprintf(out, "the largest stable step is %.6g s\n", c->limit);
  }
  check_step_note(c, note, sizeof note);
  if (note[0])
    fprintf(out, "           (%s)\n", note);
  if (isfinite(c->run_h) && fabs(c->run_h - c->h) > 1e-12 * c->h)
    fprintf(out,
            "           run takes h = %.6g s (a whole number of steps in dt_out = %.6g s): "
            "%s\n",
            c->run_h, fmin(c->mf.settings.dt_out, c->mf.settings.t_end),
            check_step_verdict(c, c->run_h) ? "stable" : "unstable");
}

/* Output i as the tables name it: "y", or "y [rad]" with its unit (a unit
 * may be UTF-8: "°C", "µm"). */
static const char *output_label(const check_state *c, int i, char *buf, size_t size) {
  const char *name = deco_system_output_name(c->sys, i), *unit = deco_system_output_unit(c->sys, i);
  if (!unit || !unit[0])
    return name;
  snprintf(buf, size, "%s [%s]", name, unit);
  return buf;
}

/* The display width of the widest output label, at least head's. */
static size_t name_width(const check_state *c, const char *head) {
  size_t w = cli_text_width(head);
  for (int i = 0; i < c->p; i++) {
    char buf[600];
    size_t wi = cli_text_width(output_label(c, i, buf, sizeof buf));
    if (wi > w)
      w = wi;
  }
  return w;
}

static size_t input_width(const check_state *c, const char *head) {
  size_t w = cli_text_width(head);
  for (int j = 0; j < c->m; j++)
    if (cli_text_width(deco_system_input_name(c->sys, j)) > w)
      w = cli_text_width(deco_system_input_name(c->sys, j));
  return w;
}

/* Two spaces, then s right-aligned in width columns of display. */
static void cell(FILE *out, const char *s, size_t width) {
  fputs("  ", out);
  cli_text_pad(out, s, width, 1);
}

static void print_gains(FILE *out, const check_state *c) {
  if (c->p == 0 || c->m == 0)
    return;
  size_t w = name_width(c, "DC gain");
  fputc('\n', out);
  cli_text_pad(out, "DC gain", w, 0);
  for (int j = 0; j < c->m; j++)
    cell(out, deco_system_input_name(c->sys, j), 12);
  fputc('\n', out);
  for (int i = 0; i < c->p; i++) {
    char label[600];
    cli_text_pad(out, output_label(c, i, label, sizeof label), w, 0);
    for (int j = 0; j < c->m; j++) {
      char buf[32];
      fmt(buf, sizeof buf, c->G[(size_t)i * c->m + j]);
      cell(out, buf, 12);
    }
    const char *t = check_output_note_text(c, i);
    fprintf(out, t ? "  (%s)\n" : "\n", t);
  }
}

/* The reasons below the step table for one pair: one line per reason, the
 * fields sharing it named together.  who is "e" or "e from r". */
static void print_reasons(FILE *out, const deco_step_info *s, const char *who) {
  static const char *const field[] = {"steady state", "rise time", "settling time",
                                      "overshoot", "peak"};
  for (int f = DECO_SI_STEADY_STATE; f <= DECO_SI_PEAK; f++) {
    const char *n = deco_step_info_note(s, f);
    /* A reason an earlier field has was printed with that field. */
    int said = 0;
    for (int g = DECO_SI_STEADY_STATE; g < f && n && !said; g++) {
      const char *m = deco_step_info_note(s, g);
      said = m && strcmp(m, n) == 0;
    }
    if (!n || said)
      continue;
    char names[96] = "";
    size_t len = 0;
    for (int g = f; g <= DECO_SI_PEAK; g++) {
      const char *m = deco_step_info_note(s, g);
      if (m && strcmp(m, n) == 0)
        len += (size_t)snprintf(names + len, sizeof names - len, "%s%s", len ? ", " : "",
                                field[g]);
    }
    fprintf(out, "  %s %s: %s\n", who, names, n);
  }
}

/* The step table: a row per output, or with several inputs a row per
 * input-output pair (an input column), each a unit step on that input
 * alone; the reason for every "-" below it. */
static void print_step_info(FILE *out, const check_state *c) {
  if (c->p == 0)
    return;
  if (!c->pinfo) {
    fputs("\nstep response: no t_end (give --t-end or simulate t_end = ...)\n", out);
    return;
  }
  if (c->m == 0) {
    fputs("\nstep response: the model has no inputs\n", out);
    return;
  }
  static const char *const head[6] = {"steady state", "rise time", "settling time",
                                      "overshoot %",  "peak",      "peak time"};
  size_t w = name_width(c, "output"), wi = c->m > 1 ? input_width(c, "input") : 0;
  fprintf(out, "\nstep response over [0, %.6g] s%s\n", c->t_end,
          c->m > 1 ? " (a unit step on each input alone)" : " (a unit step on the input)");
  cli_text_pad(out, "output", w, 0);
  if (wi) {
    fputs("  ", out);
    cli_text_pad(out, "input", wi, 0);
  }
  for (int k = 0; k < 6; k++)
    cell(out, head[k], 13);
  fputc('\n', out);
  for (int i = 0; i < c->p; i++)
    for (int j = 0; j < c->m; j++) {
      const deco_step_info *s = check_pair_info(c, i, j);
      char label[600];
      cli_text_pad(out, output_label(c, i, label, sizeof label), w, 0);
      if (wi) {
        fputs("  ", out);
        cli_text_pad(out, deco_system_input_name(c->sys, j), wi, 0);
      }
      if (!s->available) {
        fprintf(out, "  (%s)\n", s->why ? s->why : "not available");
        continue;
      }
      double v[6] = {s->steady_state,  s->rise_time, s->settling_time,
                     s->overshoot_pct, s->peak,      s->peak_time};
      for (int k = 0; k < 6; k++) {
        char buf[32];
        fmt(buf, sizeof buf, v[k]);
        cell(out, buf, 13);
      }
      fputc('\n', out);
    }
  for (int i = 0; i < c->p; i++)
    for (int j = 0; j < c->m; j++) {
      const deco_step_info *s = check_pair_info(c, i, j);
      if (!s->available)
        continue;
      char who[600];
      if (c->m > 1)
        snprintf(who, sizeof who, "%s from %s", deco_system_output_name(c->sys, i),
                 deco_system_input_name(c->sys, j));
      else
        snprintf(who, sizeof who, "%s", deco_system_output_name(c->sys, i));
      print_reasons(out, s, who);
    }
}

void check_print_text(FILE *out, const check_state *c) {
  print_poles(out, c);
  print_blocks(out, c);
  if (c->derr)
    cli_print_check_delays(out, c->mf.model, c->t_end, c->derr);
  print_steps(out, c);
  print_step_check(out, c);
  print_gains(out, c);
  print_step_info(out, c);
}
