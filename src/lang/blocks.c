/* The builder's third pass, one function per statement kind: input signals,
 * blocks (tf, gain, sum, zpk, ss), outputs, decompose requests and
 * `simulate` settings, each turned into calls of the model, signal and
 * matrix modules with the places of the model text.
 *
 * Values are checked here only where this module knows more than the one it
 * calls (the shape of a matrix as written, a constant where a signal list
 * was needed); dimensions, properness, conjugate pairs, method names and
 * numeric ranges are checked by the model and experiment modules, at the
 * places given to them. */
#include "lang_impl.h"

#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

/* A module that raised without a place (signal constructors, for one) gets
 * the place of the statement part that caused the error. */
static int relocate(builder *b, int rc, deco_loc at) {
  if (rc == DECO_OK || rc == DECO_ENOMEM || deco_ctx_loc(b->ctx).file)
    return rc;
  char msg[1024];
  snprintf(msg, sizeof msg, "%s", deco_ctx_message(b->ctx));
  return DECO_RAISE_AT(b->ctx, rc, at, "%s", msg);
}

/* A file named in the model, relative to base_dir unless absolute.
 * Allocates the NUL-terminated result (caller frees). */
static char *model_path(builder *b, span file, int line, int col) {
  if (file.n == 0) {
    DECO_RAISE_AT(b->ctx, DECO_EIO, b_loc(b, line, col), "empty file name");
    return NULL;
  }
  const char *base = b->base_dir && *b->base_dir && file.p[0] != '/' ? b->base_dir : "";
  size_t nb = strlen(base);
  int slash = nb > 0 && base[nb - 1] != '/';
  char *p = deco_alloc(b->ctx, nb + (size_t)slash + file.n + 1, 1);
  if (!p)
    return NULL;
  memcpy(p, base, nb);
  if (slash)
    p[nb] = '/';
  memcpy(p + nb + (size_t)slash, file.p, file.n);
  return p;
}

/* A NUL-terminated copy of a span (caller frees). */
static char *span_dup(builder *b, span s) {
  char *p = deco_alloc(b->ctx, s.n + 1, 1);
  if (p)
    memcpy(p, s.p, s.n);
  return p;
}

/* ---- Inputs ---- */

static deco_signal *make_table(builder *b, const stmt *s) {
  char *path = model_path(b, s->file, s->fline, s->fcol);
  char *column = s->has_column ? span_dup(b, s->column) : NULL;
  deco_signal *sig = NULL;
  if (path && (column || !s->has_column))
    sig = deco_signal_table_read(b->ctx, path, column, b_loc(b, s->fline, s->fcol));
  deco_free(path);
  deco_free(column);
  return sig;
}

int build_input(builder *b, stmt *s, const sym *y) {
  double a[3] = {0.0, 0.0, 0.0};
  for (int i = 0; i < s->nargs; i++) {
    int rc = eval_real(b, s->arg[i], &a[i]);
    if (rc)
      return rc;
  }
  deco_signal *sig = NULL;
  switch (s->sub) {
  case SRC_STEP:
    sig = deco_signal_step(b->ctx, a[0], a[1]);
    break;
  case SRC_RAMP:
    sig = deco_signal_ramp(b->ctx, a[0], a[1]);
    break;
  case SRC_SINE:
    sig = deco_signal_sine(b->ctx, a[0], a[1], a[2]);
    break;
  case SRC_PULSE:
    sig = deco_signal_pulse(b->ctx, a[0], a[1], a[2]);
    break;
  case SRC_IMPULSE:
    sig = deco_signal_impulse(b->ctx, a[0], a[1]);
    break;
  default:
    sig = make_table(b, s);
    break;
  }
  if (!sig) {
    /* The only arguments a constructor refuses after our finiteness checks
     * are a pulse's width and an impulse's negative t0. */
    const node *at = s->sub == SRC_PULSE ? s->arg[2] : s->sub == SRC_IMPULSE ? s->arg[1] : NULL;
    return relocate(b, deco_ctx_status(b->ctx), at ? node_loc(b, at) : b_loc(b, s->sline, s->scol));
  }
  int rc = deco_env_set(b->ctx, b->env, y->index, sig);
  if (rc == DECO_OK)
    rc = deco_env_name(b->ctx, b->env, y->index, b_name(b, s->name), b_loc(b, s->sline, s->scol));
  return rc;
}

