/* The figure sink (PLplot, its cairo drivers): one panel per output, the
 * simulated response over t with the exact one dashed under it, the error
 * against exact in a small axis under each panel, and the final value
 * written in the panel.  The aircraft's four outputs give the 2x2 layout
 * of the paper's Fig. 3.
 *
 * Memory is O(outputs x width), never O(samples): each panel keeps, per
 * pixel column of its trace, the least and the largest value of the
 * samples that fall in it (for the run, the exact solution and the error),
 * and draws the envelope through them: a curve of 10^8 samples draws as
 * one of its 800 columns, every extreme kept (a spike one sample wide
 * still shows).
 *
 * The figure is drawn at commit.  PLplot's cairo drivers write to a file
 * they open and close themselves, so they draw into a private temporary
 * (mkstemp in TMPDIR), whose bytes then go through the output module like
 * every other file decosim writes (the temporary, the rename onto the
 * target, the refusal of directories), and the private file is removed.
 * The page, the device and that copy are shared with the check figure
 * (checkfig.c) through observe_impl.h. */
#include "observe_impl.h"

#include <errno.h>
#include <math.h>
#include <plplot/plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MAX_PANELS DECO_FIG_PANELS
/* Pixel columns of one panel's envelope: the panel's width at two panels
 * across, so that a column is a pixel or less. */
#define COLS 800

typedef struct lane {
  double *lo, *hi; /* COLS each: the least and largest value in a column (NaN: none) */
} lane;

typedef struct plot_sink {
  deco_outfile *out; /* borrowed */
  const char *dev;   /* pngcairo, svgcairo, pdfcairo */
  int p, np;         /* outputs, panels drawn */
  double t_end;
  char title[256];
  char **names, **units;
  lane *y, *ex, *err; /* np each */
  double *last, *last_ex;
  int have_exact;
  size_t count;
} plot_sink;

const char *deco_fig_device(const char *path) {
  const char *dot = strrchr(path, '.');
  if (!dot) return NULL;
  if (strcmp(dot, ".png") == 0) return "pngcairo";
  if (strcmp(dot, ".svg") == 0) return "svgcairo";
  if (strcmp(dot, ".pdf") == 0) return "pdfcairo";
  return NULL;
}

void deco_fig_begin(const char *dev, const char *path) {
  plsdev(dev);
  plsfnam(path);
  plspage(0.0, 0.0, DECO_FIG_W, DECO_FIG_H, 0, 0);
  plscolbg(255, 255, 255);
  plscol0(1, 0, 0, 0); /* axes, text */
  plinit();
  /* About 17 px for the labels at 1600x1200 (measured on the PNG). */
  plschr(0.0, DECO_FIG_CHR);
  pladv(0);
}

static void lanes_free(lane *l, int n) {
  for (int i = 0; l && i < n; i++) {
    deco_free(l[i].lo);
    deco_free(l[i].hi);
  }
  deco_free(l);
}

static void plot_free(void *self) {
  plot_sink *s = self;
  if (!s) return;
  int n = s->np > 0 ? s->np : 1;
  for (int i = 0; i < s->np; i++) {
    if (s->names) deco_free(s->names[i]);
    if (s->units) deco_free(s->units[i]);
  }
  deco_free(s->names);
  deco_free(s->units);
  lanes_free(s->y, n);
  lanes_free(s->ex, n);
  lanes_free(s->err, n);
  deco_free(s->last);
  deco_free(s->last_ex);
  deco_free(s);
}

static lane *lanes_alloc(deco_ctx *ctx, int n) {
  lane *l = deco_alloc(ctx, (size_t)n, sizeof *l);
  for (int i = 0; l && i < n; i++) {
    l[i].lo = deco_alloc(ctx, COLS, sizeof(double));
    l[i].hi = deco_alloc(ctx, COLS, sizeof(double));
    if (!l[i].lo || !l[i].hi) {
      lanes_free(l, n);
      return NULL;
    }
    for (int c = 0; c < COLS; c++) l[i].lo[c] = l[i].hi[c] = NAN;
  }
  return l;
}

