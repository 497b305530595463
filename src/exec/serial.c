/* The serial backend: dx = A x + B u with the system's CSR matrices, one row
 * at a time.  Each row sums its A entries in column order, then its B
 * entries: a fixed order, so every run of the same system computes the same
 * bits.  This is the reference the parallel backends must match. */
#include "exec_impl.h"

typedef struct serial {
  deco_rhs rhs;
  deco_csr A, B;
} serial;

static void apply(void *self, const double *restrict x, const double *restrict u,
                  double *restrict dx) {
  const serial *s = self;
  const size_t *ap = s->A.rowptr, *bp = s->B.rowptr;
  const int *ac = s->A.col, *bc = s->B.col;
  const double *av = s->A.val, *bv = s->B.val;
  const int n = s->A.rows;
  if (u) {
    for (int i = 0; i < n; i++) {
      double acc = 0.0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      for (size_t k = bp[i]; k < bp[i + 1]; k++) acc += bv[k] * u[bc[k]];
      dx[i] = acc;
    }
  } else {
    for (int i = 0; i < n; i++) {
      double acc = 0.0;
      for (size_t k = ap[i]; k < ap[i + 1]; k++) acc += av[k] * x[ac[k]];
      dx[i] = acc;
    }
  }
}

static void *serial_alloc(deco_ctx *ctx, const deco_system *sys) {
  serial *s = deco_alloc(ctx, 1, sizeof *s);
  if (!s) return NULL;
  s->A = deco_system_A(sys);
  s->B = deco_system_B(sys);
  s->rhs.self = s;
  s->rhs.n = deco_system_nstates(sys);
  s->rhs.ninputs = deco_system_ninputs(sys);
  s->rhs.apply = apply;
  return s;
}

static void serial_free(void *self) { deco_free(self); }
static const deco_rhs *serial_rhs(const void *self) { return &((const serial *)self)->rhs; }
static int serial_workers(const void *self) {
  (void)self;
  return 1;
}

const deco_backend_type deco_backend_serial = {
    "serial", serial_alloc, serial_free, serial_rhs, serial_workers,
};