/* ---- Matrices ---- */

/* A dense matrix as written: rows-by-cols, column-major. */
typedef struct dmat {
  int rows, cols;
  double *a;
  int bare;     /* written as a bare constant, not [..] */
  deco_loc loc; /* where it is written */
} dmat;

/* The shape of a [..] node, with the ragged-row check. */
static int shape(builder *b, const node *m, const char *what, int *rows, int *cols) {
  *rows = (int)m->ival;
  *cols = m->kids ? (int)m->kids->ival : 0;
  int i = 1;
  for (const node *r = m->kids; r; r = r->next, i++)
    if (r->ival != *cols)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, r),
                           "ragged matrix: row %d of %s has %ld element%s, row 1 has %d", i, what,
                           r->ival, r->ival == 1 ? "" : "s", *cols);
  return DECO_OK;
}

static int eval_dense(builder *b, node *n, const char *what, dmat *d) {
  memset(d, 0, sizeof *d);
  d->loc = node_loc(b, n);
  if (n->kind != N_MATRIX) {
    d->rows = d->cols = 1;
    d->bare = 1;
    if (!(d->a = deco_alloc(b->ctx, 1, sizeof(double))))
      return DECO_ENOMEM;
    return eval_real(b, n, &d->a[0]);
  }
  int rc = shape(b, n, what, &d->rows, &d->cols);
  if (rc)
    return rc;
  d->a = deco_alloc(b->ctx, (size_t)d->rows * (size_t)d->cols, sizeof(double));
  if (!d->a)
    return DECO_ENOMEM;
  int i = 0;
  for (node *r = n->kids; r; r = r->next, i++) {
    int j = 0;
    for (node *e = r->kids; e; e = e->next, j++)
      if ((rc = eval_real(b, e, &d->a[i + (size_t)j * (size_t)d->rows])))
        return rc;
  }
  return DECO_OK;
}

/* A list of values (zpk zeros or poles): one row, one column or a bare
 * constant, complex values allowed.  Allocates *re and *im. */
int eval_clist(builder *b, node *n, const char *what, double **re, double **im, int *len) {
  int rows = 1, cols = 1, rc;
  *re = *im = NULL;
  *len = 0;
  if (n->kind == N_MATRIX) {
    if ((rc = shape(b, n, what, &rows, &cols)))
      return rc;
    if (rows > 1 && cols > 1)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "%s must be one row or one column, not %d-by-%d", what, rows, cols);
  }
  size_t count = (size_t)rows * (size_t)cols;
  *re = deco_alloc(b->ctx, count, sizeof(double));
  *im = deco_alloc(b->ctx, count, sizeof(double));
  if (!*re || !*im)
    return DECO_ENOMEM;
  if (n->kind != N_MATRIX) {
    cval v;
    if ((rc = eval_const(b, n, 1, &v)))
      return rc;
    (*re)[0] = v.re;
    (*im)[0] = v.im;
    *len = 1;
    return DECO_OK;
  }
  for (node *r = n->kids; r; r = r->next)
    for (node *e = r->kids; e; e = e->next) {
      cval v;
      if ((rc = eval_const(b, e, 1, &v)))
        return rc;
      (*re)[*len] = v.re;
      (*im)[*len] = v.im;
      (*len)++;
    }
  return DECO_OK;
}

/* ---- Blocks ---- */

/* y0 = [y, y', ...] of a tf or zpk block, when given. */
static int block_y0(builder *b, stmt *s, int block) {
  const kwarg *k = &s->kw[KW_Y0];
  if (!k->given)
    return DECO_OK;
  dmat d;
  int rc = eval_dense(b, k->val, "y0", &d);
  if (!rc && d.rows > 1 && d.cols > 1)
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, d.loc, "y0 must be one row or one column, not %d-by-%d",
                       d.rows, d.cols);
  if (!rc)
    rc = deco_model_set_y0(b->ctx, b->m, block, d.loc, d.a, d.rows * d.cols);
  deco_free(d.a);
  return rc;
}

