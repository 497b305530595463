/* Extreme poles of large systems by the implicitly restarted Arnoldi method
 * (Sorensen, "Implicit application of polynomial filters in a k-step Arnoldi
 * method", SIAM J. Matrix Anal. Appl. 13, 1992; Lehoucq, Sorensen & Yang,
 * ARPACK Users' Guide, SIAM 1998), through ARPACK-NG's dnaupd in regular mode
 * (OP = A, B = I) with exact shifts, matrix-free: each request of the reverse
 * communication loop is one product with A's CSR.
 *
 * Two runs: "LM" on A (largest magnitude), then "LR" (largest real part) on
 * A + sigma I with sigma twice the largest |Ritz value| of the first run
 * (twice, so that A + sigma I is not 0 when A is a multiple of I: dnaupd's
 * first step applies OP to the start vector and stops at a zero result).  The
 * Krylov spaces and the exact shifts of A and A + sigma I are the same, so the
 * shift changes nothing but ARPACK's stopping test, ||r|| <= tol |theta|: on
 * A that test is relative to the rightmost eigenvalue itself, which is tiny
 * next to ||A|| in a stiff model and 0 at an integrator (where it can never
 * pass); on A + sigma I it is relative to the spectral scale, as the stability
 * decision (DECO_AXIS_RTOL) is.
 *
 * What is returned is chosen here, not by dneupd: after dnaupd stops, every
 * Ritz value of the final Hessenberg matrix and its Ritz estimate (the
 * residual norm ||A x - theta x|| of its unit Ritz vector) are in workl at
 * ipntr(6..8), as dnaupd documents.  With rvec = false dneupd does no more
 * than copy the first iparam(5) of them (those that met dnaupd's tol); we
 * also want those that met the looser acceptance test when the restarts ran
 * out, so we read the arrays directly and dneupd is not needed.
 *
 * Not thread-safe: dnaupd and the routines under it keep their state between
 * reverse-communication calls in Fortran SAVE variables (and dgetv0 its
 * random seed), so two threads must not be inside this file at once.  The
 * starting vector is ours (info = 1 on entry), a fixed pseudo-random vector,
 * so that a result does not depend on earlier calls in the process. */
#include <arpack/arpack.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "analysis_impl.h"

/* dnaupd's stopping tolerance (relative to |theta|, i.e. to the spectral
 * scale for both runs, see above): well separated extreme eigenvalues come
 * out to about this accuracy times their condition number. */
#define ARPACK_TOL 1e-10
/* A Ritz value is returned ("converged") when its Ritz estimate is at most
 * ACCEPT_TOL times the spectral scale.  Far looser than ARPACK_TOL: in a
 * heavily clustered spectrum (the chain benchmark) nothing meets ARPACK_TOL in
 * bounded time, while a Ritz value with this residual still gives the
 * spectral radius and the rightmost real part to a few digits. */
#define ACCEPT_TOL 1e-3
/* Work per run, in units of n ncv^2 (a restart costs about 4 n ncv^2 flops
 * for the orthogonalisation and the implicit shifts, plus ncv - nev products
 * with A).  The basis size ncv is sqrt(WORK_BUDGET / (TARGET_ITERS n)) within
 * [NCV_MIN, NCV_MAX], and at least 2 nev + 1: a large basis where restarts
 * are cheap (the rightmost eigenvalues of a model sit inside its spectrum,
 * behind the fast modes, and need it: in a first version of the 3000-state
 * unit test, reals -0.2 - 0.01 j beside pairs up to +-15.5j, no rightmost
 * value met ARPACK_TOL in 300 restarts with 20 vectors, all six did in 220
 * with 40), the smallest where they are not.  Restarts per run: WORK_BUDGET / (n ncv^2) within
 * [ITER_MIN, ITER_MAX]. */
#define WORK_BUDGET 2.5e9
#define TARGET_ITERS 100.0
#define NCV_MIN 20
#define NCV_MAX 40
#define ITER_MIN 8
#define ITER_MAX 300

/* One real Ritz value or one conjugate pair (im > 0). */
typedef struct unit {
  double re, im, bound;
  int id; /* eigenvalue index in the dense path; -1 for Ritz values */
} unit;

