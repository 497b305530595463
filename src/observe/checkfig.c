/* The check figure (decosim check --plot), PLplot with its cairo drivers as
 * the run figure (plot.c) draws: the same page, fonts and file handling
 * (deco_fig_begin, deco_fig_render).
 *
 * Left, one panel per output (the first 16): the exact response over
 * [0, t_end] with its step information marked: the 2 % band around the
 * steady state shaded, the settling time a dashed vertical, the rise a
 * bracket from the 10 % crossing up to the 90 % level and along it to the
 * 90 % crossing, the peak a disc, and the values in a box in the corner the
 * curve and the marks leave free.  Right, two maps of z = h lambda for every
 * pole: a fixed window around the explicit methods' regions (Re z in
 * [-4, 1], Im z in [-3.5, 3.5], where the bounded part of every region of the
 * registry's fixed-step methods lies), and a window fitted to the poles,
 * clipped for a stiff model at CLIP_Z, beyond which a pole is an arrow at the
 * edge with its value.  The paper decosim started from draws the stability
 * domains of Euler's methods; here they are drawn for the user's model and
 * step.
 *
 * A region is {z : growth(z) <= 1} (deco_stepper_type_growth), drawn from
 * log growth on a grid of about 2 px: filled (plshade over log g <= 0) for
 * the chosen method, the contour log g = 0 (plcont) thin and faint for the
 * others.  log g is clamped to [-LOG_CLAMP, LOG_CLAMP] so that the grid
 * PLplot gets is finite everywhere (backward Euler's growth is infinite at
 * z = 1).
 *
 * PLplot ends the process on its own errors (an empty window, a non-finite
 * coordinate), so every window here is made non-empty and every coordinate
 * finite before it is handed over; its text escapes ('#') in the names the
 * user wrote are doubled. */
#include "observe_impl.h"

#include <math.h>
#include <plplot/plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/integrate.h"

#define MAX_TYPES 16
#define LOG_CLAMP 3.0
/* The fitted map's largest |z|: beyond, poles are arrows at its edge (the
 * regions are then a few pixels across, and a larger window shows nothing
 * of them). */
#define CLIP_Z 350.0
/* The fixed window. */
#define INSET_RE0 -4.0
#define INSET_RE1 1.0
#define INSET_IM 3.5
/* A point counts as inside when its growth is at most 1 + this. */
#define INSIDE_TOL 1e-12
/* Labels in panels: about 14 px (DECO_FIG_CHR gives about 17). */
#define SMALL_CHR 0.5

/* Colour map 0. */
enum {
  C_BG = 0,
  C_TEXT = 1,
  C_RESP = 2,
  C_STEADY = 3,
  C_BAND = 4,
  C_SETTLE = 5,
  C_RISE = 6,
  C_PEAK = 7,
  C_FILL = 8,
  C_IN = 9,
  C_OUT = 10,
  C_FRAME = 11,
  C_BOX = 12,    /* behind text: white, a little transparent */
  C_METHOD = 13, /* NPALETTE of them */
  NCOLOURS = 32
};

/* Okabe & Ito's palette (colour-blind safe), the yellow darkened to show on
 * white; a faint method's contour is its colour mixed half-way to white. */
#define NPALETTE 8
static const unsigned char palette[NPALETTE][3] = {{213, 94, 0},  {86, 180, 233}, {0, 158, 115},
                                                   {230, 159, 0}, {0, 114, 178},  {204, 121, 167},
                                                   {170, 150, 0}, {100, 100, 100}};

typedef struct fig {
  const deco_checkfig *f;
  const char *dev;
  int np;                                    /* panels drawn */
  const deco_stepper_type *types[MAX_TYPES]; /* the regions drawn, registry order */
  int ntypes;
  int chosen;                    /* index of the chosen method in types, or -1 */
  const deco_stepper_type *fill; /* the chosen method when its region is known, or NULL */
  deco_root *z;                  /* npoles: h lambda */
  double *gz;                    /* npoles: the chosen method's growth there (NaN: no method) */
  PLFLT *cells;                  /* GRID_MAX^2: log growth on a grid */
  PLFLT **rows;                  /* GRID_MAX row pointers into cells */
  deco_root *gridz;              /* GRID_MAX: one column of grid points */
  double *gridg;                 /* GRID_MAX: their growth */
  PLFLT *xs, *ys;                /* nt + 1: a polyline */
  deco_ctx *ctx;
  int rc; /* the first failure while drawing */
} fig;

#define GRID_MAX 320

/* ---- Small drawing helpers ---- */

static void set_rgb(int i, const unsigned char *c, double fade) {
  plscol0(i, (PLINT)(c[0] + fade * (255 - c[0])), (PLINT)(c[1] + fade * (255 - c[1])),
          (PLINT)(c[2] + fade * (255 - c[2])));
}

/* Pixels per world unit of the current viewport, in x and y. */
static void px_scale(double *sx, double *sy) {
  PLFLT nx0, nx1, ny0, ny1, wx0, wx1, wy0, wy1;
  plgvpd(&nx0, &nx1, &ny0, &ny1);
  plgvpw(&wx0, &wx1, &wy0, &wy1);
  *sx = (nx1 - nx0) * DECO_FIG_W / (wx1 - wx0);
  *sy = (ny1 - ny0) * DECO_FIG_H / (wy1 - wy0);
}

/* A filled disc of r pixels at (x, y), in the current colour. */
static void disc(double x, double y, double r) {
  double sx, sy;
  px_scale(&sx, &sy);
  PLFLT px[20], py[20];
  for (int k = 0; k < 20; k++) {
    double a = 6.28318530717958647692 * k / 20;
    px[k] = x + r * cos(a) / sx;
    py[k] = y + r * sin(a) / sy;
  }
  plfill(20, px, py);
}

/* A cross of half-size r pixels at (x, y). */
static void cross(double x, double y, double r) {
  double sx, sy;
  px_scale(&sx, &sy);
  PLFLT a[2] = {x - r / sx, x + r / sx}, b[2] = {y - r / sy, y + r / sy};
  plline(2, a, b);
  PLFLT c[2] = {y + r / sy, y - r / sy};
  plline(2, a, c);
}

