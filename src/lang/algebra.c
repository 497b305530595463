/* Block algebra in tf expressions: feedback, series, parallel, minreal and
 * delay, evaluated to rational functions as Octave's control package and
 * MATLAB compute them on tf objects (no cancellation except in minreal).
 *
 * Inside a call's arguments a block's name stands for the block's own
 * dynamics, not its output signal: `tf(feedback(G, 1), in = r)` closes a
 * loop around a copy of G's transfer function, while G stays in the diagram
 * with its own input.  A block used so is evaluated from its statement on
 * demand (any order in the file); a chain of such references is followed at
 * most DECO_LANG_MAX_DEPTH deep, and a block that reaches itself is an error
 * naming it. */
#include "lang_impl.h"

#include <complex.h>
#include <float.h>
#include <math.h>
#include <string.h>

#include "decosim/analysis.h"

/* ---- Arguments ---- */

/* The call's positional arguments (npos of them, into pos[]) and its
 * keyword arguments, each checked against the keys the function takes. */
typedef struct callargs {
  node *pos[8];
  int npos;
  node *kw[2];  /* values of keys[0], keys[1] (NULL: not given) */
} callargs;

static int split_args(builder *b, node *call, const char *const *keys, int nkeys, int min_pos,
                      int max_pos, const char *form, callargs *a) {
  memset(a, 0, sizeof *a);
  const char *fn = fn_name((int)call->ival);
  for (node *k = call->kids; k; k = k->next) {
    if (k->kind != N_KWARG) {
      if (a->npos == max_pos || a->npos == (int)(sizeof a->pos / sizeof a->pos[0]))
        return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k),
                             "too many arguments: %s takes %s", fn, form);
      a->pos[a->npos++] = k;
      continue;
    }
    int i = 0;
    while (i < nkeys && !span_eq(k->name, keys[i]))
      i++;
    if (i == nkeys)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k), "%s has no argument '%s': it takes %s",
                           fn, b_name(b, k->name), form);
    if (a->kw[i])
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k), "'%s' is given twice", keys[i]);
    a->kw[i] = k->kids;
  }
  if (a->npos < min_pos)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, call),
                         "%s needs %d argument%s: %s(%s)", fn, min_pos, min_pos == 1 ? "" : "s", fn,
                         form);
  return DECO_OK;
}

/* A constant argument (value of a key or a positional constant). */
static int const_arg(builder *b, node *n, const char *what, double *v) {
  if (!node_is_const(b, n))
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "%s must be a constant", what);
  return eval_real(b, n, v);
}

/* ---- Blocks as operands ---- */

static int zpk_ratfn(builder *b, stmt *s, deco_ratfn *out);

int block_ratfn(builder *b, const node *n, sym *y, deco_ratfn *out) {
  memset(out, 0, sizeof *out);
  stmt *s = y->st;
  const char *name = b_name(b, n->name);
  if (n->ival)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s.y[...]' is a signal; in %s a block is named alone, for its dynamics",
                         name, "a block-algebra call");
  if (s->sub == BLK_SUM)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s' is a sum block, which has no dynamics of its own to compose", name);
  if (s->sub == BLK_SS)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s' is a state-space block: compose it with ss(...), as in "
                         "'block F = ss(series(%s, G), in = u)'",
                         name, name);
  if (b->active[y->index]) {
    int rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "block '%s' is defined through itself", name);
    deco_ctx_note(b->ctx, b_loc(b, s->nline, s->ncol), "'%s' is declared here", name);
    return rc;
  }
  if (b->depth >= LANG_MAX_COMPOSE)
    return DECO_RAISE_AT(b->ctx, DECO_ELIMIT, node_loc(b, n),
                         "blocks composed of blocks nest more than %d deep", LANG_MAX_COMPOSE);
  b->active[y->index] = 1;
  b->depth++;
  int rc;
  if (s->sub == BLK_GAIN) {
    double k;
    rc = eval_real(b, s->arg[0], &k);
    if (!rc)
      rc = deco_ratfn_const(b->ctx, out, k);
  } else if (s->sub == BLK_ZPK) {
    rc = zpk_ratfn(b, s, out);
  } else {
    rc = eval_ratfn(b, s->arg[0], out);
  }
  b->depth--;
  b->active[y->index] = 0;
  return rc;
}

/* ---- Polynomials from roots ---- */

/* k prod (s - r_i) over complex roots, real part of the coefficients (as
 * Octave's real(k * poly(r))); c gets n + 1 ascending coefficients, w is
 * workspace for n + 1 complex values. */
