/* The exact reference on the output grid: z = [x; w] propagated interval by
 * interval with e^{M dt}, the exosystem state w set anew at every breakpoint
 * and at every output time.
 *
 * Accuracy.  Every regular output interval uses one cached E = e^{M dt_out}
 * (an interval counts as regular when its length is dt_out up to the
 * rounding of the grid times t_k = k dt_out).  Repeating one rounded E
 * thousands of times accumulates its rounding: on the aircraft (slowest pole
 * -0.23, so an error lives ~440 output steps) a double E of a few ulps gives
 * ~6e-14 relative, a correctly rounded one ~1.5e-14, and recomputing from a
 * checkpoint e^{M (t_k - t_c)} (50 to 100 steps back) ~3e-14: the rounding
 * of E itself is the floor in double.  So for systems up to
 * DECO_EXACT_EXT_MAX states E is computed, and z propagated, in long double
 * (expm_ext.c), which brings the aircraft to the round-off of the outputs;
 * larger systems use deco_expm in double with z still carried in long
 * double.  After every interval w is re-evaluated in closed form at t_k
 * (deco_signal_exo: the same value up to rounding), so the signal part, in
 * particular a sine's rotation, cannot drift.  Lengths other than dt_out (to
 * and from a breakpoint, a short last interval) get a fresh double
 * exponential: two per breakpoint, each applied once. */
#include <float.h>
#include <cblas.h>
#include <math.h>
#include <string.h>

#include "analysis_impl.h"
#include "decosim/dense.h"

typedef long double ldbl;

typedef struct ref_run {
  deco_exact *ex;
  double dt_out;
  ldbl *E_out;  /* e^{M dt_out}, dim * dim */
  double *E;    /* other lengths, dim * dim */
  ldbl *ework;  /* deco_exact_expm_ext workspace (small systems) */
  ldbl *z, *zn; /* state and the next one, dim */
  double *E_outd;     /* e^{M dt_out} in double (large systems only) */
  double *zd, *znd;   /* double copies of z, zn (large systems only) */
  double *w;    /* exosystem state, k */
  double *u;    /* inputs */
  const double *bp;
  size_t nbp, ib; /* breakpoints in (0, t_end) and the next one */
  double *xpeak;  /* n: the largest |x_i| over the samples, or NULL */
} ref_run;

/* zn = E z with E long double or double (one of them NULL), then z = zn.
 * Large systems (beyond DECO_EXACT_EXT_MAX) work in double with BLAS dgemv:
 * long double (x87) products of a 2000-state matrix at every sample would
 * take most of a run's time, for accuracy the double exponential does not
 * have anyway. */
static void apply(ref_run *r, const ldbl *El, const double *Ed) {
  int d = r->ex->dim;
  if (r->zd) {
    const double *E = El ? r->E_outd : Ed;
    for (int i = 0; i < d; i++)
      r->zd[i] = (double)r->z[i];
    cblas_dgemv(CblasColMajor, CblasNoTrans, d, d, 1.0, E, d, r->zd, 1, 0.0, r->znd, 1);
    for (int i = 0; i < d; i++)
      r->z[i] = r->znd[i];
    return;
  }
  for (int i = 0; i < d; i++)
    r->zn[i] = 0.0L;
  for (int j = 0; j < d; j++) {
    ldbl zj = r->z[j];
    if (El)
      for (int i = 0; i < d; i++)
        r->zn[i] += El[i + (size_t)j * d] * zj;
    else
      for (int i = 0; i < d; i++)
        r->zn[i] += (ldbl)Ed[i + (size_t)j * d] * zj;
  }
  memcpy(r->z, r->zn, (size_t)d * sizeof *r->z);
}

/* z <- e^{M dt} z, ending at time t.  A length within the rounding of the
 * grid times is no step at all, or exactly dt_out. */
