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

/* Each function's form: its one key (NULL: none), the count of its
 * positional arguments, and how it is written, for the messages. */
static const struct {
  const char *key;
  int min_pos, max_pos;
  const char *form;
} forms[] = {
    [FN_FEEDBACK] = {"sign", 2, 2, "G, H[, sign = -1]"},
    [FN_SERIES] = {NULL, 2, LANG_MAX_CALL_ARGS, "G1, G2[, ...]"},
    [FN_PARALLEL] = {NULL, 2, LANG_MAX_CALL_ARGS, "G1, G2[, ...]"},
    [FN_MINREAL] = {"tol", 1, 1, "G[, tol = T]"},
    [FN_DELAY] = {"order", 1, 1, "T[, order = 6]"},
};

/* A constant argument (value of a key or a positional constant). */
static int const_arg(builder *b, node *n, const char *what, double *v) {
  if (!node_is_const(b, n))
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "%s must be a constant", what);
  return eval_real(b, n, v);
}

/* The value of the function's key, checked (sign -1 or +1, tol > 0, order
 * an integer 1..LANG_MAX_PADE). */
static int key_value(builder *b, int fn, node *v, callargs *a) {
  double x;
  int rc;
  switch (fn) {
  case FN_FEEDBACK:
    if ((rc = const_arg(b, v, "feedback's sign", &x)))
      return rc;
    if (x != 1.0 && x != -1.0)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, v),
                           "feedback's sign is -1 (negative feedback) or +1 (positive), not %g", x);
    a->sign = x;
    return DECO_OK;
  case FN_MINREAL:
    if ((rc = const_arg(b, v, "minreal's tol", &x)))
      return rc;
    if (!(x > 0.0))
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, v),
                           "minreal's tol must be positive, not %g", x);
    a->tol = x;
    return DECO_OK;
  default:
    if ((rc = const_arg(b, v, "the Pade order", &x)))
      return rc;
    if (x != floor(x) || x < 1.0 || x > LANG_MAX_PADE)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, v),
                           "the Pade order is an integer 1..%d, not %g", LANG_MAX_PADE, x);
    a->order = (int)x;
    return DECO_OK;
  }
}

int call_args(builder *b, node *call, callargs *a) {
  int fn = (int)call->ival;
  memset(a, 0, sizeof *a);
  a->sign = -1.0;
  a->order = 6;
  if (fn < FN_FEEDBACK || fn > FN_DELAY)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, call), "unknown function");
  const char *name = fn_name(fn), *key = forms[fn].key, *form = forms[fn].form;
  node *given = NULL;
  int rc;
  for (node *k = call->kids; k; k = k->next) {
    if (k->kind != N_KWARG) {
      if (a->npos == forms[fn].max_pos)
        return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k),
                             "too many arguments: at most %d for %s(%s)", forms[fn].max_pos, name,
                             form);
      a->pos[a->npos++] = k;
      continue;
    }
    if (!key || !span_eq(k->name, key))
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k),
                           "%s has no argument '%s': it takes %s", name, b_name(b, k->name), form);
    if (given)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, k), "'%s' is given twice", key);
    given = k->kids;
  }
  if (a->npos < forms[fn].min_pos)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, call),
                         "%s needs %d argument%s: %s(%s)", name, forms[fn].min_pos,
                         forms[fn].min_pos == 1 ? "" : "s", name, form);
  if (given && (rc = key_value(b, fn, given, a)))
    return rc;
  if (fn == FN_DELAY) {
    if ((rc = const_arg(b, a->pos[0], "the delay", &a->T)))
      return rc;
    if (!(a->T >= 0.0))
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, a->pos[0]),
                           "a delay cannot be negative (%g)", a->T);
  }
  return DECO_OK;
}

/* ---- Blocks as operands ---- */

static int zpk_ratfn(builder *b, stmt *s, deco_ratfn *out);

