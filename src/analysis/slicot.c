/* SLICOT wrappers: minimal realisations, hidden (uncontrollable and
 * unobservable) modes and invariant zeros of dense state-space systems.
 *
 * SLICOT (Benner, Mehrmann, Sima, Van Huffel and Varga 1999, "SLICOT - A
 * subroutine library in systems and control theory") is the library the
 * Octave control package and python-control's slycot call for the same
 * questions; Debian ships it as Fortran 77, so the routines are declared
 * here by hand.  gfortran passes every argument by reference and appends
 * the length of each CHARACTER argument as a hidden size_t after the last
 * argument (gfortran manual, "Argument passing conventions").
 *
 * - Minimal realisation: TB01PD with JOB = 'M' (both staircase reductions,
 *   Varga 1981) after its own equilibration (EQUIL = 'S', TB01ID).
 * - Hidden modes: the controllability staircase TB01UD (orthogonal
 *   similarities only, so the eigenvalues of the split-off block are the
 *   uncontrollable modes to backward stability), on the system balanced by
 *   TB01ID first (a diagonal similarity: the modes are unchanged, and the
 *   rank decisions of the staircase see entries of comparable size, which
 *   companion and cascade realisations with coefficients over many orders
 *   do not have); the unobservable modes are the uncontrollable ones of the
 *   dual (A', C', B').  TB01PD alone gives the minimal order but not which
 *   modes it removed, nor whether for want of controllability or of
 *   observability, hence the separate staircases.
 * - Invariant zeros: AB08ND reduces the system matrix to a regular pencil
 *   (Emami-Naeini and Van Dooren 1982) whose generalised eigenvalues, from
 *   LAPACK dggev, are the zeros, as AB08ND's documentation says.
 *
 * - Robust stability (Byers' test, plain LAPACK on a Hamiltonian matrix):
 *   here beside the other dense analyses of the whole system, for the
 *   stability check leaves undetermined when a multiple pole's first-order
 *   bound is huge.
 *
 * Every routine works on copies (the caller's arrays are const except for
 * deco_ss_minreal's, which it overwrites by contract) and allocates inside
 * the call; a call that reaches SLICOT on DECO_BLOCK_DIM states or more is
 * bracketed by deco_ctx_block_begin/_end, since Fortran cannot poll. */
#include <float.h>
#include <lapack.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis_impl.h"

extern void tb01pd_(const char *job, const char *equil, const int *n, const int *m, const int *p,
                    double *a, const int *lda, double *b, const int *ldb, double *c, const int *ldc,
                    int *nr, const double *tol, int *iwork, double *dwork, const int *ldwork,
                    int *info, size_t job_len, size_t equil_len);
extern void tb01ud_(const char *jobz, const int *n, const int *m, const int *p, double *a,
                    const int *lda, double *b, const int *ldb, double *c, const int *ldc,
                    int *ncont, int *indcon, int *nblk, double *z, const int *ldz, double *tau,
                    const double *tol, int *iwork, double *dwork, const int *ldwork, int *info,
                    size_t jobz_len);
extern void tb01id_(const char *job, const int *n, const int *m, const int *p, double *maxred,
                    double *a, const int *lda, double *b, const int *ldb, double *c, const int *ldc,
                    double *scale, int *info, size_t job_len);
extern void ab08nd_(const char *equil, const int *n, const int *m, const int *p, const double *a,
                    const int *lda, const double *b, const int *ldb, const double *c,
                    const int *ldc, const double *d, const int *ldd, int *nu, int *rank, int *dinfz,
                    int *nkror, int *nkrol, int *infz, int *kronr, int *kronl, double *af,
                    const int *ldaf, double *bf, const int *ldbf, const double *tol, int *iwork,
                    double *dwork, const int *ldwork, int *info, size_t equil_len);

static int imax(int a, int b) {
  return a > b ? a : b;
}

