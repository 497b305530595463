/* decosim core: dense linear algebra (column-major, LAPACK underneath), the
 * matrix exponential, and sparse triplets with a Matrix Market reader.
 *
 * Dense matrices are plain column-major double arrays: element (i, j) of an
 * n-by-n matrix is a[i + j*n].  Nothing here allocates unless its comment says
 * so; workspaces are sized by the *_work_size functions and passed in, so the
 * step loops that use them never allocate. */
#ifndef DECOSIM_DENSE_H
#define DECOSIM_DENSE_H

#include <stddef.h>
#include "decosim/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- LU (LAPACK dgetrf / dgetrs) ---- */

/* Factor the n-by-n matrix a in place; ipiv has n entries.  Raises
 * DECO_ELAPACK (naming the singular pivot) when a is singular. */
int deco_lu_factor(deco_ctx *ctx, int n, double *a, int *ipiv);
/* Solve a x = b for nrhs right-hand sides stored column-major in b (n-by-nrhs),
 * overwriting b, with a and ipiv from deco_lu_factor.  Never fails for a valid
 * factorisation. */
void deco_lu_solve(int n, const double *lu, const int *ipiv, double *b, int nrhs);

/* c = a b, a m-by-k, b k-by-n, c m-by-n, all column-major, c distinct from a
 * and b.  A plain loop in a fixed order (bitwise reproducible). */
void deco_gemm(int m, int n, int k, const double *a, const double *b, double *c);
/* y = a x, a m-by-n column-major. */
void deco_gemv(int m, int n, const double *a, const double *x, double *y);

/* ---- Matrix exponential ---- */

/* Workspace (doubles) and integer workspace (ints) that deco_expm needs for an
 * n-by-n matrix. */
size_t deco_expm_work_size(int n);
size_t deco_expm_iwork_size(int n);
/* E = exp(t a): scaling and squaring with a [13/13] Pade approximant and the
 * lower-degree approximants when the norm allows (Higham 2005, "The scaling and
 * squaring method for the matrix exponential revisited", SIAM J. Matrix Anal.
 * Appl. 26(4)).  a is n-by-n, not modified; e is n-by-n, distinct from a.
 * work/iwork as sized above.  Raises DECO_EVALUE for a non-finite input and
 * DECO_ELAPACK if the Pade denominator is singular.  Does not allocate. */
int deco_expm(deco_ctx *ctx, int n, const double *a, double t, double *e,
              double *work, int *iwork);

/* ---- Sparse triplets ---- */

/* A sparse matrix as coordinate triplets (0-based).  A plain data type: the
 * owner frees row/col/val with deco_coo_clear().  Duplicates are summed when
 * assembled. */
typedef struct deco_coo {
  int rows, cols;
  size_t nnz;
  int *row;
  int *col;
  double *val;
} deco_coo;

/* Allocate room for nnz entries (rows, cols set, nnz = 0 filled later by the
 * caller up to cap).  Returns DECO_OK or DECO_ENOMEM. */
int deco_coo_init(deco_ctx *ctx, deco_coo *m, int rows, int cols, size_t cap);
/* Free the arrays and zero the struct; safe on a zeroed struct. */
void deco_coo_clear(deco_coo *m);
/* From a dense column-major rows-by-cols array, keeping the nonzeros. */
int deco_coo_from_dense(deco_ctx *ctx, deco_coo *m, int rows, int cols, const double *a);

/* Read a Matrix Market file (coordinate or array; real or integer; general or
 * symmetric; pattern is refused).  Errors name the place in the .mtx file
 * (file:line:col); when from.file is not NULL a note points at the model line
 * that named the file.  Sizes over max_dim rows or columns, or nnz beyond
 * what rows*cols allows, are DECO_ELIMIT errors before anything large is
 * allocated.  Non-finite values are DECO_EVALUE.  On success m owns the
 * arrays.
 * Details: keywords are case-insensitive; skew-symmetric is read too
 * (a_ji = -a_ij); symmetric kinds store only the lower triangle (an entry
 * above the diagonal is an error) and are returned with both triangles;
 * array files keep only their nonzeros.  '%' comment lines and blank lines
 * may appear after the banner; CRLF is fine.  Codes: DECO_EIO for a file that
 * cannot be opened or read (raised at `from`: "cannot open matrix file 'x':
 * No such file or directory"), DECO_EUNSUPPORTED for pattern, complex and
 * hermitian files and other objects than 'matrix', DECO_EMODEL for malformed
 * content and wrong entry counts (also a count that the rest of the file is
 * too short to hold, so a hostile size line cannot make it allocate),
 * DECO_EVALUE for indices out of range and non-finite values, DECO_ELIMIT
 * for sizes over max_dim (max_dim <= 0: INT_MAX) or a file over 1 GiB.
 * On failure m is zeroed.  Allocates the file buffer (freed) and m. */
int deco_mtx_read(deco_ctx *ctx, const char *path, deco_loc from, int max_dim,
                  deco_coo *m);

/* One BLAS thread for the process (OpenBLAS's openblas_set_num_threads,
 * looked up at run time: the reference -lblas has no such call).  OpenBLAS
 * (pthreads build) runs its own threads for every BLAS call, also from
 * inside an OpenMP region, and they spin: an OpenMP prototype ran 5x slower
 * than serial with them alive, and ARPACK's level-1 calls on the 40 000
 * states of the chain (bench/gen_chain.py 10000) took 13.1 s of a run on a
 * busy 2-core machine, against 3.8 s on one thread.  decosim's products are
 * its own; what BLAS does is short vectors and the dense analysis. */
void deco_blas_one_thread(void);

#ifdef __cplusplus
}
#endif
#endif
