/* The frequency response of one input-output pair (decosim/freq.h).
 *
 * Why a Hessenberg form: G(jw) = c (jwI - A)^-1 b + d needs one solve per
 * frequency.  A dense LU per frequency costs k^3 / 3 complex operations; with
 * A = Q H Q^T (H upper Hessenberg, Q orthogonal; LAPACK dgehrd, Golub & Van
 * Loan 4th ed. 7.4.3, backward stable) the solve with jwI - H is Gaussian
 * elimination between neighbouring rows only, O(k^2) (Laub 1981, "Efficient
 * multivariable frequency response computations", IEEE TAC 26(2)), and
 * G(jw) = (Q^T c^T)^T (jwI - H)^-1 (Q^T b) + d.  Before the reduction the
 * matrix is scaled by a diagonal (dgebal 'S', Parlett & Reinsch 1969) so that
 * a companion realisation of a tf block (rows of very different size) does
 * not lose digits: b and c take the scaling with it.
 *
 * The pair keeps only the states its input reaches and that reach its
 * output (a breadth-first search over the sparsity of A from B's column and
 * back from C's row): the other states do not appear in G, and the reduction
 * is then O(k^3) in the pair's own states (the aircraft: 4 of 16).
 *
 * Crossovers are bracketed by sign changes on the default grid and refined
 * with Brent's zeroin (Brent 1973, ch. 4; the netlib zeroin.f algorithm): on
 * Im G / |G| (the sine of the phase, smooth through -180) for the phase
 * crossovers, on log |G| for the gain crossovers, on |G| / level - 1 for the
 * bandwidth.  Octave's margin finds them as the real roots of polynomials in
 * w built from the transfer function's coefficients, which loses digits for
 * a high-order tf; the bracketing here needs only G itself, to working
 * precision. */
#include "decosim/freq.h"

#include <complex.h>
#include <float.h>
#include <lapack.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A root counts as being at 0 within this of the largest |root|. */
#define ORIGIN_RTOL 1e-8
/* Lightly damped: a peak worth extra grid points. */
#define PEAK_ZETA 0.3
/* A refined crossover is accepted when its residual is within this (a
 * sign change of Im G / |G| across a pole on the axis is not a crossover). */
#define ACCEPT_TOL 1e-6
/* The evaluations between polls of the watch. */
#define POLL_EVERY 64

struct deco_freq {
  size_t k;
  double *h;  /* k * k, upper Hessenberg, row-major (zeros below the subdiagonal) */
  double *bt; /* k: Q^T D^-1 b */
  double *ct; /* k: Q^T D c^T */
  double d;
  double complex *m; /* k * k + k: the solve's workspace */
  deco_root *poles, *zeros;
  size_t np, nz;
  int origin;
};

/* ---- The pair's states ---- */

/* mark[s] |= bit for every state reachable from the seeds already marked
 * bit, along edges s -> t from adj (CSR-like: adj_ptr, adj_idx). */
static void reach(size_t n, const size_t *adj_ptr, const int *adj_idx, unsigned char *mark,
                  unsigned char bit, size_t *queue) {
  size_t head = 0, tail = 0;
  for (size_t s = 0; s < n; s++)
    if (mark[s] & bit)
      queue[tail++] = s;
  while (head < tail) {
    size_t s = queue[head++];
    for (size_t e = adj_ptr[s]; e < adj_ptr[s + 1]; e++) {
      size_t t = (size_t)adj_idx[e];
      if (!(mark[t] & bit)) {
        mark[t] |= bit;
        queue[tail++] = t;
      }
    }
  }
}

/* The kept states of the pair (mark 3) into keep (increasing); returns how
 * many, or (size_t)-1 when out of memory. */
