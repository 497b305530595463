/* The serial backend: dx = A x + B u with the system's CSR matrices, one row
 * at a time.  Each row sums its A entries in column order, then its B
 * entries: a fixed order, so every run of the same system computes the same
 * bits.  This is the reference the parallel backends must match. */
#include "exec_impl.h"

typedef struct serial {
  deco_rhs rhs;
  deco_csr A, B;
  float *avf, *bvf; /* A's and B's values rounded to float, for single runs */
} serial;

#define CSR_REAL double
#define CSR_NAME apply
#define CSR_TERM taylor_term
#define CSR_CHEB cheb_term
#define CSR_AV A.val
#define CSR_BV B.val
#include "csr_kernel.h"

#define CSR_REAL float
#define CSR_NAME apply_single
#define CSR_TERM taylor_term_single
#define CSR_CHEB cheb_term_single
#define CSR_AV avf
#define CSR_BV bvf
#include "csr_kernel.h"

static float *to_float(deco_ctx *ctx, const deco_csr *m) {
  size_t nnz = m->rowptr ? m->rowptr[m->rows] : 0;
  float *v = deco_alloc(ctx, nnz > 0 ? nnz : 1, sizeof(float));
  if (v)
    for (size_t k = 0; k < nnz; k++) v[k] = (float)m->val[k];
  return v;
}

static void serial_free(void *self) {
  serial *s = self;
  if (!s) return;
  deco_free(s->avf);
  deco_free(s->bvf);
  deco_free(s);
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
  s->avf = to_float(ctx, &s->A);
  s->bvf = to_float(ctx, &s->B);
  if (!s->avf || !s->bvf) {
    serial_free(s);
    return NULL;
  }
  s->rhs.apply_single = apply_single;
  s->rhs.taylor_term = taylor_term;
  s->rhs.taylor_term_single = taylor_term_single;
  s->rhs.cheb_term = cheb_term;
  s->rhs.cheb_term_single = cheb_term_single;
  return s;
}
static const deco_rhs *serial_rhs(const void *self) { return &((const serial *)self)->rhs; }
static int serial_workers(const void *self) {
  (void)self;
  return 1;
}

const deco_backend_type deco_backend_serial = {
    "serial", serial_alloc, serial_free, serial_rhs, serial_workers,
};