/* The checks every entry point makes. */
static int check_sizes(deco_ctx *ctx, const char *what, int n, int m, int p, const double *A,
                       const double *B, const double *C) {
  if (n < 0 || m < 0 || p < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "%s: negative size (n %d, m %d, p %d)", what, n, m, p);
  if (n > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "%s is computed densely up to %d states; this system "
                      "has %d",
                      what, DECO_DENSE_MAX, n);
  if (n > 0 && (!A || (m > 0 && !B) || (p > 0 && !C)))
    return DECO_RAISE(ctx, DECO_EINVAL, "%s: a matrix is NULL", what);
  return DECO_OK;
}

int deco_ss_minreal(deco_ctx *ctx, int n, int m, int p, double *A, double *B, double *C, double tol,
                    int *nr) {
  int rc = check_sizes(ctx, "a minimal realisation", n, m, p, A, B, C);
  if (rc)
    return rc;
  if (!nr)
    return DECO_RAISE(ctx, DECO_EINVAL, "a minimal realisation: nr is NULL");
  *nr = 0;
  if (n == 0)
    return DECO_OK;
  /* TB01PD works on the dual system in place, so B needs max(m, p) columns
   * and C a leading dimension of max(m, p): copies in that shape. */
  int s = imax(1, imax(m, p));
  int ldwork = imax(1, n + imax(n, imax(3 * m, 3 * p)));
  size_t nn = (size_t)n;
  double *b = deco_alloc(ctx, nn * (size_t)s * 2 + (size_t)ldwork, sizeof *b);
  int *iwork = deco_alloc(ctx, nn + (size_t)s, sizeof *iwork);
  if (!b || !iwork) {
    deco_free(b);
    deco_free(iwork);
    return DECO_ENOMEM;
  }
  double *c = b + nn * (size_t)s, *dwork = c + nn * (size_t)s;
  for (int j = 0; j < m; j++)
    memcpy(b + (size_t)j * nn, B + (size_t)j * nn, nn * sizeof *b);
  for (int j = 0; j < n; j++)
    for (int i = 0; i < p; i++)
      c[(size_t)j * (size_t)s + (size_t)i] = C[(size_t)j * (size_t)p + (size_t)i];
  int lda = n, ldb = n, ldc = s, info = 0;
  int blocked = deco_block_large(ctx, n);
  tb01pd_("M", "S", &n, &m, &p, A, &lda, b, &ldb, c, &ldc, nr, &tol, iwork, dwork, &ldwork, &info,
          1, 1);
  deco_unblock(ctx, blocked);
  if (info != 0) {
    deco_free(b);
    deco_free(iwork);
    return DECO_RAISE(ctx, DECO_ELAPACK,
                      "a minimal realisation: SLICOT TB01PD returned "
                      "INFO = %d",
                      info);
  }
  /* Repack into the leading dimensions of the contract.  In increasing
   * order each entry moves to a place at or before its own, never onto one
   * not yet read. */
  int r = *nr;
  for (int j = 0; j < r; j++)
    for (int i = 0; i < r; i++)
      A[(size_t)j * (size_t)r + (size_t)i] = A[(size_t)j * nn + (size_t)i];
  for (int j = 0; j < m; j++)
    for (int i = 0; i < r; i++)
      B[(size_t)j * (size_t)r + (size_t)i] = b[(size_t)j * nn + (size_t)i];
  for (int j = 0; j < r; j++)
    for (int i = 0; i < p; i++)
      C[(size_t)j * (size_t)p + (size_t)i] = c[(size_t)j * (size_t)s + (size_t)i];
  deco_free(b);
  deco_free(iwork);
  return DECO_OK;
}

/* The modes of (A, B) that B does not reach: A is balanced with its B and
 * C (TB01ID, in place on the copies), reduced to the staircase form
 * [[Ac, *], [0, Au]] (TB01UD), and the eigenvalues of Au (n - ncont of
 * them) go into ev in deco_analysis_eig's order.  a, b, c are scratch
 * copies (n-by-n, n-by-max(m,1), max(p,1)-by-n), overwritten. */