static int advance(deco_ctx *ctx, ref_run *r, double dt, double t) {
  double ulps = 8.0 * DBL_EPSILON * fmax(fabs(t), r->dt_out);
  if (!(dt > 0.5 * ulps))
    return DECO_OK;
  if (fabs(dt - r->dt_out) <= ulps) {
    apply(r, r->E_out, NULL);
    return DECO_OK;
  }
  int rc = deco_exact_expm(ctx, r->ex, dt, r->E);
  if (rc == DECO_OK)
    apply(r, NULL, r->E);
  return rc;
}

/* w from the piece of every signal that contains t (from the right). */
static int reset_exo(deco_ctx *ctx, ref_run *r, double t) {
  int rc = deco_exact_exo_at(ctx, r->ex, t, r->w);
  for (int j = 0; j < r->ex->k; j++)
    r->z[r->ex->n + j] = r->w[j];
  return rc;
}

/* y = C x + D u(t) with u from the right; sums in row order.  Also the
 * state peaks when asked for. */
static void sample(ref_run *r, double t, double *y) {
  const deco_system *sys = r->ex->sys;
  for (int i = 0; r->xpeak && i < r->ex->n; i++)
    if (fabsl(r->z[i]) > r->xpeak[i]) r->xpeak[i] = (double)fabsl(r->z[i]);
  deco_csr C = deco_system_C(sys), D = deco_system_D(sys);
  if (r->ex->nin > 0)
    deco_env_eval(r->ex->env, t, DECO_SIDE_RIGHT, r->u);
  for (int i = 0; i < C.rows; i++) {
    ldbl sum = 0.0L;
    for (size_t p = C.rowptr[i]; p < C.rowptr[i + 1]; p++)
      sum += (ldbl)C.val[p] * r->z[C.col[p]];
    for (size_t p = D.rowptr[i]; p < D.rowptr[i + 1]; p++)
      sum += (ldbl)D.val[p] * r->u[D.col[p]];
    /* Past the range of double the exact value is +inf, never NaN (an
     * overflowed exponential can give inf - inf): a NaN would drop out of
     * every maximum taken over the samples, an infinity makes them null. */
    y[i] = isfinite(sum) && isfinite((double)sum) ? (double)sum : INFINITY;
  }
}

/* From t_prev to t_next through every breakpoint in (t_prev, t_next]. */
static int interval(deco_ctx *ctx, ref_run *r, double t_prev, double t_next) {
  double ta = t_prev;
  int rc;
  while (r->ib < r->nbp && r->bp[r->ib] <= t_next) {
    double b = r->bp[r->ib++];
    if ((rc = advance(ctx, r, b - ta, b)) != DECO_OK)
      return rc;
    if ((rc = reset_exo(ctx, r, b)) != DECO_OK)
      return rc;
    ta = b;
  }
  if ((rc = advance(ctx, r, t_next - ta, t_next)) != DECO_OK)
    return rc;
  return reset_exo(ctx, r, t_next);
}

/* E_out, in long double for small systems. */
static int output_step(deco_ctx *ctx, ref_run *r) {
  int d = r->ex->dim;
  size_t dd = (size_t)d * d;
  if (r->ework) {
    if (!isfinite(r->dt_out))
      return DECO_RAISE(ctx, DECO_EVALUE, "exact reference: dt_out is not finite");
    /* An entry beyond the range of double (even of long double) is the
     * exact solution growing past it, as an unstable model does over a long
     * span: the reference carries it on, and sample() reports +inf for the
     * outputs it reaches, so the run itself goes on until its own values
     * stop being finite and is stopped there, naming the block (DESIGN
     * section 5: unstable models stop only at non-finite values). */
    deco_exact_expm_ext(d, r->ex->M, r->dt_out, r->E_out, r->ework);
    return DECO_OK;
  }
  int rc = deco_exact_expm(ctx, r->ex, r->dt_out, r->E_outd);
  for (size_t e = 0; rc == DECO_OK && e < dd; e++)
    r->E_out[e] = r->E_outd[e];
  return rc;
}