static int plot_open(deco_ctx *ctx, void *self, const deco_sink_header *h) {
  plot_sink *s = self;
  s->p = h->noutputs;
  s->np = h->noutputs < MAX_PANELS ? h->noutputs : MAX_PANELS;
  /* PLplot ends the process on an empty window (plwind with equal limits):
   * a span of one sample at t = 0 draws over [0, 1]. */
  s->t_end = h->t_end > 0.0 && isfinite(h->t_end) ? h->t_end : 1.0;
  if (h->title) snprintf(s->title, sizeof s->title, "%s", h->title);
  if (h->noutputs > MAX_PANELS)
    deco_ctx_warn(ctx, DECO_NOLOC, "the figure shows the first %d of the %d outputs",
                  MAX_PANELS, h->noutputs);
  int n = s->np > 0 ? s->np : 1;
  s->names = deco_alloc(ctx, (size_t)n, sizeof *s->names);
  s->units = deco_alloc(ctx, (size_t)n, sizeof *s->units);
  s->y = lanes_alloc(ctx, n);
  s->ex = lanes_alloc(ctx, n);
  s->err = lanes_alloc(ctx, n);
  s->last = deco_alloc(ctx, (size_t)n, sizeof *s->last);
  s->last_ex = deco_alloc(ctx, (size_t)n, sizeof *s->last_ex);
  int ok = s->names && s->units && s->y && s->ex && s->err && s->last && s->last_ex;
  for (int i = 0; ok && i < s->np; i++) {
    s->names[i] = deco_strdup(ctx, h->names[i]);
    s->units[i] = deco_strdup(ctx, h->units[i]);
    ok = s->names[i] && s->units[i];
  }
  return ok ? DECO_OK : DECO_ENOMEM;
}

static void widen(lane *l, int c, double v) {
  if (!isfinite(v)) return;
  if (!(l->lo[c] <= v)) l->lo[c] = v;
  if (!(l->hi[c] >= v)) l->hi[c] = v;
}

static int plot_write_exact(deco_ctx *ctx, void *self, size_t k, double t, const double *y,
                            const double *yex) {
  (void)ctx;
  (void)k;
  plot_sink *s = self;
  double f = t / s->t_end; /* t_end > 0 (plot_open) */
  if (!(f > 0.0)) f = 0.0;
  if (f > 1.0) f = 1.0;
  int c = (int)(f * COLS);
  if (c >= COLS) c = COLS - 1;
  for (int i = 0; i < s->np; i++) {
    widen(&s->y[i], c, y[i]);
    s->last[i] = y[i];
    if (yex) {
      widen(&s->ex[i], c, yex[i]);
      widen(&s->err[i], c, y[i] - yex[i]);
      s->last_ex[i] = yex[i];
    }
  }
  if (yex) s->have_exact = 1;
  s->count++;
  return DECO_OK;
}

static int plot_write(deco_ctx *ctx, void *self, double t, const double *y) {
  return plot_write_exact(ctx, self, 0, t, y, NULL);
}

/* The range of lanes a and b (b may be NULL) over their columns, widened a
 * little (and made non-empty). */
static void range_of(const lane *a, const lane *b, double *lo, double *hi) {
  double mn = INFINITY, mx = -INFINITY;
  for (int c = 0; c < COLS; c++) {
    if (a->lo[c] == a->lo[c]) mn = fmin(mn, a->lo[c]), mx = fmax(mx, a->hi[c]);
    if (b && b->lo[c] == b->lo[c]) mn = fmin(mn, b->lo[c]), mx = fmax(mx, b->hi[c]);
  }
  if (!(mn <= mx)) mn = mx = 0.0;
  double pad = 0.05 * (mx - mn);
  if (!isfinite(pad)) pad = 0.0; /* a range beyond DBL_MAX: its ends as they are */
  else if (!(pad > 0.0)) pad = mn != 0.0 ? 0.05 * fabs(mn) : 1.0;
  *lo = mn - pad;
  *hi = mx + pad;
}

