/* Evaluation of expressions in three modes: constants (real, or complex in
 * zpk lists), rational functions of s, and linear combinations of signals
 * (the argument of sum()).
 *
 * Constant subexpressions are folded in double precision first, as MATLAB
 * computes `1/3/(s+1)` from the double 1/3: a rational function only appears
 * where s (or a let in s) does, and its arithmetic is poly.h's, which never
 * cancels.  Every constant result is checked for finiteness where it is made,
 * so `1e300*1e300` is an error at the product's column.  Recursion follows
 * the tree, whose depth the bracket limit bounds (lists are loops). */
#include "lang_impl.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- Names ---- */

static const char *kind_word(int kind) {
  return kind == SYM_INPUT ? "an input" : "a block";
}

static int unknown(builder *b, const node *n) {
  return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "unknown name '%s'",
                       b_name(b, n->name));
}

/* The let behind a N_NAME node, or an error naming what the name is. */
static int let_of(builder *b, const node *n, const char *need, letval **lv) {
  sym *y = b_lookup(b, n->name);
  if (!y)
    return unknown(b, n);
  if (y->kind != SYM_LET)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "'%s' is %s (a signal); %s",
                         b_name(b, n->name), kind_word(y->kind), need);
  if (n->ival)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'%s' is a let; only a block has outputs NAME.y[k]", b_name(b, n->name));
  *lv = &b->lets[y->index];
  return DECO_OK;
}

int resolve_sig(builder *b, const node *n, deco_sigref *ref) {
  sym *y = b_lookup(b, n->name);
  memset(ref, 0, sizeof *ref);
  ref->loc = node_loc(b, n);
  if (!y)
    return unknown(b, n);
  if (y->kind == SYM_LET)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, ref->loc, "'%s' is a let, not a signal",
                         b_name(b, n->name));
  if (y->kind == SYM_INPUT && n->ival)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, ref->loc,
                         "'%s' is an input; only a block has outputs NAME.y[k]",
                         b_name(b, n->name));
  /* The port saturates at INT_SAT: quote it as written, not as stored.  No
   * block has that many outputs (its C would not fit in a model file). */
  if (n->ival >= INT_SAT)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, ref->loc, "block %s has no output y[%.*s]",
                         b_name(b, n->name), (int)n->port.n, n->port.p);
  ref->kind = y->kind == SYM_INPUT ? DECO_SIG_INPUT : DECO_SIG_BLOCK;
  ref->index = y->index;
  ref->port = n->ival ? (int)n->ival - 1 : 0;
  return DECO_OK;
}

int node_is_const(builder *b, node *n) {
  if (n->cst)
    return n->cst == 1;
  int c = 1;
  if (n->kind == N_S || n->kind == N_CALL) {
    c = 0;
  } else if (n->kind == N_NAME) {
    /* Unknown names count as constant so that the constant evaluator is the
     * one that reports them. */
    sym *y = b_lookup(b, n->name);
    if (y && y->kind == SYM_LET)
      c = b->lets[y->index].is_const;
    else if (y)
      c = 0;
  } else {
    for (node *k = n->kids; k; k = k->next)
      if (!node_is_const(b, k))
        c = 0;
  }
  n->cst = c ? 1 : 2;
  return c;
}

/* ---- Constants ---- */

static int finite(builder *b, const node *n, cval v) {
  if (isfinite(v.re) && isfinite(v.im))
    return DECO_OK;
  return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, n),
                       "constant is not finite (the arithmetic overflows)");
}

static int is_zero(cval v) {
  return v.re == 0.0 && v.im == 0.0;
}

static int is_subnormal(cval v) {
  return (v.re != 0.0 && fabs(v.re) < DBL_MIN) || (v.im != 0.0 && fabs(v.im) < DBL_MIN);
}

/* Underflow, as overflow, is checked where a constant is made: a product,
 * quotient or power of nonzero operands that rounds to 0 (`(1e-200)^2`) is
 * an error at the expression's column, since a coefficient silently lost is
 * a wrong model; one that becomes subnormal (from operands that were not)
 * is a warning there.  A sum is exact near 0 (Hauser 1996, "Handling
 * floating-point exceptions in numeric programs", TOPLAS 18(2)), so it can
 * only cancel, never underflow. */
