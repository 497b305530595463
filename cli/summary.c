/* The human summary of a run: what was run (every value used, DESIGN section
 * 3), then one row per output with its value at t_end, the exact value and
 * the errors.  Values are %.15g, so that a run can be compared with the exact
 * value to the last digits that matter (the theme of the tool); errors are
 * %.3g, as more digits of an error say nothing.  Settings are %.10g.  A null
 * (no reference, or not finite) is "-". */
#include "cli.h"

#include <math.h>
#include <string.h>

#include "decosim/integrate.h"

#define NUM_MAX 32
#define NCOLS 9

const char *cli_reference_name(int ref) {
  switch (ref) {
  case DECO_REF_EXACT: return "exact";
  case DECO_REF_ESTIMATE: return "estimate";
  case DECO_REF_NONE: return "none";
  default: return "none";
  }
}

static void fmt_digits(char *buf, double v, int digits) {
  if (isfinite(v)) snprintf(buf, NUM_MAX, "%.*g", digits, v);
  else snprintf(buf, NUM_MAX, "-");
}

static void fmt_num(char *buf, double v) { fmt_digits(buf, v, 10); }

static int is_adaptive(const deco_settings *s) {
  const deco_stepper_type *t = deco_stepper_type_lookup(s->method);
  return t && (deco_stepper_type_flags(t) & DECO_STEPPER_ADAPTIVE) && !s->fixed_step;
}

static void print_header(FILE *out, const char *model, const cli_sets *sets,
                         const deco_settings *s, const deco_result *r) {
  char a[NUM_MAX], b[NUM_MAX];
  fprintf(out, "model      %s\n", model);
  cli_print_sets(out, sets);
  fprintf(out, "method     %s\n", deco_result_method(r));
  fmt_num(a, deco_result_h(r));
  fmt_num(b, s->h);
  if (deco_result_h_adjusted(r))
    fprintf(out, "h          %s (h adjusted from %s so that dt_out is a multiple)\n", a, b);
  else if (is_adaptive(s))
    fprintf(out, "h          %s (the first step; rtol %g, atol %g)\n", a, s->rtol, s->atol);
  else
    fprintf(out, "h          %s\n", a);
  fmt_num(a, s->t_end);
  fprintf(out, "t_end      %s\n", a);
  fmt_num(a, s->dt_out);
  fprintf(out, "dt_out     %s\n", a);
  fprintf(out, "precision  %s\n", s->precision);
  int w = deco_result_workers(r);
  fprintf(out, "backend    %s (%d worker%s)\n", deco_result_backend(r), w, w == 1 ? "" : "s");
  double c0 = deco_result_comm_share(r, 0), c1 = deco_result_comm_share(r, 1);
  if (!isnan(c0))
    fprintf(out, "mpi calls  %.1f %% to %.1f %% of each computing rank's run (exchanging, "
                 "reducing, sending samples; waiting included)\n",
            100.0 * c0, 100.0 * c1);
  if (deco_result_jacobi(r)) {
    int dense = 0;
    double rho = deco_result_coupling_radius(r, &dense);
    fmt_num(a, deco_result_coupling_step(r));
    fprintf(out, "coupling   jacobi, macro step %s s", a);
    if (isfinite(rho))
      fprintf(out, "; macro-step map's spectral radius %.9g%s (%s)", rho,
              dense ? "" : ", by ARPACK", rho <= 1.0 ? "stable" : "grows");
    fputc('\n', out);
  }
  fprintf(out, "reference  %s\n", cli_reference_name(deco_result_reference(r)));
  if (is_adaptive(s))
    fprintf(out, "steps      %ld (%ld rejected)\n", deco_result_steps(r), deco_result_rejected(r));
  else
    fprintf(out, "steps      %ld\n", deco_result_steps(r));
  fprintf(out, "wall time  %.3g s\n", deco_result_wall_s(r));
  deco_realtime rt;
  if (deco_result_realtime(r, &rt))
    fprintf(out, "real time  x%g (%s): %ld frames, %ld overruns, lateness p50 %.0f us, p99 %.0f "
                 "us, max %.0f us\n",
            rt.factor, rt.skip ? "skip" : "catchup", rt.frames, rt.overruns, rt.lateness_p50_us,
            rt.lateness_p99_us, rt.lateness_max_us);
}

/* The numeric cells of output i. */
static void row_numbers(const deco_result *r, int i, char cells[NCOLS - 2][NUM_MAX]) {
  fmt_digits(cells[0], deco_result_final(r, i), 15);
  fmt_digits(cells[1], deco_result_exact_final(r, i), 15);
  fmt_digits(cells[2], deco_result_max_abs_error(r, i), 3);
  fmt_digits(cells[3], deco_result_max_rel_error(r, i), 3);
  fmt_digits(cells[4], deco_result_roundoff_error(r, i), 3);
  double share = cli_roundoff_share(r, i);
  if (isfinite(share)) snprintf(cells[5], NUM_MAX, "%.0f %%", 100.0 * share);
  else snprintf(cells[5], NUM_MAX, "-");
  fmt_digits(cells[6], deco_result_coupling_error(r, i), 3);
}

static void widen(size_t *w, const char *s) {
  size_t n = cli_text_width(s);
  if (n > *w) *w = n;
}

void cli_print_summary(FILE *out, const char *model, const cli_sets *sets,
                       const deco_settings *s, const deco_result *r, const deco_system *sys) {
  static const char *const head[NCOLS] = {"output",        "unit",          "final",
                                          "exact",         "max abs error", "max rel error",
                                          "round-off",     "share",
                                          "coupling error"};
  print_header(out, model, sets, s, r);
  int p = deco_result_noutputs(r);
  if (p <= 0) return;
  /* The round-off columns (single runs): the largest difference from the
   * double run at the same step, and its share of the error.  The coupling
   * error (jacobi runs): the largest difference from the stage run. */
  int show[NCOLS];
  for (int c = 0; c < NCOLS; c++) show[c] = c < 6 || (c < 8 ? deco_result_single(r) : deco_result_jacobi(r));
  size_t w[NCOLS];
  char cells[NCOLS - 2][NUM_MAX];
  for (int c = 0; c < NCOLS; c++) w[c] = cli_text_width(head[c]);
  for (int i = 0; i < p; i++) {
    widen(&w[0], deco_system_output_name(sys, i));
    widen(&w[1], deco_system_output_unit(sys, i));
    row_numbers(r, i, cells);
    for (int c = 2; c < NCOLS; c++) widen(&w[c], cells[c - 2]);
  }
  fputc('\n', out);
  fprintf(out, "%-*s  %-*s", (int)w[0], head[0], (int)w[1], head[1]);
  for (int c = 2; c < NCOLS; c++)
    if (show[c]) fprintf(out, "  %*s", (int)w[c], head[c]);
  fputc('\n', out);
  for (int i = 0; i < p; i++) {
    row_numbers(r, i, cells);
    /* Padded by display width: a unit "°C/s" is 5 bytes, 4 columns. */
    cli_text_pad(out, deco_system_output_name(sys, i), w[0], 0);
    fputs("  ", out);
    cli_text_pad(out, deco_system_output_unit(sys, i), w[1], 0);
    for (int c = 2; c < NCOLS; c++)
      if (show[c]) fprintf(out, "  %*s", (int)w[c], cells[c - 2]);
    fputc('\n', out);
  }
}
