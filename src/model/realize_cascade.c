/* The cascade realisation: a transfer function as a series connection of
 * first- and second-order sections (Jackson, "Digital Filters and Signal
 * Processing", 3rd ed., 1996, ch. 11; Oppenheim & Schafer, "Discrete-Time
 * Signal Processing", 6.3: the cascade form keeps each pole pair in a section
 * of its own, so the realisation's sensitivity to rounding is that of the
 * poles and zeros themselves, not that of the expanded coefficients).
 *
 * 1. Poles and zeros: the roots of the denominator and of the numerator
 *    (realize_roots.c), or the zpk block's own values.  A complex pair whose
 *    imaginary part is below 2^-27 of its modulus is taken as a real double
 *    root: that changes the quadratic's constant term by less than half an
 *    ulp and avoids sections with a huge 1/omega in C.
 * 2. Sections, as SciPy's zpk2sos does for analog systems (scipy.signal,
 *    _filter_design.py, zpk2sos with analog=True): repeatedly the remaining
 *    pole closest to the imaginary axis forms a section (with its conjugate,
 *    or with the next real pole closest to the axis, or alone when it is the
 *    last real one), and takes the zeros nearest to it (a complex pair, or
 *    up to two real zeros).  Sections are placed from the output backwards,
 *    so the least damped ones come last.  Unlike zpk2sos, a choice of zeros
 *    is taken only when the zeros left can still be placed in the sections
 *    left (a complex pair needs a second-order section), which covers
 *    zpk2sos's special cases and the ones it misses; and a section of two
 *    real poles without a complex zero pair is split into two first-order
 *    sections, the most benign realisation of a real pole.
 * 3. Gains: every section but the last has unit DC gain where that is
 *    defined (no pole or zero at 0), else unit high-frequency gain where it
 *    is biproper, else unit gain magnitude at j|p| (|p| its largest pole);
 *    the last section takes the remainder, so internal signals stay of the
 *    size of the input.
 * 4. State space per section: a first-order section x' = p x + u; a complex
 *    pair sigma +- j omega in the real modal form A = [sigma omega; -omega
 *    sigma] (normal, so its rounding is that of its eigenvalues), input into
 *    the second state; two real poles with a complex zero pair as A = [p1 0;
 *    1 p2] (two first-order lags in series).  C and D match the section's
 *    numerator, computed in long double from the roots.
 * 5. Assembly: section i's input is section i-1's output y = C x + D u, so
 *    the input row of section i carries the previous sections' output row
 *    (A block lower-triangular) and B only what passes every feed-through.
 *
 * Everything here runs once, when a block is defined. */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "model/model_impl.h"

/* A pair with im below this fraction of its modulus is a real double root. */
#define NEAR_REAL 0x1p-27
/* Backward error (realize_roots.c) above which the realisation warns.  A
 * well-conditioned polynomial gives about 1e-16; 1e-10 means the roots lost
 * six digits more than the coefficients' rounding explains. */
#define WARN_BACKWARD 1e-10

/* A pole or zero: real (im == 0) or the pair re +- j im (im > 0). */
typedef struct root {
  double re, im;
} root;

typedef struct section {
  int order;   /* 1 or 2 */
  int cpole;   /* order 2: 1 for the pair p[0] +- j p[1], 0 for real p[0], p[1] */
  double p[2]; /* order 1: p[0] */
  int nz;      /* zeros, 0..order */
  int czero;   /* 1: the pair z[0] +- j z[1] (nz = 2) */
  double z[2]; /* real zeros otherwise */
  long double g;
} section;

/* ---- Poles and zeros ---- */
/* re + j im (glibc's CMPLXL needs GCC builtins that clang lacks). */
static long double complex cmplx(long double re, long double im) {
  return re + im * (long double complex)I;
}

/* Appends the root re +- j im (im >= 0) to out at k, a near-real pair as two
 * real roots; returns the new count. */
