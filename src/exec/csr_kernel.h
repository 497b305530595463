/* The serial backend's product dx = A x + B u, and the fused Taylor term
 * (integrate.h), written once and instantiated per precision: include this
 * file with CSR_REAL (the element type), CSR_NAME and CSR_TERM (the
 * functions' names) and CSR_AV, CSR_BV (the members of struct serial that
 * hold A's and B's values in that type) defined; it undefines them.  Each
 * row sums its A entries in column order, then its B entries. */
static void CSR_NAME(void *self, const CSR_REAL *restrict x, const CSR_REAL *restrict u,
                     CSR_REAL *restrict dx) {
  const serial *s = self;
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  const int n = s->A.rows;
  if (u) {
    for (int i = 0; i < n; i++) {
      CSR_REAL acc = 0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      for (size_t k = bp[i]; k < bp[i + 1]; k++) acc += bv[k] * u[bc[k]];
      dx[i] = acc;
    }
  } else {
    for (int i = 0; i < n; i++) {
      CSR_REAL acc = 0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      dx[i] = acc;
    }
  }
}
static void CSR_TERM(void *self, const CSR_REAL *restrict y, const CSR_REAL *restrict u,
                     CSR_REAL sc, CSR_REAL *restrict ynext, CSR_REAL *restrict acc,
                     CSR_REAL *norms) {
  const serial *s = self;
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  const int n = s->A.rows;
  CSR_REAL ymax = 0, amax = 0;
  for (int i = 0; i < n; i++) {
    CSR_REAL z = 0;
    for (size_t k = ap[i]; k < ap[i + 1]; k++) z += av[k] * y[ac[k]];
    if (u)
      for (size_t k = bp[i]; k < bp[i + 1]; k++) z += bv[k] * u[bc[k]];
    CSR_REAL v = sc * z, a = acc[i] + v;
    ynext[i] = v;
    acc[i] = a;
    CSR_REAL va = v < 0 ? -v : v, aa = a < 0 ? -a : a;
    if (!(va <= ymax)) ymax = va;
    if (!(aa <= amax)) amax = aa;
  }
  norms[0] = ymax;
  norms[1] = amax;
}
static void CSR_CHEB(void *self, const CSR_REAL *restrict p, const CSR_REAL *restrict u,
                     const CSR_REAL *restrict pm, CSR_REAL c, CSR_REAL ib, CSR_REAL a,
                     CSR_REAL *restrict pn, CSR_REAL *restrict acc, CSR_REAL *norms) {
  const serial *s = self;
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const CSR_REAL *av = s->CSR_AV, *bv = s->CSR_BV;
  const int n = s->A.rows;
  const CSR_REAL two = 2;
  CSR_REAL pmax = 0, amax = 0;
  for (int i = 0; i < n; i++) {
    CSR_REAL z = 0;
    for (size_t k = ap[i]; k < ap[i + 1]; k++) z += av[k] * p[ac[k]];
    if (u)
      for (size_t k = bp[i]; k < bp[i + 1]; k++) z += bv[k] * u[bc[k]];
    CSR_REAL v = two * ((z - c * p[i]) * ib) + pm[i], w = acc[i] + a * v;
    pn[i] = v;
    acc[i] = w;
    CSR_REAL va = v < 0 ? -v : v, wa = w < 0 ? -w : w;
    if (!(va <= pmax)) pmax = va;
    if (!(wa <= amax)) amax = wa;
  }
  norms[0] = pmax;
  norms[1] = amax;
}
#undef CSR_CHEB
#undef CSR_TERM
#undef CSR_REAL
#undef CSR_NAME
#undef CSR_AV
#undef CSR_BV
