/* decosim model: polynomials and rational functions in s, with exact
 * (uncancelled) rational arithmetic as MATLAB's tf does it.
 *
 * Plain value types: the caller owns every deco_poly / deco_ratfn it gets from
 * a function here and frees it with deco_poly_clear / deco_ratfn_clear.
 * Coefficients are ascending: c[0] + c[1] s + ... + c[deg] s^deg.  The zero
 * polynomial has deg 0 and c[0] = 0.  Results are trimmed of zero leading
 * coefficients except that deg >= 0 always.  Every operation checks the result
 * degree against DECO_POLY_MAX_DEGREE (DECO_ELIMIT) and every coefficient for
 * finiteness (DECO_EVALUE); it raises in ctx with the loc given, so the error
 * points at the operator or operand in the model file.
 *
 * Output arguments: a result is built in fresh storage and then stored in the
 * output, which is taken as uninitialised (it is not freed first, so clear a
 * value before reusing its variable).  The deco_poly functions accept an
 * output that is one of the operands; its old storage is then released.  On
 * failure the output is left empty ({0, NULL}, safe to clear), except that an
 * output which is also an operand keeps its old value.  Functions without a
 * loc raise at DECO_NOLOC.  None of them keep a pointer to their operands. */
#ifndef DECOSIM_POLY_H
#define DECOSIM_POLY_H

#include "decosim/core.h"

#ifdef __cplusplus
extern "C" {
#endif

#define DECO_POLY_MAX_DEGREE 1000

typedef struct deco_poly {
  int deg;
  double *c; /* deg + 1 coefficients, ascending; owned */
} deco_poly;

typedef struct deco_ratfn {
  deco_poly num;
  deco_poly den; /* never the zero polynomial */
} deco_ratfn;

int deco_poly_const(deco_ctx *ctx, deco_poly *p, double v);
int deco_poly_s(deco_ctx *ctx, deco_poly *p); /* p = s */
int deco_poly_copy(deco_ctx *ctx, deco_poly *dst, const deco_poly *src);
void deco_poly_clear(deco_poly *p);
int deco_poly_add(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a, const deco_poly *b);
int deco_poly_sub(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a, const deco_poly *b);
int deco_poly_mul(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a, const deco_poly *b);
int deco_poly_scale(deco_ctx *ctx, deco_loc loc, deco_poly *r, const deco_poly *a, double k);
int deco_poly_is_zero(const deco_poly *p);
/* Value at a real point (Horner). */
double deco_poly_eval(const deco_poly *p, double x);

int deco_ratfn_const(deco_ctx *ctx, deco_ratfn *r, double v);
int deco_ratfn_s(deco_ctx *ctx, deco_ratfn *r);
int deco_ratfn_copy(deco_ctx *ctx, deco_ratfn *dst, const deco_ratfn *src);
void deco_ratfn_clear(deco_ratfn *r);
/* r may not alias a or b.  Division by the zero rational function is a
 * DECO_EVALUE error ("division by zero").  When a denominator is a constant
 * the operation does not multiply denominators up (a/1 + b/1 = (a+b)/1). */
int deco_ratfn_add(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, const deco_ratfn *b);
int deco_ratfn_sub(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, const deco_ratfn *b);
int deco_ratfn_mul(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, const deco_ratfn *b);
int deco_ratfn_div(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, const deco_ratfn *b);
int deco_ratfn_neg(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a);
/* r = a^k, k in 0..DECO_POLY_MAX_DEGREE, by repeated squaring; the degree is
 * checked before anything is computed. */
int deco_ratfn_pow(deco_ctx *ctx, deco_loc loc, deco_ratfn *r, const deco_ratfn *a, int k);
/* True when both num and den have degree 0 (a constant); *v gets its value. */
int deco_ratfn_is_const(const deco_ratfn *r, double *v);

/* The controllable companion form of num/den (ascending coefficients;
 * den[n] != 0 and nd <= n, the caller's to check): A n-by-n column-major
 * with leading dimension lda (ones on the superdiagonal, -den[j]/den[n] in
 * the last row), B = e_n (n entries), C = num/den[n] - D den/den[n] (n
 * entries) and *D = num[n]/den[n] (0 when nd < n).  A, B and C must be
 * zeroed: only the nonzeros are written.  Does not allocate. */
void deco_companion_dense(const double *num, int nd, const double *den, int n, double *A,
                          int lda, double *B, double *C, double *D);

#ifdef __cplusplus
}
#endif
#endif