/* An arrow of len pixels ending at (x, y), pointing along (dx, dy) (pixel
 * directions, unit length). */
static void arrow(double x, double y, double dx, double dy, double len) {
  double sx, sy;
  px_scale(&sx, &sy);
  PLFLT ax[2] = {x - len * dx / sx, x}, ay[2] = {y - len * dy / sy, y};
  plline(2, ax, ay);
  for (int s = -1; s <= 1; s += 2) {
    double c = cos(0.45), sn = s * sin(0.45);
    double hx = -(dx * c - dy * sn), hy = -(dx * sn + dy * c);
    PLFLT bx[2] = {x, x + 0.4 * len * hx / sx}, by[2] = {y, y + 0.4 * len * hy / sy};
    plline(2, bx, by);
  }
}

/* A polyline through the finite points of y over t (a non-finite value
 * breaks it). */
static void curve(fig *g, const double *t, const double *y, size_t n) {
  size_t m = 0;
  for (size_t k = 0; k <= n; k++) {
    if (k < n && isfinite(y[k])) {
      g->xs[m] = t[k];
      g->ys[m++] = y[k];
      continue;
    }
    if (m > 1)
      plline((PLINT)m, g->xs, g->ys);
    m = 0;
  }
}

/* The height of a character of the current size in pixels; its width is
 * about CHAR_W of that (DejaVu Sans, measured on the PNG). */
#define CHAR_W 0.7
static double char_px(void) {
  PLFLT def, ht, x0, x1, y0, y1;
  plgchr(&def, &ht);
  plgspa(&x0, &x1, &y0, &y1);
  return ht * DECO_FIG_W / (x1 - x0);
}

#define MAX_LINES 6
#define LINE_LEN 96

/* n lines of text in a white box with a grey frame, right-justified, in the
 * corner of the current window where the box covers the fewest points of the
 * curve (t, y) of nt points, never over one of the nmarks marks (re, im:
 * t, y) when a corner avoids them all (lower right, upper right, upper left,
 * lower left first on a tie).  At the current character height, or at 12 px when the
 * box is wider than the window there; nothing (0 returned) when it is still
 * wider. */
static int text_block(const double *t, const double *y, size_t nt, const deco_root *marks,
                      int nmarks, char lines[][LINE_LEN], const int *colour, int n) {
  PLFLT wx0, wx1, wy0, wy1, def, ht;
  plgvpw(&wx0, &wx1, &wy0, &wy1);
  plgchr(&def, &ht);
  double sx, sy, width = 0.0, ch = char_px();
  px_scale(&sx, &sy);
  size_t longest = 0;
  for (int j = 0; j < n; j++)
    longest = strlen(lines[j]) > longest ? strlen(lines[j]) : longest;
  double avail = 0.94 * (wx1 - wx0) * sx;
  if (CHAR_W * ch * (double)longest > avail && ch > 12.0) {
    plschr(0.0, ht / def * 12.0 / ch); /* 12 px */
    ch = char_px();
  }
  width = CHAR_W * ch * (double)longest;
  if (width > avail)
    return 0;
  double line = 1.6 * ch / sy, pad = 0.5 * ch, bw = (width + 2.0 * pad) / sx;
  double bh = n * line + 2.0 * pad / sy, mx = 0.03 * (wx1 - wx0), my = 0.03 * (wy1 - wy0);
  /* Candidate boxes: [x0, x0 + bw] x [y0, y0 + bh]. */
  double cx[4] = {wx1 - mx - bw, wx1 - mx - bw, wx0 + mx, wx0 + mx};
  double cy[4] = {wy0 + my, wy1 - my - bh, wy1 - my - bh, wy0 + my};
  int best = 0;
  size_t fewest = (size_t)-1;
  for (int k = 0; k < 4; k++) {
    size_t hits = 0;
    for (size_t i = 0; y && i < nt; i++)
      hits += t[i] >= cx[k] && t[i] <= cx[k] + bw && y[i] >= cy[k] && y[i] <= cy[k] + bh;
    for (int i = 0; i < nmarks; i++)
      hits += (marks[i].re >= cx[k] - 8.0 / sx && marks[i].re <= cx[k] + bw + 8.0 / sx &&
               marks[i].im >= cy[k] - 8.0 / sy && marks[i].im <= cy[k] + bh + 8.0 / sy)
                  ? nt + 1
                  : 0;
    if (hits < fewest)
      fewest = hits, best = k;
  }
  double x0 = cx[best], y0 = cy[best];
  PLFLT bx[5] = {x0, x0 + bw, x0 + bw, x0, x0}, by[5] = {y0, y0, y0 + bh, y0 + bh, y0};
  plcol0(C_BOX);
  plfill(4, bx, by);
  plcol0(C_FRAME);
  plwidth(1.5);
  plline(5, bx, by);
  for (int j = 0; j < n; j++) {
    plcol0(colour[j]);
    plptex(x0 + bw - pad / sx, y0 + bh - pad / sy - (j + 0.5) * line, 1.0, 0.0, 1.0, lines[j]);
  }
  return 1;
}

/* text broken at blanks into lines of at most width characters (a longer
 * word stands alone, cut at LINE_LEN); returns the count, at most max. */
static int wrap(const char *text, size_t width, char lines[][LINE_LEN], int max) {
  int n = 0;
  size_t len = 0;
  if (width < 8)
    width = 8;
  if (width >= LINE_LEN)
    width = LINE_LEN - 1;
  while (*text && n < max) {
    while (*text == ' ')
      text++;
    size_t w = strcspn(text, " ");
    if (!w)
      break;
    if (len && len + 1 + w > width) {
      n++;
      len = 0;
      if (n == max)
        break;
    }
    if (len)
      lines[n][len++] = ' ';
    size_t take = w < LINE_LEN - 1 - len ? w : LINE_LEN - 1 - len;
    memcpy(lines[n] + len, text, take);
    len += take;
    lines[n][len] = '\0';
    text += w;
  }
  return len ? n + 1 : n;
}

/* A tick interval of 1, 2 or 5 times a power of 10 giving about n ticks
 * over span (> 0). */
static double nice_step(double span, int n) {
  double raw = span / n, p = pow(10.0, floor(log10(raw))), m = raw / p;
  return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * p;
}

