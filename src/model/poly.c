/* Polynomials and rational functions in s with uncancelled arithmetic, as
 * MATLAB's tf objects do it: p1/q1 + p2/q2 = (p1 q2 + p2 q1) / (q1 q2), so a
 * block has as many states as its expanded denominator's degree.  Constant
 * denominators are the one exception: they are scaled, never convolved, so
 * that polynomial arithmetic (everything over 1) stays polynomial.
 *
 * Every result is computed into fresh storage and only then stored in the
 * output argument, so a failed operation never leaves a half-built value and
 * the poly functions may write over one of their operands. */
#include "decosim/poly.h"

#include <math.h>
#include <string.h>

/* ---- Polynomials ---- */

static int check_degree(deco_ctx *ctx, deco_loc loc, long deg) {
  if (deg > DECO_POLY_MAX_DEGREE)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc, "polynomial degree %ld exceeds the limit of %d",
                         deg, DECO_POLY_MAX_DEGREE);
  return DECO_OK;
}

/* Fresh zeroed storage for a polynomial of degree deg. */
static int poly_new(deco_ctx *ctx, deco_poly *p, int deg) {
  p->deg = deg;
  p->c = deco_alloc(ctx, (size_t)deg + 1, sizeof(double));
  return p->c ? DECO_OK : DECO_ENOMEM;
}

/* Trims zero leading coefficients and checks that every coefficient is
 * finite (an overflow in a product shows up here).  Frees t on failure. */
static int finish(deco_ctx *ctx, deco_loc loc, deco_poly *t) {
  while (t->deg > 0 && t->c[t->deg] == 0.0)
    t->deg--;
  for (int i = 0; i <= t->deg; i++) {
    if (!isfinite(t->c[i])) {
      deco_poly_clear(t);
      return DECO_RAISE_AT(ctx, DECO_EVALUE, loc,
                           "coefficient is not finite (the arithmetic overflows)");
    }
  }
  return DECO_OK;
}

/* Stores the finished temporary t in r.  When r is one of the operands its old
 * storage is released; otherwise r is taken as uninitialised. */
static void store(deco_poly *r, deco_poly *t, const deco_poly *a, const deco_poly *b) {
  if (r == a || r == b)
    deco_poly_clear(r);
  *r = *t;
}

/* Marks r as empty after a failure, unless it is an operand (then it stays). */
static int fail(deco_poly *r, const deco_poly *a, const deco_poly *b, int status) {
  if (r != a && r != b) {
    r->deg = 0;
    r->c = NULL;
  }
  return status;
}

int deco_poly_const(deco_ctx *ctx, deco_poly *p, double v) {
  p->deg = 0;
  p->c = NULL;
  if (!isfinite(v))
    return DECO_RAISE(ctx, DECO_EVALUE, "constant %g is not finite", v);
  if (poly_new(ctx, p, 0))
    return fail(p, NULL, NULL, DECO_ENOMEM);
  p->c[0] = v;
  return DECO_OK;
}

int deco_poly_s(deco_ctx *ctx, deco_poly *p) {
  if (poly_new(ctx, p, 1))
    return fail(p, NULL, NULL, DECO_ENOMEM);
  p->c[1] = 1.0;
  return DECO_OK;
}

int deco_poly_copy(deco_ctx *ctx, deco_poly *dst, const deco_poly *src) {
  deco_poly t;
  if (dst == src)
    return DECO_OK;
  if (!src->c)
    return deco_poly_const(ctx, dst, 0.0); /* an emptied value reads as zero */
  if (poly_new(ctx, &t, src->deg))
    return fail(dst, NULL, NULL, DECO_ENOMEM);
  memcpy(t.c, src->c, ((size_t)src->deg + 1) * sizeof(double));
  *dst = t;
  return DECO_OK;
}

void deco_poly_clear(deco_poly *p) {
  if (!p)
    return;
  deco_free(p->c);
  p->c = NULL;
  p->deg = 0;
}

