/* Block definitions: tf, zpk, ss, gain and sum, each checked, copied and
 * realised as a local LTI system (deco_lti) when it is set, so that assembly
 * treats every block alike.  A setter that fails leaves the block undefined
 * and frees what it built. */
#include <lapack.h>
#include <math.h>
#include <string.h>

#include "decosim/poly.h"
#include "model/model_impl.h"

/* Relative tolerance within which a complex zero or pole and its conjugate
 * are taken as a pair. */
#define CONJ_RTOL 1e-12

static const char *plural(int n) {
  return n == 1 ? "" : "s";
}

/* Undoes a partly built definition. */
static void undo(deco_mblock *b) {
  deco_free(b->in);
  deco_free(b->x0);
  deco_free(b->tf.a);
  deco_free(b->tf.b);
  deco_lti_clear(&b->lti);
  b->in = NULL;
  b->x0 = NULL;
  memset(&b->tf, 0, sizeof b->tf);
}

/* Copies nin signals into b->in. */
static int copy_sigs(deco_ctx *ctx, deco_model *m, deco_mblock *b, int nin,
                     const deco_sigref *sig) {
  if (!(b->in = deco_alloc(ctx, (size_t)nin, sizeof(deco_sigref))))
    return DECO_ENOMEM;
  for (int i = 0; i < nin; i++) {
    int st = deco_model_copy_sig(ctx, m, &b->in[i], &sig[i]);
    if (st)
      return st;
  }
  return DECO_OK;
}

/* Interns the definition's loc and records the block as defined. */
static int commit(deco_ctx *ctx, deco_model *m, deco_mblock *b, deco_loc loc, int kind) {
  int st = deco_model_intern(ctx, m, &loc);
  if (st)
    return st;
  b->def = loc;
  b->kind = kind;
  return DECO_OK;
}

/* ---- tf ---- */

static int trimmed(const double *c, int deg) {
  while (deg > 0 && c[deg] == 0.0)
    deg--;
  return deg;
}

static int check_coefs(deco_ctx *ctx, deco_loc loc, const double *c, int deg, const char *what) {
  for (int i = 0; i <= deg; i++)
    if (!isfinite(c[i]))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "%s coefficient of s^%d is not finite", what, i);
  return DECO_OK;
}

/* Divides by the leading denominator coefficient and splits off the
 * feed-through d = b_n / a_n of a biproper function (polynomial division by
 * the monic denominator, one step). */
static int normalise(deco_ctx *ctx, deco_loc loc, const double *num, int nd, const double *den,
                     int n, deco_tfcoef *tf) {
  double lead = den[n];
  tf->n = n;
  tf->a = deco_alloc(ctx, (size_t)n, sizeof(double));
  tf->b = tf->a ? deco_alloc(ctx, (size_t)n, sizeof(double)) : NULL;
  if (!tf->b)
    return DECO_ENOMEM;
  tf->d = nd == n ? num[n] / lead : 0.0;
  int finite = isfinite(tf->d);
  for (int i = 0; i < n; i++) {
    tf->a[i] = den[i] / lead;
    tf->b[i] = (i <= nd ? num[i] / lead : 0.0) - tf->d * tf->a[i];
    finite = finite && isfinite(tf->a[i]) && isfinite(tf->b[i]);
  }
  if (!finite)
    return DECO_RAISE_AT(ctx, DECO_EVALUE, loc,
                         "dividing by the leading denominator coefficient %g overflows", lead);
  return DECO_OK;
}

/* The common path of tf and zpk; roots are zpk's zeros and poles as given
 * (NULL for tf: the realisation finds them from the coefficients). */