static int add_root(root *out, int k, double re, double im) {
  if (im > 0.0 && im <= NEAR_REAL * hypot(re, im)) {
    out[k].re = re;
    out[k++].im = 0.0;
    im = 0.0;
  }
  out[k].re = re;
  out[k++].im = im;
  return k;
}

static int from_set(const deco_rootset *r, root *out) {
  int k = 0;
  for (int i = 0; i < r->count; i++)
    k = add_root(out, k, r->re[i], r->im[i]);
  return k;
}

/* Given values (a zpk block's): reals and the upper members of pairs.  The
 * degree they make (a pair twice) must be deg when exact, at most deg
 * otherwise, and the lower members must be as many as the upper ones (their
 * pairing was checked by deco_model_set_zpk). */
static int from_given(deco_ctx *ctx, const double *re, const double *im, int n, int deg, int exact,
                      const char *what, root *out, int *count) {
  int d = 0, upper = 0, lower = 0;
  for (int i = 0; i < n; i++) {
    upper += im[i] > 0.0;
    lower += im[i] < 0.0;
    d += im[i] == 0.0 ? 1 : im[i] > 0.0 ? 2 : 0;
  }
  if (upper != lower || d > deg || (exact && d != deg))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "realisation: the %s given make degree %d with %d upper and %d lower "
                      "members of pairs; expected degree %d",
                      what, d, upper, lower, deg);
  int k = 0;
  for (int i = 0; i < n; i++)
    if (im[i] >= 0.0)
      k = add_root(out, k, re[i], im[i]);
  *count = k;
  return DECO_OK;
}

/* ---- Sections: pairing as zpk2sos does, with a feasibility check ---- */

typedef struct pool {
  const root *r;
  int n;
  char *used;
  int ncomplex, nreal; /* unused ones */
} pool;

static void count_kinds(pool *p) {
  for (int i = 0; i < p->n; i++) {
    if (p->r[i].im > 0.0)
      p->ncomplex++;
    else
      p->nreal++;
  }
}

static void take(pool *p, int i) {
  p->used[i] = 1;
  if (p->r[i].im > 0.0)
    p->ncomplex--;
  else
    p->nreal--;
}

/* The unused pole closest to the imaginary axis (ties: the less damped, then
 * the first), among reals only when real_only; -1 when none. */
static int worst(const pool *p, int real_only) {
  int best = -1;
  for (int i = 0; i < p->n; i++) {
    if (p->used[i] || (real_only && p->r[i].im > 0.0))
      continue;
    if (best < 0 || fabs(p->r[i].re) < fabs(p->r[best].re) ||
        (fabs(p->r[i].re) == fabs(p->r[best].re) && p->r[i].im > p->r[best].im))
      best = i;
  }
  return best;
}

/* The unused zero nearest to x: kind 0 any, 1 real, 2 complex; -1 if none. */
static int nearest(const pool *z, root x, int kind, int skip) {
  int best = -1;
  double bd = INFINITY;
  for (int i = 0; i < z->n; i++) {
    int cplx = z->r[i].im > 0.0;
    if (z->used[i] || i == skip || (kind == 1 && cplx) || (kind == 2 && !cplx))
      continue;
    double d = hypot(z->r[i].re - x.re, z->r[i].im - x.im);
    if (best < 0 || d < bd) {
      best = i;
      bd = d;
    }
  }
  return best;
}

/* Whether the zeros left after taking dc pairs and dr reals fit into the
 * sections the unused poles will form (s2 second-order, s1 first-order). */
static int fits(const pool *z, const pool *p, int dc, int dr) {
  int s2 = p->ncomplex + p->nreal / 2, s1 = p->nreal % 2;
  int zc = z->ncomplex - dc, zr = z->nreal - dr;
  return zc <= s2 && zr <= s1 + 2 * (s2 - zc);
}

/* Gives section s the zeros nearest to pole x: for a second-order section a
 * complex pair or up to two reals, the nearest kind first; for a first-order
 * one a real zero; each choice only if the rest still fits. */
