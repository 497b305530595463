/* The shared-memory backends' products dx = A x + B u, and the fused Taylor
 * and Chebyshev terms (integrate.h), written once and instantiated per
 * precision: include this file with CSR_REAL (the element type), CSR_NAME,
 * CSR_TERM and CSR_CHEB (the functions' names), CSR_AV, CSR_BV (the
 * members of struct shared that hold A's and B's values in that type) and
 * CSR_ABSMAX (integrate.h's max-norm rule in that type) defined; it
 * undefines them.
 *
 * Each row sums its A entries in column order, then its B entries, whichever
 * thread computes it: the rows of thread w are [tfirst[w], tfirst[w + 1]),
 * and a thread's norms are combined over the threads with the rule of
 * deco_absmax (a NaN anywhere gives NaN), so the bits do not depend on the
 * thread count. */
#define CSR_CAT_(a, b) a##b
#define CSR_CAT(a, b) CSR_CAT_(a, b)

static void CSR_CAT(CSR_NAME, _rows)(const shared *s, size_t lo, size_t hi,
                                     const CSR_REAL *restrict x, const CSR_REAL *restrict u,
                                     CSR_REAL *restrict dx) {
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  if (u) {
    for (size_t i = lo; i < hi; i++) {
      CSR_REAL acc = 0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      for (size_t k = bp[i]; k < bp[i + 1]; k++) acc += bv[k] * u[bc[k]];
      dx[i] = acc;
    }
  } else {
    for (size_t i = lo; i < hi; i++) {
      CSR_REAL acc = 0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      dx[i] = acc;
    }
  }
}

static void CSR_NAME(void *self, const CSR_REAL *restrict x, const CSR_REAL *restrict u,
                     CSR_REAL *restrict dx) {
  const shared *s = self;
  if (s->nthreads <= 1) {
    CSR_CAT(CSR_NAME, _rows)(s, 0, s->rhs.n, x, u, dx);
    return;
  }
#pragma omp parallel num_threads(s->nthreads)
  for (int w = omp_get_thread_num(); w < s->nthreads; w += omp_get_num_threads())
    CSR_CAT(CSR_NAME, _rows)(s, s->tfirst[w], s->tfirst[w + 1], x, u, dx);
}

static void CSR_CAT(CSR_TERM, _rows)(const shared *s, size_t lo, size_t hi,
                                     const CSR_REAL *restrict y, const CSR_REAL *restrict u,
                                     CSR_REAL sc, CSR_REAL *restrict ynext,
                                     CSR_REAL *restrict acc, double *norms) {
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  CSR_REAL ymax = 0, amax = 0;
  for (size_t i = lo; i < hi; i++) {
    CSR_REAL z = 0;
    for (size_t k = ap[i]; k < ap[i + 1]; k++) z += av[k] * y[ac[k]];
    if (u)
      for (size_t k = bp[i]; k < bp[i + 1]; k++) z += bv[k] * u[bc[k]];
    CSR_REAL v = sc * z, a = acc[i] + v;
    ynext[i] = v;
    acc[i] = a;
    ymax = CSR_ABSMAX(ymax, v);
    amax = CSR_ABSMAX(amax, a);
  }
  norms[0] = (double)ymax;
  norms[1] = (double)amax;
}

static void CSR_TERM(void *self, const CSR_REAL *restrict y, const CSR_REAL *restrict u,
                     CSR_REAL sc, CSR_REAL *restrict ynext, CSR_REAL *restrict acc,
                     CSR_REAL *norms) {
  shared *s = self;
  if (s->nthreads <= 1) {
    CSR_CAT(CSR_TERM, _rows)(s, 0, s->rhs.n, y, u, sc, ynext, acc, s->part);
  } else {
#pragma omp parallel num_threads(s->nthreads)
    for (int w = omp_get_thread_num(); w < s->nthreads; w += omp_get_num_threads())
      CSR_CAT(CSR_TERM, _rows)(s, s->tfirst[w], s->tfirst[w + 1], y, u, sc, ynext, acc,
                               s->part + 2 * w);
  }
  norms[0] = (CSR_REAL)part_max(s, 0);
  norms[1] = (CSR_REAL)part_max(s, 1);
}

static void CSR_CAT(CSR_CHEB, _rows)(const shared *s, size_t lo, size_t hi,
                                     const CSR_REAL *restrict p, const CSR_REAL *restrict u,
                                     const CSR_REAL *restrict pm, CSR_REAL c, CSR_REAL ib,
                                     CSR_REAL a, CSR_REAL *restrict pn,
                                     CSR_REAL *restrict acc, double *norms) {
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  const CSR_REAL two = 2;
  CSR_REAL pmax = 0, amax = 0;
  for (size_t i = lo; i < hi; i++) {
    CSR_REAL z = 0;
    for (size_t k = ap[i]; k < ap[i + 1]; k++) z += av[k] * p[ac[k]];
    if (u)
      for (size_t k = bp[i]; k < bp[i + 1]; k++) z += bv[k] * u[bc[k]];
    CSR_REAL v = two * ((z - c * p[i]) * ib) + pm[i], w = acc[i] + a * v;
    pn[i] = v;
    acc[i] = w;
    pmax = CSR_ABSMAX(pmax, v);
    amax = CSR_ABSMAX(amax, w);
  }
  norms[0] = (double)pmax;
  norms[1] = (double)amax;
}

static void CSR_CHEB(void *self, const CSR_REAL *restrict p, const CSR_REAL *restrict u,
                     const CSR_REAL *restrict pm, CSR_REAL c, CSR_REAL ib, CSR_REAL a,
                     CSR_REAL *restrict pn, CSR_REAL *restrict acc, CSR_REAL *norms) {
  shared *s = self;
  if (s->nthreads <= 1) {
    CSR_CAT(CSR_CHEB, _rows)(s, 0, s->rhs.n, p, u, pm, c, ib, a, pn, acc, s->part);
  } else {
#pragma omp parallel num_threads(s->nthreads)
    for (int w = omp_get_thread_num(); w < s->nthreads; w += omp_get_num_threads())
      CSR_CAT(CSR_CHEB, _rows)(s, s->tfirst[w], s->tfirst[w + 1], p, u, pm, c, ib, a, pn, acc,
                               s->part + 2 * w);
  }
  norms[0] = (CSR_REAL)part_max(s, 0);
  norms[1] = (CSR_REAL)part_max(s, 1);
}
#undef CSR_CAT
#undef CSR_CAT_
#undef CSR_CHEB
#undef CSR_TERM
#undef CSR_REAL
#undef CSR_NAME
#undef CSR_AV
#undef CSR_BV
#undef CSR_ABSMAX
