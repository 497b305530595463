/* The Bode figure (decosim bode --plot), PLplot with its cairo drivers as
 * the run and check figures draw (plot.c: the same page, fonts and file
 * handling, deco_fig_begin and deco_fig_render).
 *
 * One cell per pair (the first DECO_FIG_PANELS; 1, 2, 3 or 4 across as the
 * run figure lays out its panels): the magnitude in dB over log10 w above,
 * the phase in degrees below, on one frequency axis.  0 dB and the -180 +
 * k 360 degree lines that the phase reaches are dashed; each gain margin is
 * a red vertical at its phase crossover from the curve to 0 dB (its
 * crossing of the -180 line marked below), each phase margin a green
 * vertical at its gain crossover from the -180 + k 360 line to the curve
 * (its 0 dB crossing marked above), the first of each kind drawn thicker
 * and every one labelled with its value (the first MAX_LABELS of a kind).
 *
 * PLplot ends the process on its own errors (an empty window, a non-finite
 * coordinate), so every window is made non-empty and only finite points are
 * handed over; its text escape '#' in the names the user wrote is doubled. */
#include "observe_impl.h"

#include <math.h>
#include <plplot/plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_LABELS 4
/* Labels in panels: about 14 px (DECO_FIG_CHR gives about 17). */
#define SMALL_CHR 0.5

enum { C_BG = 0, C_TEXT = 1, C_CURVE = 2, C_GRID = 3, C_GM = 4, C_PM = 5, C_REF = 6 };

/* s with every '#' doubled (PLplot's escape), into buf. */
static void plain(char *dst, size_t n, const char *src) {
  size_t k = 0;
  for (; *src && k + 2 < n; src++) {
    if (*src == '#')
      dst[k++] = '#';
    dst[k++] = *src;
  }
  dst[k] = '\0';
}

/* The least and largest finite value of v, padded by 5 % (and made
 * non-empty); with_zero: 0 inside too. */
static void range_of(const double *v, size_t n, double extra_lo, double extra_hi, double *lo,
                     double *hi) {
  double mn = extra_lo, mx = extra_hi;
  for (size_t i = 0; i < n; i++)
    if (isfinite(v[i])) {
      mn = fmin(mn, v[i]);
      mx = fmax(mx, v[i]);
    }
  if (!(mn <= mx))
    mn = mx = 0.0;
  double pad = 0.05 * (mx - mn);
  if (!(pad > 0.0))
    pad = mn != 0.0 ? 0.05 * fabs(mn) : 1.0;
  *lo = mn - pad;
  *hi = mx + pad;
}

/* v at w (linear in log w between the grid's points; NaN outside). */
static double at(const deco_bodefig_pair *p, const double *v, double w) {
  if (!(w >= p->w[0] && w <= p->w[p->n - 1]))
    return NAN;
  size_t a = 0, b = p->n - 1;
  while (b - a > 1) {
    size_t m = (a + b) / 2;
    if (p->w[m] <= w)
      a = m;
    else
      b = m;
  }
  double t = (log(w) - log(p->w[a])) / (log(p->w[b]) - log(p->w[a]));
  return v[a] + t * (v[b] - v[a]);
}

/* The curve in runs of finite points. */
static void curve(const deco_bodefig_pair *p, const double *v, PLFLT *xs, PLFLT *ys) {
  size_t m = 0;
  for (size_t i = 0; i <= p->n; i++) {
    if (i < p->n && isfinite(v[i])) {
      xs[m] = log10(p->w[i]);
      ys[m++] = v[i];
      continue;
    }
    if (m > 1)
      plline((PLINT)m, xs, ys);
    m = 0;
  }
}

static void segment(double x0, double y0, double x1, double y1) {
  PLFLT x[2] = {x0, x1}, y[2] = {y0, y1};
  plline(2, x, y);
}

static void dot(double x, double y) {
  PLFLT px = x, py = y;
  plpoin(1, &px, &py, 17); /* a filled disc */
}

static void hline_dashed(double x0, double x1, double y) {
  plcol0(C_REF);
  pllsty(2);
  plwidth(1.2);
  segment(x0, y, x1, y);
  pllsty(1);
}

/* The axes with a faint grid. */
static void axes(const char *xopt, double ytick) {
  plcol0(C_GRID);
  plwidth(0.8);
  plbox("g", 0.0, 0, "g", ytick, 0);
  plcol0(C_TEXT);
  plwidth(1.5);
  plbox(xopt, 0.0, 0, "bcnstv", ytick, 0);
}

static double phase_tick(double span) {
  return span <= 100.0 ? 15.0 : span <= 240.0 ? 45.0 : span <= 600.0 ? 90.0 : 180.0;
}

/* The header line of a kind of margin: "GM 14.4 dB at 5.98 rad/s (1); 3.2
 * dB at 9.1 (2)" (numbers only when there are several), at most
 * MAX_LABELS of them and the count of the rest. */