int block_enter(builder *b, const node *n, sym *y) {
  const char *name = b_name(b, n->name);
  if (n->ival)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s.y[...]' is a signal; in a block-algebra call a block is named alone, "
                         "for its dynamics",
                         name);
  if (b->active[y->index]) {
    int rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "block '%s' is defined through itself", name);
    deco_ctx_note(b->ctx, b_loc(b, y->st->nline, y->st->ncol), "'%s' is declared here", name);
    return rc;
  }
  if (b->depth >= LANG_MAX_COMPOSE)
    return DECO_RAISE_AT(b->ctx, DECO_ELIMIT, node_loc(b, n),
                         "blocks composed of blocks nest more than %d deep", LANG_MAX_COMPOSE);
  b->active[y->index] = 1;
  b->depth++;
  return DECO_OK;
}

void block_leave(builder *b, sym *y) {
  b->depth--;
  b->active[y->index] = 0;
}

int block_ratfn(builder *b, const node *n, sym *y, deco_ratfn *out) {
  memset(out, 0, sizeof *out);
  stmt *s = y->st;
  const char *name = b_name(b, n->name);
  if (s->sub == BLK_SUM)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s' is a sum block, which has no dynamics of its own to compose", name);
  if (s->sub == BLK_SS)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s' is a state-space block: compose it with ss(...), as in "
                         "'block F = ss(series(%s, G), in = u)'",
                         name, name);
  int rc = block_enter(b, n, y);
  if (rc)
    return rc;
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
  block_leave(b, y);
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

/* zpk(zeros = [...], poles = [...], gain = k) as a rational function: the
 * polynomials the block itself is built from (deco_zpk_polys). */
static int zpk_ratfn(builder *b, stmt *s, deco_ratfn *out) {
  zpk_args z;
  int rc = zpk_args_eval(b, s, &z);
  if (rc)
    return rc;
  out->num.c = deco_alloc(b->ctx, (size_t)z.nz + 1, sizeof(double));
  out->den.c = deco_alloc(b->ctx, (size_t)z.np + 1, sizeof(double));
  out->num.deg = z.nz;
  out->den.deg = z.np;
  if (!out->num.c || !out->den.c)
    rc = DECO_ENOMEM;
  else
    rc = deco_zpk_polys(b->ctx, b_loc(b, s->sline, s->scol), z.zre, z.zim, z.nz, z.pre, z.pim,
                        z.np, z.k, out->num.c, out->den.c);
  /* gain = 0: the zero polynomial has degree 0 (poly.h's invariant). */
  while (!rc && out->num.deg > 0 && out->num.c[out->num.deg] == 0.0)
    out->num.deg--;
  if (rc)
    deco_ratfn_clear(out);
  zpk_args_free(&z);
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
  deco_loc at = node_loc(b, n);
  callargs a;
  memset(out, 0, sizeof *out);
  int rc = call_args(b, n, &a);
  if (rc)
    return rc;
  b->in_call++;
  switch ((int)n->ival) {
  case FN_FEEDBACK: {
    deco_ratfn g, h;
    if ((rc = eval_ratfn(b, a.pos[0], &g)))
      break;
    if ((rc = eval_ratfn(b, a.pos[1], &h))) {
      deco_ratfn_clear(&g);
      break;
    }
    rc = tf_feedback(b, at, &g, &h, a.sign, out);
    deco_ratfn_clear(&g);
    deco_ratfn_clear(&h);
    break;
  }
  case FN_SERIES:
  case FN_PARALLEL: {
    int ser = n->ival == FN_SERIES;
    deco_ratfn acc, x, r;
    if ((rc = eval_ratfn(b, a.pos[0], &acc)))
      break;
    for (int i = 1; i < a.npos && !rc; i++) {
      if ((rc = eval_ratfn(b, a.pos[i], &x)))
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
    deco_ratfn g;
    if ((rc = eval_ratfn(b, a.pos[0], &g)))
      break;
    rc = tf_minreal(b, at, &g, a.tol, out);
    deco_ratfn_clear(&g);
    break;
  }
  default: /* FN_DELAY */
    rc = b->no_delay ? deco_ratfn_const(b->ctx, out, 1.0) : pade_ratfn(b, at, a.T, a.order, out);
    if (!rc)
      note_delay(b, &at, a.T, a.order);
    break;
  }
  b->in_call--;
  if (rc)
    deco_ratfn_clear(out);
  return rc;
}
