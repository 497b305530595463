/* Block algebra on state-space operands: `block F = ss(series(G1, G2),
 * in = u)`.  Operands are ss blocks (their A, B, C, D as written), composed
 * ss blocks, and tf expressions (lets, tf/zpk/gain blocks, calls), which are
 * realised in controllable companion form first.  The formulas are the
 * textbook interconnections that Octave's control package uses
 * (@lti/series, parallel, feedback): dense, column-major, exact apart from
 * the products they form and, for feedback with feed-through, one LU of
 * I - sign D1 D2. */
#include "lang_impl.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "decosim/analysis.h"
#include "decosim/dense.h"

void lss_clear(lss *s) {
  deco_free(s->A);
  deco_free(s->B);
  deco_free(s->C);
  deco_free(s->D);
  memset(s, 0, sizeof *s);
}

static int lss_alloc(builder *b, lss *s, int n, int m, int p) {
  memset(s, 0, sizeof *s);
  s->n = n;
  s->m = m;
  s->p = p;
  s->A = deco_alloc(b->ctx, (size_t)n * (size_t)n + 1, sizeof(double));
  s->B = deco_alloc(b->ctx, (size_t)n * (size_t)m + 1, sizeof(double));
  s->C = deco_alloc(b->ctx, (size_t)p * (size_t)n + 1, sizeof(double));
  s->D = deco_alloc(b->ctx, (size_t)p * (size_t)m + 1, sizeof(double));
  if (s->A && s->B && s->C && s->D)
    return DECO_OK;
  lss_clear(s);
  return DECO_ENOMEM;
}

#define AT(M, ld, i, j) (M)[(size_t)(i) + (size_t)(j) * (size_t)(ld)]

/* Controllable companion form of a proper rational function. */
static int realize(builder *b, deco_loc at, const deco_ratfn *g, lss *out) {
  int n = g->den.deg;
  if (g->num.deg > n && !deco_poly_is_zero(&g->num))
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at,
                         "transfer function is improper: numerator degree %d > denominator "
                         "degree %d",
                         g->num.deg, n);
  if (n > DECO_MAX_STATES)
    return DECO_RAISE_AT(b->ctx, DECO_ELIMIT, at, "too many states");
  int rc = lss_alloc(b, out, n, 1, 1);
  if (rc)
    return rc;
  deco_companion_dense(g->num.c, g->num.deg, g->den.c, n, out->A, n > 0 ? n : 1, out->B, out->C,
                       out->D);
  return DECO_OK;
}

static int eval_ss(builder *b, node *n, lss *out);

/* An operand: a state-space block, or a tf expression realised. */
static int operand(builder *b, node *n, lss *out) {
  memset(out, 0, sizeof *out);
  if (n->kind == N_CALL)
    return eval_ss(b, n, out);
  if (n->kind == N_NAME) {
    sym *y = b_lookup(b, n->name);
    if (y && y->kind == SYM_BLOCK && y->st->sub == BLK_SS) {
      int rc = block_enter(b, n, y);
      if (rc)
        return rc;
      rc = y->st->arg[0] ? eval_ss(b, y->st->arg[0], out) : ss_block_matrices(b, y->st, out);
      block_leave(b, y);
      return rc;
    }
  }
  deco_ratfn g;
  b->in_call++;
  int rc = eval_ratfn(b, n, &g);
  b->in_call--;
  if (rc)
    return rc;
  rc = realize(b, node_loc(b, n), &g, out);
  deco_ratfn_clear(&g);
  return rc;
}

/* c (r-by-q, ld r) = a (r-by-k, ld r) * bm (k-by-q, ld k), added when add. */
static void mul(int r, int q, int k, const double *a, const double *bm, double *c, int ldc,
                double scale) {
  for (int j = 0; j < q; j++)
    for (int i = 0; i < r; i++) {
      double s = 0.0;
      for (int l = 0; l < k; l++)
        s += a[(size_t)i + (size_t)l * (size_t)r] * bm[(size_t)l + (size_t)j * (size_t)k];
      c[(size_t)i + (size_t)j * (size_t)ldc] += scale * s;
    }
}

/* Copies an r-by-q block (ld r) into c at (i0, j0), ld ldc. */
static void put(int r, int q, const double *a, double *c, int ldc, int i0, int j0, double scale) {
  for (int j = 0; j < q; j++)
    for (int i = 0; i < r; i++)
      c[(size_t)(i0 + i) + (size_t)(j0 + j) * (size_t)ldc] += scale * a[(size_t)i + (size_t)j * r];
}