typedef struct arnoldi {
  deco_csr A;
  int n, nev, ncv, lworkl, maxiter;
  double *start, *resid, *v, *workd, *workl;
  /* An operator instead of A (deco_analysis_operator_radius), and the first
   * error it gave. */
  int (*op)(void *user, const double *x, double *y);
  void *user;
  int op_status;
} arnoldi;

static int cmp_canonical(const void *pa, const void *pb) {
  const unit *a = pa, *b = pb;
  if (a->re != b->re)
    return a->re > b->re ? -1 : 1;
  if (a->im != b->im)
    return a->im < b->im ? -1 : 1;
  return 0;
}

static int cmp_magnitude(const void *pa, const void *pb) {
  const unit *a = pa, *b = pb;
  double ma = hypot(a->re, a->im), mb = hypot(b->re, b->im);
  if (ma != mb)
    return ma > mb ? -1 : 1;
  return cmp_canonical(pa, pb);
}

/* Sorts u (nu units) by the wanted order and keeps the first ones up to nev
 * eigenvalues (a pair counts two; one that straddles the limit is kept whole,
 * so at most nev + 1).  Returns the number of units kept. */
static int keep_wanted(unit *u, int nu, int nev, int magnitude) {
  qsort(u, (size_t)nu, sizeof *u, magnitude ? cmp_magnitude : cmp_canonical);
  int count = 0, k = 0;
  while (k < nu && count < nev)
    count += u[k++].im > 0.0 ? 2 : 1;
  return k;
}

/* The same eigenvalue found by both runs: the same index (dense), or two
 * Ritz values that their residuals cannot tell apart. */
static int same(const unit *a, const unit *b, double scale) {
  if (a->id >= 0 || b->id >= 0)
    return a->id == b->id;
  double slack = a->bound + b->bound + 8.0 * DBL_EPSILON * scale;
  return hypot(a->re - b->re, a->im - b->im) <= slack;
}

/* Writes the union of lm (nlm units) and lr (nlr), duplicates of lm dropped
 * from lr, into out in the canonical order, and each value's residual into
 * res (NULL: not wanted).  lm must have room for nlm + nlr units: the union
 * is formed (and sorted) there. */
static size_t merge(unit *lm, int nlm, const unit *lr, int nlr, double scale, deco_root *out,
                    double *res) {
  int nu = nlm;
  for (int j = 0; j < nlr; j++) {
    int dup = 0;
    for (int i = 0; i < nlm && !dup; i++)
      dup = same(&lm[i], &lr[j], scale);
    if (!dup)
      lm[nu++] = lr[j];
  }
  qsort(lm, (size_t)nu, sizeof *lm, cmp_canonical);
  size_t k = 0;
  for (int i = 0; i < nu; i++) {
    for (int c = 0; c <= (lm[i].im > 0.0); c++) {
      if (res)
        res[k] = lm[i].bound;
      out[k].re = lm[i].re;
      out[k++].im = c ? -lm[i].im : lm[i].im;
    }
  }
  return k;
}

/* ---- Small systems: every eigenvalue, densely ---- */

/* The residual given to a dense eigenvalue is eps ||A||_F: the QR algorithm
 * is backward stable, its eigenvalues exact for a matrix within a modest
 * multiple of that of A (Golub & Van Loan, 4th ed., 7.5.6). */
static int extreme_dense(deco_ctx *ctx, const deco_system *sys, int nev, deco_root *out,
                         double *res, size_t *nout) {
  size_t n = deco_system_nstates(sys);
  deco_root *ev = deco_alloc(ctx, n, sizeof *ev);
  unit *u = ev ? deco_alloc(ctx, 2 * n, sizeof *u) : NULL;
  if (!u) {
    deco_free(ev);
    return DECO_ENOMEM;
  }
  double anorm = 0.0;
  int rc = deco_analysis_poles_bounded(ctx, sys, ev, NULL, &anorm);
  if (rc == DECO_OK) {
    int nu = 0;
    for (size_t i = 0; i < n; i++) {
      if (ev[i].im < 0.0)
        continue; /* the second of a pair */
      unit x = {ev[i].re, ev[i].im, DBL_EPSILON * anorm, (int)i};
      u[nu] = u[(int)n + nu] = x;
      nu++;
    }
    int nlm = keep_wanted(u, nu, nev, 1);
    int nlr = keep_wanted(u + n, nu, nev, 0);
    *nout = merge(u, nlm, u + n, nlr, 0.0, out, res);
  }
  deco_free(u);
  deco_free(ev);
  return rc;
}

