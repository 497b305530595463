/* The shared-memory backends: serial (one thread, the reference) and openmp
 * (the same rows on T threads).  One source: serial is the one-thread case.
 *
 * The subsystems are the system's state groups (an experiment that splits a
 * block renumbers the system first, deco_partition_system, so that every
 * subsystem is a group).  Threads get contiguous runs of subsystems balanced
 * by the work of a product (deco_partition_place), so thread w owns one
 * index range of rows; the products, and every element-wise loop of the
 * steppers (stepper_impl.h, DECO_PAR), run over those ranges, each row with
 * the same operations in the same order as on one thread.  That is why the
 * openmp results equal serial's to the bit: no floating-point sum is split
 * across threads (DESIGN of the parallel semantics, docs/parallel.md).
 *
 * Fork-join, not one long parallel region: each product and each loop is
 * its own region.  The driver, the step control and the sample callback
 * stay on the calling thread, so nothing in them needs to agree across
 * threads, and the methods whose step is one solve over all states
 * (backward-euler, trapezoid, exact) run as they do serially.  A region
 * costs a few microseconds (bench/, docs/performance.md), against about a
 * millisecond for one rk4 stage on the 400 000-state chain. */
#include "exec_impl.h"

#include <omp.h>
#include <string.h>
#include <unistd.h>
#include "decosim/partition.h"

typedef struct shared {
  deco_rhs rhs;
  deco_csr A, B, C, D;
  int p;
  float *avf, *bvf; /* A's and B's values rounded to float, for single runs */
  int nthreads;
  size_t *sub_first; /* nsub + 1 */
  int *thread_sub;   /* nthreads + 1 */
  size_t *tfirst;    /* nthreads + 1: the threads' row ranges */
  double *part;      /* 2 per thread: partial norms of the fused terms */
  size_t nheld;      /* coupling = jacobi: the held states and their sources */
  const size_t *held, *source;
} shared;

/* The combined maximum of slot j of the threads' partial norms. */
static double part_max(const shared *s, int j) {
  double m = 0.0;
  for (int w = 0; w < (s->nthreads > 1 ? s->nthreads : 1); w++) m = deco_absmax(m, s->part[2 * w + j]);
  return m;
}

#define CSR_REAL double
#define CSR_NAME apply
#define CSR_TERM taylor_term
#define CSR_CHEB cheb_term
#define CSR_AV A.val
#define CSR_BV B.val
#define CSR_ABSMAX deco_absmax
#include "csr_kernel.h"

#define CSR_REAL float
#define CSR_NAME apply_single
#define CSR_TERM taylor_term_single
#define CSR_CHEB cheb_term_single
#define CSR_AV avf
#define CSR_BV bvf
#define CSR_ABSMAX deco_absmaxf
#include "csr_kernel.h"

/* y = C x + D u (u NULL: C x), each row in column order, then its D
 * entries; p rows, on the calling thread. */
static void outputs(void *self, const double *x, const double *u, double *y) {
  const shared *s = self;
  for (int i = 0; i < s->p; i++) {
    double acc = 0.0;
    if (x && s->C.rowptr)
      for (size_t k = s->C.rowptr[i]; k < s->C.rowptr[i + 1]; k++) acc += s->C.val[k] * x[s->C.col[k]];
    if (u && s->D.rowptr && s->rhs.ninputs > 0)
      for (size_t k = s->D.rowptr[i]; k < s->D.rowptr[i + 1]; k++) acc += s->D.val[k] * u[s->D.col[k]];
    y[i] = acc;
  }
}

/* coupling = jacobi: every held state takes its source's bits (one
 * process: a copy; few states, on the calling thread). */
static void hold(void *self, double *x) {
  const shared *s = self;
  for (size_t i = 0; i < s->nheld; i++) x[s->held[i]] = x[s->source[i]];
}

static void hold_single(void *self, float *x) {
  const shared *s = self;
  for (size_t i = 0; i < s->nheld; i++) x[s->held[i]] = x[s->source[i]];
}

static float *to_float(deco_ctx *ctx, const deco_csr *m) {
  size_t nnz = m->rowptr ? m->rowptr[m->rows] : 0;
  float *v = deco_alloc(ctx, nnz > 0 ? nnz : 1, sizeof(float));
  if (v)
    for (size_t k = 0; k < nnz; k++) v[k] = (float)m->val[k];
  return v;
}

static void shared_free(void *self) {
  shared *s = self;
  if (!s) return;
  deco_free(s->avf);
  deco_free(s->bvf);
  deco_free(s->sub_first);
  deco_free(s->thread_sub);
  deco_free(s->tfirst);
  deco_free(s->part);
  deco_free(s);
}

/* The subsystems (the system's groups) and their loads, and the threads'
 * placement.  threads 0: min(cores, subsystems). */