static int dims(builder *b, const node *n, const char *fn, const char *what, int got, int want) {
  return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "%s: %s %d, but %d %s needed", fn,
                       what, got, want, want == 1 ? "is" : "are");
}

/* u -> G1 -> G2 -> y:  A = [A1 0; B2 C1 A2], B = [B1; B2 D1],
 * C = [D2 C1, C2], D = D2 D1. */
static int ss_series(builder *b, const node *at, const lss *g1, const lss *g2, lss *out) {
  if (g1->p != g2->m)
    return dims(b, at, "series(G1, G2)", "G1 has outputs", g1->p, g2->m);
  int n1 = g1->n, n2 = g2->n, n = n1 + n2;
  int rc = lss_alloc(b, out, n, g1->m, g2->p);
  if (rc)
    return rc;
  put(n1, n1, g1->A, out->A, n, 0, 0, 1.0);
  put(n2, n2, g2->A, out->A, n, n1, n1, 1.0);
  mul(n2, n1, g1->p, g2->B, g1->C, out->A + n1, n, 1.0);
  put(n1, g1->m, g1->B, out->B, n, 0, 0, 1.0);
  mul(n2, g1->m, g1->p, g2->B, g1->D, out->B + n1, n, 1.0);
  mul(g2->p, n1, g1->p, g2->D, g1->C, out->C, g2->p, 1.0);
  put(g2->p, n2, g2->C, out->C, g2->p, 0, n1, 1.0);
  mul(g2->p, g1->m, g1->p, g2->D, g1->D, out->D, g2->p, 1.0);
  return DECO_OK;
}

/* y = G1 u + G2 u. */
static int ss_parallel(builder *b, const node *at, const lss *g1, const lss *g2, lss *out) {
  if (g1->m != g2->m)
    return dims(b, at, "parallel(G1, G2)", "G2 has inputs", g2->m, g1->m);
  if (g1->p != g2->p)
    return dims(b, at, "parallel(G1, G2)", "G2 has outputs", g2->p, g1->p);
  int n1 = g1->n, n2 = g2->n, n = n1 + n2;
  int rc = lss_alloc(b, out, n, g1->m, g1->p);
  if (rc)
    return rc;
  put(n1, n1, g1->A, out->A, n, 0, 0, 1.0);
  put(n2, n2, g2->A, out->A, n, n1, n1, 1.0);
  put(n1, g1->m, g1->B, out->B, n, 0, 0, 1.0);
  put(n2, g1->m, g2->B, out->B, n, n1, 0, 1.0);
  put(g1->p, n1, g1->C, out->C, g1->p, 0, 0, 1.0);
  put(g1->p, n2, g2->C, out->C, g1->p, 0, n1, 1.0);
  put(g1->p, g1->m, g1->D, out->D, g1->p, 0, 0, 1.0);
  put(g1->p, g1->m, g2->D, out->D, g1->p, 0, 0, 1.0);
  return DECO_OK;
}

/* e = r + sign H y, y = G e.  With F = (I - sign D1 D2)^-1 (p-by-p):
 *   y = F (C1 x1 + sign D1 C2 x2 + D1 r),
 *   e = r + sign C2 x2 + sign D2 y,
 *   x1' = A1 x1 + B1 e,  x2' = A2 x2 + B2 y. */