static int define_tf(deco_ctx *ctx, deco_model *m, deco_mblock *b, deco_loc loc, const double *num,
                     int nd, const double *den, int dd, deco_sigref in, int kind,
                     const deco_realize_info *roots) {
  int st;
  if ((st = check_coefs(ctx, loc, num, nd, "numerator")))
    return st;
  if ((st = check_coefs(ctx, loc, den, dd, "denominator")))
    return st;
  nd = trimmed(num, nd);
  dd = trimmed(den, dd);
  if (dd == 0 && den[0] == 0.0)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "transfer function denominator is zero");
  if (nd > dd)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "transfer function is improper: numerator degree %d > denominator "
                         "degree %d",
                         nd, dd);
  if (dd > DECO_POLY_MAX_DEGREE)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc, "denominator degree %d exceeds the limit of %d", dd,
                         DECO_POLY_MAX_DEGREE);
  if ((st = normalise(ctx, loc, num, nd, den, dd, &b->tf)))
    return st;
  deco_realize_info info = {0};
  if (roots)
    info = *roots;
  info.name = b->name;
  info.loc = loc;
  if ((st = deco_realize_block(ctx, &b->tf, &info, &b->lti)))
    return st;
  if ((st = copy_sigs(ctx, m, b, 1, &in)))
    return st;
  return commit(ctx, m, b, loc, kind);
}

int deco_model_set_tf(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, const double *num,
                      int num_deg, const double *den, int den_deg, deco_sigref in) {
  deco_mblock *b;
  int st = deco_model_begin_set(ctx, m, block, loc, &b);
  if (st)
    return st;
  if (!num || !den || num_deg < 0 || den_deg < 0)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "tf needs a numerator and a denominator");
  st = define_tf(ctx, m, b, loc, num, num_deg, den, den_deg, in, DECO_BLOCK_TF, NULL);
  if (st)
    undo(b);
  return st;
}

/* ---- zpk ---- */

/* Pairs every complex value with its conjugate: partner[i] is the index of
 * the conjugate for the first of a pair, -1 for a real value and -2 for the
 * second of a pair.  Each value takes the nearest unpaired conjugate within
 * CONJ_RTOL |z|. */
static int pair_conjugates(deco_ctx *ctx, deco_loc loc, const double *re, const double *im, int n,
                           const char *what, int *partner) {
  for (int i = 0; i < n; i++)
    partner[i] = im[i] == 0.0 ? -1 : -3;
  for (int i = 0; i < n; i++) {
    if (partner[i] != -3)
      continue;
    double tol = CONJ_RTOL * hypot(re[i], im[i]), best = INFINITY;
    int bj = -1;
    for (int j = i + 1; j < n; j++) {
      if (partner[j] != -3)
        continue;
      double dist = hypot(re[j] - re[i], im[j] + im[i]);
      if (dist <= tol && dist < best) {
        best = dist;
        bj = j;
      }
    }
    if (bj < 0)
      return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                           "complex %s %.17g%+.17gj has no conjugate (complex %ss come in "
                           "conjugate pairs)",
                           what, re[i], im[i], what);
    partner[i] = bj;
    partner[bj] = -2;
  }
  return DECO_OK;
}

/* c (degree deg) times (s - r), in place; c has room for deg + 2. */
static void mul_linear(double *c, int deg, double r) {
  c[deg + 1] = c[deg];
  for (int i = deg; i >= 1; i--)
    c[i] = c[i - 1] - r * c[i];
  c[0] = -r * c[0];
}

/* c (degree deg) times (s^2 + p s + q), in place; c has room for deg + 3. */
static void mul_quadratic(double *c, int deg, double p, double q) {
  for (int i = deg + 2; i >= 0; i--) {
    double v = i >= 2 ? c[i - 2] : 0.0;
    if (i >= 1 && i - 1 <= deg)
      v += p * c[i - 1];
    if (i <= deg)
      v += q * c[i];
    c[i] = v;
  }
}

/* k prod (s - z) into c (n + 1 entries), conjugate pairs as the real
 * quadratic s^2 - 2 Re(z) s + |z|^2 of their mean. */