static size_t pair_states(deco_ctx *ctx, const deco_system *sys, int in, int out, size_t *keep) {
  size_t n = deco_system_nstates(sys);
  deco_csr A = deco_system_A(sys), B = deco_system_B(sys), C = deco_system_C(sys);
  size_t nnz = A.rowptr[n];
  unsigned char *mark = deco_alloc(ctx, n + 1, 1);
  size_t *queue = deco_alloc(ctx, n + 1, sizeof *queue);
  size_t *tptr = deco_alloc(ctx, n + 2, sizeof *tptr);
  int *tidx = deco_alloc(ctx, nnz + 1, sizeof *tidx);
  size_t count = (size_t)-1;
  if (mark && queue && tptr && tidx) {
    /* Forward edges c -> r for A(r, c) != 0: A's transpose. */
    for (size_t e = 0; e < nnz; e++)
      if (A.val[e] != 0.0)
        tptr[(size_t)A.col[e] + 2]++;
    for (size_t s = 0; s < n; s++)
      tptr[s + 2] += tptr[s + 1];
    for (size_t r = 0; r < n; r++)
      for (size_t e = A.rowptr[r]; e < A.rowptr[r + 1]; e++)
        if (A.val[e] != 0.0)
          tidx[tptr[(size_t)A.col[e] + 1]++] = (int)r;
    for (size_t r = 0; r < n; r++)
      for (size_t e = B.rowptr[r]; e < B.rowptr[r + 1]; e++)
        if (B.col[e] == in && B.val[e] != 0.0)
          mark[r] |= 1;
    reach(n, tptr, tidx, mark, 1, queue);
    /* Backward edges r -> c: A's own rows (exact zeros stored by
     * cancellation make a harmless extra edge). */
    for (size_t e = C.rowptr[out]; e < C.rowptr[out + 1]; e++)
      if (C.val[e] != 0.0)
        mark[C.col[e]] |= 2;
    reach(n, A.rowptr, A.col, mark, 2, queue);
    count = 0;
    for (size_t s = 0; s < n; s++)
      if (mark[s] == 3)
        keep[count++] = s;
  }
  deco_free(mark);
  deco_free(queue);
  deco_free(tptr);
  deco_free(tidx);
  return count;
}

/* The entry (r, col) of a CSR matrix (0 when not stored). */
static double csr_at(deco_csr m, size_t r, int col) {
  for (size_t e = m.rowptr[r]; e < m.rowptr[r + 1]; e++)
    if (m.col[e] == col)
      return m.val[e];
  return 0.0;
}

/* The dense reduced a (k x k, column-major), b and c of the kept states. */
static void dense_pair(const deco_system *sys, int in, int out, const size_t *keep, size_t k,
                       size_t *where, double *a, double *b, double *c) {
  size_t n = deco_system_nstates(sys);
  deco_csr A = deco_system_A(sys), B = deco_system_B(sys), C = deco_system_C(sys);
  for (size_t s = 0; s < n; s++)
    where[s] = (size_t)-1;
  for (size_t i = 0; i < k; i++)
    where[keep[i]] = i;
  for (size_t i = 0; i < k; i++) {
    size_t r = keep[i];
    for (size_t e = A.rowptr[r]; e < A.rowptr[r + 1]; e++) {
      size_t j = where[A.col[e]];
      if (j != (size_t)-1)
        a[i + j * k] += A.val[e];
    }
    b[i] = csr_at(B, r, in);
  }
  for (size_t e = C.rowptr[out]; e < C.rowptr[out + 1]; e++) {
    size_t j = where[C.col[e]];
    if (j != (size_t)-1)
      c[j] += C.val[e];
  }
}

/* ---- Hessenberg form ---- */

