/* Owned CSR matrices: allocation, and assembly from triplets in linear time
 * for the usual short rows.
 *
 * Triplets are distributed into their rows by a counting sort (Knuth, TAOCP
 * vol. 3, 5.2, "distribution counting"), which keeps their input order
 * within a row; each row is then sorted by column with a stable sort, so
 * duplicates end up adjacent in input order and are summed in that order.
 * The result's bits therefore depend on the triplet order alone. */
#include <math.h>
#include <string.h>

#include "model/model_impl.h"

int deco_spm_alloc(deco_ctx *ctx, deco_spm *m, int rows, int cols, size_t nnz) {
  memset(m, 0, sizeof *m);
  m->rowptr = deco_alloc(ctx, (size_t)rows + 1, sizeof(size_t));
  m->col = m->rowptr ? deco_alloc(ctx, nnz, sizeof(int)) : NULL;
  m->val = m->col ? deco_alloc(ctx, nnz, sizeof(double)) : NULL;
  if (!m->val) {
    deco_spm_clear(m);
    return DECO_ENOMEM;
  }
  m->rows = rows;
  m->cols = cols;
  return DECO_OK;
}

void deco_spm_clear(deco_spm *m) {
  if (!m)
    return;
  deco_free(m->rowptr);
  deco_free(m->col);
  deco_free(m->val);
  memset(m, 0, sizeof *m);
}

deco_csr deco_spm_view(const deco_spm *m) {
  static const size_t zero_rowptr[1] = {0};
  deco_csr v;
  v.rows = m->rows;
  v.cols = m->cols;
  v.rowptr = m->rowptr ? m->rowptr : zero_rowptr;
  v.col = m->col;
  v.val = m->val;
  return v;
}

/* Merges adjacent equal columns of each row, summing in order, and moves the
 * rows together. */
static void merge_duplicates(deco_spm *m) {
  size_t w = 0, start = m->rowptr[0];
  for (int r = 0; r < m->rows; r++) {
    size_t end = m->rowptr[r + 1];
    m->rowptr[r] = w;
    for (size_t q = start; q < end; q++) {
      if (w > m->rowptr[r] && m->col[w - 1] == m->col[q]) {
        m->val[w - 1] += m->val[q];
      } else {
        m->col[w] = m->col[q];
        m->val[w] = m->val[q];
        w++;
      }
    }
    start = end;
  }
  m->rowptr[m->rows] = w;
}

/* Rows up to this length are sorted by insertion; longer ones by merging. */
#define SHORT_ROW 32

/* Stable insertion sort by index. */
static void insertion_sort(int *idx, double *val, size_t len) {
  for (size_t i = 1; i < len; i++) {
    int c = idx[i];
    double v = val[i];
    size_t j = i;
    for (; j > 0 && idx[j - 1] > c; j--) {
      idx[j] = idx[j - 1];
      val[j] = val[j - 1];
    }
    idx[j] = c;
    val[j] = v;
  }
}

/* One pass of a bottom-up merge sort: runs of width w from (si, sv) into
 * (di, dv), the left run winning ties (Knuth, TAOCP vol. 3, 5.2.4). */
static void merge_pass(const int *si, const double *sv, int *di, double *dv, size_t len, size_t w) {
  for (size_t lo = 0; lo < len; lo += 2 * w) {
    size_t mid = lo + w < len ? lo + w : len, hi = lo + 2 * w < len ? lo + 2 * w : len;
    size_t i = lo, j = mid, o = lo;
    while (i < mid && j < hi) {
      int right = si[j] < si[i];
      di[o] = right ? si[j] : si[i];
      dv[o++] = right ? sv[j++] : sv[i++];
    }
    for (; i < mid; i++, o++) {
      di[o] = si[i];
      dv[o] = sv[i];
    }
    for (; j < hi; j++, o++) {
      di[o] = si[j];
      dv[o] = sv[j];
    }
  }
}

