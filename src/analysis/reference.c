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
 * exponential: two per breakpoint, each applied once.
 *
 * Memory.  The reference is a stream (deco_exact_ref): the caller reads the
 * samples in order, as many at a time as it has room for, so that a run of
 * 1e8 samples holds one chunk of outputs instead of all of them (3.2 GB for
 * the aircraft's four outputs).  The stream keeps only z, the exponentials
 * and the breakpoints; a rewind starts again from x0 with the same
 * exponentials, so a second pass costs the propagation alone and gives the
 * same bits.
 *
 * Impulses.  An impulse has no exosystem; at its time (a breakpoint, or the
 * start) x jumps by the column of B times its area, the increment of
 * deco_env_jump that the driver adds too, after the exosystem state is set
 * anew and before a sample at that time (the state from the right); one at
 * t_end itself is in the last sample. */
#include <cblas.h>
#include <float.h>
#include <math.h>
#include <string.h>

#include "analysis_impl.h"
#include "decosim/dense.h"

typedef long double ldbl;

struct deco_exact_ref {
  deco_exact *ex;
  double t_end, dt_out;
  size_t count, next; /* samples, and the next one to produce */
  ldbl *E_out;        /* e^{M dt_out}, dim * dim, row-major (apply reads rows) */
  double *E;          /* other lengths, dim * dim */
  ldbl *ework;        /* deco_exact_expm_ext workspace (small systems) */
  ldbl *z, *zn;       /* state and the next one, dim */
  double *E_outd;     /* e^{M dt_out} in double (large systems only) */
  double *zd, *znd;   /* double copies of z, zn (large systems only) */
  double *w;          /* exosystem state, k */
  double *u;          /* inputs */
  double *dx;         /* an impulse's jump of x, n */
  double *bp;         /* breakpoints in (0, t_end) (owned) */
  size_t nbp, ib;     /* their count and the next one */
  double *xpeak;      /* n: the largest |x_i| over the samples read, or NULL */
  double *buf;        /* chunk * p outputs for deco_exact_ref_at: samples blo .. bhi - 1 */
  size_t chunk, blo, bhi;
};

/* zn = E z with E long double or double (one of them NULL), then z = zn.
 * Large systems (beyond DECO_EXACT_EXT_MAX) work in double with BLAS dgemv:
 * long double (x87) products of a 2000-state matrix at every sample would
 * take most of a run's time, for accuracy the double exponential does not
 * have anyway. */
static void apply(deco_exact_ref *r, const ldbl *El, const double *Ed) {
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
  /* Row by row, each sum in column order: the accumulator stays in a
   * register (x87 long double loads and stores are slow; a column sweep
   * that updated zn in memory took 2.7 us a sample on the aircraft's 18
   * states, most of a 1e8-sample run's reference). */
  for (int i = 0; i < d; i++) {
    ldbl acc = 0.0L;
    if (El)
      for (int j = 0; j < d; j++)
        acc += El[j + (size_t)i * d] * r->z[j];
    else
      for (int j = 0; j < d; j++)
        acc += (ldbl)Ed[i + (size_t)j * d] * r->z[j];
    r->zn[i] = acc;
  }
  memcpy(r->z, r->zn, (size_t)d * sizeof *r->z);
}

/* z <- e^{M dt} z, ending at time t.  A length within the rounding of the
 * grid times is no step at all, or exactly dt_out. */
static int advance(deco_ctx *ctx, deco_exact_ref *r, double dt, double t) {
  /* The grid's rounding is relative to its times, and no interval is longer
   * than t_end: with dt_out = 1e300 and t_end = 6 a tolerance relative to
   * dt_out took the whole span for "no step at all". */
  double ulps = 8.0 * DBL_EPSILON * fmax(fabs(t), fmin(r->dt_out, r->t_end));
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
static int reset_exo(deco_ctx *ctx, deco_exact_ref *r, double t) {
  int rc = deco_exact_exo_at(ctx, r->ex, t, r->w);
  for (int j = 0; j < r->ex->k; j++)
    r->z[r->ex->n + j] = r->w[j];
  return rc;
}

/* x += the jump of the impulses at exactly t (added in long double to the
 * same double increments the driver adds). */
static void jump(deco_exact_ref *r, double t) {
  if (r->ex->nin == 0 || deco_env_jumps_at(r->ex->env, t) == 0)
    return;
  deco_env_jump(r->ex->env, r->ex->sys, t, 0, (size_t)r->ex->n, r->dx);
  for (int i = 0; i < r->ex->n; i++)
    r->z[i] += (ldbl)r->dx[i];
}

/* The state peaks when asked for, and y = C x + D u(t) with u from the
 * right (sums in row order) when y is not NULL. */
static void sample(deco_exact_ref *r, double t, double *y) {
  const deco_system *sys = r->ex->sys;
  for (int i = 0; r->xpeak && i < r->ex->n; i++)
    if (fabsl(r->z[i]) > r->xpeak[i])
      r->xpeak[i] = (double)fabsl(r->z[i]);
  if (!y)
    return;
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
static int interval(deco_ctx *ctx, deco_exact_ref *r, double t_prev, double t_next) {
  double ta = t_prev;
  int rc;
  while (r->ib < r->nbp && r->bp[r->ib] <= t_next) {
    double b = r->bp[r->ib++];
    if ((rc = advance(ctx, r, b - ta, b)) != DECO_OK)
      return rc;
    if ((rc = reset_exo(ctx, r, b)) != DECO_OK)
      return rc;
    jump(r, b);
    ta = b;
  }
  if ((rc = advance(ctx, r, t_next - ta, t_next)) != DECO_OK)
    return rc;
  return reset_exo(ctx, r, t_next);
}

/* E_out, in long double for small systems. */
static int output_step(deco_ctx *ctx, deco_exact_ref *r) {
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
    int blocked = deco_block_large(ctx, d);
    deco_exact_expm_ext(d, r->ex->M, r->dt_out, r->E_out, r->ework);
    deco_unblock(ctx, blocked);
    for (int i = 0; i < d; i++)
      for (int j = i + 1; j < d; j++) {
        ldbl t = r->E_out[i + (size_t)j * d];
        r->E_out[i + (size_t)j * d] = r->E_out[j + (size_t)i * d];
        r->E_out[j + (size_t)i * d] = t;
      }
    return DECO_OK;
  }
  /* deco_expm itself, not deco_exact_expm, which would take the long
   * double route for the systems up to DECO_EXACT_EXT_MAX that a caller
   * asked to keep in double (deco_exact_ref_alloc_in). */
  int blocked = deco_block_large(ctx, d);
  int rc = deco_expm(ctx, d, r->ex->M, r->dt_out, r->E_outd, r->ex->work, r->ex->iwork);
  deco_unblock(ctx, blocked);
  for (size_t e = 0; rc == DECO_OK && e < dd; e++)
    r->E_out[e] = r->E_outd[e];
  return rc;
}

void deco_exact_ref_free(deco_exact_ref *r) {
  if (!r)
    return;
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
  deco_free(r->dx);
  deco_free(r->bp);
  deco_free(r->xpeak);
  deco_free(r->buf);
  deco_exact_free(r->ex);
  deco_free(r);
}

static int ref_alloc_work(deco_ctx *ctx, deco_exact_ref *r, int peaks, int ext_max) {
  size_t d = (size_t)r->ex->dim, dd = d * d;
  int ext = r->ex->dim <= ext_max;
  if (!(r->E_out = deco_alloc(ctx, dd, sizeof *r->E_out)) ||
      !(r->E = deco_alloc(ctx, dd, sizeof *r->E)) ||
      (ext && !(r->ework = deco_alloc(ctx, deco_exact_expm_ext_work_size(r->ex->dim),
                                      sizeof *r->ework))) ||
      !(r->z = deco_alloc(ctx, d, sizeof *r->z)) || !(r->zn = deco_alloc(ctx, d, sizeof *r->zn)) ||
      !(r->w = deco_alloc(ctx, (size_t)r->ex->k + 1, sizeof *r->w)) ||
      !(r->u = deco_alloc(ctx, (size_t)r->ex->nin + 1, sizeof *r->u)) ||
      !(r->dx = deco_alloc(ctx, (size_t)r->ex->n + 1, sizeof *r->dx)) ||
      (peaks && !(r->xpeak = deco_alloc(ctx, (size_t)r->ex->n + 1, sizeof *r->xpeak))))
    return DECO_ENOMEM;
  if (!ext && (!(r->E_outd = deco_alloc(ctx, dd, sizeof *r->E_outd)) ||
               !(r->zd = deco_alloc(ctx, d, sizeof *r->zd)) ||
               !(r->znd = deco_alloc(ctx, d, sizeof *r->znd))))
    return DECO_ENOMEM;
  return DECO_OK;
}

size_t deco_chunk_samples(size_t nt, int p) {
  size_t c = DECO_CHUNK_VALUES / (size_t)(p > 0 ? p : 1);
  if (c < 1)
    c = 1;
  return c < nt ? c : nt;
}

deco_exact_ref *deco_exact_ref_alloc(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                     double t_end, double dt_out, int peaks, int chunked) {
  return deco_exact_ref_alloc_in(ctx, sys, env, t_end, dt_out, peaks, chunked, DECO_EXACT_EXT_MAX);
}

deco_exact_ref *deco_exact_ref_alloc_in(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                                        double t_end, double dt_out, int peaks, int chunked,
                                        int ext_max) {
  if (!(t_end > 0.0) || !isfinite(t_end) || !(dt_out > 0.0) || !isfinite(dt_out)) {
    DECO_RAISE(ctx, DECO_EINVAL,
               "exact reference: t_end (%g) and dt_out (%g) must be positive and finite", t_end,
               dt_out);
    return NULL;
  }
  deco_exact_ref *r = deco_alloc(ctx, 1, sizeof *r);
  if (!r)
    return NULL;
  r->t_end = t_end;
  r->dt_out = dt_out;
  r->count = deco_grid_count(t_end, dt_out);
  int rc = (r->ex = deco_exact_alloc(ctx, sys, env)) ? DECO_OK : deco_ctx_status(ctx);
  if (rc == DECO_OK)
    rc = ref_alloc_work(ctx, r, peaks, ext_max < DECO_EXACT_EXT_MAX ? ext_max : DECO_EXACT_EXT_MAX);
  if (rc == DECO_OK && r->ex->nin > 0)
    rc = deco_env_breakpoints(ctx, env, 0.0, t_end, &r->bp, &r->nbp);
  if (rc == DECO_OK && chunked) {
    int p = deco_system_noutputs(sys);
    r->chunk = deco_chunk_samples(r->count, p);
    if (!(r->buf = deco_alloc(ctx, r->chunk, (size_t)(p > 0 ? p : 1) * sizeof *r->buf)))
      rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK)
    rc = output_step(ctx, r);
  if (rc != DECO_OK) {
    deco_exact_ref_free(r);
    return NULL;
  }
  deco_exact_ref_rewind(r);
  return r;
}

void deco_exact_ref_rewind(deco_exact_ref *r) {
  r->next = 0;
  r->ib = 0;
  r->blo = r->bhi = 0;
  for (int i = 0; r->xpeak && i < r->ex->n; i++)
    r->xpeak[i] = 0.0;
}

size_t deco_exact_ref_count(const deco_exact_ref *r) {
  return r->count;
}

size_t deco_exact_ref_position(const deco_exact_ref *r) {
  return r->next;
}

int deco_exact_ref_read(deco_ctx *ctx, deco_exact_ref *r, size_t max, double *Y, size_t *got) {
  const deco_system *sys = r->ex->sys;
  size_t p = (size_t)deco_system_noutputs(sys), done = 0;
  int rc = DECO_OK;
  for (; done < max && r->next < r->count; done++) {
    /* One sample costs O(dim^2), at most a few ms at the dense limit: a
     * poll each (one load when no stop is asked for). */
    if ((rc = deco_ctx_poll(ctx)) != DECO_OK)
      break;
    size_t k = r->next;
    if ((k & 255) == 0) deco_ctx_set_progress(ctx, (double)k / (double)r->count);
    double *y = Y ? Y + done * p : NULL;
    if (k == 0) {
      const double *x0 = deco_system_x0(sys);
      for (int i = 0; i < r->ex->n; i++)
        r->z[i] = x0[i];
      if ((rc = reset_exo(ctx, r, 0.0)) != DECO_OK)
        break;
      jump(r, 0.0);
      sample(r, 0.0, y);
    } else {
      double t_prev = deco_grid_time(k - 1, r->count, r->t_end, r->dt_out);
      double t_k = deco_grid_time(k, r->count, r->t_end, r->dt_out);
      if ((rc = interval(ctx, r, t_prev, t_k)) != DECO_OK)
        break;
      /* t_end is no breakpoint, but an impulse there is in the last sample
       * (from the right), as the driver's last sample has it. */
      if (k + 1 == r->count)
        jump(r, t_k);
      sample(r, t_k, y);
    }
    r->next++;
  }
  if (got)
    *got = done;
  return rc;
}

int deco_exact_ref_at(deco_ctx *ctx, deco_exact_ref *r, size_t k, const double **y) {
  if (!r->buf || k >= r->count)
    return DECO_RAISE(ctx, DECO_EINVAL, "exact reference: no sample %zu of %zu in chunks", k,
                      r->count);
  if (k >= r->blo && k < r->bhi) {
    *y = r->buf + (k - r->blo) * (size_t)deco_system_noutputs(r->ex->sys);
    return DECO_OK;
  }
  /* Behind the stream and not in the chunk: a new pass, from the start. */
  if (k < r->next)
    deco_exact_ref_rewind(r);
  int phase = deco_ctx_set_phase(ctx, DECO_PHASE_REFERENCE);
  while (k >= r->bhi) {
    size_t got = 0;
    int rc = deco_exact_ref_read(ctx, r, r->chunk, r->buf, &got);
    if (rc != DECO_OK)
      return rc; /* the phase stays where it failed */
    if (got == 0)
      return DECO_RAISE(ctx, DECO_EINVAL, "exact reference: sample %zu not reached", k);
    r->blo = r->next - got;
    r->bhi = r->next;
  }
  deco_ctx_set_phase(ctx, phase);
  *y = r->buf + (k - r->blo) * (size_t)deco_system_noutputs(r->ex->sys);
  return DECO_OK;
}

void deco_exact_ref_state(const deco_exact_ref *r, double *z) {
  for (int i = 0; i < r->ex->dim; i++)
    z[i] = (double)r->z[i];
}

const double *deco_exact_ref_peaks(const deco_exact_ref *r) {
  return r->xpeak;
}

int deco_exact_reference(deco_ctx *ctx, const deco_system *sys, const deco_env *env, double t_end,
                         double dt_out, double *Y, double *x_end) {
  return deco_exact_reference_peaks(ctx, sys, env, t_end, dt_out, Y, x_end, NULL);
}

int deco_exact_reference_peaks(deco_ctx *ctx, const deco_system *sys, const deco_env *env,
                               double t_end, double dt_out, double *Y, double *x_end,
                               double *x_peak) {
  deco_exact_ref *r = deco_exact_ref_alloc(ctx, sys, env, t_end, dt_out, x_peak != NULL, 0);
  if (!r)
    return deco_ctx_status(ctx);
  int rc = deco_exact_ref_read(ctx, r, r->count, Y, NULL);
  for (int i = 0; rc == DECO_OK && x_end && i < r->ex->n; i++)
    x_end[i] = (double)r->z[i];
  for (int i = 0; rc == DECO_OK && x_peak && i < r->ex->n; i++)
    x_peak[i] = r->xpeak[i];
  deco_exact_ref_free(r);
  return rc;
}