/* r = a + sign b. */
static int add_signed(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a,
                      const deco_poly *b, double sign) {
  int deg = a->deg > b->deg ? a->deg : b->deg;
  deco_poly t;
  int st = check_degree(ctx, loc, deg);
  if (!st)
    st = poly_new(ctx, &t, deg);
  if (st)
    return fail(r, a, b, st);
  for (int i = 0; i <= a->deg; i++)
    t.c[i] = a->c[i];
  for (int i = 0; i <= b->deg; i++)
    t.c[i] += sign * b->c[i];
  if ((st = finish(ctx, loc, &t)))
    return fail(r, a, b, st);
  store(r, &t, a, b);
  return DECO_OK;
}

int deco_poly_add(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a,
                  const deco_poly *b) {
  return add_signed(ctx, loc, r, a, b, 1.0);
}

int deco_poly_sub(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a,
                  const deco_poly *b) {
  return add_signed(ctx, loc, r, a, b, -1.0);
}

/* Convolution; the degree is checked before any storage is taken.  A
 * coefficient that is 0 only because a product of nonzero coefficients
 * underflowed is an error, as for constants: (1e-200 s + 1)^2 silently lost
 * its s^2 term and became a first-order block.  (A coefficient that cancels,
 * as s's in (s + 1)(s - 1), is a true 0.) */
int deco_poly_mul(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a,
                  const deco_poly *b) {
  deco_poly t;
  unsigned char lost[DECO_POLY_MAX_DEGREE + 1];
  int st = check_degree(ctx, loc, (long)a->deg + b->deg);
  if (!st)
    st = poly_new(ctx, &t, a->deg + b->deg);
  if (st)
    return fail(r, a, b, st);
  memset(lost, 0, (size_t)(a->deg + b->deg) + 1);
  for (int i = 0; i <= a->deg; i++) {
    if (a->c[i] == 0.0)
      continue;
    for (int j = 0; j <= b->deg; j++) {
      double p = a->c[i] * b->c[j];
      if (p == 0.0 && b->c[j] != 0.0)
        lost[i + j] = 1;
      t.c[i + j] += p;
    }
  }
  for (int k = a->deg + b->deg; k >= 0; k--)
    if (lost[k] && t.c[k] == 0.0) {
      st = DECO_RAISE_AT(ctx, DECO_EVALUE, loc,
                         "the coefficient of s^%d underflows to 0 (a product of coefficients "
                         "goes below the smallest double, about 4.9e-324)",
                         k);
      deco_poly_clear(&t);
      return fail(r, a, b, st);
    }
  if ((st = finish(ctx, loc, &t)))
    return fail(r, a, b, st);
  store(r, &t, a, b);
  return DECO_OK;
}

int deco_poly_scale(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a, double k) {
  deco_poly t;
  int st = DECO_OK;
  if (!isfinite(k))
    st = DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "constant %g is not finite", k);
  if (!st)
    st = poly_new(ctx, &t, a->deg);
  if (st)
    return fail(r, a, NULL, st);
  for (int i = 0; i <= a->deg; i++)
    t.c[i] = k * a->c[i];
  if ((st = finish(ctx, loc, &t)))
    return fail(r, a, NULL, st);
  store(r, &t, a, NULL);
  return DECO_OK;
}

int deco_poly_is_zero(const deco_poly *p) {
  return !p->c || (p->deg == 0 && p->c[0] == 0.0);
}

double deco_poly_eval(const deco_poly *p, double x) {
  double v = 0.0;
  if (!p->c)
    return 0.0;
  for (int i = p->deg; i >= 0; i--)
    v = v * x + p->c[i];
  return v;
}

/* ---- Rational functions ---- */

static int is_const_poly(const deco_poly *p) {
  return p->deg == 0;
}

static void rat_empty(deco_ratfn *r) {
  r->num.deg = r->den.deg = 0;
  r->num.c = r->den.c = NULL;
}

/* Products that underflow to zero can make a denominator vanish even when
 * neither factor does; that is a division by zero too. */