static void expand(const double *re, const double *im, int n, const int *partner, double k,
                   double *c) {
  int deg = 0;
  c[0] = k;
  for (int i = 0; i < n; i++) {
    if (partner[i] == -1) {
      mul_linear(c, deg++, re[i]);
    } else if (partner[i] >= 0) {
      int j = partner[i];
      double a = 0.5 * (re[i] + re[j]), b = 0.5 * (fabs(im[i]) + fabs(im[j]));
      mul_quadratic(c, deg, -2.0 * a, a * a + b * b);
      deg += 2;
    }
  }
}

static int check_values(deco_ctx *ctx, deco_loc loc, const double *re, const double *im, int n,
                        const char *what) {
  for (int i = 0; i < n; i++)
    if (!isfinite(re[i]) || !isfinite(im[i]))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "%s %d is not finite", what, i + 1);
  return DECO_OK;
}

int deco_zpk_polys(deco_ctx *ctx, deco_loc loc, const double *zre, const double *zim, int nz,
                   const double *pre, const double *pim, int np, double k, double *num,
                   double *den) {
  int st;
  if (!isfinite(k))
    return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "zpk gain is not finite");
  if ((st = check_values(ctx, loc, zre, zim, nz, "zero")))
    return st;
  if ((st = check_values(ctx, loc, pre, pim, np, "pole")))
    return st;
  if (nz > np)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "transfer function is improper: numerator degree %d > denominator "
                         "degree %d",
                         nz, np);
  if (np > DECO_POLY_MAX_DEGREE)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc, "denominator degree %d exceeds the limit of %d", np,
                         DECO_POLY_MAX_DEGREE);
  int *partner = deco_alloc(ctx, (size_t)np + 1, sizeof(int));
  if (!partner)
    return DECO_ENOMEM;
  st = pair_conjugates(ctx, loc, zre, zim, nz, "zero", partner);
  if (!st)
    expand(zre, zim, nz, partner, k, num);
  if (!st)
    st = pair_conjugates(ctx, loc, pre, pim, np, "pole", partner);
  if (!st)
    expand(pre, pim, np, partner, 1.0, den);
  deco_free(partner);
  return st;
}

static int define_zpk(deco_ctx *ctx, deco_model *m, deco_mblock *b, deco_loc loc, const double *zre,
                      const double *zim, int nz, const double *pre, const double *pim, int np,
                      double k, deco_sigref in) {
  double *num = deco_alloc(ctx, (size_t)(nz > np ? nz : np) + 1, sizeof(double));
  double *den = num ? deco_alloc(ctx, (size_t)np + 1, sizeof(double)) : NULL;
  int st = den ? DECO_OK : DECO_ENOMEM;
  if (!st)
    st = deco_zpk_polys(ctx, loc, zre, zim, nz, pre, pim, np, k, num, den);
  deco_realize_info roots = {NULL, loc, 1, zre, zim, pre, pim, nz, np, k};
  if (!st)
    st = define_tf(ctx, m, b, loc, num, nz, den, np, in, DECO_BLOCK_ZPK, &roots);
  deco_free(num);
  deco_free(den);
  return st;
}

int deco_model_set_zpk(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, const double *zre,
                       const double *zim, int nz, const double *pre, const double *pim, int np,
                       double k, deco_sigref in) {
  deco_mblock *b;
  int st = deco_model_begin_set(ctx, m, block, loc, &b);
  if (st)
    return st;
  if (nz < 0 || np < 0 || (nz > 0 && (!zre || !zim)) || (np > 0 && (!pre || !pim)))
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "zpk needs its zeros and poles");
  st = define_zpk(ctx, m, b, loc, zre, zim, nz, pre, pim, np, k, in);
  if (st)
    undo(b);
  return st;
}

/* ---- ss ---- */

/* Every size against A's n and the number of input signals, in the order
 * A, B, C, D, x0, each at its own matrix's loc. */