static double complex poly_at(const deco_poly *p, double complex s) {
  double complex v = 0.0;
  for (int k = p->deg; k >= 0; k--)
    v = v * s + p->c[k];
  return v;
}

/* Whether g = r times the Pade factors of the delays, checked at three
 * frequencies around 1/T to 1e-9 relative: then the delays are factors of
 * the block and its true response is r's, shifted. */
static int delays_are_factors(builder *b, const deco_ratfn *g, const deco_ratfn *r, double T) {
  const double w[] = {0.3, 1.0, 3.0};
  for (int i = 0; i < 3; i++) {
    double complex s = I * w[i] / T;
    double complex want = poly_at(&r->num, s) / poly_at(&r->den, s);
    for (int k = 0; k < b->nblk_dly; k++) {
      deco_ratfn p;
      if (pade_ratfn(b, b->blk_dly[k].loc, b->blk_dly[k].T, b->blk_dly[k].order, &p)) {
        deco_ctx_forget_error(b->ctx);
        return 0;
      }
      want *= poly_at(&p.num, s) / poly_at(&p.den, s);
      deco_ratfn_clear(&p);
    }
    double complex got = poly_at(&g->num, s) / poly_at(&g->den, s);
    if (!(cabs(got - want) <= 1e-9 * fmax(cabs(got), cabs(want)) + 1e-300))
      return 0;
  }
  return 1;
}

/* Delay calls met from here to delays_end are the block's (note_delay). */
static void delays_begin(builder *b) {
  b->nblk_dly = 0;
  b->dly = b->blk_dly;
  b->ndly = &b->nblk_dly;
}

static void delays_end(builder *b) {
  b->dly = NULL;
  b->ndly = NULL;
}

/* The delays met while evaluating the block, recorded in the model for
 * check's report; their total dead time in *T. */
static int add_delays(builder *b, int block, double *T) {
  *T = 0.0;
  for (int i = 0; i < b->nblk_dly; i++) {
    deco_model_delay d = {b->blk_dly[i].T, b->blk_dly[i].order, b->blk_dly[i].loc};
    int rc = deco_model_add_delay(b->ctx, b->m, block, &d);
    if (rc)
      return rc;
    *T += d.T;
  }
  return DECO_OK;
}

/* A tf block's delays, and its delay-free part when the delays are its
 * factors. */
static int block_delays(builder *b, stmt *s, int block, const deco_ratfn *g) {
  if (b->nblk_dly == 0)
    return DECO_OK;
  double T;
  int rc0 = add_delays(b, block, &T);
  if (rc0)
    return rc0;
  if (!(T > 0.0))
    return DECO_OK;
  deco_ratfn r;
  delayrec keep[LANG_MAX_DELAYS];
  int nkeep = b->nblk_dly;
  memcpy(keep, b->blk_dly, sizeof keep);
  b->no_delay = 1;
  int rc = eval_ratfn(b, s->arg[0], &r);
  b->no_delay = 0;
  memcpy(b->blk_dly, keep, sizeof keep);
  b->nblk_dly = nkeep;
  if (rc)
    return rc;
  if (r.num.deg <= r.den.deg && delays_are_factors(b, g, &r, T))
    rc = deco_model_set_delay_free(b->ctx, b->m, block, r.num.c, r.num.deg, r.den.c, r.den.deg);
  deco_ratfn_clear(&r);
  return rc;
}

static int build_tf(builder *b, stmt *s, int block, deco_sigref in) {
  deco_ratfn g;
  delays_begin(b);
  int rc = eval_ratfn(b, s->arg[0], &g);
  delays_end(b);
  if (rc)
    return rc;
  rc = deco_model_set_tf(b->ctx, b->m, block, node_loc(b, s->arg[0]), g.num.c, g.num.deg, g.den.c,
                         g.den.deg, in);
  if (!rc)
    rc = block_y0(b, s, block);
  if (!rc)
    rc = block_delays(b, s, block, &g);
  deco_ratfn_clear(&g);
  return rc;
}