static int hessenberg(deco_ctx *ctx, deco_freq *f, double *a, const double *b, const double *c) {
  int k = (int)f->k, one = 1, ilo = 1, ihi = k, info = 0, lwork = -1;
  double *scale = deco_alloc(ctx, f->k, sizeof *scale);
  double *tau = deco_alloc(ctx, f->k, sizeof *tau);
  double query = 0.0, q2 = 0.0;
  if (!scale || !tau) {
    deco_free(scale);
    deco_free(tau);
    return DECO_ENOMEM;
  }
  LAPACK_dgebal("S", &k, a, &k, &ilo, &ihi, scale, &info);
  /* A_bal = S^-1 A S: b takes S^-1, c takes S. */
  for (size_t i = 0; i < f->k; i++) {
    f->bt[i] = b[i] / scale[i];
    f->ct[i] = c[i] * scale[i];
  }
  LAPACK_dgehrd(&k, &ilo, &ihi, a, &k, tau, &query, &lwork, &info);
  LAPACK_dormhr("L", "T", &k, &one, &ilo, &ihi, a, &k, tau, f->bt, &k, &q2, &lwork, &info);
  lwork = (int)fmax(fmax(query, q2), (double)k) + 1;
  double *work = deco_alloc(ctx, (size_t)lwork, sizeof *work);
  int rc = work ? DECO_OK : DECO_ENOMEM;
  if (rc == DECO_OK) {
    deco_ctx_block_begin(ctx);
    LAPACK_dgehrd(&k, &ilo, &ihi, a, &k, tau, work, &lwork, &info);
    if (info == 0)
      LAPACK_dormhr("L", "T", &k, &one, &ilo, &ihi, a, &k, tau, f->bt, &k, work, &lwork, &info);
    if (info == 0)
      LAPACK_dormhr("L", "T", &k, &one, &ilo, &ihi, a, &k, tau, f->ct, &k, work, &lwork, &info);
    deco_ctx_block_end(ctx);
    if (info != 0)
      rc =
          DECO_RAISE(ctx, DECO_ELAPACK, "frequency response: dgehrd/dormhr failed (info %d)", info);
  }
  /* Row-major for the solves (deco_freq_eval). */
  for (size_t j = 0; rc == DECO_OK && j < f->k; j++)
    for (size_t i = 0; i < f->k; i++)
      f->h[i * f->k + j] = i <= j + 1 ? a[i + j * f->k] : 0.0;
  deco_free(work);
  deco_free(scale);
  deco_free(tau);
  return rc;
}

/* ---- Poles and zeros ---- */

/* The invariant zeros of (a, b, c, d) (deco_ss_invariant_zeros: SLICOT
 * AB08ND and dggev, as Octave's zero). */
static int pair_zeros(deco_ctx *ctx, deco_freq *f, const double *a, const double *b,
                      const double *c) {
  int n = (int)f->k, nz = 0;
  if (!(f->zeros = deco_alloc(ctx, f->k + 1, sizeof *f->zeros)))
    return DECO_ENOMEM;
  int rc = deco_ss_invariant_zeros(ctx, n, 1, 1, a, b, c, &f->d, 0.0, f->zeros, &nz);
  f->nz = rc == DECO_OK ? (size_t)nz : 0;
  return rc;
}

/* The largest |root| of both lists, and whether r is at 0 against it. */
static double root_scale(const deco_freq *f) {
  double s = 0.0;
  for (size_t i = 0; i < f->np; i++)
    s = fmax(s, hypot(f->poles[i].re, f->poles[i].im));
  for (size_t i = 0; i < f->nz; i++)
    s = fmax(s, hypot(f->zeros[i].re, f->zeros[i].im));
  return s;
}

static int at_origin(deco_root r, double scale) {
  return hypot(r.re, r.im) <= ORIGIN_RTOL * scale;
}

static int origin_order(const deco_freq *f) {
  double s = root_scale(f);
  int k = 0;
  for (size_t i = 0; i < f->nz; i++)
    k += at_origin(f->zeros[i], s);
  for (size_t i = 0; i < f->np; i++)
    k -= at_origin(f->poles[i], s);
  return k;
}

/* ---- The pair ---- */