static int run_grid(deco_ctx *ctx, ref_run *r, double t_end, double *Y) {
  const deco_system *sys = r->ex->sys;
  int n = r->ex->n, p = deco_system_noutputs(sys), rc;
  size_t count = deco_grid_count(t_end, r->dt_out);
  const double *x0 = deco_system_x0(sys);
  for (int i = 0; i < n; i++)
    r->z[i] = x0[i];
  if ((rc = reset_exo(ctx, r, 0.0)) != DECO_OK)
    return rc;
  if ((rc = output_step(ctx, r)) != DECO_OK)
    return rc;
  sample(r, 0.0, Y);
  for (size_t k = 1; k < count; k++) {
    double t_prev = deco_grid_time(k - 1, count, t_end, r->dt_out);
    double t_k = deco_grid_time(k, count, t_end, r->dt_out);
    if ((rc = interval(ctx, r, t_prev, t_k)) != DECO_OK)
      return rc;
    sample(r, t_k, Y + k * (size_t)p);
  }
  return DECO_OK;
}

static void run_free(ref_run *r) {
  deco_free(r->E_out);
  deco_free(r->E);
  deco_free(r->ework);
  deco_free(r->z);
  deco_free(r->zn);
  deco_free(r->E_outd);
  deco_free(r->zd);
  deco_free(r->znd);
  deco_free(r->w);
  deco_free(r->u);
  deco_exact_free(r->ex);
}

static int run_alloc(deco_ctx *ctx, ref_run *r) {
  size_t d = (size_t)r->ex->dim, dd = d * d;
  int ext = r->ex->dim <= DECO_EXACT_EXT_MAX;
  if (!(r->E_out = deco_alloc(ctx, dd, sizeof *r->E_out)) ||
      !(r->E = deco_alloc(ctx, dd, sizeof *r->E)) ||
      (ext && !(r->ework = deco_alloc(ctx, deco_exact_expm_ext_work_size(r->ex->dim),
                                      sizeof *r->ework))) ||
      !(r->z = deco_alloc(ctx, d, sizeof *r->z)) || !(r->zn = deco_alloc(ctx, d, sizeof *r->zn)) ||
      !(r->w = deco_alloc(ctx, (size_t)r->ex->k + 1, sizeof *r->w)) ||
      !(r->u = deco_alloc(ctx, (size_t)r->ex->nin + 1, sizeof *r->u)))
    return DECO_ENOMEM;
  if (!ext && (!(r->E_outd = deco_alloc(ctx, dd, sizeof *r->E_outd)) ||
               !(r->zd = deco_alloc(ctx, d, sizeof *r->zd)) ||
               !(r->znd = deco_alloc(ctx, d, sizeof *r->znd))))
    return DECO_ENOMEM;
  return DECO_OK;
}

int deco_exact_reference(deco_ctx *ctx, const deco_system *sys, const deco_env *env, double t_end,
                         double dt_out, double *Y, double *x_end) {
  return deco_exact_reference_peaks(ctx, sys, env, t_end, dt_out, Y, x_end, NULL);
}

int deco_exact_reference_peaks(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               double t_end, double dt_out, double *Y, double *x_end,
                               double *x_peak) {
  if (!(t_end > 0.0) || !isfinite(t_end) || !(dt_out > 0.0) || !isfinite(dt_out))
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "exact reference: t_end (%g) and dt_out (%g) must be positive and finite",
                      t_end, dt_out);
  ref_run r = {0};
  r.dt_out = dt_out;
  r.xpeak = x_peak;
  for (size_t i = 0; x_peak && i < deco_system_nstates(sys); i++) x_peak[i] = 0.0;
  if (!(r.ex = deco_exact_alloc(ctx, sys, env)))
    return deco_ctx_status(ctx);
  double *bp = NULL;
  int rc = run_alloc(ctx, &r);
  if (rc == DECO_OK && r.ex->nin > 0)
    rc = deco_env_breakpoints(ctx, env, 0.0, t_end, &bp, &r.nbp);
  r.bp = bp;
  if (rc == DECO_OK)
    rc = run_grid(ctx, &r, t_end, Y);
  if (rc == DECO_OK && x_end)
    for (int i = 0; i < r.ex->n; i++)
      x_end[i] = (double)r.z[i];
  deco_free(bp);
  run_free(&r);
  return rc;
}