static int check_ss_dims(deco_ctx *ctx, const deco_ss_def *d) {
  int n = d->A->rows, nin = d->nin, nout = d->C->rows;
  if (d->A->cols != n)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->aloc, "A is %d-by-%d; it must be square", n,
                         d->A->cols);
  if (d->B->rows != n)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->bloc, "B has %d row%s but A is %d-by-%d", d->B->rows,
                         plural(d->B->rows), n, n);
  if (d->B->cols != nin)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->bloc,
                         "B has %d column%s but the block has %d input signal%s", d->B->cols,
                         plural(d->B->cols), nin, plural(nin));
  if (d->C->cols != n)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->cloc, "C has %d column%s but A is %d-by-%d",
                         d->C->cols, plural(d->C->cols), n, n);
  if (d->D && d->D->rows != nout)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->dloc, "D has %d row%s but C has %d", d->D->rows,
                         plural(d->D->rows), nout);
  if (d->D && d->D->cols != nin)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->dloc,
                         "D has %d column%s but the block has %d input signal%s", d->D->cols,
                         plural(d->D->cols), nin, plural(nin));
  if (d->x0 && d->x0_len > 0 && d->x0_len != n)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, d->x0loc, "x0 has %d entr%s but A is %d-by-%d",
                         d->x0_len, d->x0_len == 1 ? "y" : "ies", n, n);
  return DECO_OK;
}

static int define_ss(deco_ctx *ctx, deco_model *m, deco_mblock *b, deco_loc loc,
                     const deco_ss_def *d) {
  deco_lti *s = &b->lti;
  int st = check_ss_dims(ctx, d);
  if (!st)
    st = deco_spm_from_coo(ctx, &s->A, d->A, "A", d->aloc, DECO_MAX_STATES);
  if (!st)
    st = deco_spm_from_coo(ctx, &s->B, d->B, "B", d->bloc, DECO_MAX_STATES);
  if (!st)
    st = deco_spm_from_coo(ctx, &s->C, d->C, "C", d->cloc, DECO_MAX_STATES);
  if (!st && d->D)
    st = deco_spm_from_coo(ctx, &s->D, d->D, "D", d->dloc, DECO_MAX_STATES);
  if (!st && !d->D)
    st = deco_spm_alloc(ctx, &s->D, d->C->rows, d->nin, 0);
  if (st)
    return st;
  s->n = d->A->rows;
  s->nin = d->nin;
  s->nout = d->C->rows;
  if (d->x0) {
    for (int i = 0; i < s->n; i++)
      if (!isfinite(d->x0[i]))
        return DECO_RAISE_AT(ctx, DECO_EVALUE, d->x0loc, "x0 entry %d is not finite", i + 1);
    if (!(b->x0 = deco_alloc(ctx, (size_t)s->n, sizeof(double))))
      return DECO_ENOMEM;
    memcpy(b->x0, d->x0, (size_t)s->n * sizeof(double));
  }
  if ((st = copy_sigs(ctx, m, b, d->nin, d->in)))
    return st;
  return commit(ctx, m, b, loc, DECO_BLOCK_SS);
}

int deco_model_set_ss(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                      const deco_ss_def *def) {
  deco_mblock *b;
  int st = deco_model_begin_set(ctx, m, block, loc, &b);
  if (st)
    return st;
  if (!def || !def->A || !def->B || !def->C || def->nin < 0 || (def->nin > 0 && !def->in))
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "ss needs A, B, C and its input signals");
  st = define_ss(ctx, m, b, loc, def);
  if (st)
    undo(b);
  return st;
}

/* ---- gain and sum: static blocks, D only ---- */