static void choose_zeros(pool *z, const pool *p, section *s, root x) {
  int any = nearest(z, x, 0, -1);
  int cfirst = any >= 0 && z->r[any].im > 0.0;
  int c = nearest(z, x, 2, -1), r1 = nearest(z, x, 1, -1);
  int r2 = r1 >= 0 ? nearest(z, x, 1, r1) : -1;
  /* (complex pairs, reals) to take, in order of preference */
  static const int pair_first[4][2] = {{1, 0}, {0, 2}, {0, 1}, {0, 0}};
  static const int real_first[4][2] = {{0, 2}, {0, 1}, {1, 0}, {0, 0}};
  const int(*opt)[2] = cfirst ? pair_first : real_first;
  s->nz = 0;
  for (int k = 0; k < 4; k++) {
    int dc = opt[k][0], dr = opt[k][1];
    if (s->order == 1 && (dc > 0 || dr > 1))
      continue;
    if ((dc && c < 0) || (dr >= 1 && r1 < 0) || (dr == 2 && r2 < 0) || !fits(z, p, dc, dr))
      continue;
    if (dc) {
      take(z, c);
      s->czero = 1;
      s->nz = 2;
      s->z[0] = z->r[c].re;
      s->z[1] = z->r[c].im;
    } else {
      int idx[2] = {r1, r2};
      for (int j = 0; j < dr; j++) {
        take(z, idx[j]);
        s->z[s->nz++] = z->r[idx[j]].re;
      }
    }
    return;
  }
}

/* Forms the sections in reverse (output first) into rev; returns the count. */
static int pair_up(pool *p, pool *z, section *rev) {
  int ns = 0;
  while (p->ncomplex + p->nreal > 0) {
    section *s = &rev[ns++];
    memset(s, 0, sizeof *s);
    int i = worst(p, 0);
    root x = p->r[i];
    take(p, i);
    s->p[0] = x.re;
    if (x.im > 0.0) {
      s->order = 2;
      s->cpole = 1;
      s->p[1] = x.im;
    } else if (p->nreal > 0) {
      int j = worst(p, 1);
      take(p, j);
      s->order = 2;
      s->p[1] = p->r[j].re;
    } else {
      s->order = 1;
    }
    choose_zeros(z, p, s, x);
  }
  return ns;
}

/* Cascade order (input first) from rev, splitting real-pole second-order
 * sections without a complex zero pair into first-order ones (the pole
 * closest to the axis, which chose the zeros, keeps the first of them and
 * comes last).  Returns the count. */
static int unfold(const section *rev, int nrev, section *out) {
  int ns = 0;
  for (int k = nrev - 1; k >= 0; k--) {
    const section *s = &rev[k];
    if (s->order == 1 || s->cpole || s->czero) {
      out[ns++] = *s;
      continue;
    }
    section a = {1, 0, {s->p[1], 0.0}, 0, 0, {0.0, 0.0}, 0.0L};
    section b = {1, 0, {s->p[0], 0.0}, 0, 0, {0.0, 0.0}, 0.0L};
    b.nz = s->nz >= 1;
    b.z[0] = s->z[0];
    a.nz = s->nz == 2;
    a.z[0] = s->z[1];
    out[ns++] = a;
    out[ns++] = b;
  }
  return ns;
}

/* ---- Gains ---- */

/* The section's monic numerator and denominator at s. */
static void section_eval(const section *s, long double complex x, long double complex *num,
                         long double complex *den) {
  if (s->order == 1) {
    *den = x - s->p[0];
  } else if (s->cpole) {
    long double complex pp = cmplx(s->p[0], s->p[1]);
    *den = (x - pp) * (x - conjl(pp));
  } else {
    *den = (x - s->p[0]) * (x - s->p[1]);
  }
  if (s->czero) {
    long double complex zz = cmplx(s->z[0], s->z[1]);
    *num = (x - zz) * (x - conjl(zz));
  } else {
    *num = 1.0L;
    for (int j = 0; j < s->nz; j++)
      *num *= x - s->z[j];
  }
}