static int small(builder *b, const node *n, int nonzero_in, int subnormal_in, cval v) {
  if (nonzero_in && is_zero(v))
    return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, n),
                         "constant underflows to 0 (the arithmetic goes below the smallest "
                         "double, about 4.9e-324)");
  if (!subnormal_in && is_subnormal(v))
    deco_ctx_warn(b->ctx, node_loc(b, n), "constant %s",
                  deco_number_problem(DECO_NUMBER_SUBNORMAL));
  return DECO_OK;
}

static cval cval_mul(cval a, cval b) {
  cval r;
  if (a.im == 0.0 && b.im == 0.0) {
    r.re = a.re * b.re;
    r.im = 0.0;
  } else {
    r.re = a.re * b.re - a.im * b.im;
    r.im = a.re * b.im + a.im * b.re;
  }
  return r;
}

/* a / b for b != 0: real division when both are real, else Smith's
 * algorithm (R. L. Smith 1962, "Algorithm 116: Complex division", CACM
 * 5(8)), which avoids the overflow of the textbook formula. */
static cval cval_div(cval a, cval b) {
  cval r;
  if (a.im == 0.0 && b.im == 0.0) {
    r.re = a.re / b.re;
    r.im = 0.0;
  } else if (fabs(b.re) >= fabs(b.im)) {
    double q = b.im / b.re, d = b.re + b.im * q;
    r.re = (a.re + a.im * q) / d;
    r.im = (a.im - a.re * q) / d;
  } else {
    double q = b.re / b.im, d = b.re * q + b.im;
    r.re = (a.re * q + a.im) / d;
    r.im = (a.im * q - a.re) / d;
  }
  return r;
}

/* a^k, k >= 0: pow() for reals (glibc's is correctly rounded in nearly all
 * cases), binary powering for complex values (Knuth, TAOCP vol. 2, 4.6.3). */
static cval cval_pow(cval a, long k) {
  cval r = {1.0, 0.0};
  if (a.im == 0.0) {
    r.re = pow(a.re, (double)k);
    return r;
  }
  while (k > 0) {
    if (k & 1)
      r = cval_mul(r, a);
    k >>= 1;
    if (k > 0)
      a = cval_mul(a, a);
  }
  return r;
}

static int div_zero(builder *b, const node *n) {
  return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, n), "division by zero");
}

static int const_list(builder *b, node *n, int allow_imag, cval *v) {
  int rc = eval_const(b, n->kids, allow_imag, v);
  for (node *k = n->kids->next; k && !rc; k = k->next) {
    cval x, prev = *v;
    if ((rc = eval_const(b, k, allow_imag, &x)))
      break;
    if (n->kind == N_SUM) {
      v->re = k->op == '+' ? v->re + x.re : v->re - x.re;
      v->im = k->op == '+' ? v->im + x.im : v->im - x.im;
    } else if (n->kind == N_PROD && k->op == '/') {
      if (x.re == 0.0 && x.im == 0.0)
        return div_zero(b, k);
      *v = cval_div(*v, x);
    } else {
      *v = cval_mul(*v, x);
    }
    rc = finite(b, n, *v);
    if (!rc)
      rc = small(b, n, n->kind != N_SUM && !is_zero(prev) && !is_zero(x),
                 is_subnormal(prev) || is_subnormal(x), *v);
  }
  return rc;
}

int eval_const(builder *b, node *n, int allow_imag, cval *v) {
  letval *lv;
  int rc;
  v->re = v->im = 0.0;
  switch (n->kind) {
  case N_NUM:
    v->re = n->num;
    return DECO_OK;
  case N_IMAG:
    if (!allow_imag)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "imaginary numbers are allowed only in zpk zeros and poles");
    v->im = n->num;
    return DECO_OK;
  case N_S:
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "'s' is not allowed here: a constant is needed");
  case N_NAME:
    if ((rc = let_of(b, n, "a constant is needed here", &lv)))
      return rc;
    if (!lv->is_const)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                           "'%s' depends on s, but a constant is needed here", b_name(b, n->name));
    v->re = lv->c;
    return DECO_OK;
  case N_NEG:
    if ((rc = eval_const(b, n->kids, allow_imag, v)))
      return rc;
    v->re = -v->re;
    v->im = -v->im;
    return DECO_OK;
  case N_POW:
    if ((rc = eval_const(b, n->kids, allow_imag, v)))
      return rc;
    cval base = *v;
    *v = cval_pow(*v, n->ival);
    if ((rc = finite(b, n, *v)))
      return rc;
    return small(b, n, !is_zero(base), is_subnormal(base), *v);
  case N_SUM:
  case N_PROD:
  case N_IMPL:
    return const_list(b, n, allow_imag, v);
  case N_CALL:
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "%s(...) is a transfer function, but a constant is needed here",
                         fn_name((int)n->ival));
  default:
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "a matrix is not allowed here: a single value is needed");
  }
}