static void margins_text(char *buf, size_t size, const char *kind, const char *unit,
                         const double *v, const double *w, size_t n) {
  size_t k = (size_t)snprintf(buf, size, "%s", kind);
  for (size_t i = 0; i < n && i < MAX_LABELS && k < size; i++) {
    if (i == 0)
      k += (size_t)snprintf(buf + k, size - k, " %.3g %s at %.3g rad/s", v[i], unit, w[i]);
    else
      k += (size_t)snprintf(buf + k, size - k, "; %.3g at %.3g", v[i], w[i]);
    if (n > 1 && k < size)
      k += (size_t)snprintf(buf + k, size - k, " (%zu)", i + 1);
  }
  if (n > MAX_LABELS && k < size)
    snprintf(buf + k, size - k, "; %zu more", n - MAX_LABELS);
}

/* The mark's number beside a vertical at x (when there are several). */
static void mark_number(size_t i, size_t n, double x, double y) {
  if (n < 2 || i >= MAX_LABELS)
    return;
  char lab[16];
  snprintf(lab, sizeof lab, " %zu", i + 1);
  plptex(x, y, 1.0, 0.0, 0.0, lab);
}

static void magnitude_panel(const deco_bodefig_pair *p, double x0, double x1, double y0, double y1,
                            PLFLT *xs, PLFLT *ys) {
  double lo, hi, l0 = log10(p->w[0]), l1 = log10(p->w[p->n - 1]);
  int marks = p->ngm + p->npm > 0;
  range_of(p->mag_db, p->n, marks ? 0.0 : INFINITY, marks ? 0.0 : -INFINITY, &lo, &hi);
  plvpor(x0, x1, y0, y1);
  plwind(l0, l1, lo, hi);
  axes("bcstl", 0.0);
  char from[300], to[300], lab[700];
  plain(from, sizeof from, p->from);
  plain(to, sizeof to, p->to);
  pllab("", "magnitude [dB]", "");
  snprintf(lab, sizeof lab, "%s -> %s", from, to);
  plmtex("t", 0.7, 0.0, 0.0, lab);
  if (lo < 0.0 && hi > 0.0)
    hline_dashed(l0, l1, 0.0);
  plcol0(C_CURVE);
  plwidth(2.0);
  curve(p, p->mag_db, xs, ys);
  plschr(0.0, SMALL_CHR);
  double bw_db = at(p, p->mag_db, p->bandwidth);
  if (isfinite(bw_db)) {
    plcol0(C_TEXT);
    dot(log10(p->bandwidth), bw_db);
    snprintf(lab, sizeof lab, "  bandwidth %.3g rad/s (-3 dB)", p->bandwidth);
    plptex(log10(p->bandwidth), bw_db, 1.0, 0.0, 0.0, lab);
  }
  for (size_t i = 0; i < p->ngm; i++) {
    double x = log10(p->gm_w[i]), y = -p->gm_db[i];
    if (!(x >= l0 && x <= l1) || !isfinite(y))
      continue;
    plcol0(C_GM);
    plwidth(i ? 1.5 : 3.0);
    segment(x, y, x, 0.0);
    dot(x, y);
    mark_number(i, p->ngm, x, 0.5 * y);
  }
  for (size_t i = 0; i < p->npm; i++) {
    double x = log10(p->pm_w[i]);
    if (!(x >= l0 && x <= l1))
      continue;
    plcol0(C_PM);
    dot(x, 0.0);
  }
  plcol0(C_GM);
  if (p->ngm)
    margins_text(lab, sizeof lab, "GM", "dB", p->gm_db, p->gm_w, p->ngm);
  else
    snprintf(lab, sizeof lab, "no gain margin: no phase crossover");
  plmtex("t", 0.7, 1.0, 1.0, lab);
  plschr(0.0, DECO_FIG_CHR);
  plcol0(C_TEXT);
}

static void phase_panel(const deco_bodefig_pair *p, double x0, double x1, double y0, double y1,
                        PLFLT *xs, PLFLT *ys) {
  double l0 = log10(p->w[0]), l1 = log10(p->w[p->n - 1]), lo, hi;
  /* The reference lines the marks use must show. */
  double rlo = INFINITY, rhi = -INFINITY;
  for (size_t i = 0; i < p->npm; i++) {
    double phi = at(p, p->phase_deg, p->pm_w[i]);
    if (isfinite(phi))
      rlo = fmin(rlo, phi - p->pm_deg[i]), rhi = fmax(rhi, phi - p->pm_deg[i]);
  }
  range_of(p->phase_deg, p->n, rlo, rhi, &lo, &hi);
  plvpor(x0, x1, y0, y1);
  plwind(l0, l1, lo, hi);
  axes("bcnstl", phase_tick(hi - lo));
  pllab("w [rad/s]", "phase [deg]", "");
  for (double r = 180.0 + 360.0 * floor((lo - 180.0) / 360.0); r <= hi; r += 360.0)
    if (r >= lo && fmod(fabs(r), 360.0) == 180.0)
      hline_dashed(l0, l1, r);
  plcol0(C_CURVE);
  plwidth(2.0);
  curve(p, p->phase_deg, xs, ys);
  plschr(0.0, SMALL_CHR);
  char lab[700];
  for (size_t i = 0; i < p->npm; i++) {
    double x = log10(p->pm_w[i]), phi = at(p, p->phase_deg, p->pm_w[i]);
    if (!(x >= l0 && x <= l1) || !isfinite(phi))
      continue;
    double ref = phi - p->pm_deg[i];
    plcol0(C_PM);
    plwidth(i ? 1.5 : 3.0);
    segment(x, ref, x, phi);
    dot(x, phi);
    mark_number(i, p->npm, x, 0.5 * (ref + phi));
  }
  for (size_t i = 0; i < p->ngm; i++) {
    double x = log10(p->gm_w[i]), phi = at(p, p->phase_deg, p->gm_w[i]);
    if (!(x >= l0 && x <= l1) || !isfinite(phi))
      continue;
    plcol0(C_GM);
    dot(x, -180.0 + 360.0 * round((phi + 180.0) / 360.0));
  }
  plcol0(C_PM);
  if (p->npm)
    margins_text(lab, sizeof lab, "PM", "deg", p->pm_deg, p->pm_w, p->npm);
  else
    snprintf(lab, sizeof lab, "no phase margin: |G| never crosses 0 dB");
  plmtex("t", 0.8, 1.0, 1.0, lab);
  plschr(0.0, DECO_FIG_CHR);
  plcol0(C_TEXT);
}