deco_freq *deco_freq_alloc(deco_ctx *ctx, const deco_system *sys, int in, int out) {
  if (!sys || in < 0 || in >= deco_system_ninputs(sys) || out < 0 ||
      out >= deco_system_noutputs(sys)) {
    DECO_RAISE(ctx, DECO_EINVAL, "frequency response: no input %d or output %d", in, out);
    return NULL;
  }
  size_t n = deco_system_nstates(sys);
  size_t *keep = deco_alloc(ctx, n + 1, sizeof *keep);
  deco_freq *f = deco_alloc(ctx, 1, sizeof *f);
  if (!keep || !f) {
    deco_free(keep);
    deco_free(f);
    return NULL;
  }
  size_t k = pair_states(ctx, sys, in, out, keep);
  int rc = k == (size_t)-1 ? DECO_ENOMEM : DECO_OK;
  if (rc == DECO_OK && k > DECO_FREQ_MAX_STATES)
    rc = DECO_RAISE(ctx, DECO_ELIMIT,
                    "the pair %s -> %s keeps %zu states: the frequency response is limited to "
                    "%d (a dense Hessenberg form)",
                    deco_system_input_name(sys, in), deco_system_output_name(sys, out), k,
                    DECO_FREQ_MAX_STATES);
  double *a = NULL, *b = NULL, *c = NULL, *a2 = NULL;
  size_t *where = NULL;
  if (rc == DECO_OK) {
    f->k = k;
    f->d = csr_at(deco_system_D(sys), (size_t)out, in);
    size_t kk = k * k + 1;
    a = deco_alloc(ctx, kk, sizeof *a);
    a2 = deco_alloc(ctx, kk, sizeof *a2);
    b = deco_alloc(ctx, k + 1, sizeof *b);
    c = deco_alloc(ctx, k + 1, sizeof *c);
    where = deco_alloc(ctx, n + 1, sizeof *where);
    f->h = deco_alloc(ctx, kk, sizeof *f->h);
    f->bt = deco_alloc(ctx, k + 1, sizeof *f->bt);
    f->ct = deco_alloc(ctx, k + 1, sizeof *f->ct);
    f->m = deco_alloc(ctx, kk + k, sizeof *f->m);
    f->poles = deco_alloc(ctx, k + 1, sizeof *f->poles);
    if (!a || !a2 || !b || !c || !where || !f->h || !f->bt || !f->ct || !f->m || !f->poles)
      rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK) {
    dense_pair(sys, in, out, keep, k, where, a, b, c);
    for (size_t i = 0; i < k * k; i++)
      if (!isfinite(a[i]))
        rc = DECO_RAISE(ctx, DECO_EVALUE, "frequency response: A is not finite");
  }
  if (rc == DECO_OK && k > 0) {
    memcpy(a2, a, k * k * sizeof *a);
    rc = deco_analysis_eig(ctx, (int)k, a, f->poles);
  }
  if (rc == DECO_OK && k > 0) {
    f->np = k;
    rc = pair_zeros(ctx, f, a, b, c);
  }
  if (rc == DECO_OK && k > 0)
    rc = hessenberg(ctx, f, a2, b, c);
  if (rc == DECO_OK)
    f->origin = origin_order(f);
  deco_free(keep);
  deco_free(where);
  deco_free(a);
  deco_free(a2);
  deco_free(b);
  deco_free(c);
  if (rc != DECO_OK) {
    deco_freq_free(f);
    return NULL;
  }
  return f;
}

void deco_freq_free(deco_freq *f) {
  if (!f)
    return;
  deco_free(f->h);
  deco_free(f->bt);
  deco_free(f->ct);
  deco_free(f->m);
  deco_free(f->poles);
  deco_free(f->zeros);
  deco_free(f);
}

size_t deco_freq_nstates(const deco_freq *f) {
  return f->k;
}

const deco_root *deco_freq_poles(const deco_freq *f, size_t *n) {
  *n = f->np;
  return f->poles;
}

const deco_root *deco_freq_zeros(const deco_freq *f, size_t *n) {
  *n = f->nz;
  return f->zeros;
}

int deco_freq_origin_order(const deco_freq *f) {
  return f->origin;
}

/* ---- G(jw) ---- */