/* src with PLplot's escape character doubled ("##" draws "#"), cut to n. */
static void plain(char *dst, size_t n, const char *src) {
  size_t k = 0;
  for (; *src && k + 2 < n; src++) {
    if (*src == '#')
      dst[k++] = '#';
    dst[k++] = *src;
  }
  dst[k] = '\0';
}

static void fmt_num(char *buf, size_t n, double v) {
  if (isfinite(v))
    snprintf(buf, n, "%.4g", v);
  else
    snprintf(buf, n, "-");
}

/* ---- The responses ---- */

/* Where s y first reaches level (s the sign of the steady state): linear
 * between the samples around it, 0 when the first sample does. */
static double first_crossing(const double *t, const double *y, size_t n, double s, double level) {
  for (size_t k = 0; k < n; k++) {
    if (!(s * y[k] >= level))
      continue;
    if (k == 0)
      return 0.0;
    double a = s * y[k - 1], b = s * y[k];
    double f = b > a ? (level - a) / (b - a) : 1.0;
    return t[k - 1] + f * (t[k] - t[k - 1]);
  }
  return NAN;
}

/* The range of the panel: the response, 0, the band and the peak. */
static void response_range(const deco_checkfig *f, const deco_checkfig_output *o, int has_ss,
                           double *lo, double *hi) {
  double mn = 0.0, mx = 0.0;
  for (size_t k = 0; o->y && k < f->nt; k++)
    if (isfinite(o->y[k]))
      mn = fmin(mn, o->y[k]), mx = fmax(mx, o->y[k]);
  if (has_ss) {
    double ss = o->info->steady_state, b = 0.02 * fabs(ss);
    mn = fmin(mn, ss - b);
    mx = fmax(mx, ss + b);
  }
  double pad = 0.08 * (mx - mn);
  if (!isfinite(pad))
    pad = 0.0;
  else if (!(pad > 0.0))
    pad = mn != 0.0 ? 0.08 * fabs(mn) : 1.0;
  *lo = mn - pad;
  *hi = mx + pad;
  if (!(*lo < *hi) || !isfinite(*lo) || !isfinite(*hi))
    *lo = -1.0, *hi = 1.0;
}

/* The marks of the step information inside the window [0, t_end] x [lo, hi]:
 * the rise as a bracket up from the 10 % crossing to the 90 % level and
 * along it to the 90 % crossing (in the corner the rising response leaves
 * empty), the settling time a dashed vertical, the peak a disc; their values
 * in a block in the corner the response leaves empty at the right (below the
 * steady state for a positive one, above for a negative one). */
static void step_marks(fig *g, const deco_checkfig_output *o, double lo, double hi) {
  const deco_checkfig *f = g->f;
  const deco_step_info *si = o->info;
  double ss = si->steady_state, s = ss > 0.0 ? 1.0 : -1.0, te = f->t_end;
  char unit[2 * LINE_LEN], lines[MAX_LINES][LINE_LEN], v[32], w[32];
  int colour[MAX_LINES], nl = 0, nm = 0;
  deco_root marks[3];
  fmt_num(v, sizeof v, ss);
  colour[nl] = C_TEXT;
  plain(unit, sizeof unit, o->unit);
  snprintf(lines[nl++], sizeof lines[0], "steady state %s%s%.40s", v, unit[0] ? " " : "", unit);
  if (isfinite(si->settling_time)) {
    double ts = si->settling_time;
    plcol0(C_SETTLE);
    plwidth(2.0);
    pllsty(2);
    PLFLT x[2] = {ts, ts}, y[2] = {lo, hi};
    plline(2, x, y);
    pllsty(1);
  }
  if (isfinite(si->rise_time)) {
    double t10 = o->y ? first_crossing(f->t, o->y, f->nt, s, 0.1 * fabs(ss)) : NAN;
    double t90 = t10 + si->rise_time;
    if (isfinite(t10) && t90 <= te * (1.0 + 1e-12)) {
      plcol0(C_RISE);
      plwidth(2.5);
      PLFLT lx[3] = {t10, t10, t90}, ly[3] = {0.1 * ss, 0.9 * ss, 0.9 * ss};
      plline(3, lx, ly);
      disc(t10, 0.1 * ss, 4.5);
      disc(t90, 0.9 * ss, 4.5);
      marks[nm++] = (deco_root){t10, 0.1 * ss};
      marks[nm++] = (deco_root){t90, 0.9 * ss};
    }
    fmt_num(v, sizeof v, si->rise_time);
    colour[nl] = C_RISE;
    snprintf(lines[nl++], sizeof lines[0], "rise %s s", v);
  } else {
    colour[nl] = C_TEXT;
    snprintf(lines[nl++], sizeof lines[0], "90 %% not reached by t_end");
  }
  fmt_num(v, sizeof v, si->settling_time);
  colour[nl] = isfinite(si->settling_time) ? C_SETTLE : C_TEXT;
  snprintf(lines[nl++], sizeof lines[0],
           isfinite(si->settling_time) ? "settling %s s" : "not settled by t_end", v);
  if (isfinite(si->peak) && isfinite(si->peak_time)) {
    plcol0(C_PEAK);
    disc(si->peak_time, si->peak, 6.0);
    marks[nm++] = (deco_root){si->peak_time, si->peak};
    fmt_num(v, sizeof v, si->peak);
    fmt_num(w, sizeof w, si->peak_time);
    colour[nl] = C_PEAK;
    snprintf(lines[nl++], sizeof lines[0], "peak %s at %s s", v, w);
    fmt_num(v, sizeof v, si->overshoot_pct);
    colour[nl] = C_PEAK;
    snprintf(lines[nl++], sizeof lines[0], "overshoot %s %%", v);
  }
  plschr(0.0, SMALL_CHR);
  text_block(f->t, o->y, f->nt, marks, nm, lines, colour, nl);
  plschr(0.0, DECO_FIG_CHR);
}

