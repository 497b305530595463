/* The mpi and hybrid backends: the subsystems on MPI ranks (hybrid: and on
 * OpenMP threads inside each rank), rank 0 the central node.
 *
 * Rank 0 holds the whole system and no states of the run: it does the
 * analysis and the reference, sends each rank the run to make (a job), and
 * gathers the samples (deco_gather, integrate.h), which go through the same
 * checks and outputs as a serial run's.  Ranks 1 .. P-1 each hold a
 * contiguous run of subsystems (deco_partition_place over the compute ranks
 * times their threads) and run deco_drive on their slice: the same driver
 * and steppers as serial, with this file's products and reductions.
 *
 * Why the bits equal serial's:
 *  - a product row sums its entries in the column order of the assembled
 *    matrix, after every coupling value it reads has arrived: the values
 *    travel into a ghost buffer (non-blocking point-to-point, only between
 *    ranks that need them), and each entry reads its value from the slice
 *    or from the buffer, in the row's own order;
 *  - element-wise loops are per element (stepper_impl.h);
 *  - a max norm is exact in any order (a NaN anywhere gives NaN); a sum is
 *    taken per subsystem, then over the subsystems in order, after
 *    gathering every subsystem's value on every rank;
 *  - the outputs are computed on rank 0 from the states C reads (sent with
 *    each sample) in column order, or for the series methods between their
 *    steps from C x of rows that one rank holds whole, as serial does.
 *
 * coupling = jacobi (deco_drive_opts.coupling_step > 0) runs on the jacobi
 * system (deco_system_jacobi, model.h), whose subsystems read no other
 * subsystem: another's states come in through held states, refreshed at
 * each macro step's start (deco_rhs.hold) with the bits of their sources.
 * A subsystem is never split across ranks, so the products exchange
 * nothing there; the held states' exchange (sources of other ranks,
 * point-to-point between the ranks concerned, lists computed on every rank
 * from the held and source lists as the products' are from A) is the only
 * message of a macro step besides the reductions and the samples.  The
 * implicit and exact methods run too: they factor each subsystem alone.
 *
 * Messages: rank 0 sends JOB (the method and the driver's options), STOP
 * (its sink failed: the compute ranks agree at the next sample and end) and
 * QUIT (the status to exit with).  Compute ranks send BATCH (up to
 * BATCH_BYTES of samples) and END (status, message, statistics).  Rank 0
 * and idle compute ranks wait by probing with a growing sleep in between
 * (WAIT_NS_MIN to WAIT_NS_MAX), not in a blocking call (Open MPI's blocking calls poll: a spinning central node
 * would take a core from the ranks that compute).  MPI is called only from
 * the thread that initialised it (MPI_THREAD_FUNNELED). */
#include "exec_impl.h"

#ifdef DECO_HAVE_MPI

#include <math.h>
#include <mpi.h>
#include <omp.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include "decosim/partition.h"

enum { TAG_JOB = 7101, TAG_QUIT, TAG_STOP, TAG_BATCH, TAG_END, TAG_HALO, TAG_MODEL, TAG_HOLD };

/* A batch of samples is sent once it holds this many bytes (or the run
 * ends): few messages, and rank 0 never far behind. */
#define BATCH_BYTES 65536
/* The sleeps between two probes of a waiting rank: from 50 us, doubling
 * to 10 ms while nothing comes, so that a rank waiting long (rank 0 while
 * the chain's 201 samples fill one batch, a computing rank between jobs)
 * wakes rarely, and one that gets messages often sees them soon; the
 * longest sleep bounds the delay in seeing a message or a signal.  On the
 * chain at N = 1e5 (2000 rk4 steps, 4.7 s) rank 0's whole command took
 * 5.3 s of user time and 1.7 s of system time, as much as a serial
 * command's reading and analysis alone (5.3 s and 1.6 s): the wait itself
 * costs too little to see. */
#define WAIT_NS_MIN 50000L
#define WAIT_NS_MAX 10000000L

typedef struct job_msg {
  char method[64];
  double t_end, dt_out, h, rtol, atol, center, halfwidth;
  double coupling_step; /* deco_drive_opts.coupling_step: > 0 for coupling = jacobi */
  int fixed_step, precision, free_steps, outputs_only;
} job_msg;

typedef struct end_msg {
  int status;
  int h_adjusted;
  long steps, rejected, rhs_evals;
  double h_used;
  double comm_s, run_s; /* time in MPI calls, and the whole run's */
  char message[1024];
} end_msg;

/* What every rank knows of the placement. */
typedef struct place {
  int ncomp;         /* compute ranks: P - 1 */
  int threads;       /* per compute rank */
  int nsub;
  size_t *sub_lo;    /* nsub + 1: the subsystems' first states */
  int *worker_sub;   /* ncomp * threads + 1 */
  size_t *rank_lo;   /* ncomp + 1: compute rank c holds [rank_lo[c], rank_lo[c + 1]) */
  int *row_owner;    /* p: the compute rank whose states output row i reads, -1 when it
                      * reads several ranks', -2 when none */
  int *ncread;       /* ncomp: the states of rank c that C reads */
  int *nowned;       /* ncomp: the output rows rank c holds whole */
  int slot;          /* doubles per sample slot: 2 + the largest of those */
  int per_batch;     /* samples per batch */
} place;

/* One exchange of state values between the computing ranks
 * (non-blocking point-to-point, only between the ranks that need them):
 * the states of other ranks this rank's rows read (its ghosts), received
 * into a buffer, and the states of its slice it sends each neighbour.
 * halo_build makes one from what every rank's rows read. */
typedef struct halo {
  size_t nghost;
  size_t *ghost;    /* nghost: the ghosts' global indices, increasing */
  double *xg;       /* nghost: where they arrive */
  float *xgf;
  int nnb;          /* neighbour ranks (world ranks) */
  int *nb_rank;
  /* per neighbour: its run of the ghosts, and of send_idx */
  int *send_off, *send_cnt, *recv_off, *recv_cnt;
  size_t *send_idx; /* local indices of the states sent, increasing per neighbour */
  double *sendbuf;
  float *sendbuff;
  MPI_Request *req; /* room for a receive and a send per neighbour */
} halo;

typedef struct mpib {
  deco_rhs rhs;
  MPI_Comm world, comp;
  int rank, size;
  const deco_system *sys;
  place pl;
  deco_backend *serial; /* rank 0: the products for runs made here (companions) */
  MPI_Op op_max;
  /* ---- a compute rank's slice ---- */
  int c;            /* compute rank: rank - 1 */
  size_t lo, nloc;
  int nthreads;
  int *thread_sub;  /* local: nthreads + 1 */
  size_t *sub_first;/* local: nsub_loc + 1 */
  size_t *tfirst;   /* nthreads + 1 */
  int nsub_loc;
  size_t *arow;     /* nloc + 1 */
  int *acol;        /* own: local index >= 0; ghost g: -(g + 1) */
  double *aval;
  float *avalf;
  size_t *brow;
  int *bcol;
  double *bval;
  float *bvalf;
  unsigned char *edge; /* per local row: 1 when it reads a ghost */
  size_t *edges;
  size_t nedges;
  halo ah;          /* A's columns outside the slice (the products) */
  /* coupling = jacobi: the slice's held states (local indices) and their
   * sources (local index >= 0; ghost g of hh: -(g + 1)) */
  size_t nhold;
  size_t *hold_dst;
  int *hold_src;
  halo hh;          /* the held states' sources on other ranks (hold) */
  /* outputs: rows held whole, with local columns */
  int nowned;
  int *owned_row;
  size_t *crow;
  int *ccol;
  double *cval;
  int ncread;
  size_t *cread;    /* local indices of the states C reads, increasing */
  double *subsum_all; /* nsub */
  int *sub_cnt, *sub_disp; /* ncomp: Allgatherv counts */
  double comm_s; /* time in MPI calls during the current job */
  /* batches */
  double *batch[2];
  MPI_Request breq[2];
  int bcur, bfill;
} mpib;