/* A static block y = sum_j k[j] u_j over n ports (exact zeros left out). */
static int define_static(deco_ctx *ctx, deco_model *m, deco_mblock *b, deco_loc loc, int n,
                         const double *k, const deco_sigref *sig, int kind) {
  deco_lti *s = &b->lti;
  size_t nnz = 0;
  for (int j = 0; j < n; j++) {
    if (!isfinite(k[j]))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "%s coefficient %d is not finite",
                           kind == DECO_BLOCK_GAIN ? "gain" : "sum", j + 1);
    nnz += k[j] != 0.0;
  }
  int st = deco_spm_alloc(ctx, &s->A, 0, 0, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &s->B, 0, n, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &s->C, 1, 0, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &s->D, 1, n, nnz);
  if (st)
    return st;
  for (int j = 0; j < n; j++)
    if (k[j] != 0.0) {
      s->D.col[s->D.rowptr[1]] = j;
      s->D.val[s->D.rowptr[1]++] = k[j];
    }
  s->nin = n;
  s->nout = 1;
  if ((st = copy_sigs(ctx, m, b, n, sig)))
    return st;
  return commit(ctx, m, b, loc, kind);
}

int deco_model_set_gain(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, double k,
                        deco_sigref in) {
  deco_mblock *b;
  int st = deco_model_begin_set(ctx, m, block, loc, &b);
  if (st)
    return st;
  st = define_static(ctx, m, b, loc, 1, &k, &in, DECO_BLOCK_GAIN);
  if (st)
    undo(b);
  return st;
}

int deco_model_set_sum(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, int n,
                       const double *coef, const deco_sigref *sig) {
  deco_mblock *b;
  int st = deco_model_begin_set(ctx, m, block, loc, &b);
  if (st)
    return st;
  if (n < 1 || !coef || !sig)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "a sum needs at least one signal");
  st = define_static(ctx, m, b, loc, n, coef, sig, DECO_BLOCK_SUM);
  if (st)
    undo(b);
  return st;
}

/* ---- Initial conditions from y0, and delays ---- */