/* Panel i in the grid cell [x0, x1] x [y0, y1] (normalised page). */
static void response_panel(fig *g, int i, double x0, double x1, double y0, double y1) {
  const deco_checkfig *f = g->f;
  const deco_checkfig_output *o = &f->outputs[i];
  const deco_step_info *si = o->info;
  int avail = si && si->available;
  int has_ss = avail && isfinite(si->steady_state) && si->steady_state != 0.0;
  double w = x1 - x0, lo, hi, te = f->t_end;
  plvpor(x0 + 0.06 + 0.03 * w, x1 - 0.03 * w, y0 + 0.065, y1 - 0.045);
  response_range(f, o, has_ss, &lo, &hi);
  plwind(0.0, te, lo, hi);
  if (has_ss) {
    /* The band first, under everything. */
    double ss = si->steady_state, b = 0.02 * fabs(ss);
    PLFLT bx[4] = {0.0, te, te, 0.0}, by[4] = {ss - b, ss - b, ss + b, ss + b};
    plcol0(C_BAND);
    plfill(4, bx, by);
  }
  plcol0(C_TEXT);
  plwidth(1.5);
  double sx, sy;
  px_scale(&sx, &sy);
  int nx = (int)(te * sx / 70.0);
  plbox("bcnst", nice_step(te, nx < 2 ? 2 : nx), 0, "bcnstv", 0.0, 0);
  char lab[304], name[300], unit[300];
  plain(name, sizeof name, o->name);
  plain(unit, sizeof unit, o->unit);
  if (unit[0])
    snprintf(lab, sizeof lab, "[%s]", unit);
  else
    lab[0] = '\0';
  pllab("t [s]", lab, name);
  if (has_ss) {
    plcol0(C_STEADY);
    pllsty(2);
    plwidth(1.5);
    PLFLT lx[2] = {0.0, te}, ly[2] = {si->steady_state, si->steady_state};
    plline(2, lx, ly);
    pllsty(1);
  }
  if (o->y) {
    plcol0(C_RESP);
    plwidth(2.5);
    curve(g, f->t, o->y, f->nt);
  }
  plwidth(1.5);
  plcol0(C_TEXT);
  plschr(0.0, SMALL_CHR);
  const char *why = !si                           ? NULL
                    : !avail                      ? (si->why ? si->why : "not available")
                    : !isfinite(si->steady_state) ? "no finite steady state"
                    : !has_ss                     ? "steady state 0"
                                                  : NULL;
  if (why) {
    char lines[MAX_LINES][LINE_LEN];
    int colour[MAX_LINES];
    snprintf(lab, sizeof lab, "no step information: %s", why);
    int n = wrap(lab, (size_t)(0.9 * te * sx / (CHAR_W * char_px())), lines, MAX_LINES);
    for (int j = 0; j < n; j++)
      colour[j] = C_TEXT;
    text_block(f->t, o->y, f->nt, NULL, 0, lines, colour, n);
  }
  plschr(0.0, DECO_FIG_CHR);
  if (has_ss)
    step_marks(g, o, lo, hi);
  plcol0(C_TEXT);
  plwidth(1.5);
}

/* The left part of the page, [0, right] x [bottom, top]. */
static void responses(fig *g, double right, double bottom, double top) {
  const deco_checkfig *f = g->f;
  if (g->np == 0 || f->nt < 2) {
    plvpor(0.02, right - 0.02, bottom, top);
    plwind(0.0, 1.0, 0.0, 1.0);
    plcol0(C_TEXT);
    plptex(0.5, 0.55, 1.0, 0.0, 0.5,
           f->no_response ? f->no_response : "no outputs: no step responses to draw");
    return;
  }
  int ncol = g->np <= 1 ? 1 : g->np <= 6 ? 2 : g->np <= 12 ? 3 : 4;
  int nrow = (g->np + ncol - 1) / ncol;
  double span = top - bottom;
  for (int i = 0; i < g->np; i++) {
    int r = i / ncol, c = i % ncol;
    double x0 = right * c / ncol, x1 = right * (c + 1) / ncol;
    double y1 = top - span * r / nrow, y0 = top - span * (r + 1) / nrow;
    response_panel(g, i, x0, x1, y0, y1);
  }
  /* The key, under the panels. */
  plvpor(0.0, right, 0.0, bottom);
  plwind(0.0, 1.0, 0.0, 1.0);
  plschr(0.0, SMALL_CHR);
  plcol0(C_TEXT);
  plptex(0.5, 0.7, 1.0, 0.0, 0.5,
         "the exact response (blue) to the model's inputs, its steady state (dashed) and 2 % band "
         "(shaded);");
  plptex(0.5, 0.25, 1.0, 0.0, 0.5,
         "the rise from 10 % to 90 % (orange), the settling time "
         "(green), the peak (purple)");
  plschr(0.0, DECO_FIG_CHR);
}

/* ---- The maps of h lambda ---- */

typedef struct window {
  double x0, x1, y0, y1;
} window;

static void to_world(PLFLT i, PLFLT j, PLFLT *x, PLFLT *y, PLPointer data) {
  const PLFLT *w = data; /* x0, dx, y0, dy */
  *x = w[0] + i * w[1];
  *y = w[2] + j * w[3];
}

/* log growth of method type t over an nx by ny grid of w into g->rows. */
static int grid_growth(fig *g, const deco_stepper_type *t, const window *w, int nx, int ny) {
  double dx = (w->x1 - w->x0) / (nx - 1), dy = (w->y1 - w->y0) / (ny - 1);
  for (int i = 0; i < nx; i++) {
    for (int j = 0; j < ny; j++) {
      g->gridz[j].re = w->x0 + i * dx;
      g->gridz[j].im = w->y0 + j * dy;
    }
    int rc = deco_stepper_type_growth(g->ctx, t, g->gridz, (size_t)ny, g->gridg);
    if (rc != DECO_OK)
      return rc;
    for (int j = 0; j < ny; j++) {
      double lg = log(g->gridg[j]);
      if (!(lg >= -LOG_CLAMP))
        lg = isnan(lg) ? LOG_CLAMP : -LOG_CLAMP;
      g->rows[i][j] = lg > LOG_CLAMP ? LOG_CLAMP : lg;
    }
  }
  return DECO_OK;
}

/* Whether the grid changes sign (a contour to draw). */
static int grid_crosses(const fig *g, int nx, int ny) {
  int neg = 0, pos = 0;
  for (int i = 0; i < nx; i++)
    for (int j = 0; j < ny; j++) {
      neg |= g->rows[i][j] < 0.0;
      pos |= g->rows[i][j] > 0.0;
    }
  return neg && pos;
}