static int build_sum(builder *b, stmt *s, int block) {
  lincomb l;
  int rc = eval_lincomb(b, s->arg[0], &l);
  if (!rc)
    rc = lincomb_merge(b, &l);
  if (rc) {
    lincomb_clear(&l);
    return rc;
  }
  if (l.is_const) {
    lincomb_clear(&l);
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, s->arg[0]),
                         "sum() needs at least one signal");
  }
  double *c = deco_alloc(b->ctx, (size_t)l.n, sizeof *c);
  deco_sigref *g = deco_alloc(b->ctx, (size_t)l.n, sizeof *g);
  rc = c && g ? DECO_OK : DECO_ENOMEM;
  for (int i = 0; i < l.n && !rc; i++) {
    c[i] = l.t[i].c;
    g[i] = l.t[i].sig;
  }
  if (!rc)
    rc = deco_model_set_sum(b->ctx, b->m, block, b_loc(b, s->sline, s->scol), l.n, c, g);
  deco_free(c);
  deco_free(g);
  lincomb_clear(&l);
  return rc;
}

void zpk_args_free(zpk_args *z) {
  deco_free(z->zre);
  deco_free(z->zim);
  deco_free(z->pre);
  deco_free(z->pim);
  memset(z, 0, sizeof *z);
}

int zpk_args_eval(builder *b, stmt *s, zpk_args *z) {
  memset(z, 0, sizeof *z);
  int rc = eval_clist(b, s->kw[KW_ZEROS].val, "zeros", &z->zre, &z->zim, &z->nz);
  if (!rc)
    rc = eval_clist(b, s->kw[KW_POLES].val, "poles", &z->pre, &z->pim, &z->np);
  if (!rc)
    rc = eval_real(b, s->kw[KW_GAIN].val, &z->k);
  if (rc)
    zpk_args_free(z);
  return rc;
}

static int build_zpk(builder *b, stmt *s, int block, deco_sigref in) {
  zpk_args z;
  int rc = zpk_args_eval(b, s, &z);
  if (!rc)
    rc = deco_model_set_zpk(b->ctx, b->m, block, b_loc(b, s->sline, s->scol), z.zre, z.zim, z.nz,
                            z.pre, z.pim, z.np, z.k, in);
  if (!rc)
    rc = block_y0(b, s, block);
  zpk_args_free(&z);
  return rc;
}

static int build_gain(builder *b, stmt *s, int block, deco_sigref in) {
  double k;
  int rc = eval_real(b, s->arg[0], &k);
  if (rc)
    return rc;
  return deco_model_set_gain(b->ctx, b->m, block, b_loc(b, s->sline, s->scol), k, in);
}

/* The signals of ss's `in`: one signal, or a list of one row or column. */
static int ss_inputs(builder *b, node *n, deco_sigref **in, int *nin) {
  int rows = 1, cols = 1, rc;
  *in = NULL;
  *nin = 0;
  if (n->kind == N_MATRIX) {
    if ((rc = shape(b, n, "the signal list", &rows, &cols)))
      return rc;
    if (rows > 1 && cols > 1)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "the signal list must be one row or one column, not %d-by-%d", rows,
                           cols);
  }
  *in = deco_alloc(b->ctx, (size_t)rows * (size_t)cols, sizeof **in);
  if (!*in)
    return DECO_ENOMEM;
  if (n->kind != N_MATRIX) {
    *nin = 1;
    return resolve_sig(b, n, &(*in)[0]);
  }
  for (node *r = n->kids; r; r = r->next)
    for (node *e = r->kids; e; e = e->next)
      if ((rc = resolve_sig(b, e, &(*in)[(*nin)++])))
        return rc;
  return DECO_OK;
}

/* One ss matrix: from mtx("file") or as written.  A bare 0 for D or x0
 * means zeros of the right size (*zero set, m left empty). */
static int ss_matrix(builder *b, const kwarg *k, const char *what, int zero_ok, deco_coo *m,
                     deco_loc *at, int *zero) {
  *zero = 0;
  if (k->is_mtx) {
    *at = b_loc(b, k->fline, k->fcol);
    char *path = model_path(b, k->file, k->fline, k->fcol);
    if (!path)
      return deco_ctx_status(b->ctx);
    int rc = deco_mtx_read(b->ctx, path, *at, DECO_MAX_STATES, m);
    deco_free(path);
    return rc;
  }
  dmat d;
  int rc = eval_dense(b, k->val, what, &d);
  *at = d.loc;
  if (!rc && zero_ok && d.bare && d.a[0] == 0.0)
    *zero = 1;
  else if (!rc)
    rc = relocate(b, deco_coo_from_dense(b->ctx, m, d.rows, d.cols, d.a), d.loc);
  deco_free(d.a);
  return rc;
}