/* ---- Waiting without spinning ---- */

/* Probe for a message from src (any tag) until one comes; DECO_EINTERRUPT
 * when ctx's stop flag is set first (ctx may be NULL). */
/* One sleep of a wait, *ns long, and the next one's length. */
static void nap(long *ns) {
  struct timespec ts = {*ns / 1000000000L, *ns % 1000000000L};
  nanosleep(&ts, NULL);
  if (*ns < WAIT_NS_MAX) *ns = *ns * 2 < WAIT_NS_MAX ? *ns * 2 : WAIT_NS_MAX;
}

static int wait_probe(deco_ctx *ctx, MPI_Comm comm, int src, MPI_Status *st) {
  long ns = WAIT_NS_MIN;
  for (;;) {
    int flag = 0;
    MPI_Iprobe(src, MPI_ANY_TAG, comm, &flag, st);
    if (flag) return DECO_OK;
    if (ctx && deco_ctx_stopping(ctx))
      return DECO_RAISE(ctx, DECO_EINTERRUPT, "interrupted during integration");
    nap(&ns);
  }
}

/* Receive a probed message from a computing rank, giving up when ctx's
 * stop flag is set: a batch of 64 KiB travels in pieces, and when its
 * sender is killed half way (mpirun's SIGKILL of a lost rank) a blocking
 * MPI_Recv never returns, so that rank 0 would not cut and name its partial
 * file before mpirun kills it too (seen in 1 of 5 runs of the test of a
 * killed rank).  The abandoned receive is left to MPI_Finalize's end. */
static int recv_wait(deco_ctx *ctx, void *buf, int count, MPI_Datatype type, int src, int tag,
                     MPI_Comm comm) {
  MPI_Request req;
  MPI_Irecv(buf, count, type, src, tag, comm, &req);
  long ns = WAIT_NS_MIN;
  for (;;) {
    int flag = 0;
    MPI_Test(&req, &flag, MPI_STATUS_IGNORE);
    if (flag) return DECO_OK;
    if (deco_ctx_stopping(ctx))
      return DECO_RAISE(ctx, DECO_EINTERRUPT, "interrupted during integration");
    nap(&ns);
  }
}

/* ---- The placement every rank computes the same way ---- */

static void place_clear(place *pl) {
  deco_free(pl->sub_lo);
  deco_free(pl->worker_sub);
  deco_free(pl->rank_lo);
  deco_free(pl->row_owner);
  deco_free(pl->ncread);
  deco_free(pl->nowned);
  memset(pl, 0, sizeof *pl);
}

static int owner_of(const place *pl, size_t i) {
  return (int)deco_sorted_find(pl->rank_lo, (size_t)pl->ncomp, i);
}

static int place_build(deco_ctx *ctx, place *pl, const deco_system *sys, int ncomp, int threads) {
  memset(pl, 0, sizeof *pl);
  pl->ncomp = ncomp;
  pl->threads = threads;
  deco_partition *part = deco_partition_build(ctx, sys, 1);
  if (!part) return deco_ctx_status(ctx);
  int nsub = pl->nsub = deco_partition_nsub(part);
  int workers = ncomp * threads, p = deco_system_noutputs(sys);
  size_t *load = deco_alloc(ctx, (size_t)nsub + 1, sizeof(size_t));
  pl->sub_lo = deco_alloc(ctx, (size_t)nsub + 1, sizeof(size_t));
  pl->worker_sub = deco_alloc(ctx, (size_t)workers + 1, sizeof(int));
  pl->rank_lo = deco_alloc(ctx, (size_t)ncomp + 1, sizeof(size_t));
  pl->row_owner = deco_alloc(ctx, p > 0 ? (size_t)p : 1, sizeof(int));
  pl->ncread = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  pl->nowned = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  int rc = DECO_OK;
  if (!load || !pl->sub_lo || !pl->worker_sub || !pl->rank_lo || !pl->row_owner || !pl->ncread ||
      !pl->nowned)
    rc = DECO_ENOMEM;
  for (int i = 0; rc == DECO_OK && i < nsub; i++) {
    pl->sub_lo[i] = deco_partition_sub_first(part, i);
    load[i] = deco_partition_sub_load(part, i);
  }
  if (rc == DECO_OK) pl->sub_lo[nsub] = deco_partition_nstates(part);
  deco_partition_free(part);
  if (rc == DECO_OK && workers > nsub)
    rc = DECO_RAISE(ctx, DECO_ELIMIT,
                    "%d workers (%d computing ranks x %d threads) but only %d subsystems; use "
                    "fewer, or split a block into more subsystems (decompose BLOCK into N)",
                    workers, ncomp, threads, nsub);
  if (rc == DECO_OK) rc = deco_partition_place(ctx, load, nsub, workers, pl->worker_sub);
  deco_free(load);
  if (rc != DECO_OK) {
    place_clear(pl);
    return rc;
  }
  for (int c = 0; c <= ncomp; c++) pl->rank_lo[c] = pl->sub_lo[pl->worker_sub[c * threads]];
  /* Which rank holds each output row whole, and what each rank sends. */
  deco_csr C = deco_system_C(sys);
  for (int i = 0; i < p; i++) {
    int own = -2;
    for (size_t k = C.rowptr[i]; k < C.rowptr[i + 1]; k++) {
      int o = owner_of(pl, (size_t)C.col[k]);
      own = own == -2 ? o : (own == o ? o : -1);
    }
    pl->row_owner[i] = own;
    if (own >= 0) pl->nowned[own]++;
  }
  size_t n = deco_system_nstates(sys);
  unsigned char *read = deco_alloc(ctx, n > 0 ? n : 1, 1);
  if (!read) {
    place_clear(pl);
    return DECO_ENOMEM;
  }
  for (size_t k = 0; C.rowptr && k < C.rowptr[p]; k++) read[C.col[k]] = 1;
  for (size_t i = 0; i < n; i++)
    if (read[i]) pl->ncread[owner_of(pl, i)]++;
  deco_free(read);
  int most = 0;
  for (int c = 0; c < ncomp; c++) {
    if (pl->ncread[c] > most) most = pl->ncread[c];
    if (pl->nowned[c] > most) most = pl->nowned[c];
  }
  pl->slot = 2 + most;
  pl->per_batch = BATCH_BYTES / (8 * pl->slot);
  if (pl->per_batch < 1) pl->per_batch = 1;
  return DECO_OK;
}

/* ---- The slice of a compute rank ---- */

/* The rule of every max norm (deco_absmax) as an MPI operation, on maxima
 * (each >= 0 or NaN). */
static void max_nan(void *in, void *inout, int *len, MPI_Datatype *type) {
  (void)type;
  const double *a = in;
  double *b = inout;
  for (int i = 0; i < *len; i++) b[i] = deco_absmax(b[i], a[i]);
}

static void reduce(void *self, int op, double *v, int m) {
  mpib *b = self;
  double t0 = MPI_Wtime();
  MPI_Allreduce(MPI_IN_PLACE, v, m, MPI_DOUBLE, op == DECO_REDUCE_MIN ? MPI_MIN : b->op_max,
                b->comp);
  b->comm_s += MPI_Wtime() - t0;
}

