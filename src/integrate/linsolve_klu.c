/* Sparse LU behind the linear-solver seam: SuiteSparse KLU (Davis & Palamadai
 * Natarajan 2010, "Algorithm 907: KLU, a direct sparse solver for circuit
 * simulation problems", ACM TOMS 37(3)): a block triangular form (BTF), an
 * approximate minimum degree ordering of each block (Amestoy, Davis & Duff
 * 1996), and Gilbert & Peierls' (1988) left-looking LU with partial pivoting.
 *
 * The pattern of I - c A does not depend on c, so it is built and ordered
 * (klu_analyze) once in alloc, and each factor only refills the values and
 * runs klu_factor into its slot.  KLU takes compressed columns while A is
 * compressed rows: the CSR arrays of M = I - c A, read as CSC, are those of
 * M^T, so M^T is what KLU factors, and solve calls klu_tsolve, which solves
 * (M^T)^T x = M x = b.  No transpose is ever formed.
 *
 * Each factor frees the slot's previous numeric object and lets klu_factor
 * allocate a new one, rather than klu_refactor into the old one: refactoring
 * keeps the pivot sequence chosen for another c, which partial pivoting would
 * no longer choose, and a slot is refilled only for a new step size (once per
 * run at a fixed step, and for the few shortened steps near breakpoints).
 *
 * KLU is double only; the single build (real.h) converts b to double, solves
 * and rounds the solution back to float (linsolve.h says why). */
#include "integrate/linsolve.h"
#include "integrate/stepper_impl.h"

#include <klu.h>
#include <limits.h>
#include <stdint.h>

/* The bytes of one numeric factorisation, for the cache budget: KLU keeps a
 * double and an int index for every entry of L and U, plus a few arrays of n
 * (56 bytes a column measured).  The entries are klu_analyze's estimate for
 * its ordering, because the fill depends on the pattern far more than on
 * the number of entries: the factors hold 2.2 times the entries of I - c A
 * on the chain of bench/gen_chain.py, but 56 to 61 times on random patterns
 * of 2000 states with 5 to 21 entries a row.  Against klu_common.memusage
 * after klu_factor, the estimate came out 5 % above the true size on the
 * chain (368 kB against 352 kB at 2000 states) and 5 % to 40 % above on the
 * random patterns, in none of them below it. */
#define KLU_ENTRY_BYTES (sizeof(double) + sizeof(int))
#define KLU_COLUMN_BYTES 64

typedef struct klu_ls {
  deco_csr A;
  int n, nslots;
  int *mp, *mi; /* CSR of I - c A (n + 1, nnz): the CSC of its transpose */
  int *pos;     /* for each entry of A, its place in mi */
  int *diag;    /* for each row, the place of its diagonal in mi */
  double *mx;   /* the values of I - c A, refilled by each factor */
  double *xd;   /* single build: the right-hand side in double */
  klu_common common;
  klu_symbolic *sym;
  klu_numeric **num; /* nslots; NULL when a slot holds nothing */
} klu_ls;

static void klu_ls_free(void *p) {
  klu_ls *ls = p;
  if (!ls)
    return;
  if (ls->num)
    for (int s = 0; s < ls->nslots; s++)
      klu_free_numeric(&ls->num[s], &ls->common);
  klu_free_symbolic(&ls->sym, &ls->common);
  deco_free(ls->num);
  deco_free(ls->mp);
  deco_free(ls->mi);
  deco_free(ls->pos);
  deco_free(ls->diag);
  deco_free(ls->mx);
  deco_free(ls->xd);
  deco_free(ls);
}

/* One error path for KLU's status codes; what names the call. */
static int klu_raise(deco_ctx *ctx, const klu_ls *ls, const char *what) {
  const klu_common *c = &ls->common;
  switch (c->status) {
  case KLU_SINGULAR:
    /* The factored matrix is M^T: its column singular_col is row
     * singular_col of I - c A. */
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "%s: the %d-by-%d matrix is singular (a zero pivot at row %d)", what, ls->n,
                      ls->n, c->singular_col + 1);
  case KLU_OUT_OF_MEMORY:
    return DECO_RAISE(ctx, DECO_ENOMEM, "%s: out of memory", what);
  case KLU_TOO_LARGE:
    return DECO_RAISE(ctx, DECO_EUNSUPPORTED, "%s: the factors overflow KLU's int indices", what);
  default:
    return DECO_RAISE(ctx, DECO_ELAPACK, "%s: KLU status %d", what, c->status);
  }
}

/* The pattern of I - c A: the entries of A with the diagonal inserted in
 * order where A has none; pos and diag say where each value goes. */