/* x0 as a vector: the entries of a one-row or one-column matrix. */
static int ss_x0(builder *b, const deco_coo *m, deco_loc at, double **x0, int *len) {
  if (m->rows > 1 && m->cols > 1)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "x0 must be one row or one column, not %d-by-%d",
                         m->rows, m->cols);
  *len = m->rows * m->cols;
  if (*len == 0)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "x0 is empty; write x0 = 0 for a zero state");
  *x0 = deco_alloc(b->ctx, (size_t)*len, sizeof **x0);
  if (!*x0)
    return DECO_ENOMEM;
  for (size_t i = 0; i < m->nnz; i++)
    (*x0)[m->row[i] + m->col[i]] += m->val[i];
  return DECO_OK;
}

/* A dense copy of a coo matrix (rows-by-cols, column-major). */
static int coo_dense(builder *b, const deco_coo *c, double *a) {
  (void)b;
  for (size_t i = 0; i < c->nnz; i++)
    a[(size_t)c->row[i] + (size_t)c->col[i] * (size_t)c->rows] += c->val[i];
  return DECO_OK;
}

int ss_block_matrices(builder *b, stmt *s, lss *out) {
  static const int keys[] = {KW_A, KW_B, KW_C, KW_D};
  static const char *const names[] = {"A", "B", "C", "D"};
  deco_coo m[4];
  deco_loc at[4];
  int zero[4] = {0, 0, 0, 1}, rc = DECO_OK;
  memset(m, 0, sizeof m);
  memset(out, 0, sizeof *out);
  for (int i = 0; i < 4 && !rc; i++)
    if (s->kw[keys[i]].given)
      rc = ss_matrix(b, &s->kw[keys[i]], names[i], i == 3, &m[i], &at[i], &zero[i]);
  int n = m[0].rows;
  deco_loc def = b_loc(b, s->sline, s->scol);
  if (!rc && m[0].cols != n)
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, at[0], "A is %d-by-%d; it must be square", n,
                       m[0].cols);
  if (!rc && m[1].rows != n)
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, at[1], "B has %d rows but A is %d-by-%d", m[1].rows,
                       n, n);
  if (!rc && m[2].cols != n)
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, at[2], "C has %d columns but A is %d-by-%d",
                       m[2].cols, n, n);
  if (!rc && !zero[3] && (m[3].rows != m[2].rows || m[3].cols != m[1].cols))
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, zero[3] ? def : at[3],
                       "D is %d-by-%d but C has %d rows and B %d columns", m[3].rows, m[3].cols,
                       m[2].rows, m[1].cols);
  if (!rc) {
    out->n = n;
    out->m = m[1].cols;
    out->p = m[2].rows;
    out->A = deco_alloc(b->ctx, (size_t)n * (size_t)n + 1, sizeof(double));
    out->B = deco_alloc(b->ctx, (size_t)n * (size_t)out->m + 1, sizeof(double));
    out->C = deco_alloc(b->ctx, (size_t)out->p * (size_t)n + 1, sizeof(double));
    out->D = deco_alloc(b->ctx, (size_t)out->p * (size_t)out->m + 1, sizeof(double));
    if (!out->A || !out->B || !out->C || !out->D)
      rc = DECO_ENOMEM;
  }
  for (int i = 0; i < 4 && !rc; i++)
    if (!(i == 3 && zero[3]))
      coo_dense(b, &m[i], i == 0 ? out->A : i == 1 ? out->B : i == 2 ? out->C : out->D);
  for (int i = 0; i < 4; i++)
    deco_coo_clear(&m[i]);
  if (rc)
    lss_clear(out);
  return rc;
}