int eval_real(builder *b, node *n, double *v) {
  cval c;
  int rc = eval_const(b, n, 0, &c);
  *v = c.re;
  return rc;
}

/* ---- Rational functions ---- */

/* r = a op b for the operator of a list element. */
static int ratfn_op(builder *b, const node *n, int kind, int op, deco_ratfn *r, const deco_ratfn *x,
                    const deco_ratfn *y) {
  deco_loc l = node_loc(b, n);
  if (kind == N_SUM)
    return op == '+' ? deco_ratfn_add(b->ctx, l, r, x, y) : deco_ratfn_sub(b->ctx, l, r, x, y);
  if (kind == N_PROD && op == '/')
    return deco_ratfn_div(b->ctx, l, r, x, y);
  return deco_ratfn_mul(b->ctx, l, r, x, y);
}

static int ratfn_list(builder *b, node *n, deco_ratfn *out) {
  deco_ratfn acc, x, r;
  int rc = eval_ratfn(b, n->kids, &acc);
  if (rc)
    return rc;
  for (node *k = n->kids->next; k; k = k->next) {
    if ((rc = eval_ratfn(b, k, &x)))
      break;
    if (n->kind == N_PROD && k->op == '/' && deco_poly_is_zero(&x.num))
      rc = div_zero(b, k);
    else
      rc = ratfn_op(b, n, n->kind, k->op, &r, &acc, &x);
    deco_ratfn_clear(&x);
    if (rc)
      break;
    deco_ratfn_clear(&acc);
    acc = r;
  }
  if (rc) {
    deco_ratfn_clear(&acc);
    memset(out, 0, sizeof *out);
    return rc;
  }
  *out = acc;
  return DECO_OK;
}

int eval_ratfn(builder *b, node *n, deco_ratfn *out) {
  deco_ratfn x;
  letval *lv;
  int rc;
  memset(out, 0, sizeof *out);
  if (node_is_const(b, n)) {
    double v;
    if ((rc = eval_real(b, n, &v)))
      return rc;
    return deco_ratfn_const(b->ctx, out, v);
  }
  switch (n->kind) {
  case N_S:
    return deco_ratfn_s(b->ctx, out);
  case N_NAME: {
    sym *y = b_lookup(b, n->name);
    if (y && y->kind == SYM_BLOCK && b->in_call)
      return block_ratfn(b, n, y, out);
    if ((rc = let_of(b, n,
                     b->in_call ? "in a block-algebra call only numbers, 's', lets and blocks "
                                  "may appear"
                                : "only numbers, 's' and let names may appear here",
                     &lv)))
      return rc;
    for (int i = 0; i < lv->ndly; i++)
      note_delay(b, &lv->dly[i].loc, lv->dly[i].T, lv->dly[i].order);
    return deco_ratfn_copy(b->ctx, out, &lv->r);
  }
  case N_CALL:
    return eval_call(b, n, out);
  case N_NEG:
  case N_POW:
    if ((rc = eval_ratfn(b, n->kids, &x)))
      return rc;
    if (n->kind == N_NEG)
      rc = deco_ratfn_neg(b->ctx, node_loc(b, n), out, &x);
    else
      rc = deco_ratfn_pow(b->ctx, node_loc(b, n), out, &x, (int)n->ival);
    deco_ratfn_clear(&x);
    return rc;
  default:
    return ratfn_list(b, n, out);
  }
}

/* ---- Linear combinations of signals ---- */

void lincomb_clear(lincomb *l) {
  deco_free(l->t);
  memset(l, 0, sizeof *l);
}