static int uncontrollable(deco_ctx *ctx, int n, int m, int p, double *a, double *b, double *c,
                          double tol, deco_root *ev, int *count) {
  int lda = n, ldb = n, ldc = imax(1, p), info = 0, ncont = 0, indcon = 0, ldz = 1;
  double maxred = 0.0;
  int ldwork = imax(1, imax(n, imax(3 * m, p)));
  size_t nn = (size_t)n;
  double *dwork = deco_alloc(ctx, (size_t)ldwork + 2 * nn + 1, sizeof *dwork);
  int *iwork = deco_alloc(ctx, nn + (size_t)m + 1, sizeof *iwork);
  if (!dwork || !iwork) {
    deco_free(dwork);
    deco_free(iwork);
    return DECO_ENOMEM;
  }
  double *scale = dwork + ldwork, *tau = scale + nn, z = 0.0;
  int *nblk = iwork + m;
  int blocked = deco_block_large(ctx, n);
  const char *routine = "TB01ID";
  tb01id_("A", &n, &m, &p, &maxred, a, &lda, b, &ldb, c, &ldc, scale, &info, 1);
  if (info == 0) {
    routine = "TB01UD";
    tb01ud_("N", &n, &m, &p, a, &lda, b, &ldb, c, &ldc, &ncont, &indcon, nblk, &z, &ldz, tau, &tol,
            iwork, dwork, &ldwork, &info, 1);
  }
  deco_unblock(ctx, blocked);
  deco_free(dwork);
  deco_free(iwork);
  if (info != 0)
    return DECO_RAISE(ctx, DECO_ELAPACK, "hidden modes: SLICOT %s returned INFO = %d", routine,
                      info);
  int k = n - ncont;
  *count = k;
  if (k == 0)
    return DECO_OK;
  /* The trailing block, packed (it starts at (ncont, ncont)). */
  for (int j = 0; j < k; j++)
    for (int i = 0; i < k; i++)
      a[(size_t)j * (size_t)k + (size_t)i] = a[(size_t)(ncont + j) * nn + (size_t)(ncont + i)];
  return deco_analysis_eig(ctx, k, a, ev);
}

int deco_ss_hidden_modes(deco_ctx *ctx, int n, int m, int p, const double *A, const double *B,
                         const double *C, double tol, deco_root *unc, int *nunc, deco_root *unobs,
                         int *nunobs) {
  int rc = check_sizes(ctx, "hidden modes", n, m, p, A, B, C);
  if (rc)
    return rc;
  if (!unc || !nunc || !unobs || !nunobs)
    return DECO_RAISE(ctx, DECO_EINVAL, "hidden modes: an output is NULL");
  *nunc = *nunobs = 0;
  if (n == 0)
    return DECO_OK;
  size_t nn = (size_t)n, s = (size_t)imax(1, imax(m, p));
  double *a = deco_alloc(ctx, nn * nn + 2 * nn * s, sizeof *a);
  if (!a)
    return DECO_ENOMEM;
  double *b = a + nn * nn, *c = b + nn * s;
  /* (A, B, C) with C at leading dimension max(p, 1). */
  memcpy(a, A, nn * nn * sizeof *a);
  if (m > 0)
    memcpy(b, B, nn * (size_t)m * sizeof *b);
  for (size_t j = 0; j < nn; j++)
    for (int i = 0; i < p; i++)
      c[j * (size_t)imax(1, p) + (size_t)i] = C[j * (size_t)p + (size_t)i];
  rc = uncontrollable(ctx, n, m, p, a, b, c, tol, unc, nunc);
  if (rc == DECO_OK) {
    /* The dual (A', C', B'): A' n-by-n, C' n-by-p, B' m-by-n (ld max(m, 1)). */
    size_t ldd = (size_t)imax(1, m);
    for (size_t j = 0; j < nn; j++)
      for (size_t i = 0; i < nn; i++)
        a[j * nn + i] = A[i * nn + j];
    for (int j = 0; j < p; j++)
      for (size_t i = 0; i < nn; i++)
        b[(size_t)j * nn + i] = C[i * (size_t)p + (size_t)j];
    for (size_t j = 0; j < nn; j++)
      for (int i = 0; i < m; i++)
        c[j * ldd + (size_t)i] = B[(size_t)i * nn + j];
    rc = uncontrollable(ctx, n, p, m, a, b, c, tol, unobs, nunobs);
  }
  deco_free(a);
  return rc;
}