/* block F = ss(CALL, in = ..., x0 = ...): the composition's matrices. */
static int build_ss_call(builder *b, stmt *s, int block) {
  lss g;
  delays_begin(b);
  int rc = eval_ss_call(b, s->arg[0], &g);
  delays_end(b);
  double T;
  if (!rc)
    rc = add_delays(b, block, &T);
  if (rc) {
    lss_clear(&g);
    return rc;
  }
  deco_coo m[4];
  memset(m, 0, sizeof m);
  deco_loc at = node_loc(b, s->arg[0]);
  rc = relocate(b, deco_coo_from_dense(b->ctx, &m[0], g.n, g.n, g.A), at);
  if (!rc)
    rc = relocate(b, deco_coo_from_dense(b->ctx, &m[1], g.n, g.m, g.B), at);
  if (!rc)
    rc = relocate(b, deco_coo_from_dense(b->ctx, &m[2], g.p, g.n, g.C), at);
  if (!rc)
    rc = relocate(b, deco_coo_from_dense(b->ctx, &m[3], g.p, g.m, g.D), at);
  double *x0 = NULL;
  deco_sigref *in = NULL;
  deco_ss_def def;
  memset(&def, 0, sizeof def);
  deco_loc x0at = at;
  if (!rc && s->kw[KW_X0].given) {
    deco_coo xm;
    int zero = 0;
    memset(&xm, 0, sizeof xm);
    rc = ss_matrix(b, &s->kw[KW_X0], "x0", 1, &xm, &x0at, &zero);
    if (!rc && !zero)
      rc = ss_x0(b, &xm, x0at, &x0, &def.x0_len);
    deco_coo_clear(&xm);
  }
  if (!rc)
    rc = ss_inputs(b, s->kw[KW_IN].val, &in, &def.nin);
  if (!rc) {
    def.A = &m[0];
    def.B = &m[1];
    def.C = &m[2];
    def.D = &m[3];
    def.x0 = x0;
    def.aloc = def.bloc = def.cloc = def.dloc = at;
    def.x0loc = x0at;
    def.in = in;
    rc = deco_model_set_ss(b->ctx, b->m, block, b_loc(b, s->sline, s->scol), &def);
  }
  for (int i = 0; i < 4; i++)
    deco_coo_clear(&m[i]);
  deco_free(x0);
  deco_free(in);
  lss_clear(&g);
  return rc;
}

static int build_ss(builder *b, stmt *s, int block) {
  if (s->arg[0])
    return build_ss_call(b, s, block);
  static const struct {
    int key;
    const char *name;
  } mats[] = {{KW_A, "A"}, {KW_B, "B"}, {KW_C, "C"}, {KW_D, "D"}, {KW_X0, "x0"}};
  deco_coo m[5];
  deco_loc at[5] = {DECO_NOLOC, DECO_NOLOC, DECO_NOLOC, DECO_NOLOC, DECO_NOLOC};
  int zero[5] = {0, 0, 0, 1, 1}, rc = DECO_OK;
  deco_ss_def def;
  memset(m, 0, sizeof m);
  memset(&def, 0, sizeof def);
  for (int i = 0; i < 5 && !rc; i++)
    if (s->kw[mats[i].key].given)
      rc = ss_matrix(b, &s->kw[mats[i].key], mats[i].name, i >= 3, &m[i], &at[i], &zero[i]);
  double *x0 = NULL;
  deco_sigref *in = NULL;
  if (!rc && !zero[4])
    rc = ss_x0(b, &m[4], at[4], &x0, &def.x0_len);
  if (!rc)
    rc = ss_inputs(b, s->kw[KW_IN].val, &in, &def.nin);
  if (!rc) {
    def.A = &m[0];
    def.B = &m[1];
    def.C = &m[2];
    def.D = zero[3] ? NULL : &m[3];
    def.x0 = x0;
    def.aloc = at[0];
    def.bloc = at[1];
    def.cloc = at[2];
    def.dloc = at[3].file ? at[3] : b_loc(b, s->sline, s->scol);
    def.x0loc = at[4].file ? at[4] : b_loc(b, s->sline, s->scol);
    def.in = in;
    rc = deco_model_set_ss(b->ctx, b->m, block, b_loc(b, s->sline, s->scol), &def);
  }
  for (int i = 0; i < 5; i++)
    deco_coo_clear(&m[i]);
  deco_free(x0);
  deco_free(in);
  return rc;
}