void deco_freq_eval(deco_freq *f, double w, double *re, double *im) {
  /* Row-major (f->h too): the elimination adds row j to row j + 1 and the
   * back substitution takes a row's dot product, both contiguous (column-
   * major storage took 62 s against 46 s for `bode` on 2000 states). */
  size_t k = f->k;
  double complex *m = f->m, *x = f->m + k * k, s = w * I;
  for (size_t i = 0; i < k; i++) {
    size_t j0 = i > 0 ? i - 1 : 0;
    for (size_t j = j0; j < k; j++)
      m[i * k + j] = -f->h[i * k + j];
    m[i * k + i] += s;
    x[i] = f->bt[i];
  }
  /* Elimination with partial pivoting between rows j and j + 1 (the only
   * row below the diagonal that has an entry in column j). */
  for (size_t j = 0; j + 1 < k; j++) {
    double complex *r0 = m + j * k, *r1 = m + (j + 1) * k;
    if (cabs(r1[j]) > cabs(r0[j])) {
      for (size_t c = j; c < k; c++) {
        double complex t = r0[c];
        r0[c] = r1[c];
        r1[c] = t;
      }
      double complex t = x[j];
      x[j] = x[j + 1];
      x[j + 1] = t;
    }
    if (r0[j] == 0.0)
      continue; /* the column is 0: singular, found below */
    double complex l = r1[j] / r0[j];
    if (l == 0.0)
      continue;
    for (size_t c = j + 1; c < k; c++)
      r1[c] -= l * r0[c];
    x[j + 1] -= l * x[j];
  }
  for (size_t i = k; i-- > 0;) {
    const double complex *r = m + i * k;
    if (r[i] == 0.0) {
      *re = *im = INFINITY;
      return;
    }
    double complex t = x[i];
    for (size_t c = i + 1; c < k; c++)
      t -= r[c] * x[c];
    x[i] = t / r[i];
  }
  double complex g = f->d;
  for (size_t i = 0; i < k; i++)
    g += f->ct[i] * x[i];
  *re = creal(g);
  *im = cimag(g);
}

/* ---- The grid ---- */