static double sum_subsystems(void *self, const double *local) {
  mpib *b = self;
  double t0 = MPI_Wtime();
  MPI_Allgatherv(local, b->nsub_loc, MPI_DOUBLE, b->subsum_all, b->sub_cnt, b->sub_disp,
                 MPI_DOUBLE, b->comp);
  b->comm_s += MPI_Wtime() - t0;
  double s = 0.0;
  for (int i = 0; i < b->pl.nsub; i++) s += b->subsum_all[i];
  return s;
}

/* The outputs are rank 0's: nothing here (deco_rhs.remote_outputs). */
static void no_outputs(void *self, const double *x, const double *u, double *y) {
  const mpib *b = self;
  (void)x;
  (void)u;
  for (int i = 0; i < deco_system_noutputs(b->sys); i++) y[i] = 0.0;
}

static void outputs_of(void *self, const double *v, double *cv) {
  const mpib *b = self;
  for (int j = 0; j < b->nowned; j++) {
    double a = 0.0;
    for (size_t k = b->crow[j]; k < b->crow[j + 1]; k++) a += b->cval[k] * v[b->ccol[k]];
    cv[b->owned_row[j]] = a;
  }
}

static void outputs_of_single(void *self, const float *v, double *cv) {
  const mpib *b = self;
  for (int j = 0; j < b->nowned; j++) {
    double a = 0.0;
    for (size_t k = b->crow[j]; k < b->crow[j + 1]; k++)
      a += b->cval[k] * (double)v[b->ccol[k]];
    cv[b->owned_row[j]] = a;
  }
}

#define MK_REAL double
#define MK_TYPE MPI_DOUBLE
#define MK_APPLY apply
#define MK_HOLD hold
#define MK_AV aval
#define MK_BV bval
#define MK_XG xg
#define MK_SEND sendbuf
#include "mpi_kernel.h"

#define MK_REAL float
#define MK_TYPE MPI_FLOAT
#define MK_APPLY apply_single
#define MK_HOLD hold_single
#define MK_AV avalf
#define MK_BV bvalf
#define MK_XG xgf
#define MK_SEND sendbuff
#include "mpi_kernel.h"

/* ---- Exchanges between computing ranks ---- */

static void halo_clear(halo *h) {
  void *arrays[] = {h->ghost,    h->xg,       h->xgf,      h->nb_rank,
                    h->send_off, h->send_cnt, h->recv_off, h->recv_cnt,
                    h->send_idx, h->sendbuf,  h->sendbuff, h->req};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) deco_free(arrays[i]);
  memset(h, 0, sizeof *h);
}

/* The ghosts: the states outside [lo, hi) that the rows [lo, hi) of the
 * pattern read, in increasing global index, so that those of one owner are
 * one run of the buffer. */
static int halo_ghosts(deco_ctx *ctx, halo *h, size_t n, size_t lo, size_t hi,
                       const size_t *rowptr, const int *col) {
  unsigned char *mark = deco_alloc(ctx, n > 0 ? n : 1, 1);
  if (!mark) return DECO_ENOMEM;
  for (size_t k = rowptr[lo]; k < rowptr[hi]; k++) {
    size_t j = (size_t)col[k];
    if (j < lo || j >= hi) mark[j] = 1;
  }
  size_t ng = 0;
  for (size_t j = 0; j < n; j++) ng += mark[j];
  h->nghost = ng;
  h->ghost = deco_alloc(ctx, ng > 0 ? ng : 1, sizeof(size_t));
  h->xg = deco_alloc(ctx, ng > 0 ? ng : 1, sizeof(double));
  h->xgf = deco_alloc(ctx, ng > 0 ? ng : 1, sizeof(float));
  if (h->ghost)
    for (size_t j = 0, g = 0; j < n; j++)
      if (mark[j]) h->ghost[g++] = j;
  deco_free(mark);
  return h->ghost && h->xg && h->xgf ? DECO_OK : DECO_ENOMEM;
}

/* Which states of [lo, hi) the rows [qlo, qhi) of the pattern read:
 * need[i - lo] = 1 for each (need cleared first); returns their count. */
static int reads_from(const size_t *rowptr, const int *col, size_t qlo, size_t qhi, size_t lo,
                      size_t hi, unsigned char *need) {
  memset(need, 0, hi - lo);
  int cnt = 0;
  for (size_t k = rowptr[qlo]; k < rowptr[qhi]; k++) {
    size_t j = (size_t)col[k];
    if (j >= lo && j < hi && !need[j - lo]) {
      need[j - lo] = 1;
      cnt++;
    }
  }
  return cnt;
}

static int halo_lists_alloc(deco_ctx *ctx, halo *h, int ncomp) {
  h->nb_rank = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  h->send_off = deco_alloc(ctx, (size_t)ncomp + 1, sizeof(int));
  h->send_cnt = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  h->recv_off = deco_alloc(ctx, (size_t)ncomp + 1, sizeof(int));
  h->recv_cnt = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  h->req = deco_alloc(ctx, 2 * (size_t)ncomp + 1, sizeof(MPI_Request));
  return h->nb_rank && h->send_off && h->send_cnt && h->recv_off && h->recv_cnt && h->req
             ? DECO_OK
             : DECO_ENOMEM;
}

/* The exchange lists of compute rank me: what it receives from each owner
 * (a run of its ghosts), and what each other rank q receives from it (q's
 * ghosts inside this slice, found from q's rows of the pattern).  The
 * neighbours are counted first, then the states sent are listed. */
static int halo_lists(deco_ctx *ctx, halo *h, const place *pl, int me, const size_t *rowptr,
                      const int *col) {
  size_t lo = pl->rank_lo[me], hi = pl->rank_lo[me + 1];
  unsigned char *need = deco_alloc(ctx, hi > lo ? hi - lo : 1, 1);
  if (!need || halo_lists_alloc(ctx, h, pl->ncomp) != DECO_OK) {
    deco_free(need);
    return DECO_ENOMEM;
  }
  size_t sent = 0, g = 0;
  for (int q = 0; q < pl->ncomp; q++) {
    if (q == me) continue;
    size_t g0 = g;
    while (g < h->nghost && h->ghost[g] < pl->rank_lo[q + 1]) g++;
    int scnt = reads_from(rowptr, col, pl->rank_lo[q], pl->rank_lo[q + 1], lo, hi, need);
    if (g == g0 && scnt == 0) continue;
    h->nb_rank[h->nnb] = q + 1;
    h->recv_off[h->nnb] = (int)g0;
    h->recv_cnt[h->nnb] = (int)(g - g0);
    h->send_off[h->nnb] = (int)sent;
    h->send_cnt[h->nnb] = scnt;
    sent += (size_t)scnt;
    h->nnb++;
  }
  h->send_idx = deco_alloc(ctx, sent > 0 ? sent : 1, sizeof(size_t));
  h->sendbuf = deco_alloc(ctx, sent > 0 ? sent : 1, sizeof(double));
  h->sendbuff = deco_alloc(ctx, sent > 0 ? sent : 1, sizeof(float));
  int rc = h->send_idx && h->sendbuf && h->sendbuff ? DECO_OK : DECO_ENOMEM;
  for (int k = 0; rc == DECO_OK && k < h->nnb; k++) {
    int q = h->nb_rank[k] - 1;
    reads_from(rowptr, col, pl->rank_lo[q], pl->rank_lo[q + 1], lo, hi, need);
    size_t at = (size_t)h->send_off[k];
    for (size_t i = 0; i < hi - lo; i++)
      if (need[i]) h->send_idx[at++] = i;
  }
  deco_free(need);
  return rc;
}