int deco_model_set_y0(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, const double *y0,
                      int len) {
  if (block < 0 || block >= m->nblocks || !y0)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "no block with index %d", block);
  deco_mblock *b = &m->blocks[block];
  if (b->kind != DECO_BLOCK_TF && b->kind != DECO_BLOCK_ZPK)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "y0 is for tf and zpk blocks; an ss block takes x0");
  int n = b->lti.n;
  if (n == 0)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "block %s has no states (a constant transfer function): it takes no y0",
                         b->name);
  if (len < 1 || len > n)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "y0 has %d entr%s but block %s has order %d: y0 = [y, y', ...] gives at "
                         "most %d value%s",
                         len, len == 1 ? "y" : "ies", b->name, n, n, plural(n));
  for (int i = 0; i < len; i++)
    if (!isfinite(y0[i]))
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "y0 entry %d is not finite", i + 1);
  /* O, row k = C A^k (column-major n-by-n), each row and its right-hand
   * side scaled to unit 1-norm so the condition estimate measures the
   * realisation's observability, not the growth of ||A^k||. */
  size_t nn = (size_t)n;
  double *O = deco_alloc(ctx, nn * nn, sizeof *O);
  double *r = deco_alloc(ctx, nn, sizeof *r), *t = deco_alloc(ctx, nn, sizeof *t);
  double *x = deco_alloc(ctx, nn, sizeof *x), *work = deco_alloc(ctx, 4 * nn, sizeof *work);
  lapack_int *ipiv = deco_alloc(ctx, nn, sizeof *ipiv), *iwork = deco_alloc(ctx, nn, sizeof *iwork);
  int st = O && r && t && x && work && ipiv && iwork ? DECO_OK : DECO_ENOMEM;
  deco_csr A = deco_spm_view(&b->lti.A), C = deco_spm_view(&b->lti.C);
  for (size_t p = C.rowptr[0]; !st && p < C.rowptr[1]; p++)
    r[C.col[p]] += C.val[p];
  for (int k = 0; k < n && !st; k++) {
    double norm = 0.0;
    for (int j = 0; j < n; j++)
      norm += fabs(r[j]);
    double scale = norm > 0.0 && isfinite(norm) ? 1.0 / norm : 1.0;
    for (int j = 0; j < n; j++)
      O[(size_t)k + (size_t)j * nn] = r[j] * scale;
    x[k] = (k < len ? y0[k] : 0.0) * scale;
    /* t = r A */
    memset(t, 0, nn * sizeof *t);
    for (int i = 0; i < n; i++)
      if (r[i] != 0.0)
        for (size_t p = A.rowptr[i]; p < A.rowptr[i + 1]; p++)
          t[A.col[p]] += r[i] * A.val[p];
    memcpy(r, t, nn * sizeof *r);
  }
  if (!st) {
    lapack_int ln = n, info = 0, one = 1, cinfo = 0;
    double anorm = 0.0, rcond = 0.0;
    for (int j = 0; j < n; j++) {
      double col = 0.0;
      for (int i = 0; i < n; i++)
        col += fabs(O[(size_t)i + (size_t)j * nn]);
      anorm = col > anorm ? col : anorm;
    }
    LAPACK_dgetrf(&ln, &ln, O, &ln, ipiv, &info);
    if (info == 0) {
      char norm1 = '1', tr = 'N';
      LAPACK_dgecon(&norm1, &ln, O, &ln, &anorm, &rcond, work, iwork, &cinfo);
      if (rcond >= 1e-13)
        LAPACK_dgetrs(&tr, &ln, &one, O, &ln, ipiv, x, &ln, &info);
    }
    if (info != 0 || rcond < 1e-13) {
      st = DECO_RAISE_AT(ctx, DECO_EMODEL, loc,
                         "y0 cannot be mapped to the states of block %s: its realisation is not "
                         "observable (reciprocal condition %.2g), as when numerator and "
                         "denominator share a factor",
                         b->name, rcond);
      deco_ctx_note(ctx, b->def, "write the transfer function as minreal(...) to cancel it");
    }
  }
  for (int i = 0; i < n && !st; i++)
    if (!isfinite(x[i]))
      st = DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "y0 gives a state that is not finite");
  if (!st) {
    deco_free(b->x0);
    b->x0 = x;
    x = NULL;
  }
  deco_free(O);
  deco_free(r);
  deco_free(t);
  deco_free(x);
  deco_free(work);
  deco_free(ipiv);
  deco_free(iwork);
  return st;
}

int deco_model_add_delay(deco_ctx *ctx, deco_model *m, int block, const deco_model_delay *d) {
  if (block < 0 || block >= m->nblocks || !d)
    return DECO_RAISE(ctx, DECO_EINVAL, "no block with index %d", block);
  deco_mblock *b = &m->blocks[block];
  deco_model_delay *g = deco_realloc(ctx, b->delays, (size_t)b->ndelays + 1, sizeof *g);
  if (!g)
    return DECO_ENOMEM;
  b->delays = g;
  g[b->ndelays] = *d;
  int st = deco_model_intern(ctx, m, &g[b->ndelays].loc);
  if (!st)
    b->ndelays++;
  return st;
}

int deco_model_set_delay_free(deco_ctx *ctx, deco_model *m, int block, const double *num, int nd,
                              const double *den, int dd) {
  if (block < 0 || block >= m->nblocks || !num || !den || nd < 0 || dd < 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "no block with index %d", block);
  deco_mblock *b = &m->blocks[block];
  double *n = deco_alloc(ctx, (size_t)nd + 1, sizeof *n);
  double *d = deco_alloc(ctx, (size_t)dd + 1, sizeof *d);
  if (!n || !d) {
    deco_free(n);
    deco_free(d);
    return DECO_ENOMEM;
  }
  memcpy(n, num, ((size_t)nd + 1) * sizeof *n);
  memcpy(d, den, ((size_t)dd + 1) * sizeof *d);
  deco_free(b->free_num);
  deco_free(b->free_den);
  b->free_num = n;
  b->free_den = d;
  b->free_nd = nd;
  b->free_dd = dd;
  return DECO_OK;
}