static void build_pattern(klu_ls *ls) {
  const deco_csr *A = &ls->A;
  int p = 0;
  for (int i = 0; i < ls->n; i++) {
    int has_diag = 0;
    ls->mp[i] = p;
    for (size_t k = A->rowptr[i]; k < A->rowptr[i + 1]; k++) {
      int j = A->col[k];
      if (!has_diag && j >= i) {
        has_diag = 1;
        ls->diag[i] = p;
        if (j > i)
          ls->mi[p++] = i;
      }
      ls->pos[k] = p;
      ls->mi[p++] = j;
    }
    if (!has_diag) {
      ls->diag[i] = p;
      ls->mi[p++] = i;
    }
  }
  ls->mp[ls->n] = p;
}

static void *klu_ls_alloc(deco_ctx *ctx, const deco_csr *A, int *nslots) {
  size_t n = (size_t)A->rows, nnz = A->rowptr[A->rows];
  *nslots = 2;
  if (nnz > (size_t)INT_MAX - n) {
    DECO_RAISE(ctx, DECO_EUNSUPPORTED, "klu: %zu entries exceed KLU's int indices", nnz + n);
    return NULL;
  }
  klu_ls *ls = deco_alloc(ctx, 1, sizeof *ls);
  if (!ls)
    return NULL;
  ls->A = *A;
  ls->n = A->rows;
  klu_defaults(&ls->common);
  ls->mp = deco_alloc(ctx, n + 1, sizeof(int));
  ls->mi = deco_alloc(ctx, nnz + n, sizeof(int));
  ls->pos = deco_alloc(ctx, nnz > 0 ? nnz : 1, sizeof(int));
  ls->diag = deco_alloc(ctx, n, sizeof(int));
  ls->mx = deco_alloc(ctx, nnz + n, sizeof(double));
#ifdef DECO_SINGLE
  ls->xd = deco_alloc(ctx, n, sizeof(double));
  int have_xd = ls->xd != NULL;
#else
  int have_xd = 1;
#endif
  if (!ls->mp || !ls->mi || !ls->pos || !ls->diag || !ls->mx || !have_xd) {
    klu_ls_free(ls);
    return NULL;
  }
  build_pattern(ls);
  ls->sym = klu_analyze(ls->n, ls->mp, ls->mi, &ls->common);
  if (!ls->sym) {
    klu_raise(ctx, ls, "klu analyze");
    klu_ls_free(ls);
    return NULL;
  }
  double entries = ls->sym->lnz + ls->sym->unz;
  double bytes = entries * (double)KLU_ENTRY_BYTES + (double)(KLU_COLUMN_BYTES * n);
  ls->nslots = deco_hcache_slots(bytes < (double)SIZE_MAX ? (size_t)bytes : SIZE_MAX);
  ls->num = deco_alloc(ctx, (size_t)ls->nslots, sizeof *ls->num);
  if (!ls->num) {
    klu_ls_free(ls);
    return NULL;
  }
  *nslots = ls->nslots;
  return ls;
}

/* The values of I - c A, entry by entry as dense_factor computes them, so
 * that both solvers factor the same numbers. */
static void fill(klu_ls *ls, double c) {
  const deco_csr *A = &ls->A;
  for (int i = 0; i < ls->n; i++) {
    ls->mx[ls->diag[i]] = 1.0;
    for (size_t k = A->rowptr[i]; k < A->rowptr[i + 1]; k++)
      ls->mx[ls->pos[k]] = A->col[k] == i ? 1.0 + -c * A->val[k] : -c * A->val[k];
  }
}

static int klu_ls_factor(deco_ctx *ctx, void *p, int slot, double c) {
  klu_ls *ls = p;
  fill(ls, c);
  klu_free_numeric(&ls->num[slot], &ls->common);
  ls->num[slot] = klu_factor(ls->mp, ls->mi, ls->mx, ls->sym, &ls->common);
  if (!ls->num[slot])
    return klu_raise(ctx, ls, "klu factor");
  return DECO_OK;
}

static void klu_ls_solve(void *p, int slot, deco_real *b) {
  klu_ls *ls = p;
#ifdef DECO_SINGLE
  for (int i = 0; i < ls->n; i++)
    ls->xd[i] = b[i];
  klu_tsolve(ls->sym, ls->num[slot], ls->n, 1, ls->xd, &ls->common);
  for (int i = 0; i < ls->n; i++)
    b[i] = DECO_R(ls->xd[i]);
#else
  klu_tsolve(ls->sym, ls->num[slot], ls->n, 1, b, &ls->common);
#endif
}

const deco_linsolve_ops deco_linsolve_klu = {
    "sparse LU (KLU)", klu_ls_alloc, klu_ls_free, klu_ls_factor, klu_ls_solve,
};
