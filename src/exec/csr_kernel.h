/* The serial backend's product dx = A x + B u, written once and instantiated
 * per precision: include this file with CSR_REAL (the element type),
 * CSR_NAME (the function's name) and CSR_AV, CSR_BV (the members of struct
 * serial that hold A's and B's values in that type) defined; it undefines
 * them.  Each row sums its A entries in column order, then its B entries. */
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
#undef CSR_REAL
#undef CSR_NAME
#undef CSR_AV
#undef CSR_BV