/* The gain that normalises a section (see the file comment, step 3). */
static long double unit_gain(const section *s) {
  long double complex num, den;
  section_eval(s, 0.0L, &num, &den);
  if (creall(num) != 0.0L && creall(den) != 0.0L)
    return creall(den) / creall(num);
  if (s->nz == s->order)
    return 1.0L;
  long double r = s->order == 2 && s->cpole ? hypotl(s->p[0], s->p[1]) : fabsl(s->p[0]);
  if (s->order == 2 && !s->cpole && fabsl(s->p[1]) > r)
    r = fabsl(s->p[1]);
  section_eval(s, cmplx(0.0L, r > 0.0L ? r : 1.0L), &num, &den);
  long double g = cabsl(den) / cabsl(num);
  return isfinite(g) && g > 0.0L ? g : 1.0L;
}

static void distribute_gain(section *sec, int ns, double k) {
  long double rest = k;
  for (int i = 0; i + 1 < ns; i++) {
    sec[i].g = unit_gain(&sec[i]);
    rest /= sec[i].g;
  }
  if (ns > 0)
    sec[ns - 1].g = rest;
}

/* ---- State space of one section ---- */

typedef struct ssec {
  int q, in;   /* states; the local row the input enters (B = e_in) */
  double a[4]; /* q-by-q, row-major */
  double c[2], d;
} ssec;

/* Numerator minus denominator, times g: r1 s + r0, with d = g for a
 * biproper section (file comment, step 4). */
static void numerator_rest(const section *s, long double *r1, long double *r0, long double *d) {
  long double g = s->g, sg = s->p[0], w = s->p[1];
  long double a1 = s->cpole ? -2.0L * sg : -(sg + w), a0 = s->cpole ? sg * sg + w * w : sg * w;
  *d = 0.0L;
  if (s->nz == 2) {
    long double n1, n0m; /* n1 and n0 - a0 */
    if (s->czero) {
      long double zr = s->z[0], zi = s->z[1];
      n1 = -2.0L * zr;
      n0m = s->cpole ? (zr - sg) * (zr + sg) + (zi - w) * (zi + w) : zr * zr + zi * zi - a0;
    } else {
      n1 = -((long double)s->z[0] + s->z[1]);
      n0m = (long double)s->z[0] * s->z[1] - a0;
    }
    *d = g;
    *r1 = g * (n1 - a1);
    *r0 = g * n0m;
  } else if (s->nz == 1) {
    *r1 = g;
    *r0 = -g * s->z[0];
  } else {
    *r1 = 0.0L;
    *r0 = g;
  }
}

static void realise_section(const section *s, ssec *o) {
  memset(o, 0, sizeof *o);
  o->q = s->order;
  if (s->order == 1) {
    long double g = s->g;
    o->a[0] = s->p[0];
    o->c[0] = (double)(s->nz ? g * ((long double)s->p[0] - s->z[0]) : g);
    o->d = (double)(s->nz ? g : 0.0L);
    return;
  }
  long double r1, r0, d;
  numerator_rest(s, &r1, &r0, &d);
  o->d = (double)d;
  if (s->cpole) { /* [sigma omega; -omega sigma], B = e2 */
    o->a[0] = o->a[3] = s->p[0];
    o->a[1] = s->p[1];
    o->a[2] = -s->p[1];
    o->in = 1;
    o->c[1] = (double)r1;
    o->c[0] = (double)((r0 + r1 * s->p[0]) / s->p[1]);
  } else { /* [p1 0; 1 p2], B = e1 */
    o->a[0] = s->p[0];
    o->a[2] = 1.0;
    o->a[3] = s->p[1];
    o->c[0] = (double)r1;
    o->c[1] = (double)(r0 + r1 * s->p[1]);
  }
}

/* ---- Assembly ---- */

typedef struct trip {
  int *row, *col;
  double *val;
  size_t n;
} trip;