static void poly_from_roots(const deco_root *r, int n, double k, double *c, double complex *w) {
  w[0] = 1.0;
  for (int i = 0; i < n; i++) {
    double complex z = r[i].re + r[i].im * I;
    w[i + 1] = w[i];
    for (int j = i; j >= 1; j--)
      w[j] = w[j - 1] - z * w[j];
    w[0] = -z * w[0];
  }
  for (int i = 0; i <= n; i++)
    c[i] = k * creal(w[i]);
}

static int poly_of(builder *b, deco_loc at, const deco_root *r, int n, double k, deco_poly *p) {
  memset(p, 0, sizeof *p);
  double *c = deco_alloc(b->ctx, (size_t)n + 1, sizeof *c);
  double complex *w = deco_alloc(b->ctx, (size_t)n + 1, sizeof *w);
  if (!c || !w) {
    deco_free(c);
    deco_free(w);
    return DECO_ENOMEM;
  }
  poly_from_roots(r, n, k, c, w);
  deco_free(w);
  for (int i = 0; i <= n; i++)
    if (!isfinite(c[i])) {
      deco_free(c);
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, at, "coefficient is not finite");
    }
  p->c = c;
  p->deg = n;
  while (p->deg > 0 && p->c[p->deg] == 0.0)
    p->deg--;
  return DECO_OK;
}

/* zpk(zeros = [...], poles = [...], gain = k) as a rational function. */
static int zpk_ratfn(builder *b, stmt *s, deco_ratfn *out) {
  double *zre = NULL, *zim = NULL, *pre = NULL, *pim = NULL, k = 0.0;
  int nz = 0, np = 0;
  int rc = eval_clist(b, s->kw[KW_ZEROS].val, "zeros", &zre, &zim, &nz);
  if (!rc)
    rc = eval_clist(b, s->kw[KW_POLES].val, "poles", &pre, &pim, &np);
  if (!rc)
    rc = eval_real(b, s->kw[KW_GAIN].val, &k);
  deco_root *r = NULL;
  if (!rc && !(r = deco_alloc(b->ctx, (size_t)(nz + np) + 1, sizeof *r)))
    rc = DECO_ENOMEM;
  deco_loc at = b_loc(b, s->sline, s->scol);
  if (!rc) {
    for (int i = 0; i < nz; i++)
      r[i] = (deco_root){zre[i], zim[i]};
    for (int i = 0; i < np; i++)
      r[nz + i] = (deco_root){pre[i], pim[i]};
    rc = poly_of(b, at, r, nz, k, &out->num);
    if (!rc && (rc = poly_of(b, at, r + nz, np, 1.0, &out->den)))
      deco_poly_clear(&out->num);
  }
  deco_free(r);
  deco_free(zre);
  deco_free(zim);
  deco_free(pre);
  deco_free(pim);
  return rc;
}

/* ---- The functions ---- */

/* feedback: n1 d2 / (d1 d2 - sign n1 n2), directly (MATLAB's and Octave's
 * tf feedback), so no factor is multiplied in and cancelled later. */
static int tf_feedback(builder *b, deco_loc at, const deco_ratfn *g, const deco_ratfn *h,
                       double sign, deco_ratfn *out) {
  deco_poly nd, dd, nn;
  memset(out, 0, sizeof *out);
  int rc = deco_poly_mul(b->ctx, at, &nd, &g->num, &h->den);
  if (rc)
    return rc;
  if ((rc = deco_poly_mul(b->ctx, at, &dd, &g->den, &h->den))) {
    deco_poly_clear(&nd);
    return rc;
  }
  if ((rc = deco_poly_mul(b->ctx, at, &nn, &g->num, &h->num))) {
    deco_poly_clear(&nd);
    deco_poly_clear(&dd);
    return rc;
  }
  deco_poly den;
  rc = sign < 0 ? deco_poly_add(b->ctx, at, &den, &dd, &nn) : deco_poly_sub(b->ctx, at, &den, &dd, &nn);
  deco_poly_clear(&dd);
  deco_poly_clear(&nn);
  if (rc) {
    deco_poly_clear(&nd);
    return rc;
  }
  if (deco_poly_is_zero(&den)) {
    deco_poly_clear(&nd);
    deco_poly_clear(&den);
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at,
                         "the loop's denominator d1 d2 %s n1 n2 is 0: the feedback is singular",
                         sign < 0 ? "+" : "-");
  }
  out->num = nd;
  out->den = den;
  return DECO_OK;
}

/* Octave's tf minreal (control 3.4.0, @tf/__minreal__.m): each zero,
 * last first, cancels the nearest pole when they are closer than tol,
 * by default 1000 eps for a zero below sqrt(eps) and 1000 |z| sqrt(eps)
 * otherwise; what remains is rebuilt as k prod(s - z) / prod(s - p).  With
 * nothing cancelled the function is kept as it was, scaled to a monic
 * denominator. */
