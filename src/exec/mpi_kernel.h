/* The mpi backends' product dx = A x + B u on a computing rank's slice, and
 * the refresh of its held states (coupling = jacobi), written once and
 * instantiated per precision (mpi.c): include this file with MK_REAL (the
 * element type), MK_TYPE (its MPI type), MK_APPLY and MK_HOLD (the
 * functions' names) and MK_AV, MK_BV (the members of struct mpib holding
 * A's and B's values in that type), MK_XG, MK_SEND (the members of struct
 * halo holding the ghost buffer and the send buffer in that type) defined;
 * it undefines them.
 *
 * The coupling values the slice's rows read travel first (non-blocking:
 * received into the ghost buffer, sent from the send buffer); the rows that
 * read none are computed meanwhile, on the rank's threads; the others after
 * every value has arrived.  Each row sums its A entries in the column order
 * of the assembled matrix (an entry's value from the slice or the ghost
 * buffer), then its B entries: serial's order. */
#define MK_CAT_(a, b) a##b
#define MK_CAT(a, b) MK_CAT_(a, b)

/* Start h's exchange of x's values: the receives into h's ghost buffer,
 * the sends from its send buffer.  Returns the requests posted (in
 * h->req), for MK_APPLY_wait. */
static int MK_CAT(MK_APPLY, _post)(mpib *b, halo *h, const MK_REAL *x, int tag) {
  MK_REAL *xg = h->MK_XG, *sb = h->MK_SEND;
  int nr = 0;
  double t0 = MPI_Wtime();
  for (int q = 0; q < h->nnb; q++)
    if (h->recv_cnt[q] > 0)
      MPI_Irecv(xg + h->recv_off[q], h->recv_cnt[q], MK_TYPE, h->nb_rank[q], tag, b->world,
                &h->req[nr++]);
  for (int q = 0; q < h->nnb; q++) {
    int off = h->send_off[q], cnt = h->send_cnt[q];
    for (int i = 0; i < cnt; i++) sb[off + i] = x[h->send_idx[off + i]];
    if (cnt > 0) MPI_Isend(sb + off, cnt, MK_TYPE, h->nb_rank[q], tag, b->world, &h->req[nr++]);
  }
  b->comm_s += MPI_Wtime() - t0;
  return nr;
}

static void MK_CAT(MK_APPLY, _wait)(mpib *b, halo *h, int nr) {
  double t0 = MPI_Wtime();
  if (nr > 0) MPI_Waitall(nr, h->req, MPI_STATUSES_IGNORE);
  b->comm_s += MPI_Wtime() - t0;
}

static inline MK_REAL MK_CAT(MK_APPLY, _row)(const mpib *b, size_t i, const MK_REAL *x,
                                             const MK_REAL *xg, const MK_REAL *u) {
  const MK_REAL *av = b->MK_AV, *bv = b->MK_BV;
  MK_REAL acc = 0;
  for (size_t k = b->arow[i]; k < b->arow[i + 1]; k++) {
    int c = b->acol[k];
    acc += av[k] * (c >= 0 ? x[c] : xg[-c - 1]);
  }
  if (u)
    for (size_t k = b->brow[i]; k < b->brow[i + 1]; k++) acc += bv[k] * u[b->bcol[k]];
  return acc;
}

static void MK_CAT(MK_APPLY, _inner)(const mpib *b, size_t lo, size_t hi,
                                     const MK_REAL *restrict x, const MK_REAL *restrict u,
                                     MK_REAL *restrict dx) {
  const MK_REAL *av = b->MK_AV, *bv = b->MK_BV;
  const size_t *ap = b->arow, *bp = b->brow;
  const int *ac = b->acol, *bc = b->bcol;
  for (size_t i = lo; i < hi; i++) {
    if (b->edge[i]) continue;
    MK_REAL acc = 0;
    for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
    if (u)
      for (size_t k = bp[i]; k < bp[i + 1]; k++) acc += bv[k] * u[bc[k]];
    dx[i] = acc;
  }
}

static void MK_APPLY(void *self, const MK_REAL *restrict x, const MK_REAL *restrict u,
                     MK_REAL *restrict dx) {
  mpib *b = self;
  int nr = MK_CAT(MK_APPLY, _post)(b, &b->ah, x, TAG_HALO);
  if (b->nthreads <= 1) {
    MK_CAT(MK_APPLY, _inner)(b, 0, b->nloc, x, u, dx);
  } else {
#pragma omp parallel num_threads(b->nthreads)
    for (int w = omp_get_thread_num(); w < b->nthreads; w += omp_get_num_threads())
      MK_CAT(MK_APPLY, _inner)(b, b->tfirst[w], b->tfirst[w + 1], x, u, dx);
  }
  MK_CAT(MK_APPLY, _wait)(b, &b->ah, nr);
  const MK_REAL *xg = b->ah.MK_XG;
  for (size_t e = 0; e < b->nedges; e++) {
    size_t i = b->edges[e];
    dx[i] = MK_CAT(MK_APPLY, _row)(b, i, x, xg, u);
  }
}

/* deco_rhs.hold: every held state of the slice takes its source's bits, a
 * local copy or a value of the hold exchange (b->hh, tag TAG_HOLD: between
 * the ranks concerned alone).  A source is never held (deco_system_jacobi),
 * so the copies may go in any order: the local ones while the others
 * travel.  A few states a macro step: on the calling thread. */
static void MK_HOLD(void *self, MK_REAL *x) {
  mpib *b = self;
  int nr = MK_CAT(MK_APPLY, _post)(b, &b->hh, x, TAG_HOLD);
  for (size_t i = 0; i < b->nhold; i++)
    if (b->hold_src[i] >= 0) x[b->hold_dst[i]] = x[b->hold_src[i]];
  MK_CAT(MK_APPLY, _wait)(b, &b->hh, nr);
  const MK_REAL *xg = b->hh.MK_XG;
  for (size_t i = 0; i < b->nhold; i++)
    if (b->hold_src[i] < 0) x[b->hold_dst[i]] = xg[-b->hold_src[i] - 1];
}

#undef MK_CAT
#undef MK_CAT_
#undef MK_REAL
#undef MK_TYPE
#undef MK_APPLY
#undef MK_HOLD
#undef MK_AV
#undef MK_BV
#undef MK_XG
#undef MK_SEND