/* The regions over window w (the viewport set): the others' boundaries
 * faint, then the chosen one filled with its boundary. */
static void regions(fig *g, const window *w) {
  double sx, sy;
  px_scale(&sx, &sy);
  int nx = (int)((w->x1 - w->x0) * sx / 2.0), ny = (int)((w->y1 - w->y0) * sy / 2.0);
  nx = nx < 40 ? 40 : nx > GRID_MAX ? GRID_MAX : nx;
  ny = ny < 40 ? 40 : ny > GRID_MAX ? GRID_MAX : ny;
  PLFLT tr[4] = {w->x0, (w->x1 - w->x0) / (nx - 1), w->y0, (w->y1 - w->y0) / (ny - 1)};
  PLFLT level = 0.0;
  const deco_stepper_type *chosen = g->fill;
  if (chosen && grid_growth(g, chosen, w, nx, ny) == DECO_OK) {
    plshade((PLFLT_MATRIX)g->rows, nx, ny, NULL, w->x0, w->x1, w->y0, w->y1, -2.0 * LOG_CLAMP, 0.0,
            0, (PLFLT)C_FILL, 1.0, 0, 0.0, 0, 0.0, plfill, 1, NULL, NULL);
  }
  for (int k = 0; k < g->ntypes; k++) {
    if (k == g->chosen)
      continue;
    int rc = grid_growth(g, g->types[k], w, nx, ny);
    if (rc != DECO_OK) {
      g->rc = rc;
      return;
    }
    if (!grid_crosses(g, nx, ny))
      continue;
    plcol0(C_METHOD + k % NPALETTE);
    plwidth(1.5);
    plcont((PLFLT_MATRIX)g->rows, nx, ny, 1, nx, 1, ny, &level, 1, to_world, tr);
  }
  if (chosen && grid_growth(g, chosen, w, nx, ny) == DECO_OK && grid_crosses(g, nx, ny)) {
    plcol0(g->chosen >= 0 ? C_METHOD + g->chosen % NPALETTE : C_TEXT);
    plwidth(2.5);
    plcont((PLFLT_MATRIX)g->rows, nx, ny, 1, nx, 1, ny, &level, 1, to_world, tr);
  }
  plwidth(1.5);
}

static int in_window(const window *w, deco_root z) {
  return z.re >= w->x0 && z.re <= w->x1 && z.im >= w->y0 && z.im <= w->y1;
}

/* The point where the segment from 0 to z leaves w (0 is inside w), pulled
 * in by a few pixels. */
static deco_root edge_point(const window *w, deco_root z) {
  double t = 1.0;
  if (z.re < w->x0)
    t = fmin(t, w->x0 / z.re);
  if (z.re > w->x1)
    t = fmin(t, w->x1 / z.re);
  if (z.im < w->y0)
    t = fmin(t, w->y0 / z.im);
  if (z.im > w->y1)
    t = fmin(t, w->y1 / z.im);
  deco_root p = {0.985 * t * z.re, 0.985 * t * z.im};
  return p;
}

/* Marks every h lambda in w; those outside w as arrows at its edge, the
 * farthest labelled with its value when label.  Returns how many are
 * outside w. */
static size_t pole_marks(fig *g, const window *w, int label) {
  const deco_checkfig *f = g->f;
  size_t outside = 0, far = 0;
  double sx, sy, farthest = -1.0;
  px_scale(&sx, &sy);
  for (size_t i = 0; i < f->npoles; i++) {
    deco_root z = g->z[i];
    if (!isfinite(z.re) || !isfinite(z.im))
      continue;
    int in = !isfinite(g->gz[i]) ? -1 : g->gz[i] <= 1.0 + INSIDE_TOL;
    plcol0(in < 0 ? C_TEXT : in ? C_IN : C_OUT);
    if (in_window(w, z)) {
      if (in) {
        disc(z.re, z.im, 5.5);
      } else {
        plwidth(3.0);
        cross(z.re, z.im, 7.0);
      }
      plwidth(1.5);
      continue;
    }
    outside++;
    deco_root p = edge_point(w, z);
    double dx = z.re * sx, dy = z.im * sy, len = hypot(dx, dy);
    plwidth(2.5);
    arrow(p.re, p.im, dx / len, dy / len, 26.0);
    plwidth(1.5);
    double m = hypot(z.re, z.im);
    if (m > farthest)
      farthest = m, far = i;
  }
  if (label && outside) {
    deco_root z = g->z[far], p = edge_point(w, z);
    double dx = z.re * sx, dy = z.im * sy, len = hypot(dx, dy);
    char lab[96], a[32], b[32];
    fmt_num(a, sizeof a, z.re);
    fmt_num(b, sizeof b, fabs(z.im));
    if (z.im != 0.0)
      snprintf(lab, sizeof lab, "h#gl = %s %c %sj", a, z.im < 0 ? '-' : '+', b);
    else
      snprintf(lab, sizeof lab, "h#gl = %s", a);
    double just = dx / len < -0.5 ? 0.0 : dx / len > 0.5 ? 1.0 : 0.5;
    double lx = p.re - 34.0 * dx / len / sx, ly = p.im - 34.0 * dy / len / sy + 10.0 / sy;
    plcol0(C_OUT);
    plschr(0.0, SMALL_CHR);
    plptex(lx, ly, 1.0, 0.0, just, lab);
    plschr(0.0, DECO_FIG_CHR);
  }
  return outside;
}

/* Axis labels of the maps: the tick value rounded to its step (data: the x
 * and y steps), so that the tick at 0 reads 0, not -0.000. */
static void tick_label(PLINT axis, PLFLT value, char *label, PLINT length, PLPointer data) {
  const double *step = data;
  double st = step[axis == PL_Y_AXIS], v = nearbyint(value / st) * st;
  if (fabs(v) < 1e-9 * st)
    v = 0.0;
  snprintf(label, (size_t)length, "%.6g", v);
}