/* Canonical order (deco_analysis_eig's): decreasing real part, then
 * increasing |im|, the member with im > 0 of a pair first. */
static int root_cmp(const void *pa, const void *pb) {
  const deco_root *a = pa, *b = pb;
  if (a->re != b->re)
    return a->re > b->re ? -1 : 1;
  if (fabs(a->im) != fabs(b->im))
    return fabs(a->im) < fabs(b->im) ? -1 : 1;
  if (a->im != b->im)
    return a->im > b->im ? -1 : 1;
  return 0;
}

int deco_ss_invariant_zeros(deco_ctx *ctx, int n, int m, int p, const double *A, const double *B,
                            const double *C, const double *D, double tol, deco_root *zeros,
                            int *nz) {
  int rc = check_sizes(ctx, "invariant zeros", n, m, p, A, B, C);
  if (rc)
    return rc;
  if (!zeros || !nz || ((size_t)m * (size_t)p > 0 && !D))
    return DECO_RAISE(ctx, DECO_EINVAL, "invariant zeros: an argument is NULL");
  *nz = 0;
  if (n == 0)
    return DECO_OK;
  /* Sizes from AB08ND's argument list, with room to spare: AF and BF are
   * (n + max(m, p))-square, the workspace its stated upper bound
   * max(s + 1, n) + max(3 (s + 1), n + s) for s = max(m, p), doubled. */
  int s = imax(m, p), ld = n + s, ldp = imax(1, p);
  int ldwork = 2 * (imax(s + 1, n) + imax(3 * (s + 1), n + s)) + 8 * ld;
  size_t sq = (size_t)ld * (size_t)ld;
  double *af = deco_alloc(ctx,
                          2 * sq + (size_t)ldwork + 3 * (size_t)n + (size_t)ldp * (size_t)n +
                              (size_t)ldp * (size_t)imax(1, m),
                          sizeof *af);
  int *iw = deco_alloc(ctx, 3 * (size_t)ld + 3 * (size_t)n + 8, sizeof *iw);
  if (!af || !iw) {
    deco_free(af);
    deco_free(iw);
    return DECO_ENOMEM;
  }
  double *bf = af + sq, *dwork = bf + sq, *alphar = dwork + ldwork, *alphai = alphar + n;
  double *beta = alphai + n, *c = beta + n, *d = c + (size_t)ldp * (size_t)n;
  int *infz = iw, *kronr = infz + n + 1, *kronl = kronr + ld + 1, *iwork = kronl + ld + 1;
  /* C and D at leading dimension max(p, 1) (p may be 0). */
  for (int j = 0; j < n; j++)
    for (int i = 0; i < p; i++)
      c[(size_t)j * (size_t)ldp + (size_t)i] = C[(size_t)j * (size_t)p + (size_t)i];
  for (int j = 0; j < m; j++)
    for (int i = 0; i < p; i++)
      d[(size_t)j * (size_t)ldp + (size_t)i] = D[(size_t)j * (size_t)p + (size_t)i];
  int lda = n, ldb = n, nu = 0, rank = 0, dinfz = 0, nkror = 0, nkrol = 0, info = 0;
  const double *bb = m > 0 ? B : af; /* a valid pointer when there are no inputs */
  int blocked = deco_block_large(ctx, n);
  ab08nd_("S", &n, &m, &p, A, &lda, bb, &ldb, c, &ldp, d, &ldp, &nu, &rank, &dinfz, &nkror, &nkrol,
          infz, kronr, kronl, af, &ld, bf, &ld, &tol, iwork, dwork, &ldwork, &info, 1);
  if (info == 0 && nu > 0) {
    /* The regular pencil lambda BF - AF (nu-by-nu): its generalised
     * eigenvalues, without eigenvectors. */
    char jv = 'N';
    int one = 1, lwork = ldwork;
    double vdum = 0.0;
    LAPACK_dggev(&jv, &jv, &nu, af, &ld, bf, &ld, alphar, alphai, beta, &vdum, &one, &vdum, &one,
                 dwork, &lwork, &info);
    if (info != 0)
      info = 1000 + info;
  }
  deco_unblock(ctx, blocked);
  if (info != 0) {
    deco_free(af);
    deco_free(iw);
    return DECO_RAISE(ctx, DECO_ELAPACK, "invariant zeros: %s returned INFO = %d",
                      info > 1000 ? "LAPACK dggev" : "SLICOT AB08ND",
                      info > 1000 ? info - 1000 : info);
  }
  /* BF is invertible by construction, so beta = 0 only from rounding: such
   * an eigenvalue is at infinity and is not a finite zero. */
  int k = 0;
  for (int i = 0; i < nu; i++) {
    if (beta[i] == 0.0)
      continue;
    zeros[k].re = alphar[i] / beta[i];
    zeros[k++].im = alphai[i] / beta[i];
  }
  qsort(zeros, (size_t)k, sizeof *zeros, root_cmp);
  *nz = k;
  deco_free(af);
  deco_free(iw);
  return DECO_OK;
}