static int ss_feedback(builder *b, const node *at, const lss *g, const lss *h, double sg,
                       lss *out) {
  if (h->m != g->p)
    return dims(b, at, "feedback(G, H)", "H has inputs", h->m, g->p);
  if (h->p != g->m)
    return dims(b, at, "feedback(G, H)", "H has outputs", h->p, g->m);
  int n1 = g->n, n2 = h->n, n = n1 + n2, m = g->m, p = g->p;
  /* Yx = [C1, sign D1 C2] (p-by-n) and Yr = D1 (p-by-m): y = F (Yx x + Yr r). */
  double *F = deco_alloc(b->ctx, (size_t)p * (size_t)p + 1, sizeof *F);
  double *Y = deco_alloc(b->ctx, (size_t)p * ((size_t)n + (size_t)m) + 1, sizeof *Y);
  int *ipiv = deco_alloc(b->ctx, (size_t)p + 1, sizeof *ipiv);
  int rc = F && Y && ipiv ? lss_alloc(b, out, n, m, p) : DECO_ENOMEM;
  if (!rc) {
    for (int i = 0; i < p; i++)
      F[i + (size_t)i * p] = 1.0;
    mul(p, p, m, g->D, h->D, F, p, -sg);
    put(p, n1, g->C, Y, p, 0, 0, 1.0);
    mul(p, n2, m, g->D, h->C, Y + (size_t)p * n1, p, sg);
    put(p, m, g->D, Y, p, 0, n, 1.0);
    if (p > 0 && deco_lu_factor(b->ctx, p, F, ipiv) != DECO_OK) {
      deco_ctx_forget_error(b->ctx);
      rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, at),
                         "feedback(G, H): I %s D_G D_H is singular, an algebraic loop",
                         sg < 0 ? "+" : "-");
    } else if (p > 0) {
      deco_lu_solve(p, F, ipiv, Y, n + m); /* Y = F [Yx Yr] */
    }
  }
  if (!rc) {
    const double *Yx = Y, *Yr = Y + (size_t)p * n;
    /* y: C = Yx, D = Yr. */
    put(p, n, Yx, out->C, p, 0, 0, 1.0);
    put(p, m, Yr, out->D, p, 0, 0, 1.0);
    /* e = E x + Er r with E = [0, sign C2] + sign D2 Yx, Er = I + sign D2 Yr (m rows). */
    double *E = deco_alloc(b->ctx, (size_t)m * ((size_t)n + (size_t)m) + 1, sizeof *E);
    if (!E) {
      rc = DECO_ENOMEM;
    } else {
      put(m, n2, h->C, E, m, 0, n1, sg);
      mul(m, n + m, p, h->D, Y, E, m, sg);
      for (int i = 0; i < m; i++)
        E[(size_t)i + ((size_t)n + i) * m] += 1.0;
      /* x1' = A1 x1 + B1 (E x + Er r);  x2' = A2 x2 + B2 (Yx x + Yr r). */
      put(n1, n1, g->A, out->A, n, 0, 0, 1.0);
      put(n2, n2, h->A, out->A, n, n1, n1, 1.0);
      double *T = deco_alloc(b->ctx, (size_t)n * ((size_t)n + (size_t)m) + 1, sizeof *T);
      if (!T) {
        rc = DECO_ENOMEM;
      } else {
        mul(n1, n + m, m, g->B, E, T, n, 1.0);
        mul(n2, n + m, p, h->B, Y, T + n1, n, 1.0);
        for (int j = 0; j < n; j++)
          for (int i = 0; i < n; i++)
            AT(out->A, n, i, j) += AT(T, n, i, j);
        put(n, m, T + (size_t)n * n, out->B, n, 0, 0, 1.0);
        deco_free(T);
      }
      deco_free(E);
    }
  }
  deco_free(F);
  deco_free(Y);
  deco_free(ipiv);
  if (rc)
    lss_clear(out);
  return rc;
}

static int ss_minreal(builder *b, const node *at, lss *g, double tol) {
  int nr = 0;
  if (g->n == 0)
    return DECO_OK;
  int rc = deco_ss_minreal(b->ctx, g->n, g->m, g->p, g->A, g->B, g->C, tol, &nr);
  if (rc && rc != DECO_ENOMEM) {
    char msg[512];
    snprintf(msg, sizeof msg, "%s", deco_ctx_message(b->ctx));
    return DECO_RAISE_AT(b->ctx, rc, node_loc(b, at), "minreal: %s", msg);
  }
  if (rc)
    return rc;
  g->n = nr;
  return DECO_OK;
}

static int eval_ss(builder *b, node *n, lss *out) {
  memset(out, 0, sizeof *out);
  int fn = (int)n->ival;
  if (fn == FN_DELAY)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                         "delay(...) is a transfer function factor: write it inside a tf "
                         "expression, e.g. series(G, delay(2))");
  callargs a;
  int rc = call_args(b, n, &a);
  if (rc)
    return rc;
  lss acc, x, r;
  if ((rc = operand(b, a.pos[0], &acc)))
    return rc;
  if (fn == FN_MINREAL) {
    if ((rc = ss_minreal(b, n, &acc, a.tol)))
      lss_clear(&acc);
    else
      *out = acc;
    return rc;
  }
  for (int i = 1; i < a.npos && !rc; i++) {
    if ((rc = operand(b, a.pos[i], &x)))
      break;
    if (fn == FN_SERIES)
      rc = ss_series(b, a.pos[i], &acc, &x, &r);
    else if (fn == FN_PARALLEL)
      rc = ss_parallel(b, a.pos[i], &acc, &x, &r);
    else
      rc = ss_feedback(b, n, &acc, &x, a.sign, &r);
    lss_clear(&x);
    if (!rc) {
      lss_clear(&acc);
      acc = r;
    }
  }
  if (rc)
    lss_clear(&acc);
  else
    *out = acc;
  return rc;
}

int eval_ss_call(builder *b, node *n, lss *out) {
  b->in_call++;
  int rc = eval_ss(b, n, out);
  b->in_call--;
  return rc;
}
