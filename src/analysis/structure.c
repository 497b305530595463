/* Structural reachability in the pattern of A: the states an input drives
 * and the states an output sees (the structural controllable and observable
 * parts; Lin, "Structural controllability", IEEE Trans. Automat. Control
 * 19(3), 1974, for the graph view).  Breadth-first searches, O(n + nnz). */
#include <string.h>

#include "analysis_impl.h"

void deco_reach_clear(deco_reach *r) {
  deco_free(r->cptr);
  deco_free(r->crow);
  deco_free(r->queue);
  deco_free(r->mark);
  deco_free(r->pos);
  deco_free(r->idx);
  memset(r, 0, sizeof *r);
}

/* The column pattern of A by a counting sort of its entries. */
static void build_columns(deco_reach *r) {
  deco_csr A = deco_system_A(r->sys);
  for (int row = 0; row < A.rows; row++)
    for (size_t p = A.rowptr[row]; p < A.rowptr[row + 1]; p++)
      r->cptr[A.col[p] + 1]++;
  for (int c = 0; c < r->n; c++)
    r->cptr[c + 1] += r->cptr[c];
  for (int c = 0; c < r->n; c++)
    r->pos[c] = 0;
  for (int row = 0; row < A.rows; row++)
    for (size_t p = A.rowptr[row]; p < A.rowptr[row + 1]; p++) {
      int c = A.col[p];
      r->crow[r->cptr[c] + (size_t)r->pos[c]++] = row;
    }
}

int deco_reach_init(deco_ctx *ctx, deco_reach *r, const deco_system *sys) {
  memset(r, 0, sizeof *r);
  r->sys = sys;
  r->n = (int)deco_system_nstates(sys);
  size_t n = (size_t)r->n + 1, nnz = deco_system_A(sys).rowptr[r->n];
  r->cptr = deco_alloc(ctx, n, sizeof *r->cptr);
  r->crow = deco_alloc(ctx, nnz + 1, sizeof *r->crow);
  r->queue = deco_alloc(ctx, n, sizeof *r->queue);
  r->mark = deco_alloc(ctx, n, sizeof *r->mark);
  r->pos = deco_alloc(ctx, n, sizeof *r->pos);
  r->idx = deco_alloc(ctx, n, sizeof *r->idx);
  if (!r->cptr || !r->crow || !r->queue || !r->mark || !r->pos || !r->idx) {
    deco_reach_clear(r);
    return DECO_ENOMEM;
  }
  build_columns(r);
  return DECO_OK;
}

void deco_reach_reset(deco_reach *r) {
  memset(r->mark, 0, (size_t)r->n);
  r->count = 0;
}

/* Spreads bit 1 from every marked state to the states whose derivative it
 * enters (down the columns of A). */
static void spread_forward(deco_reach *r) {
  int head = 0, tail = 0;
  for (int s = 0; s < r->n; s++)
    if (r->mark[s] & 1u)
      r->queue[tail++] = s;
  while (head < tail) {
    int c = r->queue[head++];
    for (size_t p = r->cptr[c]; p < r->cptr[c + 1]; p++) {
      int row = r->crow[p];
      if (!(r->mark[row] & 1u)) {
        r->mark[row] |= 1u;
        r->queue[tail++] = row;
      }
    }
  }
}

void deco_reach_from_input(deco_reach *r, int j) {
  deco_csr B = deco_system_B(r->sys);
  for (int row = 0; j >= 0 && row < B.rows; row++)
    for (size_t p = B.rowptr[row]; p < B.rowptr[row + 1]; p++)
      if (B.col[p] == j && B.val[p] != 0.0)
        r->mark[row] |= 1u;
  spread_forward(r);
}

void deco_reach_from_x0(deco_reach *r) {
  const double *x0 = deco_system_x0(r->sys);
  for (int s = 0; x0 && s < r->n; s++)
    if (x0[s] != 0.0)
      r->mark[s] |= 1u;
  spread_forward(r);
}

void deco_reach_to_output(deco_reach *r, int i) {
  deco_csr A = deco_system_A(r->sys), C = deco_system_C(r->sys);
  int head = 0, tail = 0;
  for (size_t p = C.rowptr[i]; p < C.rowptr[i + 1]; p++)
    if (C.val[p] != 0.0 && !(r->mark[C.col[p]] & 2u)) {
      r->mark[C.col[p]] |= 2u;
      r->queue[tail++] = C.col[p];
    }
  while (head < tail) {
    int row = r->queue[head++];
    for (size_t p = A.rowptr[row]; p < A.rowptr[row + 1]; p++) {
      int c = A.col[p];
      if (!(r->mark[c] & 2u)) {
        r->mark[c] |= 2u;
        r->queue[tail++] = c;
      }
    }
  }
}

void deco_reach_subset(deco_reach *r) {
  r->count = 0;
  for (int s = 0; s < r->n; s++) {
    r->pos[s] = -1;
    if (r->mark[s] == 3u) {
      r->pos[s] = r->count;
      r->idx[r->count++] = s;
    }
  }
}

void deco_reach_dense(const deco_reach *r, int i, double *A, double *B, double *c, double *d) {
  deco_csr As = deco_system_A(r->sys), Bs = deco_system_B(r->sys);
  deco_csr Cs = deco_system_C(r->sys), Ds = deco_system_D(r->sys);
  size_t k = (size_t)r->count;
  int m = deco_system_ninputs(r->sys);
  memset(A, 0, k * k * sizeof *A);
  memset(B, 0, k * (size_t)(m > 0 ? m : 0) * sizeof *B);
  memset(c, 0, k * sizeof *c);
  memset(d, 0, (size_t)(m > 0 ? m : 0) * sizeof *d);
  for (size_t a = 0; a < k; a++) {
    int row = r->idx[a];
    for (size_t p = As.rowptr[row]; p < As.rowptr[row + 1]; p++)
      if (r->pos[As.col[p]] >= 0)
        A[a + (size_t)r->pos[As.col[p]] * k] += As.val[p];
    for (size_t p = Bs.rowptr[row]; p < Bs.rowptr[row + 1]; p++)
      B[a + (size_t)Bs.col[p] * k] += Bs.val[p];
  }
  for (size_t p = Cs.rowptr[i]; p < Cs.rowptr[i + 1]; p++)
    if (r->pos[Cs.col[p]] >= 0)
      c[r->pos[Cs.col[p]]] += Cs.val[p];
  for (size_t p = Ds.rowptr[i]; p < Ds.rowptr[i + 1]; p++)
    d[Ds.col[p]] += Ds.val[p];
}