/* The envelope of a lane: through each column's least and largest value. */
static void draw_lane(const lane *l, double t_end, PLFLT *xs, PLFLT *ys) {
  int n = 0;
  for (int c = 0; c < COLS; c++) {
    if (l->lo[c] != l->lo[c]) continue;
    double t = (c + 0.5) / COLS * t_end;
    xs[n] = t;
    ys[n++] = l->lo[c];
    if (l->hi[c] != l->lo[c]) {
      xs[n] = t;
      ys[n++] = l->hi[c];
    }
  }
  if (n > 1) plline(n, xs, ys);
}

static void ylabel(char *buf, size_t n, const char *what, const char *unit) {
  if (unit[0]) snprintf(buf, n, "%s [%s]", what, unit);
  else snprintf(buf, n, "%s", what);
}

/* Panel i in the grid cell [x0, x1] x [y0, y1] (normalised page). */
static void draw_panel(const plot_sink *s, int i, double x0, double x1, double y0, double y1,
                       PLFLT *xs, PLFLT *ys) {
  double w = x1 - x0, h = y1 - y0, lo, hi;
  char lab[300];
  /* The response, above. */
  plvpor(x0 + 0.16 * w, x1 - 0.04 * w, y0 + 0.42 * h, y1 - 0.12 * h);
  range_of(&s->y[i], s->have_exact ? &s->ex[i] : NULL, &lo, &hi);
  plcol0(1);
  plwind(0.0, s->t_end, lo, hi);
  plwidth(1.5);
  plbox("bcst", 0.0, 0, "bcnstv", 0.0, 0);
  ylabel(lab, sizeof lab, "", s->units[i]);
  pllab("", s->units[i][0] ? lab : "", s->names[i]);
  if (s->have_exact) {
    plcol0(2);
    pllsty(2);
    plwidth(2.0);
    draw_lane(&s->ex[i], s->t_end, xs, ys);
    pllsty(1);
  }
  plcol0(3);
  plwidth(2.0);
  draw_lane(&s->y[i], s->t_end, xs, ys);
  plwidth(1.5);
  plcol0(1);
  snprintf(lab, sizeof lab, "final %.6g%s%s", s->last[i], s->units[i][0] ? " " : "",
           s->units[i]);
  plmtex("t", 0.6, 1.0, 1.0, lab);
  /* The error against exact, below. */
  plvpor(x0 + 0.16 * w, x1 - 0.04 * w, y0 + 0.15 * h, y0 + 0.37 * h);
  if (s->have_exact) {
    range_of(&s->err[i], NULL, &lo, &hi);
    plwind(0.0, s->t_end, lo, hi);
    plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 3);
    pllab("t [s]", "error", "");
    plcol0(4);
    plwidth(1.5);
    draw_lane(&s->err[i], s->t_end, xs, ys);
    plcol0(1);
  } else {
    plwind(0.0, s->t_end, -1.0, 1.0);
    plbox("bcnst", 0.0, 0, "bc", 0.0, 0);
    pllab("t [s]", "", "");
    plptex(0.5 * s->t_end, 0.0, 1.0, 0.0, 0.5,
           "no exact reference: no exact curve, no error");
  }
}