/* The most characters of a tick label over [lo, hi] on axis. */
static size_t widest_label(double lo, double hi, double *step, PLINT axis) {
  double st = step[axis == PL_Y_AXIS];
  size_t widest = 1;
  for (double k = ceil(lo / st); k * st <= hi; k += 1.0) {
    char lab[64];
    tick_label(axis, k * st, lab, sizeof lab, step);
    widest = strlen(lab) > widest ? strlen(lab) : widest;
  }
  return widest;
}

/* A map of window w in the page box [x0, x1] x [y0, y1], equal scales. */
static void map_panel(fig *g, const window *w, double x0, double x1, double y0, double y1) {
  plvpas(x0, x1, y0, y1, (w->y1 - w->y0) / (w->x1 - w->x0));
  plwind(w->x0, w->x1, w->y0, w->y1);
  regions(g, w);
  plcol0(C_FRAME);
  plwidth(1.5);
  pllsty(3);
  PLFLT ax[2] = {w->x0, w->x1}, zy[2] = {0.0, 0.0}, zx[2] = {0.0, 0.0}, ay[2] = {w->y0, w->y1};
  plline(2, ax, zy);
  plline(2, zx, ay);
  pllsty(1);
  /* Ticks across as many as their labels leave room for, 60 px up. */
  double sx, sy;
  px_scale(&sx, &sy);
  int ny = (int)((w->y1 - w->y0) * sy / 60.0);
  double step[2] = {0.0, nice_step(w->y1 - w->y0, ny < 2 ? 2 : ny)};
  for (int nx = (int)((w->x1 - w->x0) * sx / 50.0); nx >= 1; nx--) {
    step[0] = nice_step(w->x1 - w->x0, nx < 1 ? 1 : nx);
    size_t widest = widest_label(w->x0, w->x1, step, PL_X_AXIS);
    if (step[0] * sx >= CHAR_W * char_px() * (double)widest + 24.0)
      break;
  }
  plcol0(C_TEXT);
  plslabelfunc(tick_label, step);
  plbox("bcnsto", step[0], 0, "bcnstvo", step[1], 0);
  plslabelfunc(NULL, NULL);
  /* The y label clear of the widest tick label (about CHAR_W of a
   * character height a character). */
  size_t widest = widest_label(w->y0, w->y1, step, PL_Y_AXIS);
  plmtex("b", 3.2, 0.5, 0.5, "Re(h#gl)");
  plmtex("l", fmax(3.2, CHAR_W * (double)widest + 1.6), 0.5, 0.5, "Im(h#gl)");
}

/* The legend in the page box [x0, x1] x [y0, y1]: a row per region drawn,
 * then the two pole marks. */
static void legend(fig *g, double x0, double x1, double y0, double y1) {
  plvpor(x0, x1, y0, y1);
  double rows = g->ntypes + (g->fill && g->chosen < 0) + 2.5;
  plwind(0.0, 1.0, -rows, 0.0);
  plschr(0.0, SMALL_CHR);
  double y = -0.7;
  for (int k = 0; k < g->ntypes; k++, y -= 1.0) {
    unsigned fl = deco_stepper_type_flags(g->types[k]);
    char lab[64];
    if (k == g->chosen) {
      PLFLT bx[4] = {0.0, 0.16, 0.16, 0.0}, by[4] = {y - 0.35, y - 0.35, y + 0.35, y + 0.35};
      plcol0(C_FILL);
      plfill(4, bx, by);
    }
    plcol0(C_METHOD + k % NPALETTE);
    plwidth(k == g->chosen ? 3.0 : 2.0);
    PLFLT lx[2] = {0.0, 0.16}, ly[2] = {y, y};
    plline(2, lx, ly);
    plcol0(C_TEXT);
    snprintf(lab, sizeof lab, "%s%s%s", deco_stepper_type_name(g->types[k]),
             (fl & DECO_STEPPER_ADAPTIVE) ? " (fixed h)" : "", k == g->chosen ? " (chosen)" : "");
    plptex(0.2, y - 0.2, 1.0, 0.0, 0.0, lab);
  }
  if (g->fill && g->chosen < 0) {
    char lab[64];
    PLFLT bx[4] = {0.0, 0.16, 0.16, 0.0}, by[4] = {y - 0.35, y - 0.35, y + 0.35, y + 0.35};
    plcol0(C_FILL);
    plfill(4, bx, by);
    plcol0(C_TEXT);
    snprintf(lab, sizeof lab, "%s (chosen)", deco_stepper_type_name(g->fill));
    plptex(0.2, y - 0.2, 1.0, 0.0, 0.0, lab);
    y -= 1.0;
  }
  y -= 0.3;
  if (!g->fill) {
    plcol0(C_TEXT);
    disc(0.08, y, 5.5);
    plptex(0.2, y - 0.2, 1.0, 0.0, 0.0, "h#gl of a pole");
    plschr(0.0, DECO_FIG_CHR);
    return;
  }
  plcol0(C_IN);
  disc(0.08, y, 5.5);
  plcol0(C_TEXT);
  plptex(0.2, y - 0.2, 1.0, 0.0, 0.0, "h#gl inside");
  y -= 1.0;
  plcol0(C_OUT);
  plwidth(3.0);
  cross(0.08, y, 7.0);
  plwidth(1.5);
  plcol0(C_TEXT);
  plptex(0.2, y - 0.2, 1.0, 0.0, 0.0, "h#gl outside");
  plschr(0.0, DECO_FIG_CHR);
}

/* The fitted window: every h lambda with a margin, at most CLIP_Z across;
 * 0 inside; *clipped when a pole is beyond. */
static window fitted_window(const fig *g, int *clipped) {
  double mre = 0.0, mim = 0.0, pre = 0.0;
  for (size_t i = 0; i < g->f->npoles; i++) {
    deco_root z = g->z[i];
    if (!isfinite(z.re) || !isfinite(z.im))
      continue;
    mre = fmax(mre, fabs(z.re));
    mim = fmax(mim, fabs(z.im));
    pre = fmax(pre, z.re);
  }
  double s = 1.15 * fmax(mre, mim);
  *clipped = s > CLIP_Z;
  if (*clipped)
    s = CLIP_Z;
  /* No pole away from 0: the fixed window's size; a window far below any
   * region's size shows nothing but the fill (and PLplot's ticks need a span
   * well above the rounding of its ends). */
  if (!(s > 0.0))
    s = INSET_IM;
  else if (s < 1e-9)
    s = 1e-9;
  /* Not much narrower than tall, where the page box is about square. */
  double sy = fmin(s, fmax(1.15 * mim, 0.3 * s)), left = fmax(s, 1.3 * sy);
  double right = fmin(left, fmax(0.25 * left, 1.15 * pre));
  window w = {-left, right, -sy, sy};
  return w;
}