/* ---- The Arnoldi runs ---- */

/* y = (A + shift I) x. */
static void apply(const deco_csr *A, double shift, const double *x, double *y) {
  for (int r = 0; r < A->rows; r++) {
    double s = shift * x[r];
    for (size_t p = A->rowptr[r]; p < A->rowptr[r + 1]; p++)
      s += A->val[p] * x[A->col[p]];
    y[r] = s;
  }
}

static void arnoldi_clear(arnoldi *w) {
  deco_free(w->start);
  deco_free(w->resid);
  deco_free(w->v);
  deco_free(w->workd);
  deco_free(w->workl);
}

/* Over sys's A, or (sys NULL) an operator on R^n set by the caller after. */
static int arnoldi_init(deco_ctx *ctx, arnoldi *w, const deco_system *sys, int n_op, int nev,
                        int ncv) {
  /* ARPACK's BLAS work is level 1 on vectors of n: OpenBLAS's threads only
   * spin there (dense.h, deco_blas_one_thread: 13.1 s against 3.8 s). */
  deco_blas_one_thread();
  memset(w, 0, sizeof *w);
  if (sys) w->A = deco_system_A(sys);
  w->n = sys ? w->A.rows : n_op;
  w->nev = nev;
  w->ncv = ncv;
  w->lworkl = 3 * ncv * ncv + 6 * ncv;
  double iters = WORK_BUDGET / ((double)w->n * ncv * ncv);
  w->maxiter = iters >= ITER_MAX ? ITER_MAX : iters <= ITER_MIN ? ITER_MIN : (int)iters;
  size_t n = (size_t)w->n;
  w->start = deco_alloc(ctx, n, sizeof *w->start);
  w->resid = w->start ? deco_alloc(ctx, n, sizeof *w->resid) : NULL;
  w->v = w->resid ? deco_alloc(ctx, n * (size_t)ncv, sizeof *w->v) : NULL;
  w->workd = w->v ? deco_alloc(ctx, 3 * n, sizeof *w->workd) : NULL;
  w->workl = w->workd ? deco_alloc(ctx, (size_t)w->lworkl, sizeof *w->workl) : NULL;
  if (!w->workl) {
    arnoldi_clear(w);
    return DECO_ENOMEM;
  }
  /* xorshift64 (Marsaglia 2003) from a fixed seed, uniform in [-1, 1). */
  uint64_t s = 0x9E3779B97F4A7C15u;
  for (size_t i = 0; i < n; i++) {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    w->start[i] = (double)(s >> 11) * 0x1p-52 - 1.0;
  }
  return DECO_OK;
}

/* One run of dnaupd for `which` on A + shift I.  Appends to u the Ritz
 * values (of A) whose Ritz estimate is at most ACCEPT_TOL * scale, where
 * scale is *scale, or when *scale < 0 the largest |Ritz value| of this run
 * (stored back).  *full = 1 when dnaupd met its own tolerance for nev. */