/* The exchange that brings compute rank me's rows the states of other
 * ranks they read, from a pattern over the whole system (rowptr: n + 1
 * entries; row r reads the states col[rowptr[r] .. rowptr[r + 1] - 1]).
 * Every rank computes every rank's needs from the whole pattern (which
 * each holds while it sets up), so no message is needed to agree on them. */
static int halo_build(deco_ctx *ctx, halo *h, const place *pl, int me, size_t n,
                      const size_t *rowptr, const int *col) {
  int rc = halo_ghosts(ctx, h, n, pl->rank_lo[me], pl->rank_lo[me + 1], rowptr, col);
  return rc == DECO_OK ? halo_lists(ctx, h, pl, me, rowptr, col) : rc;
}

/* The position of global state j among the ghosts of h (j must be one). */
static size_t halo_find(const halo *h, size_t j) {
  return deco_sorted_find(h->ghost, h->nghost, j);
}

static void mpib_free(void *self) {
  mpib *b = self;
  if (!b) return;
  deco_backend_free(b->serial);
  place_clear(&b->pl);
  halo_clear(&b->ah);
  halo_clear(&b->hh);
  if (b->comp != MPI_COMM_NULL) MPI_Comm_free(&b->comp);
  if (b->op_max != MPI_OP_NULL) MPI_Op_free(&b->op_max);
  void *arrays[] = {b->thread_sub, b->sub_first, b->tfirst,    b->arow,       b->acol,
                    b->aval,       b->avalf,     b->brow,      b->bcol,       b->bval,
                    b->bvalf,      b->edge,      b->edges,     b->hold_dst,   b->hold_src,
                    b->owned_row,  b->crow,      b->ccol,      b->cval,       b->cread,
                    b->subsum_all, b->sub_cnt,   b->sub_disp,  b->batch[0],   b->batch[1]};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) deco_free(arrays[i]);
  deco_free(b);
}

/* ---- Setting a compute rank's slice up ---- */

/* The slice's rows of A and B, with local columns (A: a local index, or
 * -(g + 1) for ghost g of b->ah), entries in their original order. */
static void rows_fill(mpib *b) {
  deco_csr A = deco_system_A(b->sys), B = deco_system_B(b->sys);
  size_t lo = b->lo, hi = lo + b->nloc;
  b->arow[0] = 0;
  b->brow[0] = 0;
  for (size_t i = 0; i < b->nloc; i++) {
    size_t r = lo + i, out = b->arow[i];
    b->edge[i] = 0;
    for (size_t k = A.rowptr[r]; k < A.rowptr[r + 1]; k++, out++) {
      size_t j = (size_t)A.col[k];
      if (j >= lo && j < hi) {
        b->acol[out] = (int)(j - lo);
      } else {
        b->acol[out] = -(int)halo_find(&b->ah, j) - 1;
        b->edge[i] = 1;
      }
      b->aval[out] = A.val[k];
      b->avalf[out] = (float)A.val[k];
    }
    b->arow[i + 1] = out;
    size_t bo = b->brow[i];
    if (B.rowptr)
      for (size_t k = B.rowptr[r]; k < B.rowptr[r + 1]; k++, bo++) {
        b->bcol[bo] = B.col[k];
        b->bval[bo] = B.val[k];
        b->bvalf[bo] = (float)B.val[k];
      }
    b->brow[i + 1] = bo;
    if (b->edge[i]) b->edges[b->nedges++] = i;
  }
}

/* The output rows held whole here, and the states C reads. */
static int outputs_build(deco_ctx *ctx, mpib *b) {
  const place *pl = &b->pl;
  deco_csr C = deco_system_C(b->sys);
  size_t lo = b->lo, hi = lo + b->nloc;
  int p = deco_system_noutputs(b->sys);
  b->nowned = pl->nowned[b->c];
  b->owned_row = deco_alloc(ctx, b->nowned > 0 ? (size_t)b->nowned : 1, sizeof(int));
  b->crow = deco_alloc(ctx, (size_t)b->nowned + 1, sizeof(size_t));
  size_t cn = 0;
  for (int i = 0; i < p; i++)
    if (pl->row_owner[i] == b->c) cn += C.rowptr[i + 1] - C.rowptr[i];
  b->ccol = deco_alloc(ctx, cn > 0 ? cn : 1, sizeof(int));
  b->cval = deco_alloc(ctx, cn > 0 ? cn : 1, sizeof(double));
  b->ncread = pl->ncread[b->c];
  b->cread = deco_alloc(ctx, b->ncread > 0 ? (size_t)b->ncread : 1, sizeof(size_t));
  unsigned char *rd = deco_alloc(ctx, b->nloc > 0 ? b->nloc : 1, 1);
  if (!b->owned_row || !b->crow || !b->ccol || !b->cval || !b->cread || !rd) {
    deco_free(rd);
    return DECO_ENOMEM;
  }
  b->crow[0] = 0;
  for (int i = 0, j = 0; i < p; i++) {
    for (size_t k = C.rowptr[i]; k < C.rowptr[i + 1]; k++)
      if ((size_t)C.col[k] >= lo && (size_t)C.col[k] < hi) rd[(size_t)C.col[k] - lo] = 1;
    if (pl->row_owner[i] != b->c) continue;
    b->owned_row[j] = i;
    size_t o = b->crow[j];
    for (size_t k = C.rowptr[i]; k < C.rowptr[i + 1]; k++, o++) {
      b->ccol[o] = (int)((size_t)C.col[k] - lo);
      b->cval[o] = C.val[k];
    }
    b->crow[++j] = o;
  }
  for (size_t i = 0, j = 0; i < b->nloc; i++)
    if (rd[i]) b->cread[j++] = i;
  deco_free(rd);
  return DECO_OK;
}

/* The rows [lo, lo + nloc) of A and B with local columns, the exchange of
 * A's ghost columns, and the outputs held here. */
static int slice_build(deco_ctx *ctx, mpib *b) {
  const place *pl = &b->pl;
  deco_csr A = deco_system_A(b->sys), B = deco_system_B(b->sys);
  size_t lo = b->lo, hi = pl->rank_lo[b->c + 1], nloc = b->nloc = hi - lo;
  size_t n1 = nloc > 0 ? nloc : 1;
  size_t annz = A.rowptr[hi] - A.rowptr[lo];
  size_t bnnz = B.rowptr ? B.rowptr[hi] - B.rowptr[lo] : 0;
  b->arow = deco_alloc(ctx, nloc + 1, sizeof(size_t));
  b->acol = deco_alloc(ctx, annz > 0 ? annz : 1, sizeof(int));
  b->aval = deco_alloc(ctx, annz > 0 ? annz : 1, sizeof(double));
  b->avalf = deco_alloc(ctx, annz > 0 ? annz : 1, sizeof(float));
  b->brow = deco_alloc(ctx, nloc + 1, sizeof(size_t));
  b->bcol = deco_alloc(ctx, bnnz > 0 ? bnnz : 1, sizeof(int));
  b->bval = deco_alloc(ctx, bnnz > 0 ? bnnz : 1, sizeof(double));
  b->bvalf = deco_alloc(ctx, bnnz > 0 ? bnnz : 1, sizeof(float));
  b->edge = deco_alloc(ctx, n1, 1);
  b->edges = deco_alloc(ctx, n1, sizeof(size_t));
  if (!b->arow || !b->acol || !b->aval || !b->avalf || !b->brow || !b->bcol || !b->bval ||
      !b->bvalf || !b->edge || !b->edges)
    return DECO_ENOMEM;
  int rc = halo_build(ctx, &b->ah, pl, b->c, deco_system_nstates(b->sys), A.rowptr, A.col);
  if (rc != DECO_OK) return rc;
  rows_fill(b);
  return outputs_build(ctx, b);
}