int deco_sort_pairs(deco_ctx *ctx, int *idx, double *val, size_t len) {
  size_t k = 1;
  while (k < len && idx[k - 1] <= idx[k])
    k++;
  if (k >= len)
    return DECO_OK;
  if (len <= SHORT_ROW) {
    insertion_sort(idx, val, len);
    return DECO_OK;
  }
  int *ti = deco_alloc(ctx, len, sizeof(int));
  double *tv = ti ? deco_alloc(ctx, len, sizeof(double)) : NULL;
  if (!tv) {
    deco_free(ti);
    return DECO_ENOMEM;
  }
  int *si = idx, *di = ti;
  double *sv = val, *dv = tv;
  for (size_t w = 1; w < len; w *= 2) {
    merge_pass(si, sv, di, dv, len, w);
    int *xi = si;
    si = di;
    di = xi;
    double *xv = sv;
    sv = dv;
    dv = xv;
  }
  if (si != idx) {
    memcpy(idx, si, len * sizeof(int));
    memcpy(val, sv, len * sizeof(double));
  }
  deco_free(ti);
  deco_free(tv);
  return DECO_OK;
}

int deco_spm_finish_rows(deco_ctx *ctx, deco_spm *m) {
  for (int r = 0; r < m->rows; r++) {
    size_t lo = m->rowptr[r];
    if (deco_sort_pairs(ctx, m->col + lo, m->val + lo, m->rowptr[r + 1] - lo))
      return DECO_ENOMEM;
  }
  merge_duplicates(m);
  return DECO_OK;
}

int deco_spm_from_triplets(deco_ctx *ctx, deco_spm *m, int rows, int cols, size_t nnz,
                           const int *row, const int *col, const double *val) {
  if (deco_spm_alloc(ctx, m, rows, cols, nnz))
    return DECO_ENOMEM;
  for (size_t k = 0; k < nnz; k++)
    m->rowptr[row[k] + 1]++;
  for (int r = 0; r < rows; r++)
    m->rowptr[r + 1] += m->rowptr[r];
  for (size_t k = 0; k < nnz; k++) {
    size_t q = m->rowptr[row[k]]++;
    m->col[q] = col[k];
    m->val[q] = val[k];
  }
  for (int r = rows; r > 0; r--)
    m->rowptr[r] = m->rowptr[r - 1];
  m->rowptr[0] = 0;
  if (deco_spm_finish_rows(ctx, m)) {
    deco_spm_clear(m);
    return DECO_ENOMEM;
  }
  return DECO_OK;
}

/* The checks a triplet matrix from outside the module must pass. */
static int check_coo(deco_ctx *ctx, const deco_coo *c, const char *what, deco_loc loc,
                     int max_dim) {
  if (c->rows < 0 || c->cols < 0)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "%s has a negative size (%d-by-%d)", what, c->rows,
                         c->cols);
  if (c->rows > max_dim || c->cols > max_dim)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc,
                         "%s is %d-by-%d, beyond the limit of %d rows or columns", what, c->rows,
                         c->cols, max_dim);
  for (size_t k = 0; k < c->nnz; k++) {
    if (c->row[k] < 0 || c->row[k] >= c->rows || c->col[k] < 0 || c->col[k] >= c->cols)
      return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                           "%s entry (%d, %d) is outside the %d-by-%d matrix", what, c->row[k] + 1,
                           c->col[k] + 1, c->rows, c->cols);
    if (!isfinite(c->val[k]))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "%s entry (%d, %d) is not finite", what,
                           c->row[k] + 1, c->col[k] + 1);
  }
  return DECO_OK;
}

int deco_spm_from_coo(deco_ctx *ctx, deco_spm *m, const deco_coo *c, const char *what, deco_loc loc,
                      int max_dim) {
  int st;
  memset(m, 0, sizeof *m);
  if ((st = check_coo(ctx, c, what, loc, max_dim)))
    return st;
  return deco_spm_from_triplets(ctx, m, c->rows, c->cols, c->nnz, c->row, c->col, c->val);
}