static int run(deco_ctx *ctx, arnoldi *w, const char *which, double shift, double *scale, unit *u,
               int *nu, int *full) {
  a_int iparam[11] = {0}, ipntr[14] = {0};
  a_int ido = 0, info = 1;
  iparam[0] = 1; /* exact shifts */
  iparam[2] = w->maxiter;
  iparam[6] = 1; /* regular mode */
  memcpy(w->resid, w->start, (size_t)w->n * sizeof *w->resid);
  for (;;) {
    /* One restart is about 4 n ncv^2 flops (tens of ms at 10^5 states), a
     * product far less: polling each request stops within a fraction of a
     * restart.  dnaupd's saved state needs no cleanup: the next call starts
     * afresh with ido = 0, and the caller frees the arrays. */
    int st = deco_ctx_poll(ctx);
    if (st != DECO_OK)
      return st;
    dnaupd_c(&ido, "I", w->n, which, w->nev, ARPACK_TOL, w->resid, w->ncv, w->v, w->n, iparam,
             ipntr, w->workd, w->workl, w->lworkl, &info);
    if (ido != -1 && ido != 1)
      break;
    if (!w->op) {
      apply(&w->A, shift, w->workd + ipntr[0] - 1, w->workd + ipntr[1] - 1);
    } else if ((w->op_status = w->op(w->user, w->workd + ipntr[0] - 1, w->workd + ipntr[1] - 1))) {
      return w->op_status;
    }
  }
  if (info != 0 && info != 1 && info != 3)
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "extreme poles: ARPACK dnaupd failed (info %d; which %s, n = %d, "
                      "nev = %d, ncv = %d)",
                      (int)info, which, w->n, w->nev, w->ncv);
  /* info 1: the restarts ran out; 3: no shift could be applied. */
  *full = info == 0 && iparam[4] >= w->nev;
  const double *rr = w->workl + ipntr[5] - 1, *ri = w->workl + ipntr[6] - 1;
  const double *bd = w->workl + ipntr[7] - 1;
  if (*scale < 0.0) {
    *scale = 0.0;
    for (int j = 0; j < w->ncv; j++)
      if (isfinite(rr[j]) && isfinite(ri[j]))
        *scale = fmax(*scale, hypot(rr[j], ri[j]));
  }
  for (int j = 0; j < w->ncv; j++) {
    if (!(ri[j] >= 0.0) || !isfinite(rr[j]) || !isfinite(ri[j]) || !(bd[j] <= ACCEPT_TOL * *scale))
      continue;
    unit x = {rr[j] - shift, ri[j], bd[j], -1};
    u[(*nu)++] = x;
  }
  return DECO_OK;
}

static int extreme_arnoldi(deco_ctx *ctx, const deco_system *sys, int nev, int ncv, deco_root *out,
                           double *res, size_t *nout, int *complete, int want_lr) {
  arnoldi w;
  int rc = arnoldi_init(ctx, &w, sys, 0, nev, ncv);
  if (rc != DECO_OK)
    return rc;
  /* lm has room for the union (merge appends lr to it). */
  unit *lm = deco_alloc(ctx, 3 * (size_t)ncv, sizeof *lm);
  if (!lm) {
    arnoldi_clear(&w);
    return DECO_ENOMEM;
  }
  unit *lr = lm + 2 * ncv;
  int nlm = 0, nlr = 0, full_lm = 0, full_lr = 0;
  double scale = -1.0;
  rc = run(ctx, &w, "LM", 0.0, &scale, lm, &nlm, &full_lm);
  if (rc == DECO_OK && want_lr)
    rc = run(ctx, &w, "LR", 2.0 * scale, &scale, lr, &nlr, &full_lr);
  else
    full_lr = 1;
  if (rc == DECO_OK) {
    nlm = keep_wanted(lm, nlm, nev, 1);
    nlr = keep_wanted(lr, nlr, nev, 0);
    *nout = merge(lm, nlm, lr, nlr, scale, out, res);
    *complete = full_lm && full_lr;
  }
  deco_free(lm);
  arnoldi_clear(&w);
  return rc;
}

static int extreme(deco_ctx *ctx, const deco_system *sys, int nev, deco_root *out, double *res,
                   size_t *nout, int *complete, int want_lr) {
  if (!sys || !out || !nout || !complete)
    return DECO_RAISE(ctx, DECO_EINVAL, "extreme poles: missing system or result");
  if (nev < 1 || nev > 100000)
    return DECO_RAISE(ctx, DECO_EINVAL, "extreme poles: nev = %d is outside 1 .. 100000", nev);
  *nout = 0;
  *complete = 0;
  deco_csr A = deco_system_A(sys);
  size_t nnz = A.rowptr[A.rows], nonzero = 0;
  for (size_t p = 0; p < nnz; p++) {
    if (!isfinite(A.val[p]))
      return DECO_RAISE(ctx, DECO_EVALUE, "extreme poles: an entry of A is not finite");
    nonzero += A.val[p] != 0.0;
  }
  int n = A.rows;
  *complete = 1;
  if (nonzero == 0) {
    /* A = 0 (no states, or integrators only): every pole is 0, and dnaupd
     * cannot start (A times the start vector is 0). */
    *nout = (size_t)(nev < n ? nev : n);
    memset(out, 0, *nout * sizeof *out);
    if (res)
      memset(res, 0, *nout * sizeof *res);
    return DECO_OK;
  }
  *complete = 0;
  double want = sqrt(WORK_BUDGET / (TARGET_ITERS * n));
  int ncv = want >= NCV_MAX ? NCV_MAX : want <= NCV_MIN ? NCV_MIN : (int)want;
  if (ncv < 2 * nev + 1)
    ncv = 2 * nev + 1;
  if (n < 2 * ncv && n <= DECO_DENSE_MAX) {
    int rc = extreme_dense(ctx, sys, nev, out, res, nout);
    *complete = rc == DECO_OK;
    return rc;
  }
  /* dnaupd needs nev + 2 <= ncv <= n. */
  if (ncv > n)
    ncv = n;
  if (nev > ncv - 2)
    nev = ncv - 2;
  return extreme_arnoldi(ctx, sys, nev, ncv, out, res, nout, complete, want_lr);
}