int deco_ss_transmission_zeros(deco_ctx *ctx, int n, int m, int p, const double *A, const double *B,
                               const double *C, const double *D, double tol, deco_root *zeros,
                               int *nz) {
  int rc = check_sizes(ctx, "transmission zeros", n, m, p, A, B, C);
  if (rc)
    return rc;
  if (!nz)
    return DECO_RAISE(ctx, DECO_EINVAL, "transmission zeros: nz is NULL");
  *nz = 0;
  size_t nn = (size_t)n;
  double *a = deco_alloc(ctx, nn * nn + nn * (size_t)(m + p) + 1, sizeof *a);
  if (!a)
    return DECO_ENOMEM;
  double *b = a + nn * nn, *c = b + nn * (size_t)m;
  if (n > 0) {
    memcpy(a, A, nn * nn * sizeof *a);
    if (m > 0)
      memcpy(b, B, nn * (size_t)m * sizeof *b);
    if (p > 0)
      memcpy(c, C, nn * (size_t)p * sizeof *c);
  }
  int nr = 0;
  rc = deco_ss_minreal(ctx, n, m, p, a, b, c, tol, &nr);
  if (rc == DECO_OK)
    rc = deco_ss_invariant_zeros(ctx, nr, m, p, a, b, c, D, tol, zeros, nz);
  deco_free(a);
  return rc;
}

/* dst (rows-by-cols, column-major, leading dimension rows) = the CSR m. */
static void csr_dense(deco_csr m, double *dst) {
  size_t ld = (size_t)m.rows;
  memset(dst, 0, ld * (size_t)m.cols * sizeof *dst);
  for (int r = 0; r < m.rows; r++)
    for (size_t e = m.rowptr[r]; e < m.rowptr[r + 1]; e++)
      dst[(size_t)m.col[e] * ld + (size_t)r] += m.val[e];
}

