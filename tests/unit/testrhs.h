/* A tiny CSR rhs over a system's matrices: the conformance tests' own
 * backend, so the integrators are tested without src/exec. */
#ifndef DECO_TESTRHS_H
#define DECO_TESTRHS_H

#include "decosim/integrate.h"
#include "decosim/model.h"

typedef struct csr_rhs {
  deco_rhs rhs;
  deco_csr A, B;
} csr_rhs;

static inline void csr_apply(void *self, const double *x, const double *u, double *dx) {
  const csr_rhs *r = self;
  for (int i = 0; i < r->A.rows; i++) {
    double acc = 0.0;
    for (size_t k = r->A.rowptr[i]; k < r->A.rowptr[i + 1]; k++) acc += r->A.val[k] * x[r->A.col[k]];
    if (u)
      for (size_t k = r->B.rowptr[i]; k < r->B.rowptr[i + 1]; k++)
        acc += r->B.val[k] * u[r->B.col[k]];
    dx[i] = acc;
  }
}

/* The same products in float: each entry rounded to float, float sums. */
static inline void csr_apply_single(void *self, const float *x, const float *u, float *dx) {
  const csr_rhs *r = self;
  for (int i = 0; i < r->A.rows; i++) {
    float acc = 0.0f;
    for (size_t k = r->A.rowptr[i]; k < r->A.rowptr[i + 1]; k++)
      acc += (float)r->A.val[k] * x[r->A.col[k]];
    if (u)
      for (size_t k = r->B.rowptr[i]; k < r->B.rowptr[i + 1]; k++)
        acc += (float)r->B.val[k] * u[r->B.col[k]];
    dx[i] = acc;
  }
}

static inline void csr_rhs_init(csr_rhs *r, const deco_system *sys) {
  r->A = deco_system_A(sys);
  r->B = deco_system_B(sys);
  r->rhs.self = r;
  r->rhs.n = deco_system_nstates(sys);
  r->rhs.ninputs = deco_system_ninputs(sys);
  r->rhs.apply = csr_apply;
  r->rhs.apply_single = csr_apply_single;
}

#endif