/* A heading over the page box [x0, x1] at height y (normalised page). */
static void heading(double x0, double x1, double y, double chr, const char *text) {
  plvpor(x0, x1, y - 0.02, y + 0.02);
  plwind(0.0, 1.0, 0.0, 1.0);
  plschr(0.0, chr);
  plcol0(C_TEXT);
  plptex(0.5, 0.5, 1.0, 0.0, 0.5, text);
  plschr(0.0, DECO_FIG_CHR);
}

static void maps(fig *g, double left, double bottom, double top) {
  const deco_checkfig *f = g->f;
  char lab[256], hs[32];
  fmt_num(hs, sizeof hs, f->h);
  const char *mname = f->method ? deco_stepper_type_name(f->method) : "method auto";
  size_t in = 0, known = 0;
  for (size_t i = 0; i < f->npoles; i++)
    if (isfinite(g->gz[i]))
      known++, in += g->gz[i] <= 1.0 + INSIDE_TOL;
  if (known == 1)
    snprintf(lab, sizeof lab, "%s at h = %s s: h#gl of the pole %s", mname, hs,
             in ? "inside" : "outside");
  else if (known && in == known)
    snprintf(lab, sizeof lab, "%s at h = %s s: h#gl of all %zu poles inside", mname, hs, known);
  else if (known)
    snprintf(lab, sizeof lab, "%s at h = %s s: h#gl of %zu of the %zu poles inside", mname, hs, in,
             known);
  else if (f->npoles)
    snprintf(lab, sizeof lab, "%s at h = %s s: h#gl of %zu pole%s", mname, hs, f->npoles,
             f->npoles == 1 ? "" : "s");
  else
    snprintf(lab, sizeof lab, "%s at h = %s s: no poles", mname, hs);
  heading(left + 0.02, 0.99, top - 0.012, DECO_FIG_CHR, lab);
  /* The fixed window, with the legend to its right. */
  double mid = bottom + 0.5 * (top - bottom);
  window inset = {INSET_RE0, INSET_RE1, -INSET_IM, INSET_IM};
  double ix1 = left + 0.26;
  map_panel(g, &inset, left + 0.065, ix1, mid + 0.03, top - 0.075);
  size_t beyond = pole_marks(g, &inset, 0);
  plcol0(C_TEXT);
  plschr(0.0, SMALL_CHR);
  plmtex("t", 0.8, 0.5, 0.5,
         beyond ? "the stability regions (arrows: poles beyond)" : "the stability regions");
  plschr(0.0, DECO_FIG_CHR);
  legend(g, ix1 + 0.012, 0.995, mid + 0.2, top - 0.075);
  /* The fitted window. */
  int clipped = 0;
  window w = fitted_window(g, &clipped);
  map_panel(g, &w, left + 0.065, 0.985, bottom + 0.04, mid - 0.075);
  pole_marks(g, &w, 1);
  int shows_inset = inset.x1 - inset.x0 < 0.8 * (w.x1 - w.x0);
  if (shows_inset) {
    /* Where the fixed window lies. */
    plcol0(C_FRAME);
    pllsty(2);
    PLFLT bx[5] = {fmax(inset.x0, w.x0), fmin(inset.x1, w.x1), fmin(inset.x1, w.x1),
                   fmax(inset.x0, w.x0), fmax(inset.x0, w.x0)};
    PLFLT by[5] = {fmax(inset.y0, w.y0), fmax(inset.y0, w.y0), fmin(inset.y1, w.y1),
                   fmin(inset.y1, w.y1), fmax(inset.y0, w.y0)};
    plline(5, bx, by);
    pllsty(1);
  }
  plcol0(C_TEXT);
  plschr(0.0, SMALL_CHR);
  if (clipped)
    snprintf(lab, sizeof lab, "every pole, clipped at |h#gl| = %g (arrows: beyond)", CLIP_Z);
  else
    snprintf(lab, sizeof lab, "every pole, at its own scale%s",
             shows_inset ? " (dashed: the window above)" : "");
  plmtex("t", 0.8, 0.5, 0.5, lab);
  if (f->map_note)
    plmtex("b", 5.2, 0.5, 0.5, f->map_note);
  plschr(0.0, DECO_FIG_CHR);
}

/* ---- The page ---- */

static void colours(void) {
  static const unsigned char text[3] = {0, 0, 0}, resp[3] = {31, 90, 180}, steady[3] = {90, 90, 90},
                             band[3] = {200, 232, 200}, settle[3] = {30, 130, 50},
                             rise[3] = {220, 110, 0}, peak[3] = {150, 40, 160},
                             fill[3] = {196, 218, 244}, in[3] = {0, 100, 0}, out[3] = {215, 25, 25},
                             frame[3] = {150, 150, 150};
  plscmap0n(NCOLOURS);
  plscol0(C_BG, 255, 255, 255);
  set_rgb(C_TEXT, text, 0.0);
  set_rgb(C_RESP, resp, 0.0);
  set_rgb(C_STEADY, steady, 0.0);
  set_rgb(C_BAND, band, 0.0);
  set_rgb(C_SETTLE, settle, 0.0);
  set_rgb(C_RISE, rise, 0.0);
  set_rgb(C_PEAK, peak, 0.0);
  set_rgb(C_FILL, fill, 0.0);
  set_rgb(C_IN, in, 0.0);
  set_rgb(C_OUT, out, 0.0);
  set_rgb(C_FRAME, frame, 0.0);
  for (int k = 0; k < NPALETTE; k++)
    set_rgb(C_METHOD + k, palette[k], 0.0);
  plscol0a(C_BOX, 255, 255, 255, 0.8);
}