static void put(trip *t, int r, int c, double v) {
  if (v == 0.0)
    return;
  t->row[t->n] = r;
  t->col[t->n] = c;
  t->val[t->n++] = v;
}

/* Series connection of the sections into out (file comment, step 5). */
static int assemble(deco_ctx *ctx, const ssec *ss, int ns, int n, deco_lti *out) {
  size_t cap = 4 * (size_t)ns + (size_t)n * (size_t)n / 2 + (size_t)n + 4;
  double *cur = deco_alloc(ctx, (size_t)n + 1, sizeof(double));
  trip a = {deco_alloc(ctx, cap, sizeof(int)), deco_alloc(ctx, cap, sizeof(int)),
            deco_alloc(ctx, cap, sizeof(double)), 0};
  trip b = {deco_alloc(ctx, (size_t)n + 1, sizeof(int)),
            deco_alloc(ctx, (size_t)n + 1, sizeof(int)),
            deco_alloc(ctx, (size_t)n + 1, sizeof(double)), 0};
  int st = cur && a.row && a.col && a.val && b.row && b.col && b.val ? DECO_OK : DECO_ENOMEM;
  double dcur = 1.0;
  for (int i = 0, o = 0; !st && i < ns; o += ss[i++].q) {
    const ssec *s = &ss[i];
    for (int j = 0; j < o; j++)
      put(&a, o + s->in, j, cur[j]);
    for (int r = 0; r < s->q; r++)
      for (int c = 0; c < s->q; c++)
        put(&a, o + r, o + c, s->a[r * s->q + c]);
    put(&b, o + s->in, 0, dcur);
    for (int j = 0; j < o; j++)
      cur[j] *= s->d;
    for (int r = 0; r < s->q; r++)
      cur[o + r] = s->c[r];
    dcur *= s->d;
  }
  out->n = n;
  out->nin = out->nout = 1;
  if (!st)
    st = deco_spm_from_triplets(ctx, &out->A, n, n, a.n, a.row, a.col, a.val);
  if (!st)
    st = deco_spm_from_triplets(ctx, &out->B, n, 1, b.n, b.row, b.col, b.val);
  if (!st) { /* C from cur, D from dcur, reusing b's arrays */
    b.n = 0;
    for (int j = 0; j < n; j++)
      put(&b, 0, j, cur[j]);
    st = deco_spm_from_triplets(ctx, &out->C, 1, n, b.n, b.row, b.col, b.val);
  }
  if (!st) {
    b.n = 0;
    put(&b, 0, 0, dcur);
    st = deco_spm_from_triplets(ctx, &out->D, 1, 1, b.n, b.row, b.col, b.val);
  }
  deco_free(cur);
  deco_free(a.row);
  deco_free(a.col);
  deco_free(a.val);
  deco_free(b.row);
  deco_free(b.col);
  deco_free(b.val);
  if (st)
    deco_lti_clear(out);
  return st;
}

/* ---- Entry ---- */

static const char *block_name(const deco_realize_info *info) {
  return info && info->name ? info->name : NULL;
}

/* The numerator d den(s) + b(s) (degree n) into num; its degree, or -1 when
 * it is zero. */
static int full_numerator(const deco_tfcoef *tf, double *num) {
  int m = -1;
  for (int i = 0; i <= tf->n; i++) {
    long double v = i < tf->n ? (long double)tf->b[i] + (long double)tf->d * tf->a[i] : tf->d;
    num[i] = (double)v;
    if (num[i] != 0.0)
      m = i;
  }
  return m;
}

/* Poles and zeros found from the coefficients; warns when they reproduce
 * them poorly. */