/* acc += k * x.  Terms are appended; terms of the same signal are merged
 * once at the end (lincomb_merge), so that a sum of many distinct signals
 * stays linear in time. */
static int lin_add(builder *b, const node *n, lincomb *acc, const lincomb *x, double k) {
  if (acc->n > INT_MAX - x->n)
    return DECO_RAISE_AT(b->ctx, DECO_ELIMIT, node_loc(b, n), "too many terms");
  if (acc->n + x->n > acc->cap) {
    int cap = acc->cap ? acc->cap : 4;
    while (cap < acc->n + x->n)
      cap = cap > INT_MAX / 2 ? acc->n + x->n : 2 * cap;
    lterm *t = deco_realloc(b->ctx, acc->t, (size_t)cap, sizeof *t);
    if (!t)
      return DECO_ENOMEM;
    acc->t = t;
    acc->cap = cap;
  }
  for (int i = 0; i < x->n; i++) {
    lterm *t = &acc->t[acc->n++];
    t->sig = x->t[i].sig;
    t->c = k * x->t[i].c;
    if (!isfinite(t->c))
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, n),
                           "coefficient is not finite (the arithmetic overflows)");
  }
  return DECO_OK;
}

/* Orders terms by signal, then by position (so a stable merge). */
typedef struct keyed {
  int kind, index, port, pos, first;
  double c;
  deco_loc loc;
} keyed;

static int by_signal(const void *pa, const void *pb) {
  const keyed *a = pa, *b = pb;
  if (a->kind != b->kind)
    return a->kind < b->kind ? -1 : 1;
  if (a->index != b->index)
    return a->index < b->index ? -1 : 1;
  if (a->port != b->port)
    return a->port < b->port ? -1 : 1;
  return a->pos < b->pos ? -1 : a->pos > b->pos;
}

static int by_first(const void *pa, const void *pb) {
  const keyed *a = pa, *b = pb;
  return a->first < b->first ? -1 : a->first > b->first;
}

int lincomb_merge(builder *b, lincomb *l) {
  if (l->n < 2)
    return DECO_OK;
  keyed *k = deco_alloc(b->ctx, (size_t)l->n, sizeof *k);
  if (!k)
    return DECO_ENOMEM;
  for (int i = 0; i < l->n; i++) {
    k[i].kind = l->t[i].sig.kind;
    k[i].index = l->t[i].sig.index;
    k[i].port = l->t[i].sig.port;
    k[i].loc = l->t[i].sig.loc;
    k[i].pos = i;
    k[i].c = l->t[i].c;
  }
  qsort(k, (size_t)l->n, sizeof *k, by_signal);
  /* Coefficients of one signal are added in source order; the merged term
   * keeps the place of the signal's first appearance. */
  int m = 0;
  for (int i = 0; i < l->n; i++) {
    if (m > 0 && k[m - 1].kind == k[i].kind && k[m - 1].index == k[i].index &&
        k[m - 1].port == k[i].port) {
      k[m - 1].c += k[i].c;
      continue;
    }
    k[m] = k[i];
    k[m].first = k[i].pos;
    m++;
  }
  qsort(k, (size_t)m, sizeof *k, by_first);
  for (int i = 0; i < m; i++) {
    deco_sigref r = {k[i].kind, k[i].index, k[i].port, k[i].loc};
    l->t[i].sig = r;
    l->t[i].c = k[i].c;
  }
  l->n = m;
  deco_free(k);
  return DECO_OK;
}

static int lin_scale(builder *b, const node *n, lincomb *l, double k) {
  for (int i = 0; i < l->n; i++) {
    cval before = {l->t[i].c, 0.0}, kk = {k, 0.0}, after;
    l->t[i].c *= k;
    if (!isfinite(l->t[i].c))
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, n),
                           "coefficient is not finite (the arithmetic overflows)");
    after.re = l->t[i].c;
    after.im = 0.0;
    int rc =
        small(b, n, !is_zero(before) && k != 0.0, is_subnormal(before) || is_subnormal(kk), after);
    if (rc)
      return rc;
  }
  return DECO_OK;
}