static int draw(deco_ctx *ctx, const void *arg, const char *path) {
  fig *g = (fig *)arg;
  (void)ctx;
  deco_fig_begin(g->dev, path);
  colours();
  /* The chosen method's contour in full colour, the others faint. */
  for (int k = 0; k < g->ntypes && k < NPALETTE; k++)
    set_rgb(C_METHOD + k, palette[k], k == g->chosen ? 0.0 : 0.45);
  double top = 0.95, split = 0.6;
  /* Axis labels in plain decimals up to 6 digits (0.004, not 4 x10^-3). */
  plsxax(6, 0);
  plsyax(6, 0);
  responses(g, split, 0.05, top);
  maps(g, split, 0.02, top - 0.01);
  if (g->f->title) {
    char title[512];
    plain(title, sizeof title, g->f->title);
    heading(0.0, 1.0, 0.975, DECO_FIG_CHR, title);
  }
  plend();
  return g->rc;
}

/* ---- Setting up ---- */

static void fig_free(fig *g) {
  deco_free(g->z);
  deco_free(g->gz);
  deco_free(g->cells);
  deco_free(g->rows);
  deco_free(g->gridz);
  deco_free(g->gridg);
  deco_free(g->xs);
  deco_free(g->ys);
}

/* The fixed-step methods of the registry whose region is known, in its
 * order: those with a step limit or an A-stable one (not the exact
 * propagator and the series, whose region is e^z's). */
static void pick_types(deco_ctx *ctx, fig *g) {
  int n = 0;
  const deco_stepper_type *const *all = deco_stepper_types(&n);
  deco_root z0 = {-0.5, 0.0};
  double g0;
  g->chosen = -1;
  for (int i = 0; i < n && g->ntypes < MAX_TYPES; i++) {
    unsigned fl = deco_stepper_type_flags(all[i]);
    if (fl & (DECO_STEPPER_EXACT | DECO_STEPPER_FREE))
      continue;
    if (deco_stepper_type_growth(ctx, all[i], &z0, 1, &g0) != DECO_OK)
      continue;
    if (all[i] == g->f->method)
      g->chosen = g->ntypes;
    g->types[g->ntypes++] = all[i];
  }
}

static int check_input(deco_ctx *ctx, const deco_checkfig *f) {
  if (!f || (f->npoles && !f->poles) || (f->noutputs > 0 && !f->outputs) || (f->nt > 0 && !f->t))
    return DECO_RAISE(ctx, DECO_EINVAL, "check figure: missing data");
  if (!(f->h > 0.0) || !isfinite(f->h))
    return DECO_RAISE(ctx, DECO_EINVAL, "check figure: the step must be positive, not %g", f->h);
  if (f->nt > 0 && (!(f->t_end > 0.0) || !isfinite(f->t_end)))
    return DECO_RAISE(ctx, DECO_EINVAL, "check figure: t_end must be positive, not %g", f->t_end);
  for (size_t k = 0; k < f->nt; k++)
    if (!isfinite(f->t[k]) || f->t[k] < 0.0 || f->t[k] > f->t_end * (1.0 + 1e-12) ||
        (k > 0 && !(f->t[k] >= f->t[k - 1])))
      return DECO_RAISE(ctx, DECO_EINVAL, "check figure: the times must increase in [0, t_end]");
  for (int i = 0; i < f->noutputs; i++)
    if (!f->outputs[i].name || !f->outputs[i].unit)
      return DECO_RAISE(ctx, DECO_EINVAL, "check figure: an output without a name or unit");
  return DECO_OK;
}

int deco_checkfig_write(deco_ctx *ctx, const deco_checkfig *f, deco_outfile *out) {
  int rc = check_input(ctx, f);
  if (rc != DECO_OK)
    return rc;
  const char *dev = out ? deco_fig_device(deco_outfile_path(out)) : NULL;
  if (!dev)
    return DECO_RAISE(ctx, DECO_EINVAL, "figure: a .png, .svg or .pdf file");
  fig g;
  memset(&g, 0, sizeof g);
  g.f = f;
  g.dev = dev;
  g.ctx = ctx;
  g.np = f->noutputs < DECO_FIG_PANELS ? f->noutputs : DECO_FIG_PANELS;
  if (f->noutputs > DECO_FIG_PANELS)
    deco_ctx_warn(ctx, DECO_NOLOC, "the figure shows the first %d of the %d outputs",
                  DECO_FIG_PANELS, f->noutputs);
  pick_types(ctx, &g);
  size_t np = f->npoles + 1;
  g.z = deco_alloc(ctx, np, sizeof *g.z);
  g.gz = deco_alloc(ctx, np, sizeof *g.gz);
  g.cells = deco_alloc(ctx, (size_t)GRID_MAX * GRID_MAX, sizeof *g.cells);
  g.rows = deco_alloc(ctx, GRID_MAX, sizeof *g.rows);
  g.gridz = deco_alloc(ctx, GRID_MAX, sizeof *g.gridz);
  g.gridg = deco_alloc(ctx, GRID_MAX, sizeof *g.gridg);
  g.xs = deco_alloc(ctx, f->nt + 1, sizeof *g.xs);
  g.ys = deco_alloc(ctx, f->nt + 1, sizeof *g.ys);
  if (!g.z || !g.gz || !g.cells || !g.rows || !g.gridz || !g.gridg || !g.xs || !g.ys) {
    fig_free(&g);
    return DECO_ENOMEM;
  }
  for (int i = 0; i < GRID_MAX; i++)
    g.rows[i] = g.cells + (size_t)i * GRID_MAX;
  for (size_t i = 0; i < f->npoles; i++) {
    g.z[i].re = f->h * f->poles[i].re;
    g.z[i].im = f->h * f->poles[i].im;
    g.gz[i] = NAN;
  }
  if (f->method) {
    deco_root z0 = {-0.5, 0.0};
    double g0;
    rc = deco_stepper_type_growth(ctx, f->method, &z0, 1, &g0);
    if (rc == DECO_OK) {
      g.fill = f->method;
      rc = deco_stepper_type_growth(ctx, f->method, g.z, f->npoles, g.gz);
    } else if (rc == DECO_EUNSUPPORTED) {
      /* No region to fill: the poles are drawn without a verdict. */
      deco_ctx_forget_error(ctx);
      rc = DECO_OK;
    }
  }
  if (rc == DECO_OK)
    rc = deco_fig_render(ctx, out, draw, &g);
  fig_free(&g);
  return rc;
}