static int tf_minreal(builder *b, deco_loc at, const deco_ratfn *g, double tol, deco_ratfn *out) {
  memset(out, 0, sizeof *out);
  int nz = g->num.deg, np = g->den.deg, rc = DECO_OK;
  if (deco_poly_is_zero(&g->num) || np == 0) {
    rc = deco_ratfn_copy(b->ctx, out, g);
    goto monic;
  }
  deco_root *z = deco_alloc(b->ctx, (size_t)nz + 1, sizeof *z);
  deco_root *p = deco_alloc(b->ctx, (size_t)np + 1, sizeof *p);
  if (!z || !p) {
    deco_free(z);
    deco_free(p);
    return DECO_ENOMEM;
  }
  int gz = nz ? deco_analysis_roots(b->ctx, g->num.c, nz, z) : 0;
  int gp = gz >= 0 ? deco_analysis_roots(b->ctx, g->den.c, np, p) : gz;
  if (gz < 0 || gp < 0) {
    deco_free(z);
    deco_free(p);
    return deco_ctx_status(b->ctx) ? deco_ctx_status(b->ctx) : DECO_ELAPACK;
  }
  int cancelled = 0;
  double seps = sqrt(DBL_EPSILON);
  for (int k = gz - 1; k >= 0; k--) {
    int best = -1;
    double dist = INFINITY;
    for (int i = 0; i < gp; i++) {
      double d = hypot(z[k].re - p[i].re, z[k].im - p[i].im);
      if (d < dist) {
        dist = d;
        best = i;
      }
    }
    double mag = hypot(z[k].re, z[k].im);
    double t = tol > 0.0 ? tol : mag < seps ? 1000.0 * DBL_EPSILON : 1000.0 * mag * seps;
    if (best >= 0 && dist < t) {
      memmove(&z[k], &z[k + 1], (size_t)(gz - k - 1) * sizeof *z);
      gz--;
      memmove(&p[best], &p[best + 1], (size_t)(gp - best - 1) * sizeof *p);
      gp--;
      cancelled++;
    }
  }
  if (!cancelled) {
    deco_free(z);
    deco_free(p);
    rc = deco_ratfn_copy(b->ctx, out, g);
    goto monic;
  }
  double k = g->num.c[g->num.deg] / g->den.c[g->den.deg];
  rc = poly_of(b, at, z, gz, k, &out->num);
  if (!rc && (rc = poly_of(b, at, p, gp, 1.0, &out->den)))
    deco_poly_clear(&out->num);
  deco_free(z);
  deco_free(p);
  return rc;
monic:
  if (!rc && out->den.c[out->den.deg] != 1.0) {
    double lead = out->den.c[out->den.deg];
    for (int i = 0; i <= out->num.deg; i++)
      out->num.c[i] /= lead;
    for (int i = 0; i <= out->den.deg; i++)
      out->den.c[i] /= lead;
  }
  return rc;
}

/* The [N/N] Pade approximant of exp(-s T): q(-s) / q(s) with
 * q(s) = sum_k c_k (s T)^k, c_k = (2N - k)! N! / ((2N)! k! (N - k)!)
 * (Golub and Van Loan, Matrix Computations, 4th ed., 9.3.1), as Octave's
 * pade(T, N) up to a common scale. */
int pade_ratfn(builder *b, deco_loc at, double T, int N, deco_ratfn *out) {
  memset(out, 0, sizeof *out);
  if (T == 0.0)
    return deco_ratfn_const(b->ctx, out, 1.0);
  if (deco_poly_const(b->ctx, &out->num, 0.0) || deco_poly_const(b->ctx, &out->den, 0.0)) {
    deco_ratfn_clear(out);
    return DECO_ENOMEM;
  }
  double *nc = deco_alloc(b->ctx, (size_t)N + 1, sizeof *nc);
  double *dc = deco_alloc(b->ctx, (size_t)N + 1, sizeof *dc);
  if (!nc || !dc) {
    deco_free(nc);
    deco_free(dc);
    deco_ratfn_clear(out);
    return DECO_ENOMEM;
  }
  double c = 1.0, tk = 1.0;
  for (int k = 0; k <= N; k++) {
    dc[k] = c * tk;
    nc[k] = k % 2 ? -dc[k] : dc[k];
    c = c * (double)(N - k) / ((double)(2 * N - k) * (double)(k + 1));
    tk *= T;
  }
  for (int k = 0; k <= N; k++)
    if (!isfinite(dc[k]) || (dc[k] == 0.0 && k > 0)) {
      deco_free(nc);
      deco_free(dc);
      deco_ratfn_clear(out);
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, at,
                           "delay(%g, order = %d): the Pade coefficients leave the double range", T,
                           N);
    }
  deco_free(out->num.c);
  deco_free(out->den.c);
  out->num.c = nc;
  out->den.c = dc;
  out->num.deg = out->den.deg = N;
  return DECO_OK;
}