static int check_den(deco_ctx *ctx, deco_loc loc, deco_ratfn *t) {
  if (!deco_poly_is_zero(&t->den))
    return DECO_OK;
  deco_ratfn_clear(t);
  return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "division by zero (the denominator is zero)");
}

/* r = p * q, where a constant factor scales instead of convolving. */
static int mul_or_scale(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *p,
                        const deco_poly *q) {
  if (is_const_poly(q))
    return deco_poly_scale(ctx, loc, r, p, q->c[0]);
  if (is_const_poly(p))
    return deco_poly_scale(ctx, loc, r, q, p->c[0]);
  return deco_poly_mul(ctx, loc, r, p, q);
}

int deco_ratfn_const(deco_ctx *ctx, deco_ratfn *r, double v) {
  int st;
  rat_empty(r);
  st = deco_poly_const(ctx, &r->num, v);
  if (!st)
    st = deco_poly_const(ctx, &r->den, 1.0);
  if (st)
    deco_ratfn_clear(r);
  return st;
}

int deco_ratfn_s(deco_ctx *ctx, deco_ratfn *r) {
  int st;
  rat_empty(r);
  st = deco_poly_s(ctx, &r->num);
  if (!st)
    st = deco_poly_const(ctx, &r->den, 1.0);
  if (st)
    deco_ratfn_clear(r);
  return st;
}

int deco_ratfn_copy(deco_ctx *ctx, deco_ratfn *dst, const deco_ratfn *src) {
  deco_ratfn t;
  int st;
  if (dst == src)
    return DECO_OK;
  rat_empty(&t);
  st = deco_poly_copy(ctx, &t.num, &src->num);
  if (!st)
    st = deco_poly_copy(ctx, &t.den, &src->den);
  if (st) {
    deco_ratfn_clear(&t);
    rat_empty(dst);
    return st;
  }
  *dst = t;
  return DECO_OK;
}

void deco_ratfn_clear(deco_ratfn *r) {
  if (!r)
    return;
  deco_poly_clear(&r->num);
  deco_poly_clear(&r->den);
}

/* The common end of the rational operations: check the new denominator of t,
 * then hand t over to r, or free it and leave r empty on any failure. */
static int rat_finish(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, deco_ratfn *t, int st) {
  if (!st)
    st = check_den(ctx, loc, t);
  if (st) {
    deco_ratfn_clear(t);
    rat_empty(r);
    return st;
  }
  *r = *t;
  return DECO_OK;
}

/* r = a + sign b.  Equal constant denominators are kept as they are, so
 * that p/c + q/c = (p + q)/c; otherwise (a.num b.den + sign b.num a.den) /
 * (a.den b.den), with constants scaling. */
static int rat_add_signed(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a,
                          const deco_ratfn *b, double sign) {
  deco_ratfn t;
  deco_poly u = {0, NULL}, v = {0, NULL};
  int st;
  rat_empty(&t);
  if (is_const_poly(&a->den) && is_const_poly(&b->den) && a->den.c[0] == b->den.c[0]) {
    st = add_signed(ctx, loc, &t.num, &a->num, &b->num, sign);
    if (!st)
      st = deco_poly_copy(ctx, &t.den, &a->den);
  } else {
    st = mul_or_scale(ctx, loc, &u, &a->num, &b->den);
    if (!st)
      st = mul_or_scale(ctx, loc, &v, &b->num, &a->den);
    if (!st)
      st = add_signed(ctx, loc, &t.num, &u, &v, sign);
    if (!st)
      st = mul_or_scale(ctx, loc, &t.den, &a->den, &b->den);
    deco_poly_clear(&u);
    deco_poly_clear(&v);
  }
  return rat_finish(ctx, loc, r, &t, st);
}

int deco_ratfn_add(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a,
                   const deco_ratfn *b) {
  return rat_add_signed(ctx, loc, r, a, b, 1.0);
}

int deco_ratfn_sub(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a,
                   const deco_ratfn *b) {
  return rat_add_signed(ctx, loc, r, a, b, -1.0);
}