/* The held lists of the options: increasing held states, every index a
 * state of the system. */
static int held_check(deco_ctx *ctx, const deco_backend_opts *o, size_t n) {
  if (!o->held || !o->source)
    return DECO_RAISE(ctx, DECO_EINVAL, "mpi: %zu held states but no lists", o->nheld);
  for (size_t i = 0; i < o->nheld; i++) {
    if (o->held[i] >= n || o->source[i] >= n)
      return DECO_RAISE(ctx, DECO_EINVAL, "held state %zu is not a state of the system", i + 1);
    if (i > 0 && o->held[i] <= o->held[i - 1])
      return DECO_RAISE(ctx, DECO_EINVAL, "mpi: the held states are not in increasing order");
  }
  return DECO_OK;
}

/* The pattern of the hold exchange over the whole system: the row of a
 * held state reads its source, the other rows nothing. */
static int hold_pattern(deco_ctx *ctx, const deco_backend_opts *o, size_t n, size_t **rowptr,
                        int **col) {
  *rowptr = deco_alloc(ctx, n + 1, sizeof(size_t));
  *col = deco_alloc(ctx, o->nheld, sizeof(int));
  if (!*rowptr || !*col) return DECO_ENOMEM;
  for (size_t r = 0, i = 0; r < n; r++) {
    if (i < o->nheld && o->held[i] == r) {
      (*col)[i] = (int)o->source[i];
      i++;
    }
    (*rowptr)[r + 1] = i;
  }
  return DECO_OK;
}

/* coupling = jacobi: the held states of the slice, each with where its
 * source is (this slice, or a ghost of the hold exchange b->hh), and that
 * exchange; then the rhs gets hold. */
static int hold_build(deco_ctx *ctx, mpib *b, const deco_backend_opts *o) {
  size_t n = deco_system_nstates(b->sys), lo = b->lo, hi = lo + b->nloc;
  int rc = held_check(ctx, o, n);
  if (rc != DECO_OK) return rc;
  size_t *rowptr = NULL;
  int *col = NULL;
  rc = hold_pattern(ctx, o, n, &rowptr, &col);
  if (rc == DECO_OK) rc = halo_build(ctx, &b->hh, &b->pl, b->c, n, rowptr, col);
  deco_free(rowptr);
  deco_free(col);
  if (rc != DECO_OK) return rc;
  size_t first = 0, end;
  while (first < o->nheld && o->held[first] < lo) first++;
  for (end = first; end < o->nheld && o->held[end] < hi; end++) continue;
  b->nhold = end - first;
  b->hold_dst = deco_alloc(ctx, b->nhold > 0 ? b->nhold : 1, sizeof(size_t));
  b->hold_src = deco_alloc(ctx, b->nhold > 0 ? b->nhold : 1, sizeof(int));
  if (!b->hold_dst || !b->hold_src) return DECO_ENOMEM;
  for (size_t i = 0; i < b->nhold; i++) {
    size_t s = o->source[first + i];
    b->hold_dst[i] = o->held[first + i] - lo;
    b->hold_src[i] = s >= lo && s < hi ? (int)(s - lo) : -(int)halo_find(&b->hh, s) - 1;
  }
  b->rhs.hold = hold;
  b->rhs.hold_single = hold_single;
  return DECO_OK;
}

/* The local layout: subsystems of the slice and the threads' runs. */
static int layout_build(deco_ctx *ctx, mpib *b) {
  const place *pl = &b->pl;
  int T = pl->threads, w0 = b->c * T;
  int s0 = pl->worker_sub[w0], s1 = pl->worker_sub[w0 + T];
  b->nsub_loc = s1 - s0;
  b->nthreads = T;
  b->sub_first = deco_alloc(ctx, (size_t)b->nsub_loc + 1, sizeof(size_t));
  b->thread_sub = deco_alloc(ctx, (size_t)T + 1, sizeof(int));
  b->tfirst = deco_alloc(ctx, (size_t)T + 1, sizeof(size_t));
  b->subsum_all = deco_alloc(ctx, (size_t)pl->nsub + 1, sizeof(double));
  b->sub_cnt = deco_alloc(ctx, (size_t)pl->ncomp, sizeof(int));
  b->sub_disp = deco_alloc(ctx, (size_t)pl->ncomp, sizeof(int));
  if (!b->sub_first || !b->thread_sub || !b->tfirst || !b->subsum_all || !b->sub_cnt ||
      !b->sub_disp)
    return DECO_ENOMEM;
  for (int i = 0; i <= b->nsub_loc; i++) b->sub_first[i] = pl->sub_lo[s0 + i] - b->lo;
  for (int w = 0; w <= T; w++) {
    b->thread_sub[w] = pl->worker_sub[w0 + w] - s0;
    b->tfirst[w] = b->sub_first[b->thread_sub[w]];
  }
  for (int c = 0; c < pl->ncomp; c++) {
    b->sub_disp[c] = pl->worker_sub[c * T];
    b->sub_cnt[c] = pl->worker_sub[(c + 1) * T] - pl->worker_sub[c * T];
  }
  deco_rhs *r = &b->rhs;
  r->self = b;
  r->n = b->nloc;
  r->ninputs = deco_system_ninputs(b->sys);
  r->nsub = b->nsub_loc;
  r->sub_first = b->sub_first;
  r->nthreads = T;
  r->thread_sub = b->thread_sub;
  r->outputs = no_outputs;
  r->remote_outputs = 1;
  r->first = b->lo;
  r->reduce = reduce;
  r->sum_subsystems = sum_subsystems;
  r->outputs_of = outputs_of;
  r->outputs_of_single = outputs_of_single;
  r->apply = apply;
  r->apply_single = apply_single;
  size_t slots = (size_t)pl->per_batch * (size_t)pl->slot + 1;
  b->batch[0] = deco_alloc(ctx, slots, sizeof(double));
  b->batch[1] = deco_alloc(ctx, slots, sizeof(double));
  b->breq[0] = b->breq[1] = MPI_REQUEST_NULL;
  return b->batch[0] && b->batch[1] ? DECO_OK : DECO_ENOMEM;
}