int deco_analysis_poles_extreme(deco_ctx *ctx, const deco_system *sys, int nev, deco_root *out,
                                size_t *nout, int *complete) {
  return extreme(ctx, sys, nev, out, NULL, nout, complete, 1);
}

int deco_analysis_poles_extreme_residuals(deco_ctx *ctx, const deco_system *sys, int nev,
                                          deco_root *out, double *residual, size_t *nout,
                                          int *complete) {
  return extreme(ctx, sys, nev, out, residual, nout, complete, 1);
}

int deco_analysis_spectral_radius(deco_ctx *ctx, const deco_system *sys, double *rho,
                                  int *complete) {
  enum { NEV = 6 };
  deco_root out[2 * NEV + 2];
  size_t nout = 0;
  int full = 0;
  if (!rho || !complete)
    return DECO_RAISE(ctx, DECO_EINVAL, "spectral radius: missing result");
  int rc = extreme(ctx, sys, NEV, out, NULL, &nout, &full, 0);
  if (rc != DECO_OK) return rc;
  double r = 0.0;
  for (size_t i = 0; i < nout; i++) r = fmax(r, hypot(out[i].re, out[i].im));
  *rho = r;
  *complete = full;
  return nout > 0 || deco_system_nstates(sys) == 0
             ? DECO_OK
             : DECO_RAISE(ctx, DECO_ELAPACK, "spectral radius: no Ritz value converged");
}

#define OP_RESTARTS 10

int deco_analysis_operator_radius(deco_ctx *ctx, int n, int (*op)(void *user, const double *x,
                                                                  double *y),
                                  void *user, double *rho, int *complete) {
  enum { NEV = 4 };
  if (!op || !rho || !complete || n < 1)
    return DECO_RAISE(ctx, DECO_EINVAL, "operator radius: bad arguments");
  int ncv = n - 1 < NCV_MIN ? n - 1 : NCV_MIN, nev = NEV < ncv - 1 ? NEV : ncv - 2;
  if (nev < 1)
    return DECO_RAISE(ctx, DECO_EINVAL, "operator radius: %d dimensions are too few", n);
  arnoldi w;
  int rc = arnoldi_init(ctx, &w, NULL, n, nev, ncv);
  if (rc != DECO_OK)
    return rc;
  w.op = op;
  w.user = user;
  /* The operator is a scheme's step, dearer than a product: at most
   * OP_RESTARTS restarts (about 20 applications each). */
  w.maxiter = OP_RESTARTS;
  unit *u = deco_alloc(ctx, 2 * (size_t)ncv, sizeof *u);
  int nu = 0, full = 0;
  double scale = -1.0;
  if (!u)
    rc = DECO_ENOMEM;
  if (rc == DECO_OK)
    rc = run(ctx, &w, "LM", 0.0, &scale, u, &nu, &full);
  double r = 0.0;
  for (int i = 0; rc == DECO_OK && i < nu; i++)
    r = fmax(r, hypot(u[i].re, u[i].im));
  deco_free(u);
  arnoldi_clear(&w);
  if (rc != DECO_OK)
    return rc;
  /* Nothing converged: the largest Ritz value of the last restart is the
   * estimate (scale), flagged incomplete. */
  *rho = nu > 0 ? r : scale;
  *complete = full && nu > 0;
  return DECO_OK;
}