/* r = (pn qn) / (pd qd): the shared core of mul and div. */
static int rat_cross(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_poly *pn,
                     const deco_poly *qn, const deco_poly *pd, const deco_poly *qd) {
  deco_ratfn t;
  int st;
  rat_empty(&t);
  st = mul_or_scale(ctx, loc, &t.num, pn, qn);
  if (!st)
    st = mul_or_scale(ctx, loc, &t.den, pd, qd);
  return rat_finish(ctx, loc, r, &t, st);
}

int deco_ratfn_mul(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a,
                   const deco_ratfn *b) {
  return rat_cross(ctx, loc, r, &a->num, &b->num, &a->den, &b->den);
}

int deco_ratfn_div(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a,
                   const deco_ratfn *b) {
  if (deco_poly_is_zero(&b->num)) {
    rat_empty(r);
    return DECO_RAISE_AT(ctx, DECO_EVALUE, loc, "division by zero");
  }
  return rat_cross(ctx, loc, r, &a->num, &b->den, &a->den, &b->num);
}

int deco_ratfn_neg(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a) {
  deco_ratfn t;
  int st;
  rat_empty(&t);
  st = deco_poly_scale(ctx, loc, &t.num, &a->num, -1.0);
  if (!st)
    st = deco_poly_copy(ctx, &t.den, &a->den);
  if (st) {
    deco_ratfn_clear(&t);
    rat_empty(r);
    return st;
  }
  *r = t;
  return DECO_OK;
}

/* Repeated squaring (Knuth, TAOCP vol. 2, 4.6.3, algorithm A): the result
 * takes the square of the base for each set bit of k.  The base is not
 * squared past k's top bit, so no intermediate exceeds the result's degree,
 * which is checked first. */
int deco_ratfn_pow(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, int k) {
  deco_ratfn acc, base, t;
  int top = a->num.deg > a->den.deg ? a->num.deg : a->den.deg;
  int st;
  rat_empty(r);
  if (k < 0)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "negative exponent %d", k);
  if (k > DECO_POLY_MAX_DEGREE)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc, "exponent %d exceeds the limit of %d", k,
                         DECO_POLY_MAX_DEGREE);
  if ((st = check_degree(ctx, loc, (long)top * k)))
    return st;
  if ((st = deco_ratfn_const(ctx, &acc, 1.0)))
    return st;
  if ((st = deco_ratfn_copy(ctx, &base, a))) {
    deco_ratfn_clear(&acc);
    return st;
  }
  while (k > 0 && !st) {
    if (k & 1) {
      st = deco_ratfn_mul(ctx, loc, &t, &acc, &base);
      deco_ratfn_clear(&acc);
      acc = t;
    }
    k >>= 1;
    if (k > 0 && !st) {
      st = deco_ratfn_mul(ctx, loc, &t, &base, &base);
      deco_ratfn_clear(&base);
      base = t;
    }
  }
  deco_ratfn_clear(&base);
  if (st) {
    deco_ratfn_clear(&acc);
    return st;
  }
  *r = acc;
  return DECO_OK;
}

int deco_ratfn_is_const(const deco_ratfn *r, double *v) {
  if (r->num.deg != 0 || r->den.deg != 0)
    return 0;
  if (v)
    *v = r->num.c[0] / r->den.c[0];
  return 1;
}

void deco_companion_dense(const double *num, int nd, const double *den, int n, double *A,
                          int lda, double *B, double *C, double *D) {
  double lead = den[n], d = nd == n ? num[n] / lead : 0.0;
  size_t ld = (size_t)lda;
  for (int i = 0; i + 1 < n; i++)
    A[(size_t)i + (size_t)(i + 1) * ld] = 1.0;
  for (int j = 0; j < n; j++) {
    A[(size_t)(n - 1) + (size_t)j * ld] = -den[j] / lead;
    C[j] = (j <= nd ? num[j] : 0.0) / lead - d * den[j] / lead;
  }
  if (n > 0)
    B[n - 1] = 1.0;
  *D = d;
}