void deco_freq_range(const deco_freq *f, double *w_min, double *w_max) {
  double s = root_scale(f), lo = INFINITY, hi = 0.0;
  for (size_t i = 0; i < f->np + f->nz; i++) {
    deco_root r = i < f->np ? f->poles[i] : f->zeros[i - f->np];
    if (at_origin(r, s))
      continue;
    lo = fmin(lo, hypot(r.re, r.im));
    hi = fmax(hi, hypot(r.re, r.im));
  }
  double dmin = 0.0, dmax = 2.0;
  if (hi > 0.0) {
    dmin = floor(log10(lo));
    dmax = ceil(log10(hi));
    double pad = dmin == dmax ? 2.0 : 1.0;
    dmin -= pad;
    dmax += pad;
  }
  *w_min = pow(10.0, dmin);
  *w_max = pow(10.0, dmax);
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int deco_freq_grid(deco_ctx *ctx, const deco_freq *f, double w_min, double w_max, size_t points,
                   double **w, size_t *n) {
  *w = NULL;
  *n = 0;
  if (!(w_min > 0.0 && w_max > w_min && isfinite(w_max)))
    return DECO_RAISE(ctx, DECO_EINVAL, "frequency grid: 0 < w_min < w_max (got %g, %g)", w_min,
                      w_max);
  double l0 = log10(w_min), l1 = log10(w_max);
  double want = points ? (double)points : ceil((l1 - l0) * DECO_FREQ_PER_DECADE) + 1.0;
  if (want < 2.0)
    want = 2.0;
  if (want > DECO_FREQ_MAX_POINTS)
    return DECO_RAISE(ctx, DECO_ELIMIT, "frequency grid: %.0f points, more than %d", want,
                      DECO_FREQ_MAX_POINTS);
  size_t nlog = (size_t)want;
  size_t cap = nlog + f->np + f->nz + f->np * DECO_FREQ_PEAK_POINTS;
  double *v = deco_alloc(ctx, cap, sizeof *v);
  if (!v)
    return DECO_ENOMEM;
  size_t m = 0;
  for (size_t i = 0; i < nlog; i++)
    v[m++] = i == 0          ? w_min
             : i + 1 == nlog ? w_max
                             : pow(10.0, l0 + (l1 - l0) * (double)i / (double)(nlog - 1));
  for (size_t i = 0; i < f->np + f->nz; i++) {
    deco_root r = i < f->np ? f->poles[i] : f->zeros[i - f->np];
    double a = hypot(r.re, r.im);
    if (a > w_min && a < w_max)
      v[m++] = a;
    if (i >= f->np || r.im <= 0.0 || a == 0.0)
      continue;
    /* A lightly damped pole: its peak is about 2 zeta |p| wide. */
    double zeta = fabs(r.re) / a;
    if (zeta >= PEAK_ZETA)
      continue;
    double z = fmax(zeta, 1e-9);
    for (int t = 0; t < DECO_FREQ_PEAK_POINTS; t++) {
      double u = a * (1.0 + z * (8.0 * t / (DECO_FREQ_PEAK_POINTS - 1) - 4.0));
      if (u > w_min && u < w_max)
        v[m++] = u;
    }
  }
  qsort(v, m, sizeof *v, cmp_double);
  size_t u = 0;
  for (size_t i = 0; i < m; i++)
    if (u == 0 || v[i] > v[u - 1])
      v[u++] = v[i];
  *w = v;
  *n = u;
  return DECO_OK;
}

/* ---- The response ---- */

static double deg_of(double re, double im) {
  return atan2(im, re) * (180.0 / 3.14159265358979323846);
}

int deco_freq_response(deco_ctx *ctx, deco_freq *f, const double *w, size_t n, double *mag_db,
                       double *phase_deg) {
  for (size_t i = 0; i < n; i++)
    if (!(w[i] > 0.0 && isfinite(w[i])) || (i > 0 && !(w[i] > w[i - 1])))
      return DECO_RAISE(ctx, DECO_EINVAL,
                        "frequency response: the frequencies must be "
                        "positive and increasing");
  if (n == 0)
    return DECO_OK;
  double *path = NULL;
  size_t np = 0;
  if (n > 1 && w[n - 1] > w[0]) {
    int rc = deco_freq_grid(ctx, f, w[0], w[n - 1], 0, &path, &np);
    if (rc != DECO_OK)
      return rc;
  }
  /* Along the merge of w and the path, unwrapping; the values at w kept. */
  size_t i = 0, j = 0, steps = 0;
  double prev = NAN, centre = 90.0 * f->origin;
  int rc = DECO_OK;
  while (i < n && rc == DECO_OK) {
    int is_out = j >= np || w[i] <= path[j];
    double x = is_out ? w[i] : path[j];
    if (is_out && j < np && path[j] == w[i])
      j++;
    double re, im;
    deco_freq_eval(f, x, &re, &im);
    double mag = hypot(re, im), ph = NAN;
    if (isfinite(mag) && mag > 0.0) {
      ph = deg_of(re, im);
      if (isnan(prev)) {
        /* The first branch: in (centre - 180, centre + 180]. */
        ph += 360.0 * ceil((centre - 180.0 - ph) / 360.0);
        if (ph <= centre - 180.0)
          ph += 360.0;
      } else {
        ph += 360.0 * round((prev - ph) / 360.0);
      }
      prev = ph;
    }
    if (is_out) {
      mag_db[i] = isfinite(mag) && mag > 0.0 ? 20.0 * log10(mag) : NAN;
      phase_deg[i] = ph;
      i++;
    } else {
      j++;
    }
    if (++steps % POLL_EVERY == 0)
      rc = deco_ctx_poll(ctx);
  }
  deco_free(path);
  return rc;
}

/* ---- Brent's zeroin ---- */

typedef enum { F_PHASE, F_GAIN, F_LEVEL } fkind;

typedef struct fun {
  deco_freq *f;
  fkind kind;
  double level;
} fun;

static double fval(const fun *u, double w) {
  double re, im;
  deco_freq_eval(u->f, w, &re, &im);
  double mag = hypot(re, im);
  switch (u->kind) {
  case F_PHASE:
    return mag > 0.0 && isfinite(mag) ? im / mag : NAN;
  case F_GAIN:
    return log(mag);
  default:
    return mag / u->level - 1.0;
  }
}

/* A zero of u in [a, b] with fa, fb of opposite signs (or one 0), to about
 * 4 eps |x| (Brent 1973, ch. 4, as netlib's zeroin.f). */
static double zeroin(const fun *u, double a, double b, double fa, double fb) {
  double c = a, fc = fa, d = b - a, e = d;
  for (int it = 0; it < 200; it++) {
    if ((fb > 0.0) == (fc > 0.0)) {
      c = a;
      fc = fa;
      d = e = b - a;
    }
    if (fabs(fc) < fabs(fb)) {
      a = b;
      b = c;
      c = a;
      fa = fb;
      fb = fc;
      fc = fa;
    }
    double tol = 2.0 * DBL_EPSILON * fabs(b) + 1e-300, xm = 0.5 * (c - b);
    if (fabs(xm) <= tol || fb == 0.0)
      return b;
    if (fabs(e) >= tol && fabs(fa) > fabs(fb)) {
      double s = fb / fa, p, q;
      if (a == c) {
        p = 2.0 * xm * s;
        q = 1.0 - s;
      } else {
        double r = fb / fc;
        q = fa / fc;
        p = s * (2.0 * xm * q * (q - r) - (b - a) * (r - 1.0));
        q = (q - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (p > 0.0)
        q = -q;
      p = fabs(p);
      if (2.0 * p < fmin(3.0 * xm * q - fabs(tol * q), fabs(e * q))) {
        e = d;
        d = p / q;
      } else {
        d = xm;
        e = d;
      }
    } else {
      d = xm;
      e = d;
    }
    a = b;
    fa = fb;
    b += fabs(d) > tol ? d : (xm > 0.0 ? tol : -tol);
    fb = fval(u, b);
  }
  return b;
}

/* ---- Margins ---- */

static int cmp_gm(const void *pa, const void *pb) {
  const deco_gain_margin *a = pa, *b = pb;
  int ga = a->factor >= 1.0, gb = b->factor >= 1.0;
  if (ga != gb)
    return gb - ga; /* at least 0 dB first */
  if (ga)
    return (a->factor > b->factor) - (a->factor < b->factor);
  return (a->factor < b->factor) - (a->factor > b->factor);
}

static int cmp_pm(const void *pa, const void *pb) {
  const deco_phase_margin *a = pa, *b = pb;
  return (a->deg > b->deg) - (a->deg < b->deg);
}

const char *deco_freq_note_text(int note) {
  switch (note) {
  case DECO_FREQ_NOTE_NO_PHASE_CROSSOVER:
    return "no phase crossover: the phase never reaches -180 degrees (mod 360) where Re G < 0";
  case DECO_FREQ_NOTE_NO_GAIN_CROSSOVER:
    return "no gain crossover: |G| never crosses 1 (0 dB)";
  case DECO_FREQ_NOTE_POLE_AT_ZERO:
    return "G(0) is infinite: a pole at s = 0";
  case DECO_FREQ_NOTE_ZERO_AT_ZERO:
    return "G(0) is 0: a zero at s = 0";
  case DECO_FREQ_NOTE_NO_DROP:
    return "|G| stays above |G(0)| - 3 dB in the range searched";
  default:
    return NULL;
  }
}

void deco_freq_margins_clear(deco_freq_margins *m) {
  deco_free(m->gm);
  deco_free(m->pm);
  memset(m, 0, sizeof *m);
}

/* The crossovers between grid points (re, im at each of w[0..n-1]). */
static void crossovers(deco_freq *f, const double *w, const double *re, const double *im, size_t n,
                       deco_freq_margins *m) {
  fun ph = {f, F_PHASE, 0.0}, gn = {f, F_GAIN, 0.0};
  for (size_t i = 0; i + 1 < n; i++) {
    double m0 = hypot(re[i], im[i]), m1 = hypot(re[i + 1], im[i + 1]);
    if (!(isfinite(m0) && isfinite(m1) && m0 > 0.0 && m1 > 0.0))
      continue;
    double p0 = im[i] / m0, p1 = im[i + 1] / m1;
    if ((p0 < 0.0) != (p1 < 0.0) && (re[i] < 0.0 || re[i + 1] < 0.0)) {
      double x = p1 == 0.0 ? w[i + 1] : zeroin(&ph, w[i], w[i + 1], p0, p1), a, b;
      deco_freq_eval(f, x, &a, &b);
      double g = hypot(a, b);
      if (a < 0.0 && fabs(b) <= ACCEPT_TOL * g)
        m->gm[m->ngm++] = (deco_gain_margin){x, -20.0 * log10(g), 1.0 / g};
    }
    double g0 = log(m0), g1 = log(m1);
    if ((g0 < 0.0) != (g1 < 0.0)) {
      double x = g1 == 0.0 ? w[i + 1] : zeroin(&gn, w[i], w[i + 1], g0, g1), a, b;
      deco_freq_eval(f, x, &a, &b);
      double g = hypot(a, b);
      if (fabs(g - 1.0) <= ACCEPT_TOL) {
        double deg = 180.0 + deg_of(a, b);
        m->pm[m->npm++] = (deco_phase_margin){x, deg == 0.0 ? 360.0 : deg};
      }
    }
  }
}

/* G(0), its note, and the bandwidth from the grid. */
static void dc_and_bandwidth(deco_freq *f, const double *w, const double *re, const double *im,
                             size_t n, deco_freq_margins *m) {
  m->dc_gain = m->bandwidth = NAN;
  if (f->origin < 0) {
    m->dc_note = m->bw_note = DECO_FREQ_NOTE_POLE_AT_ZERO;
    return;
  }
  if (f->origin > 0) {
    m->dc_gain = 0.0;
    m->bw_note = DECO_FREQ_NOTE_ZERO_AT_ZERO;
    return;
  }
  double r0, i0;
  deco_freq_eval(f, 0.0, &r0, &i0);
  if (!isfinite(r0)) {
    m->dc_note = m->bw_note = DECO_FREQ_NOTE_POLE_AT_ZERO;
    return;
  }
  m->dc_gain = r0;
  if (r0 == 0.0) {
    m->bw_note = DECO_FREQ_NOTE_ZERO_AT_ZERO;
    return;
  }
  fun lv = {f, F_LEVEL, fabs(r0) * pow(10.0, -3.0 / 20.0)};
  double wa = 0.0, fa = fabs(r0) / lv.level - 1.0;
  for (size_t i = 0; i < n; i++) {
    double fb = hypot(re[i], im[i]) / lv.level - 1.0;
    if (fb < 0.0) {
      m->bandwidth = zeroin(&lv, wa, w[i], fa, fb);
      return;
    }
    if (isfinite(fb)) {
      wa = w[i];
      fa = fb;
    }
  }
  m->bw_note = DECO_FREQ_NOTE_NO_DROP;
}

int deco_freq_margins_find(deco_ctx *ctx, deco_freq *f, double w_lo, double w_hi,
                           deco_freq_margins *m) {
  memset(m, 0, sizeof *m);
  double *w = NULL;
  size_t n = 0;
  int rc = deco_freq_grid(ctx, f, w_lo, w_hi, 0, &w, &n);
  if (rc != DECO_OK)
    return rc;
  double *re = deco_alloc(ctx, 2 * n, sizeof *re), *im = re ? re + n : NULL;
  m->gm = deco_alloc(ctx, n, sizeof *m->gm);
  m->pm = deco_alloc(ctx, n, sizeof *m->pm);
  if (!re || !m->gm || !m->pm)
    rc = DECO_ENOMEM;
  for (size_t i = 0; rc == DECO_OK && i < n; i++) {
    deco_freq_eval(f, w[i], &re[i], &im[i]);
    if (i % POLL_EVERY == 0)
      rc = deco_ctx_poll(ctx);
  }
  if (rc == DECO_OK) {
    m->search_min = w_lo;
    m->search_max = w_hi;
    crossovers(f, w, re, im, n, m);
    qsort(m->gm, m->ngm, sizeof *m->gm, cmp_gm);
    qsort(m->pm, m->npm, sizeof *m->pm, cmp_pm);
    m->gm_note = m->ngm ? DECO_FREQ_NOTE_NONE : DECO_FREQ_NOTE_NO_PHASE_CROSSOVER;
    m->pm_note = m->npm ? DECO_FREQ_NOTE_NONE : DECO_FREQ_NOTE_NO_GAIN_CROSSOVER;
    dc_and_bandwidth(f, w, re, im, n, m);
  }
  deco_free(w);
  deco_free(re);
  if (rc != DECO_OK)
    deco_freq_margins_clear(m);
  return rc;
}