int deco_analysis_hidden(deco_ctx *ctx, const deco_system *sys, deco_root *unc, int *nunc,
                         deco_root *unobs, int *nunobs, deco_root *minpoles, int *nr,
                         deco_root *zeros, int *nz) {
  if (!sys || !nunc || !nunobs || !nr || (zeros && !nz))
    return DECO_RAISE(ctx, DECO_EINVAL, "hidden modes: an argument is NULL");
  size_t ns = deco_system_nstates(sys);
  if (ns > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "hidden modes are computed densely up to %d states; "
                      "this system has %zu",
                      DECO_DENSE_MAX, ns);
  int n = (int)ns, m = deco_system_ninputs(sys), p = deco_system_noutputs(sys);
  *nunc = *nunobs = *nr = 0;
  if (zeros)
    *nz = 0;
  if (n == 0)
    return DECO_OK;
  size_t nn = (size_t)n, abc = nn * nn + nn * (size_t)(m + p);
  double *A = deco_alloc(ctx, 2 * abc + (size_t)p * (size_t)m + 1, sizeof *A);
  if (!A)
    return DECO_ENOMEM;
  double *B = A + nn * nn, *C = B + nn * (size_t)m;
  double *a = A + abc, *b = a + nn * nn, *c = b + nn * (size_t)m, *D = a + abc;
  csr_dense(deco_system_A(sys), A);
  if (m > 0)
    csr_dense(deco_system_B(sys), B);
  if (p > 0)
    csr_dense(deco_system_C(sys), C);
  if (m > 0 && p > 0)
    csr_dense(deco_system_D(sys), D);
  int rc = deco_ss_hidden_modes(ctx, n, m, p, A, B, C, 0.0, unc, nunc, unobs, nunobs);
  if (rc == DECO_OK) {
    memcpy(a, A, abc * sizeof *a);
    rc = deco_ss_minreal(ctx, n, m, p, a, b, c, 0.0, nr);
  }
  if (rc == DECO_OK)
    rc = deco_analysis_eig(ctx, *nr, a, minpoles);
  if (rc == DECO_OK && zeros)
    rc = deco_ss_invariant_zeros(ctx, *nr, m, p, a, b, c, D, 0.0, zeros, nz);
  deco_free(A);
  return rc;
}

int deco_analysis_block_ss(deco_ctx *ctx, const deco_model *m, int b, deco_root *poles,
                           deco_root *zeros, int *nz, deco_root *unc, int *nunc,
                           deco_root *unobs, int *nunobs) {
  deco_csr A, B, C, D;
  if (!m || deco_model_block_ss(m, b, &A, &B, &C, &D) != 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "block %d is not an ss block", b);
  if (!poles || !zeros || !nz || !nunc || !nunobs)
    return DECO_RAISE(ctx, DECO_EINVAL, "an ss block's analysis: an argument is NULL");
  int n = A.rows, nin = B.cols, p = C.rows;
  if (n > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "an ss block is analysed densely up to %d states; block %s has %d",
                      DECO_DENSE_MAX, deco_model_block_name(m, b), n);
  size_t na = (size_t)n * (size_t)n, nb = (size_t)n * (size_t)nin, nc = (size_t)p * (size_t)n;
  double *a = deco_alloc(ctx, na + nb + nc + (size_t)p * (size_t)nin + 1, sizeof *a);
  if (!a)
    return DECO_ENOMEM;
  double *bm = a + na, *cm = bm + nb, *dm = cm + nc;
  csr_dense(A, a);
  csr_dense(B, bm);
  csr_dense(C, cm);
  csr_dense(D, dm);
  int rc = deco_analysis_eig(ctx, n, a, poles);
  if (rc == DECO_OK)
    rc = deco_ss_transmission_zeros(ctx, n, nin, p, a, bm, cm, dm, 0.0, zeros, nz);
  if (rc == DECO_OK)
    rc = deco_ss_hidden_modes(ctx, n, nin, p, a, bm, cm, 0.0, unc, nunc, unobs, nunobs);
  deco_free(a);
  return rc;
}