static int layout(deco_ctx *ctx, shared *s, const deco_system *sys, int threads, int max_threads) {
  if (deco_system_nstates(sys) == 0) {
    /* No states (gains and sums only): nothing to share. */
    s->nthreads = 1;
    s->part = deco_alloc(ctx, 2, sizeof(double));
    return s->part ? DECO_OK : DECO_ENOMEM;
  }
  deco_partition *p = deco_partition_build(ctx, sys, 1);
  if (!p) return deco_ctx_status(ctx);
  int nsub = deco_partition_nsub(p);
  size_t n = deco_partition_nstates(p);
  int rc = DECO_OK;
  size_t *load = deco_alloc(ctx, nsub > 0 ? (size_t)nsub : 1, sizeof(size_t));
  s->sub_first = deco_alloc(ctx, (size_t)nsub + 1, sizeof(size_t));
  if (!load || !s->sub_first) rc = DECO_ENOMEM;
  for (int i = 0; rc == DECO_OK && i < nsub; i++) {
    s->sub_first[i] = deco_partition_sub_first(p, i);
    load[i] = deco_partition_sub_load(p, i);
  }
  if (rc == DECO_OK) s->sub_first[nsub] = n;
  deco_partition_free(p);
  int asked = threads;
  if (rc == DECO_OK && threads > nsub && nsub > 0)
    rc = DECO_RAISE(ctx, DECO_ELIMIT,
                    "%d threads but only %d subsystems; use at most %d, or split a block into "
                    "more subsystems (decompose BLOCK into N)",
                    threads, nsub, nsub);
  if (rc == DECO_OK) {
    if (threads <= 0) {
      long cores = sysconf(_SC_NPROCESSORS_ONLN);
      threads = cores < 1 ? 1 : (int)(cores < max_threads ? cores : max_threads);
      if (threads > nsub) threads = nsub > 0 ? nsub : 1;
    }
    size_t least = deco_omp_min_states();
    if (threads > 1 && least > 0 && n / least < (size_t)threads) {
      int fit = n / least < 1 ? 1 : (int)(n / least);
      if (asked > 0)
        deco_ctx_warn(ctx, DECO_NOLOC,
                      "openmp: %zu states are too few for %d threads (a thread takes at least "
                      "%zu: DECOSIM_OMP_MIN_STATES); running on %d, with the same results",
                      n, threads, least, fit);
      threads = fit;
    }
    s->nthreads = threads;
    s->thread_sub = deco_alloc(ctx, (size_t)threads + 1, sizeof(int));
    s->tfirst = deco_alloc(ctx, (size_t)threads + 1, sizeof(size_t));
    s->part = deco_alloc(ctx, 2 * (size_t)threads, sizeof(double));
    if (!s->thread_sub || !s->tfirst || !s->part) rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK && nsub > 0) rc = deco_partition_place(ctx, load, nsub, threads, s->thread_sub);
  if (rc == DECO_OK && nsub == 0) s->thread_sub[0] = s->thread_sub[1] = 0;
  for (int w = 0; rc == DECO_OK && w <= threads; w++) s->tfirst[w] = s->sub_first[s->thread_sub[w]];
  deco_free(load);
  if (rc == DECO_OK) {
    s->rhs.nsub = nsub;
    s->rhs.sub_first = s->sub_first;
    s->rhs.nthreads = threads;
    s->rhs.thread_sub = s->thread_sub;
  }
  return rc;
}

static void *shared_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o,
                          int threads, int max_threads) {
  shared *s = deco_alloc(ctx, 1, sizeof *s);
  if (!s) return NULL;
  size_t n = deco_system_nstates(sys);
  if (o && o->nheld > 0) {
    for (size_t i = 0; i < o->nheld; i++)
      if (!o->held || !o->source || o->held[i] >= n || o->source[i] >= n) {
        DECO_RAISE(ctx, DECO_EINVAL, "held state %zu is not a state of the system", i + 1);
        deco_free(s);
        return NULL;
      }
    s->nheld = o->nheld;
    s->held = o->held;
    s->source = o->source;
    s->rhs.hold = hold;
    s->rhs.hold_single = hold_single;
  }
  s->A = deco_system_A(sys);
  s->B = deco_system_B(sys);
  s->C = deco_system_C(sys);
  s->D = deco_system_D(sys);
  s->p = deco_system_noutputs(sys);
  s->rhs.self = s;
  s->rhs.n = deco_system_nstates(sys);
  s->rhs.ninputs = deco_system_ninputs(sys);
  s->rhs.apply = apply;
  s->rhs.outputs = outputs;
  s->avf = to_float(ctx, &s->A);
  s->bvf = to_float(ctx, &s->B);
  if (!s->avf || !s->bvf || layout(ctx, s, sys, threads, max_threads) != DECO_OK) {
    shared_free(s);
    return NULL;
  }
  s->rhs.apply_single = apply_single;
  s->rhs.taylor_term = taylor_term;
  s->rhs.taylor_term_single = taylor_term_single;
  s->rhs.cheb_term = cheb_term;
  s->rhs.cheb_term_single = cheb_term_single;
  return s;
}

static void *serial_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o) {
  return shared_alloc(ctx, sys, o, 1, 1);
}

/* The most threads openmp takes by default, whatever the machine: beyond
 * the memory channels of one socket the products stop scaling. */
#define OPENMP_DEFAULT_MAX 64

static void *openmp_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o) {
  int threads = o ? o->threads : 0;
  if (threads < 0) {
    DECO_RAISE(ctx, DECO_EINVAL, "openmp: %d threads", threads);
    return NULL;
  }
  deco_blas_one_thread();
  return shared_alloc(ctx, sys, o, threads, OPENMP_DEFAULT_MAX);
}

static const deco_rhs *shared_rhs(const void *self) { return &((const shared *)self)->rhs; }
static int shared_workers(const void *self) { return ((const shared *)self)->nthreads; }

const deco_backend_type deco_backend_serial = {
    "serial", serial_alloc, shared_free, shared_rhs, shared_workers, NULL,
};
const deco_backend_type deco_backend_openmp = {
    "openmp", openmp_alloc, shared_free, shared_rhs, shared_workers, NULL,
};