static int find_roots(deco_ctx *ctx, const deco_tfcoef *tf, const deco_realize_info *info,
                      double *work, root *pr, int *np, root *zr, int *nz, double *k) {
  int n = tf->n, st;
  deco_rootset rs;
  double eta_p = 0.0, eta_z = 0.0;
  memcpy(work, tf->a, (size_t)n * sizeof(double));
  work[n] = 1.0;
  if ((st = deco_realize_roots(ctx, work, n, &rs, &eta_p)))
    return st;
  *np = from_set(&rs, pr);
  deco_rootset_clear(&rs);
  int m = full_numerator(tf, work);
  *k = m >= 0 ? work[m] : 0.0;
  *nz = 0;
  if (m > 0) {
    if ((st = deco_realize_roots(ctx, work, m, &rs, &eta_z)))
      return st;
    *nz = from_set(&rs, zr);
    deco_rootset_clear(&rs);
  }
  double eta = fmax(eta_p, eta_z);
  if (!(eta <= WARN_BACKWARD)) {
    const char *name = block_name(info);
    deco_ctx_warn(ctx, info ? info->loc : DECO_NOLOC,
                  "realisation of %s%s is ill-conditioned (the roots of its %s reproduce the "
                  "coefficients only to %.1e relative): expect reduced accuracy",
                  name ? "block " : "a transfer function", name ? name : "",
                  eta_p >= eta_z ? "denominator" : "numerator", eta);
  }
  return DECO_OK;
}

static int check_finite(deco_ctx *ctx, const ssec *ss, int ns, const deco_realize_info *info) {
  for (int i = 0; i < ns; i++) {
    int ok = isfinite(ss[i].d) && isfinite(ss[i].c[0]) && isfinite(ss[i].c[1]);
    for (int j = 0; j < 4; j++)
      ok = ok && isfinite(ss[i].a[j]);
    if (!ok) {
      const char *name = block_name(info);
      return DECO_RAISE_AT(ctx, DECO_EVALUE, info ? info->loc : DECO_NOLOC,
                           "realisation of %s%s overflows: a section's coefficient is not finite",
                           name ? "block " : "a transfer function", name ? name : "");
    }
  }
  return DECO_OK;
}

int deco_realize_cascade(deco_ctx *ctx, const deco_tfcoef *tf, const deco_realize_info *info,
                         deco_lti *out) {
  int n = tf->n, np = 0, nz = 0, st;
  double k = 0.0;
  if (n == 0) /* a constant: nothing to factor */
    return deco_realize_companion(ctx, tf, out);
  memset(out, 0, sizeof *out);
  size_t cap = (size_t)n + 2;
  root *pr = deco_alloc(ctx, 2 * cap, sizeof(root));
  double *work = pr ? deco_alloc(ctx, cap, sizeof(double)) : NULL;
  char *used = work ? deco_alloc(ctx, 2 * cap, 1) : NULL;
  section *sec = used ? deco_alloc(ctx, 3 * cap, sizeof(section)) : NULL;
  ssec *ss = sec ? deco_alloc(ctx, cap, sizeof(ssec)) : NULL;
  st = ss ? DECO_OK : DECO_ENOMEM;
  root *zr = pr ? pr + cap : NULL;
  if (!st && info && info->roots_given) {
    k = info->k;
    st = from_given(ctx, info->pre, info->pim, info->np, n, 1, "poles", pr, &np);
    if (!st)
      st = from_given(ctx, info->zre, info->zim, info->nz, n, 0, "zeros", zr, &nz);
  } else if (!st) {
    st = find_roots(ctx, tf, info, work, pr, &np, zr, &nz, &k);
  }
  if (!st) {
    pool pp = {pr, np, used, 0, 0}, zz = {zr, nz, used + cap, 0, 0};
    count_kinds(&pp);
    count_kinds(&zz);
    int nrev = pair_up(&pp, &zz, sec + cap);
    int ns = unfold(sec + cap, nrev, sec);
    distribute_gain(sec, ns, k);
    for (int i = 0; i < ns; i++)
      realise_section(&sec[i], &ss[i]);
    st = check_finite(ctx, ss, ns, info);
    if (!st)
      st = assemble(ctx, ss, ns, n, out);
  }
  deco_free(pr);
  deco_free(work);
  deco_free(used);
  deco_free(sec);
  deco_free(ss);
  return st;
}