int deco_analysis_block_hidden(deco_ctx *ctx, const deco_model *m, int b, deco_root *unc, int *nunc,
                               deco_root *unobs, int *nunobs) {
  const double *a = NULL, *bn = NULL;
  double d = 0.0;
  int n = m ? deco_model_block_tf(m, b, &a, &bn, &d) : -1;
  if (n < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "hidden modes: block %d is not a tf or zpk block", b);
  if (!nunc || !nunobs)
    return DECO_RAISE(ctx, DECO_EINVAL, "hidden modes: an argument is NULL");
  *nunc = *nunobs = 0;
  if (n == 0)
    return DECO_OK;
  if (n > DECO_DENSE_MAX)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "hidden modes are computed densely up to %d states; "
                      "block %s has %d",
                      DECO_DENSE_MAX, deco_model_block_name(m, b), n);
  size_t nn = (size_t)n;
  double *A = deco_alloc(ctx, nn * nn + 2 * nn, sizeof *A);
  if (!A)
    return DECO_ENOMEM;
  double *B = A + nn * nn, *C = B + nn;
  /* The controllable companion form (realize.c's, at every order): ones on
   * the superdiagonal, -a in the last row, B = e_n, C = b. */
  for (size_t k = 0; k + 1 < nn; k++)
    A[(k + 1) * nn + k] = 1.0;
  for (size_t k = 0; k < nn; k++) {
    A[k * nn + nn - 1] = -a[k];
    C[k] = bn[k];
  }
  B[nn - 1] = 1.0;
  int rc = deco_ss_hidden_modes(ctx, n, 1, 1, A, B, C, 0.0, unc, nunc, unobs, nunobs);
  deco_free(A);
  return rc;
}

/* ---- Stability that the pole bounds alone do not decide ---- */

int deco_analysis_robustly_stable(deco_ctx *ctx, const deco_system *sys, double rel, int *robust,
                                  double *tau) {
  if (!sys || !robust || !tau || !(rel > 0.0))
    return DECO_RAISE(ctx, DECO_EINVAL, "robust stability: bad arguments");
  *robust = 0;
  *tau = NAN;
  size_t ns = deco_system_nstates(sys);
  if (ns > DECO_ROBUST_MAX)
    return DECO_OK;
  int n = (int)ns, k = 2 * n;
  if (n == 0) {
    *robust = 1;
    *tau = 0.0;
    return DECO_OK;
  }
  size_t nn = (size_t)n, kk = (size_t)k;
  double *A = deco_alloc(ctx, nn * nn + kk * kk, sizeof *A);
  deco_root *ev = deco_alloc(ctx, kk, sizeof *ev);
  if (!A || !ev) {
    deco_free(A);
    deco_free(ev);
    return DECO_ENOMEM;
  }
  double *H = A + nn * nn;
  csr_dense(deco_system_A(sys), A);
  double fro = 0.0;
  for (size_t i = 0; i < nn * nn; i++)
    fro += A[i] * A[i];
  fro = sqrt(fro);
  double t = rel * fro;
  /* H(t) = [[A, -t I], [t I, -A^T]] (column-major, k = 2n). */
  for (size_t j = 0; j < nn; j++)
    for (size_t i = 0; i < nn; i++) {
      H[i + j * kk] = A[i + j * nn];
      H[(nn + i) + (nn + j) * kk] = -A[j + i * nn];
    }
  for (size_t i = 0; i < nn; i++) {
    H[i + (nn + i) * kk] = -t;
    H[(nn + i) + i * kk] = t;
  }
  double hfro = 0.0;
  for (size_t i = 0; i < kk * kk; i++)
    hfro += H[i] * H[i];
  hfro = sqrt(hfro);
  int rc = deco_analysis_eig(ctx, k, H, ev);
  if (rc == DECO_OK) {
    double nearest = INFINITY;
    for (int i = 0; i < k; i++)
      nearest = fmin(nearest, fabs(ev[i].re));
    /* An eigenvalue of H on the imaginary axis (a point iw where
     * sigma_min(A - iwI) = t) comes out within rounding of it, a few eps
     * ||H|| times its condition; 1e-6 ||H|| leaves room for a defective one. */
    if (nearest > 1e-6 * hfro) {
      *robust = 1;
      *tau = t;
    }
  }
  deco_free(A);
  deco_free(ev);
  return rc;
}