/* The figure into the file at path. */
static int draw(deco_ctx *ctx, const void *arg, const char *path) {
  const plot_sink *s = arg;
  PLFLT *xs = malloc(2 * COLS * sizeof *xs), *ys = malloc(2 * COLS * sizeof *ys);
  if (!xs || !ys) {
    free(xs);
    free(ys);
    return DECO_RAISE(ctx, DECO_ENOMEM, "figure: out of memory");
  }
  deco_fig_begin(s->dev, path);
  plscol0(2, 110, 110, 110); /* exact, dashed */
  plscol0(3, 31, 90, 180);   /* simulated */
  plscol0(4, 200, 40, 40);   /* error */
  int ncol = s->np <= 1 ? 1 : s->np <= 4 ? 2 : s->np <= 9 ? 3 : 4;
  int nrow = (s->np + ncol - 1) / ncol;
  if (nrow < 1) nrow = 1;
  double top = s->title[0] ? 0.96 : 1.0;
  for (int i = 0; i < s->np; i++) {
    int r = i / ncol, c = i % ncol;
    double x0 = (double)c / ncol, x1 = (double)(c + 1) / ncol;
    double y1 = top - top * r / nrow, y0 = top - top * (r + 1) / nrow;
    draw_panel(s, i, x0, x1, y0, y1, xs, ys);
  }
  if (s->title[0]) {
    plvpor(0.0, 1.0, top, 1.0);
    plwind(0.0, 1.0, 0.0, 1.0);
    plcol0(1);
    plptex(0.5, 0.4, 1.0, 0.0, 0.5, s->title);
  }
  plend();
  free(xs);
  free(ys);
  return DECO_OK;
}

/* Copies the drawn file into the output file's stream. */
static int copy_into(deco_ctx *ctx, const char *from, FILE *to, const char *name) {
  FILE *f = fopen(from, "rb");
  if (!f) return DECO_RAISE(ctx, DECO_EIO, "figure: cannot read back '%s': %s", from,
                            strerror(errno));
  char buf[1 << 15];
  size_t n, total = 0;
  int rc = DECO_OK;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) {
    total += n;
    if (fwrite(buf, 1, n, to) != n) {
      rc = DECO_RAISE(ctx, DECO_EIO, "cannot write '%s': %s", name, strerror(errno));
      break;
    }
  }
  fclose(f);
  if (rc == DECO_OK && total == 0) rc = DECO_RAISE(ctx, DECO_EIO, "figure: PLplot wrote nothing");
  return rc;
}

int deco_fig_render(deco_ctx *ctx, deco_outfile *out,
                    int (*draw_fn)(deco_ctx *ctx, const void *arg, const char *path),
                    const void *arg) {
  const char *dir = getenv("TMPDIR");
  char tmp[4096];
  snprintf(tmp, sizeof tmp, "%s/decosim-figure-XXXXXX", dir && dir[0] ? dir : "/tmp");
  int fd = mkstemp(tmp);
  if (fd < 0)
    return DECO_RAISE(ctx, DECO_EIO, "figure: cannot make a temporary file in %s: %s",
                      dir && dir[0] ? dir : "/tmp", strerror(errno));
  close(fd);
  int rc = draw_fn(ctx, arg, tmp);
  if (rc == DECO_OK)
    rc = copy_into(ctx, tmp, deco_outfile_stream(out), deco_outfile_path(out));
  unlink(tmp);
  if (rc == DECO_OK) rc = deco_outfile_commit(ctx, out);
  return rc;
}

static int plot_commit(deco_ctx *ctx, void *self) {
  plot_sink *s = self;
  return deco_fig_render(ctx, s->out, draw, s);
}

static const char *plot_abort(void *self, int opened) {
  (void)opened;
  plot_sink *s = self;
  return deco_outfile_abort(s->out);
}

static const deco_sink_ops plot_ops = {
    "plot", DECO_SINK_FILE | DECO_SINK_LOSSLESS, plot_open, plot_write, plot_commit,
    plot_abort, plot_free, plot_write_exact,
};

int deco_sink_plot_format(const char *path) { return path && deco_fig_device(path) != NULL; }

deco_sink *deco_sink_plot_alloc_file(deco_ctx *ctx, deco_outfile *out) {
  const char *dev = out ? deco_fig_device(deco_outfile_path(out)) : NULL;
  if (!dev) {
    DECO_RAISE(ctx, DECO_EINVAL, "figure: a .png, .svg or .pdf file");
    return NULL;
  }
  plot_sink *s = deco_alloc(ctx, 1, sizeof *s);
  if (!s) return NULL;
  s->out = out;
  s->dev = dev;
  return deco_sink_wrap(ctx, &plot_ops, s);
}