int build_block(builder *b, stmt *s, const sym *y) {
  deco_sigref in;
  int rc;
  switch (s->sub) {
  case BLK_SUM:
    return build_sum(b, s, y->index);
  case BLK_SS:
    return build_ss(b, s, y->index);
  default:
    break;
  }
  if ((rc = resolve_sig(b, s->kw[KW_IN].val, &in)))
    return rc;
  switch (s->sub) {
  case BLK_TF:
    return build_tf(b, s, y->index, in);
  case BLK_GAIN:
    return build_gain(b, s, y->index, in);
  default:
    return build_zpk(b, s, y->index, in);
  }
}

/* ---- Outputs, decompose, simulate ---- */

int build_output(builder *b, stmt *s) {
  deco_sigref sig;
  int rc = resolve_sig(b, s->arg[0], &sig);
  if (rc)
    return rc;
  char *unit = span_dup(b, s->has_unit ? s->unit : (span){"", 0});
  char *name = span_dup(b, s->name);
  rc = unit && name
           ? deco_model_add_output(b->ctx, b->m, name, unit, sig, b_loc(b, s->nline, s->ncol))
           : DECO_ENOMEM;
  deco_free(unit);
  deco_free(name);
  return rc;
}

int build_decompose(builder *b, stmt *s) {
  sym *y = b_lookup(b, s->name);
  deco_loc at = b_loc(b, s->nline, s->ncol);
  if (!y)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "unknown name '%s'", b_name(b, s->name));
  if (y->kind != SYM_BLOCK)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "'%s' is %s; decompose needs a block",
                         b_name(b, s->name), y->kind == SYM_LET ? "a let" : "an input");
  return deco_model_add_decompose(b->ctx, b->m, y->index, (int)s->nparts, at);
}

static char *word_field(deco_settings *set, int key) {
  switch (key) {
  case DECO_KEY_METHOD:
    return set->method;
  case DECO_KEY_PRECISION:
    return set->precision;
  case DECO_KEY_COUPLING:
    return set->coupling;
  case DECO_KEY_REFERENCE:
    return set->reference;
  default:
    return NULL;
  }
}

static double *number_field(deco_settings *set, int key) {
  switch (key) {
  case DECO_KEY_T_END:
    return &set->t_end;
  case DECO_KEY_H:
    return &set->h;
  case DECO_KEY_DT_OUT:
    return &set->dt_out;
  case DECO_KEY_COUPLING_STEP:
    return &set->coupling_step;
  case DECO_KEY_TARGET:
    return &set->target;
  case DECO_KEY_RTOL:
    return &set->rtol;
  default:
    return &set->atol;
  }
}

static int setting_value(builder *b, setting *st) {
  deco_loc at = b_loc(b, st->vline, st->vcol);
  char *w = word_field(&b->set, st->key);
  if (!w)
    return eval_real(b, st->val, number_field(&b->set, st->key));
  if (st->word.n >= DECO_WORD_MAX)
    return DECO_RAISE_AT(b->ctx, DECO_ELIMIT, at,
                         "the value of '%s' is too long (at most %d bytes)", deco_key_name(st->key),
                         DECO_WORD_MAX - 1);
  memcpy(w, st->word.p, st->word.n);
  w[st->word.n] = '\0';
  return DECO_OK;
}

int build_simulate(builder *b, stmt *s) {
  for (setting *st = s->settings; st; st = st->next) {
    unsigned bit = 1u << st->key;
    if (b->set.given & bit) {
      int rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, b_loc(b, st->line, st->col),
                             "simulate key '%s' is given twice", deco_key_name(st->key));
      deco_ctx_note(b->ctx, b->keyloc[st->key], "'%s' was first given here",
                    deco_key_name(st->key));
      return rc;
    }
    int rc = setting_value(b, st);
    if (rc)
      return rc;
    b->set.given |= bit;
    b->set.loc[st->key] = b_loc(b, st->vline, st->vcol);
    b->keyloc[st->key] = b_loc(b, st->line, st->col);
  }
  return DECO_OK;
}