/* An operand: a block name alone (its dynamics), or any tf expression. */
static int operand(builder *b, node *n, deco_ratfn *out) {
  return eval_ratfn(b, n, out);
}

void note_delay(builder *b, const deco_loc *at, double T, int order) {
  if (!b->dly)
    return;
  for (int i = 0; i < *b->ndly; i++)
    if (b->dly[i].loc.line == at->line && b->dly[i].loc.col == at->col)
      return;
  if (*b->ndly < LANG_MAX_DELAYS)
    b->dly[(*b->ndly)++] = (delayrec){T, order, *at};
}

int eval_call(builder *b, node *n, deco_ratfn *out) {
  static const char *const fb_keys[] = {"sign"};
  static const char *const mr_keys[] = {"tol"};
  static const char *const dl_keys[] = {"order"};
  deco_loc at = node_loc(b, n);
  callargs a;
  int rc;
  memset(out, 0, sizeof *out);
  b->in_call++;
  switch ((int)n->ival) {
  case FN_FEEDBACK: {
    double sign = -1.0;
    if ((rc = split_args(b, n, fb_keys, 1, 2, 2, "G, H[, sign = -1]", &a)))
      break;
    if (a.kw[0] && !(rc = const_arg(b, a.kw[0], "feedback's sign", &sign)) && sign != 1.0 &&
        sign != -1.0)
      rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, a.kw[0]),
                         "feedback's sign is -1 (negative feedback) or +1 (positive), not %g",
                         sign);
    if (rc)
      break;
    deco_ratfn g, h;
    if ((rc = operand(b, a.pos[0], &g)))
      break;
    if ((rc = operand(b, a.pos[1], &h))) {
      deco_ratfn_clear(&g);
      break;
    }
    rc = tf_feedback(b, at, &g, &h, sign, out);
    deco_ratfn_clear(&g);
    deco_ratfn_clear(&h);
    break;
  }
  case FN_SERIES:
  case FN_PARALLEL: {
    int ser = n->ival == FN_SERIES;
    if ((rc = split_args(b, n, NULL, 0, 2, 8, ser ? "G1, G2[, ...]" : "G1, G2[, ...]", &a)))
      break;
    deco_ratfn acc, x, r;
    if ((rc = operand(b, a.pos[0], &acc)))
      break;
    for (int i = 1; i < a.npos && !rc; i++) {
      if ((rc = operand(b, a.pos[i], &x)))
        break;
      /* series(G1, G2) is G2 G1, as MATLAB writes it (the same for SISO). */
      rc = ser ? deco_ratfn_mul(b->ctx, at, &r, &x, &acc) : deco_ratfn_add(b->ctx, at, &r, &acc, &x);
      deco_ratfn_clear(&x);
      if (!rc) {
        deco_ratfn_clear(&acc);
        acc = r;
      }
    }
    if (rc)
      deco_ratfn_clear(&acc);
    else
      *out = acc;
    break;
  }
  case FN_MINREAL: {
    double tol = 0.0;
    if ((rc = split_args(b, n, mr_keys, 1, 1, 1, "G[, tol = T]", &a)))
      break;
    if (a.kw[0] && !(rc = const_arg(b, a.kw[0], "minreal's tol", &tol)) && !(tol > 0.0))
      rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, a.kw[0]),
                         "minreal's tol must be positive, not %g", tol);
    if (rc)
      break;
    deco_ratfn g;
    if ((rc = operand(b, a.pos[0], &g)))
      break;
    rc = tf_minreal(b, at, &g, tol, out);
    deco_ratfn_clear(&g);
    break;
  }
  case FN_DELAY: {
    double T, order = 6.0;
    if ((rc = split_args(b, n, dl_keys, 1, 1, 1, "T[, order = 6]", &a)))
      break;
    if ((rc = const_arg(b, a.pos[0], "the delay", &T)))
      break;
    if (!(T >= 0.0)) {
      rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, a.pos[0]),
                         "a delay cannot be negative (%g)", T);
      break;
    }
    if (a.kw[0] && (rc = const_arg(b, a.kw[0], "the Pade order", &order)))
      break;
    if (order != floor(order) || order < 1.0 || order > LANG_MAX_PADE) {
      rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, a.kw[0] ? a.kw[0] : n),
                         "the Pade order is an integer 1..%d, not %g", LANG_MAX_PADE, order);
      break;
    }
    rc = b->no_delay ? deco_ratfn_const(b->ctx, out, 1.0) : pade_ratfn(b, at, T, (int)order, out);
    if (!rc)
      note_delay(b, &at, T, (int)order);
    break;
  }
  default:
    rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "unknown function");
  }
  b->in_call--;
  if (rc)
    deco_ratfn_clear(out);
  return rc;
}