static void colours(void) {
  plscol0(C_CURVE, 31, 90, 180);
  plscol0(C_GRID, 225, 225, 225);
  plscol0(C_GM, 200, 40, 40);
  plscol0(C_PM, 0, 140, 90);
  plscol0(C_REF, 110, 110, 110);
}

typedef struct fig {
  const deco_bodefig *f;
  const char *dev;
  int np;
  size_t nmax;
} fig;

static int draw(deco_ctx *ctx, const void *arg, const char *path) {
  const fig *g = arg;
  PLFLT *xs = malloc(g->nmax * sizeof *xs), *ys = malloc(g->nmax * sizeof *ys);
  if (!xs || !ys) {
    free(xs);
    free(ys);
    return DECO_RAISE(ctx, DECO_ENOMEM, "figure: out of memory");
  }
  deco_fig_begin(g->dev, path);
  colours();
  int ncol = g->np <= 1 ? 1 : g->np <= 4 ? 2 : g->np <= 9 ? 3 : 4;
  int nrow = (g->np + ncol - 1) / ncol;
  double top = g->f->title ? 0.95 : 1.0;
  for (int i = 0; i < g->np; i++) {
    int r = i / ncol, c = i % ncol;
    double x0 = (double)c / ncol, x1 = (double)(c + 1) / ncol, w = x1 - x0;
    double y1 = top - top * r / nrow, y0 = top - top * (r + 1) / nrow, h = y1 - y0;
    double l = x0 + (ncol > 2 ? 0.2 : 0.12) * w, rr = x1 - 0.04 * w;
    double gap = 0.06 / nrow; /* a line of text between the panels */
    magnitude_panel(&g->f->pairs[i], l, rr, y0 + 0.53 * h + gap, y1 - 0.06 * h, xs, ys);
    phase_panel(&g->f->pairs[i], l, rr, y0 + 0.16 * h, y0 + 0.53 * h, xs, ys);
  }
  if (g->f->title) {
    char t[600];
    plain(t, sizeof t, g->f->title);
    plvpor(0.0, 1.0, top, 1.0);
    plwind(0.0, 1.0, 0.0, 1.0);
    plcol0(C_TEXT);
    plptex(0.5, 0.4, 1.0, 0.0, 0.5, t);
  }
  plend();
  free(xs);
  free(ys);
  return DECO_OK;
}

int deco_bodefig_write(deco_ctx *ctx, const deco_bodefig *f, deco_outfile *out) {
  const char *dev = out ? deco_fig_device(deco_outfile_path(out)) : NULL;
  if (!dev)
    return DECO_RAISE(ctx, DECO_EINVAL, "figure: a .png, .svg or .pdf file");
  if (!f || f->npairs < 1 || !f->pairs)
    return DECO_RAISE(ctx, DECO_EINVAL, "Bode figure: no pairs");
  fig g = {f, dev, f->npairs < DECO_FIG_PANELS ? f->npairs : DECO_FIG_PANELS, 0};
  for (int i = 0; i < g.np; i++) {
    const deco_bodefig_pair *p = &f->pairs[i];
    if (p->n < 2 || !p->w || !p->mag_db || !p->phase_deg)
      return DECO_RAISE(ctx, DECO_EINVAL, "Bode figure: fewer than 2 frequencies");
    for (size_t k = 0; k < p->n; k++)
      if (!(p->w[k] > 0.0 && isfinite(p->w[k])) || (k && !(p->w[k] > p->w[k - 1])))
        return DECO_RAISE(ctx, DECO_EINVAL,
                          "Bode figure: frequencies not positive and "
                          "increasing");
    if (p->n > g.nmax)
      g.nmax = p->n;
  }
  if (f->npairs > DECO_FIG_PANELS)
    deco_ctx_warn(ctx, DECO_NOLOC, "the figure shows the first %d of the %d pairs", DECO_FIG_PANELS,
                  f->npairs);
  return deco_fig_render(ctx, out, draw, &g);
}