static void *mpib_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o,
                        int threads) {
  int inited = 0;
  MPI_Initialized(&inited);
  if (!inited) {
    DECO_RAISE(ctx, DECO_EUNSUPPORTED,
               "the mpi backends need the process started by mpirun (mpirun -np P decosim run "
               "--backend mpi MODEL)");
    return NULL;
  }
  mpib *b = deco_alloc(ctx, 1, sizeof *b);
  if (!b) return NULL;
  b->comp = MPI_COMM_NULL;
  b->op_max = MPI_OP_NULL;
  b->world = o && o->comm ? *(const MPI_Comm *)o->comm : MPI_COMM_WORLD;
  b->sys = sys;
  MPI_Comm_rank(b->world, &b->rank);
  MPI_Comm_size(b->world, &b->size);
  if (b->size < 2) {
    DECO_RAISE(ctx, DECO_EUNSUPPORTED,
               "the mpi backends need at least 2 ranks (rank 0 gathers, the others "
               "compute); this job has 1");
    mpib_free(b);
    return NULL;
  }
  deco_blas_one_thread();
  MPI_Op_create(max_nan, 1, &b->op_max);
  /* The computing ranks' communicator, made among them alone
   * (MPI_Comm_create_group is collective over the group only): rank 0 sets
   * its backend up after the analysis, and the others must not wait for it
   * in a collective that polls. */
  if (b->rank > 0) {
    MPI_Group all, comp;
    MPI_Comm_group(b->world, &all);
    int range[1][3] = {{1, b->size - 1, 1}};
    MPI_Group_range_incl(all, 1, range, &comp);
    MPI_Comm_create_group(b->world, comp, TAG_MODEL, &b->comp);
    MPI_Group_free(&comp);
    MPI_Group_free(&all);
  }
  int rc = place_build(ctx, &b->pl, sys, b->size - 1, threads);
  if (rc == DECO_OK && b->rank == 0) {
    /* The same held states, so that runs made here have hold too. */
    deco_backend_opts so;
    memset(&so, 0, sizeof so);
    so.threads = 1;
    if (o) {
      so.nheld = o->nheld;
      so.held = o->held;
      so.source = o->source;
    }
    b->serial = deco_backend_alloc(ctx, deco_backend_type_lookup("serial"), sys, &so);
    if (!b->serial) rc = deco_ctx_status(ctx);
    else b->rhs = *deco_backend_rhs(b->serial);
  }
  if (rc == DECO_OK && b->rank > 0) {
    b->c = b->rank - 1;
    b->lo = b->pl.rank_lo[b->c];
    rc = slice_build(ctx, b);
    if (rc == DECO_OK) rc = layout_build(ctx, b);
    if (rc == DECO_OK && o && o->nheld > 0) rc = hold_build(ctx, b, o);
  }
  if (rc != DECO_OK) {
    if (deco_ctx_status(ctx) == DECO_OK) DECO_RAISE(ctx, rc, "mpi: setting up the slice failed");
    mpib_free(b);
    return NULL;
  }
  return b;
}

static void *mpi_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o) {
  return mpib_alloc(ctx, sys, o, 1);
}

/* hybrid: threads per computing rank; 0 is 2 (the seed's dual-core nodes).
 * A slice too small to share runs on one thread, by the rule of openmp
 * (deco_omp_min_states), with a warning; the results are the same. */
static void *hybrid_alloc(deco_ctx *ctx, const deco_system *sys, const deco_backend_opts *o) {
  int t = o && o->threads > 0 ? o->threads : 2;
  int size = 2, inited = 0;
  MPI_Initialized(&inited);
  if (inited) MPI_Comm_size(o && o->comm ? *(const MPI_Comm *)o->comm : MPI_COMM_WORLD, &size);
  size_t least = deco_omp_min_states(), n = deco_system_nstates(sys);
  size_t per_rank = size > 1 ? n / (size_t)(size - 1) : n;
  if (t > 1 && least > 0 && per_rank / least < (size_t)t) {
    int fit = per_rank / least < 1 ? 1 : (int)(per_rank / least);
    deco_ctx_warn(ctx, DECO_NOLOC,
                  "hybrid: about %zu states a rank are too few for %d threads (a thread takes "
                  "at least %zu: DECOSIM_OMP_MIN_STATES); running %d, with the same results",
                  per_rank, t, least, fit);
    t = fit;
  }
  return mpib_alloc(ctx, sys, o, t);
}

static const deco_rhs *mpib_rhs(const void *self) { return &((const mpib *)self)->rhs; }
static int mpib_workers(const void *self) {
  const mpib *b = self;
  return b->pl.ncomp * b->pl.threads;
}

/* ---- A compute rank's run ---- */

static void batch_flush(mpib *b) {
  if (b->bfill == 0) return;
  double t0 = MPI_Wtime();
  double *buf = b->batch[b->bcur];
  buf[0] = (double)b->bfill;
  MPI_Isend(buf, 1 + b->bfill * b->pl.slot, MPI_DOUBLE, 0, TAG_BATCH, b->world,
            &b->breq[b->bcur]);
  b->bcur ^= 1;
  MPI_Wait(&b->breq[b->bcur], MPI_STATUS_IGNORE);
  b->bfill = 0;
  b->comm_s += MPI_Wtime() - t0;
}

/* Rank 0 asked to stop (its sink failed): agreed by every computing rank
 * at the same sample, so that none waits for a product the others left. */
static int stop_asked(mpib *b) {
  double t0 = MPI_Wtime();
  int flag = 0;
  MPI_Status st;
  MPI_Iprobe(0, TAG_STOP, b->world, &flag, &st);
  if (flag) {
    int dummy;
    MPI_Recv(&dummy, 1, MPI_INT, 0, TAG_STOP, b->world, MPI_STATUS_IGNORE);
  }
  MPI_Allreduce(MPI_IN_PLACE, &flag, 1, MPI_INT, MPI_MAX, b->comp);
  b->comm_s += MPI_Wtime() - t0;
  return flag;
}

static int pack_sample(void *user, const deco_sample *s) {
  mpib *b = user;
  if (stop_asked(b)) return DECO_EINTERRUPT;
  double *slot = b->batch[b->bcur] + 1 + (size_t)b->bfill * (size_t)b->pl.slot;
  slot[0] = (double)s->k;
  if (s->x) {
    slot[1] = 0.0;
    for (int j = 0; j < b->ncread; j++) slot[2 + j] = s->x[b->cread[j]];
  } else {
    slot[1] = 1.0;
    for (int j = 0; j < b->nowned; j++) slot[2 + j] = s->cx[b->owned_row[j]];
  }
  if (++b->bfill == b->pl.per_batch) batch_flush(b);
  return DECO_OK;
}

static int run_job(deco_ctx *ctx, mpib *b, const deco_env *env, const job_msg *j) {
  end_msg e;
  memset(&e, 0, sizeof e);
  const deco_stepper_type *type = deco_stepper_type_lookup(j->method);
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = j->t_end;
  o.dt_out = j->dt_out;
  o.h = j->h;
  o.rtol = j->rtol;
  o.atol = j->atol;
  o.fixed_step = j->fixed_step;
  o.precision = j->precision;
  o.free_steps = j->free_steps;
  o.outputs_only = j->outputs_only;
  o.spectrum_center = j->center;
  o.spectrum_halfwidth = j->halfwidth;
  o.coupling_step = j->coupling_step;
  deco_drive_stats st;
  memset(&st, 0, sizeof st);
  b->bfill = 0;
  b->comm_s = 0.0;
  double t0 = MPI_Wtime();
  int rc = type ? deco_drive(ctx, type, b->sys, env, &b->rhs, &o, pack_sample, b, &st)
                : DECO_RAISE(ctx, DECO_EINVAL, "mpi: no method %s", j->method);
  batch_flush(b);
  MPI_Wait(&b->breq[0], MPI_STATUS_IGNORE);
  MPI_Wait(&b->breq[1], MPI_STATUS_IGNORE);
  e.run_s = MPI_Wtime() - t0;
  e.comm_s = b->comm_s;
  e.status = rc;
  e.steps = st.steps;
  e.rejected = st.rejected;
  e.rhs_evals = st.rhs_evals;
  e.h_used = st.h_used;
  e.h_adjusted = st.h_adjusted;
  if (rc != DECO_OK) snprintf(e.message, sizeof e.message, "%s", deco_ctx_message(ctx));
  MPI_Send(&e, (int)sizeof e, MPI_BYTE, 0, TAG_END, b->world);
  deco_ctx_clear(ctx);
  return DECO_OK;
}