static int constant_term(builder *b, const lincomb *c) {
  return DECO_RAISE_AT(b->ctx, DECO_EMODEL, c->loc,
                       "sum() cannot have a constant term: it adds signals with constant "
                       "coefficients");
}

/* One step of a '*', '/' or juxtaposition chain: acc = acc op x. */
static int lin_mul(builder *b, const node *k, int op, lincomb *acc, lincomb *x) {
  if (op == '/') {
    if (!x->is_const)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, x->loc, "sum() cannot divide by a signal");
    if (x->c == 0.0)
      return div_zero(b, k);
    if (!acc->is_const)
      return lin_scale(b, k, acc, 1.0 / x->c);
    cval a = {acc->c, 0.0}, d = {x->c, 0.0}, q;
    acc->c /= x->c;
    if (!isfinite(acc->c))
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, k),
                           "constant is not finite (the arithmetic overflows)");
    q.re = acc->c;
    q.im = 0.0;
    return small(b, k, !is_zero(a), is_subnormal(a) || is_subnormal(d), q);
  }
  if (!acc->is_const && !x->is_const)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, x->loc,
                         "sum() cannot multiply two signals: it must be linear");
  if (acc->is_const && x->is_const) {
    cval a = {acc->c, 0.0}, f = {x->c, 0.0}, p;
    acc->c *= x->c;
    if (!isfinite(acc->c))
      return DECO_RAISE_AT(b->ctx, DECO_EVALUE, node_loc(b, k),
                           "constant is not finite (the arithmetic overflows)");
    p.re = acc->c;
    p.im = 0.0;
    return small(b, k, !is_zero(a) && !is_zero(f), is_subnormal(a) || is_subnormal(f), p);
  }
  if (acc->is_const) {
    lincomb t = *acc;
    *acc = *x;
    *x = t;
  }
  return lin_scale(b, k, acc, x->c);
}

static int lin_list(builder *b, node *n, lincomb *out) {
  int rc = eval_lincomb(b, n->kids, out);
  for (node *k = n->kids->next; k && !rc; k = k->next) {
    lincomb x;
    if ((rc = eval_lincomb(b, k, &x)))
      break;
    if (n->kind == N_SUM) {
      if (x.is_const)
        rc = constant_term(b, &x);
      else if (out->is_const)
        rc = constant_term(b, out);
      else
        rc = lin_add(b, k, out, &x, k->op == '+' ? 1.0 : -1.0);
    } else {
      rc = lin_mul(b, k, n->kind == N_PROD ? k->op : '*', out, &x);
    }
    lincomb_clear(&x);
  }
  if (rc)
    lincomb_clear(out);
  return rc;
}

int eval_lincomb(builder *b, node *n, lincomb *out) {
  int rc;
  memset(out, 0, sizeof *out);
  out->loc = node_loc(b, n);
  if (node_is_const(b, n)) {
    out->is_const = 1;
    return eval_real(b, n, &out->c);
  }
  switch (n->kind) {
  case N_S:
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, out->loc,
                         "'s' is not allowed in sum(): it adds signals; use tf for dynamics");
  case N_NAME: {
    sym *y = b_lookup(b, n->name);
    if (y && y->kind == SYM_LET)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, out->loc,
                           "'%s' depends on s; sum() takes only constant coefficients",
                           b_name(b, n->name));
    lterm t = {{0, 0, 0, {NULL, 0, 0}}, 1.0};
    if ((rc = resolve_sig(b, n, &t.sig)))
      return rc;
    lincomb one = {&t, 1, 1, 0, 0.0, out->loc};
    rc = lin_add(b, n, out, &one, 1.0);
    if (rc)
      lincomb_clear(out);
    return rc;
  }
  case N_NEG:
    if ((rc = eval_lincomb(b, n->kids, out)))
      return rc;
    if ((rc = lin_scale(b, n, out, -1.0)))
      lincomb_clear(out);
    return rc;
  case N_POW:
    if (n->ival != 1)
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, out->loc,
                           "sum() cannot raise a signal to a power: it must be linear");
    return eval_lincomb(b, n->kids, out);
  case N_CALL:
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, out->loc,
                         "sum() adds signals; %s(...) is a transfer function: use it in a tf block",
                         fn_name((int)n->ival));
  default:
    return lin_list(b, n, out);
  }
}