int deco_backend_serve(deco_ctx *ctx, deco_backend *be, const deco_env *env, int *status) {
  if (!be || be->type->drive == NULL || be->type->alloc == NULL)
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_backend_serve: not an mpi backend");
  mpib *b = be->self;
  if (b->rank == 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_backend_serve: rank 0 is the central node");
  for (;;) {
    MPI_Status st;
    /* A signal (mpirun's SIGTERM) ends the wait: the caller lingers. */
    int rc = wait_probe(ctx, b->world, 0, &st);
    if (rc != DECO_OK) return rc;
    if (st.MPI_TAG == TAG_JOB) {
      job_msg j;
      MPI_Recv(&j, (int)sizeof j, MPI_BYTE, 0, TAG_JOB, b->world, MPI_STATUS_IGNORE);
      j.method[sizeof j.method - 1] = '\0';
      run_job(ctx, b, env, &j);
    } else if (st.MPI_TAG == TAG_QUIT) {
      MPI_Recv(status, 1, MPI_INT, 0, TAG_QUIT, b->world, MPI_STATUS_IGNORE);
      return DECO_OK;
    } else {
      /* A stop that came after the run had ended. */
      int dummy;
      MPI_Recv(&dummy, 1, MPI_INT, 0, st.MPI_TAG, b->world, MPI_STATUS_IGNORE);
    }
  }
}

/* ---- Rank 0: the central node ---- */

static int refuse(deco_ctx *ctx, const mpib *b, const deco_stepper_type *type,
                  const deco_drive_opts *opts) {
  unsigned fl = deco_stepper_type_flags(type);
  /* Under coupling = jacobi the steppers factor each subsystem alone, and a
   * subsystem is never split across ranks. */
  if ((fl & (DECO_STEPPER_IMPLICIT | DECO_STEPPER_EXACT)) && !(opts->coupling_step > 0))
    return DECO_RAISE(ctx, DECO_EUNSUPPORTED,
                      "%s solves over all states at once: on mpi and hybrid it needs coupling "
                      "= jacobi (--coupling jacobi), or run it on serial or openmp",
                      deco_stepper_type_name(type));
  if (opts->outputs_only)
    for (int i = 0; i < deco_system_noutputs(b->sys); i++)
      if (b->pl.row_owner[i] == -1)
        return DECO_RAISE(ctx, DECO_EUNSUPPORTED,
                          "output %s reads states of two computing ranks: %s on mpi needs "
                          "each output within one rank's subsystems",
                          deco_system_output_name(b->sys, i), deco_stepper_type_name(type));
  return DECO_OK;
}

/* After a failure here: every computing rank is told to stop and its end
 * awaited (dropping its batches), unless a signal ended the wait. */
static void drain(deco_ctx *ctx, mpib *b, int *ended) {
  int one = 1;
  for (int c = 0; c < b->pl.ncomp; c++)
    if (!ended[c]) MPI_Send(&one, 1, MPI_INT, c + 1, TAG_STOP, b->world);
  for (int c = 0; c < b->pl.ncomp; c++) {
    while (!ended[c]) {
      MPI_Status st;
      if (wait_probe(ctx, b->world, c + 1, &st) != DECO_OK) return;
      int cnt = 0;
      MPI_Get_count(&st, MPI_BYTE, &cnt);
      char *junk = deco_alloc(ctx, cnt > 0 ? (size_t)cnt : 1, 1);
      if (!junk) return;
      int rc = recv_wait(ctx, junk, cnt, MPI_BYTE, c + 1, st.MPI_TAG, b->world);
      deco_free(junk);
      if (rc != DECO_OK) return;
      if (st.MPI_TAG == TAG_END) ended[c] = 1;
    }
  }
}

/* A computing rank's share of its run spent in MPI calls, into the range. */
static void share(const end_msg *e, double *lo, double *hi) {
  if (!(e->run_s > 0.0)) return;
  double f = e->comm_s / e->run_s;
  if (f < *lo) *lo = f;
  if (f > *hi) *hi = f;
}

static int central_drive(void *self, deco_ctx *ctx, const deco_stepper_type *type,
                         const deco_system *sys, const deco_env *env,
                         const deco_drive_opts *opts, deco_sample_fn sample, void *user,
                         deco_drive_stats *stats) {
  mpib *b = self;
  deco_drive_stats local;
  if (!stats) stats = &local;
  memset(stats, 0, sizeof *stats);
  stats->comm_share_min = stats->comm_share_max = NAN;
  if (b->rank != 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "mpi: a computing rank serves (deco_backend_serve)");
  int rc = refuse(ctx, b, type, opts);
  if (rc != DECO_OK) return rc;
  const place *pl = &b->pl;
  int ncomp = pl->ncomp, p = deco_system_noutputs(sys);
  size_t n = deco_system_nstates(sys);
  deco_gather *g = deco_gather_alloc(ctx, sys, env, opts, sample, user);
  double *x = deco_alloc(ctx, n > 0 ? n : 1, sizeof(double));
  double *cx = deco_alloc(ctx, p > 0 ? (size_t)p : 1, sizeof(double));
  double **buf = deco_alloc(ctx, (size_t)ncomp, sizeof(double *));
  int *ended = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
  size_t **cread = deco_alloc(ctx, (size_t)ncomp, sizeof(size_t *));
  int **owned = deco_alloc(ctx, (size_t)ncomp, sizeof(int *));
  size_t bsize = (size_t)pl->per_batch * (size_t)pl->slot + 1;
  if (!g || !x || !cx || !buf || !ended || !cread || !owned) rc = DECO_ENOMEM;
  for (int c = 0; rc == DECO_OK && c < ncomp; c++) {
    buf[c] = deco_alloc(ctx, bsize, sizeof(double));
    cread[c] = deco_alloc(ctx, pl->ncread[c] > 0 ? (size_t)pl->ncread[c] : 1, sizeof(size_t));
    owned[c] = deco_alloc(ctx, pl->nowned[c] > 0 ? (size_t)pl->nowned[c] : 1, sizeof(int));
    if (!buf[c] || !cread[c] || !owned[c]) rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK) {
    /* Each rank's C-read states and whole rows, in the order it sends them. */
    deco_csr C = deco_system_C(sys);
    unsigned char *rd = deco_alloc(ctx, n > 0 ? n : 1, 1);
    int *fill = deco_alloc(ctx, (size_t)ncomp, sizeof(int));
    if (!rd || !fill) rc = DECO_ENOMEM;
    for (size_t k = 0; rc == DECO_OK && C.rowptr && k < C.rowptr[p]; k++) rd[C.col[k]] = 1;
    for (size_t i = 0; rc == DECO_OK && i < n; i++)
      if (rd[i]) {
        int c = owner_of(pl, i);
        cread[c][fill[c]++] = i;
      }
    for (int c = 0; fill && c < ncomp; c++) fill[c] = 0;
    for (int i = 0; rc == DECO_OK && i < p; i++)
      if (pl->row_owner[i] >= 0) owned[pl->row_owner[i]][fill[pl->row_owner[i]]++] = i;
    deco_free(rd);
    deco_free(fill);
  }
  if (rc != DECO_OK) {
    if (rc == DECO_ENOMEM) DECO_RAISE(ctx, DECO_ENOMEM, "mpi: out of memory");
    goto done;
  }
  job_msg j;
  memset(&j, 0, sizeof j);
  snprintf(j.method, sizeof j.method, "%s", deco_stepper_type_name(type));
  j.t_end = opts->t_end;
  j.dt_out = opts->dt_out;
  j.h = opts->h;
  j.rtol = opts->rtol;
  j.atol = opts->atol;
  j.center = opts->spectrum_center;
  j.halfwidth = opts->spectrum_halfwidth;
  j.coupling_step = opts->coupling_step;
  j.fixed_step = opts->fixed_step;
  j.precision = opts->precision;
  j.free_steps = opts->free_steps;
  j.outputs_only = opts->outputs_only;
  for (int c = 0; c < ncomp; c++) MPI_Send(&j, (int)sizeof j, MPI_BYTE, c + 1, TAG_JOB, b->world);
  size_t count = deco_gather_count(g), k = 0;
  end_msg e;
  int got_stats = 0;
  double smin = INFINITY, smax = -INFINITY;
  while (rc == DECO_OK) {
    int nb = -1, finished = 0;
    for (int c = 0; rc == DECO_OK && c < ncomp && !finished; c++) {
      MPI_Status st;
      if ((rc = wait_probe(ctx, b->world, c + 1, &st)) != DECO_OK) break;
      if (st.MPI_TAG == TAG_END) {
        if ((rc = recv_wait(ctx, &e, (int)sizeof e, MPI_BYTE, c + 1, TAG_END, b->world))) break;
        ended[c] = 1;
        e.message[sizeof e.message - 1] = '\0';
        if (e.status != DECO_OK) {
          rc = DECO_RAISE(ctx, e.status, "%s", e.message);
        } else if (k < count) {
          rc = DECO_RAISE(ctx, DECO_EINVAL, "mpi: rank %d ended after %zu of %zu samples", c + 1,
                          k, count);
        } else {
          finished = 1;
          share(&e, &smin, &smax);
          if (!got_stats) {
            stats->steps = e.steps;
            stats->rejected = e.rejected;
            stats->rhs_evals = e.rhs_evals;
            stats->h_used = e.h_used;
            stats->h_adjusted = e.h_adjusted;
            got_stats = 1;
          }
        }
        continue;
      }
      if ((rc = recv_wait(ctx, buf[c], (int)bsize, MPI_DOUBLE, c + 1, TAG_BATCH, b->world)))
        break;
      int m = (int)buf[c][0];
      if (nb >= 0 && m != nb)
        rc = DECO_RAISE(ctx, DECO_EINVAL, "mpi: batches of %d and %d samples", nb, m);
      nb = m;
    }
    if (rc != DECO_OK) break;
    if (finished) {
      /* The others' ends. */
      for (int c = 0; rc == DECO_OK && c < ncomp; c++) {
        if (ended[c]) continue;
        MPI_Status st;
        if ((rc = wait_probe(ctx, b->world, c + 1, &st)) != DECO_OK) break;
        if ((rc = recv_wait(ctx, &e, (int)sizeof e, MPI_BYTE, c + 1, TAG_END, b->world))) break;
        ended[c] = 1;
        share(&e, &smin, &smax);
        if (e.status != DECO_OK) {
          e.message[sizeof e.message - 1] = '\0';
          rc = DECO_RAISE(ctx, e.status, "%s", e.message);
        }
      }
      if (rc == DECO_OK && smin <= smax) {
        stats->comm_share_min = smin;
        stats->comm_share_max = smax;
      }
      break;
    }
    for (int s = 0; rc == DECO_OK && s < nb; s++) {
      int kind = -1;
      size_t ks = 0;
      for (int c = 0; c < ncomp; c++) {
        const double *slot = buf[c] + 1 + (size_t)s * (size_t)pl->slot;
        ks = (size_t)slot[0];
        kind = (int)slot[1];
        if (kind == 0)
          for (int q = 0; q < pl->ncread[c]; q++) x[cread[c][q]] = slot[2 + q];
        else
          for (int q = 0; q < pl->nowned[c]; q++) cx[owned[c][q]] = slot[2 + q];
      }
      if (kind == 1)
        for (int i = 0; i < p; i++)
          if (pl->row_owner[i] == -2) cx[i] = 0.0;
      if (ks != k) {
        rc = DECO_RAISE(ctx, DECO_EINVAL, "mpi: sample %zu came for %zu", ks, k);
        break;
      }
      rc = deco_gather_sample(g, k, kind == 0 ? x : NULL, cx);
      k++;
    }
  }
  if (rc != DECO_OK && rc != DECO_EINTERRUPT) drain(ctx, b, ended);
done:
  for (int c = 0; buf && c < ncomp; c++) deco_free(buf[c]);
  for (int c = 0; cread && c < ncomp; c++) deco_free(cread[c]);
  for (int c = 0; owned && c < ncomp; c++) deco_free(owned[c]);
  deco_free(buf);
  deco_free(cread);
  deco_free(owned);
  deco_free(ended);
  deco_free(x);
  deco_free(cx);
  deco_gather_free(g);
  return rc;
}

const deco_backend_type deco_backend_mpi = {
    "mpi", mpi_alloc, mpib_free, mpib_rhs, mpib_workers, central_drive,
};
const deco_backend_type deco_backend_hybrid = {
    "hybrid", hybrid_alloc, mpib_free, mpib_rhs, mpib_workers, central_drive,
};

int deco_backend_await_release(deco_ctx *ctx, int *status) {
  int inited = 0;
  MPI_Initialized(&inited);
  if (!inited) return DECO_EUNSUPPORTED;
  for (;;) {
    MPI_Status st;
    int rc = wait_probe(ctx, MPI_COMM_WORLD, 0, &st);
    if (rc != DECO_OK) return rc;
    int cnt = 0;
    MPI_Get_count(&st, MPI_BYTE, &cnt);
    char buf[sizeof(job_msg) + 16];
    char *in = (size_t)cnt <= sizeof buf ? buf : NULL;
    if (!in) return DECO_EINVAL;
    MPI_Recv(in, cnt, MPI_BYTE, 0, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (st.MPI_TAG == TAG_QUIT) {
      memcpy(status, in, sizeof *status);
      return DECO_OK;
    }
    if (st.MPI_TAG == TAG_JOB) {
      /* A rank that could not set up answers every job with a failure. */
      end_msg e;
      memset(&e, 0, sizeof e);
      e.status = DECO_EINVAL;
      snprintf(e.message, sizeof e.message, "a computing rank could not set its slice up");
      MPI_Send(&e, (int)sizeof e, MPI_BYTE, 0, TAG_END, MPI_COMM_WORLD);
    }
  }
}

void deco_backend_release(int status) {
  int size = 1, inited = 0;
  MPI_Initialized(&inited);
  if (!inited) return;
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  for (int r = 1; r < size; r++) MPI_Send(&status, 1, MPI_INT, r, TAG_QUIT, MPI_COMM_WORLD);
}

#else

void deco_backend_release(int status) { (void)status; }

int deco_backend_await_release(deco_ctx *ctx, int *status) {
  (void)ctx;
  (void)status;
  return DECO_EUNSUPPORTED;
}

int deco_backend_serve(deco_ctx *ctx, deco_backend *be, const deco_env *env, int *status) {
  (void)be;
  (void)env;
  (void)status;
  return DECO_RAISE(ctx, DECO_EUNSUPPORTED, "this decosim is built without MPI");
}

#endif
