/* The realisation of transfer functions (src/model/realize*.c): the cascade
 * of first- and second-order sections against the transfer function it
 * realises (frequency response, state count, block structure), the roots it
 * is built from, the choice of the companion form at low order, zpk roots as
 * given, the ill-conditioning warning, allocation failures, and the issue's
 * acceptance test: the 20th-order Butterworth filter (tf and zpk) and the
 * resonator chain of examples/ simulated with rk4 against independent
 * mpmath references (tests/data/realize_ref.py), with the companion form
 * failing the same bound. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <complex.h>
#include <float.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "decosim/experiment.h"
#include "decosim/lang.h"
#include "decosim/model.h"
#include "decosim/observe.h"
#include "model/model_impl.h"
#include "testutil.h"

typedef long double complex cld;

#define PI 3.14159265358979323846

/* ---- Helpers: transfer functions and frequency responses ---- */

/* re + j im (glibc's CMPLXL needs GCC builtins that clang lacks). */
static long double complex cmplx(long double re, long double im) {
  return re + im * (long double complex)I;
}

/* A normalised transfer function from ascending num (degree nd) and den
 * (degree dd), as deco_model_set_tf stores it; arrays owned by the test. */
typedef struct tfbuf {
  deco_tfcoef tf;
  double a[64], b[64];
  double num[64], den[64]; /* as given */
  int nd, dd;
} tfbuf;

static void make_tf(tfbuf *t, const double *num, int nd, const double *den, int dd) {
  double lead = den[dd];
  memcpy(t->num, num, (size_t)(nd + 1) * sizeof(double));
  memcpy(t->den, den, (size_t)(dd + 1) * sizeof(double));
  t->nd = nd;
  t->dd = dd;
  t->tf.n = dd;
  t->tf.a = t->a;
  t->tf.b = t->b;
  t->tf.d = nd == dd ? num[dd] / lead : 0.0;
  for (int i = 0; i < dd; i++) {
    t->a[i] = den[i] / lead;
    t->b[i] = (i <= nd ? num[i] / lead : 0.0) - t->tf.d * t->a[i];
  }
}

/* num(jw) / den(jw) of the coefficients as given, in long double. */
static cld tf_at(const tfbuf *t, double w) {
  cld s = cmplx(0.0L, w), num = 0.0L, den = 0.0L;
  for (int i = t->nd; i >= 0; i--)
    num = num * s + t->num[i];
  for (int i = t->dd; i >= 0; i--)
    den = den * s + t->den[i];
  return num / den;
}

/* Dense entry (i, j) of a CSR matrix. */
static double spm_at(const deco_spm *m, int i, int j) {
  for (size_t q = m->rowptr[i]; q < m->rowptr[i + 1]; q++)
    if (m->col[q] == j)
      return m->val[q];
  return 0.0;
}

/* C (jw I - A)^{-1} B + D of a one-input one-output lti, by Gaussian
 * elimination with partial pivoting in long double (n <= 64). */
static cld lti_at(const deco_lti *s, double w) {
  int n = s->n;
  static cld m[64][65];
  assert_true(n <= 64);
  for (int i = 0; i < n; i++) {
    for (int j = 0; j < n; j++)
      m[i][j] = (i == j ? cmplx(0.0L, w) : 0.0L) - spm_at(&s->A, i, j);
    m[i][n] = spm_at(&s->B, i, 0);
  }
  for (int k = 0; k < n; k++) {
    int p = k;
    for (int i = k + 1; i < n; i++)
      if (cabsl(m[i][k]) > cabsl(m[p][k]))
        p = i;
    for (int j = 0; j <= n; j++) {
      cld t = m[k][j];
      m[k][j] = m[p][j];
      m[p][j] = t;
    }
    for (int i = k + 1; i < n; i++) {
      cld f = m[i][k] / m[k][k];
      for (int j = k; j <= n; j++)
        m[i][j] -= f * m[k][j];
    }
  }
  cld y = spm_at(&s->D, 0, 0);
  for (int i = n - 1; i >= 0; i--) {
    cld v = m[i][n];
    for (int j = i + 1; j < n; j++)
      v -= m[i][j] * m[j][n];
    m[i][n] = v / m[i][i];
    y += spm_at(&s->C, 0, i) * m[i][n];
  }
  return y;
}

/* The largest relative difference |G_lti - G_tf| / |G_tf| over the
 * frequencies w[] times scale.  For a biproper G the difference is taken
 * relative to max(|G|, |d|), d = G(inf): the output equation y = C x + d u
 * carries d u at every frequency, so where |G| << |d| (a high-pass filter's
 * stopband) any state-space realisation, the companion form too, has an
 * error of a few ulps of |d|, not of |G|. */
static double freq_error(const deco_lti *s, const tfbuf *tf, double scale) {
  static const double w[] = {0.0, 0.1, 0.3, 0.7, 0.9, 1.0, 1.1, 1.5, 3.0, 10.0, 40.0};
  double worst = 0.0;
  for (size_t i = 0; i < sizeof w / sizeof w[0]; i++) {
    cld g = tf_at(tf, w[i] * scale), h = lti_at(s, w[i] * scale);
    if (!isfinite(cabsl(g)) || cabsl(g) == 0.0L) /* a pole or a zero at s = 0 */
      continue;
    double e = (double)(cabsl(h - g) / fmaxl(cabsl(g), fabs(tf->tf.d)));
    worst = e > worst ? e : worst;
  }
  return worst;
}

/* A is block lower-triangular with diagonal blocks of order 1 or 2: every
 * entry above the diagonal is on the first superdiagonal, and no two such
 * entries are adjacent (that would make a block of 3). */
static void assert_cascade_shape(const deco_spm *A) {
  int last_upper = -2;
  for (int i = 0; i < A->rows; i++)
    for (size_t q = A->rowptr[i]; q < A->rowptr[i + 1]; q++) {
      if (A->col[q] <= i)
        continue;
      assert_int_equal(A->col[q], i + 1);
      assert_true(last_upper < i - 1);
      last_upper = i;
    }
}

static double max_abs(const deco_spm *m) {
  double v = 0.0;
  for (size_t q = 0; q < m->rowptr[m->rows]; q++)
    v = fmax(v, fabs(m->val[q]));
  return v;
}

/* ascending c (degree deg) times (s - r), in place. */
static int times_root(double *c, int deg, double r) {
  c[deg + 1] = c[deg];
  for (int i = deg; i >= 1; i--)
    c[i] = c[i - 1] - r * c[i];
  c[0] = -r * c[0];
  return deg + 1;
}

/* ascending c (degree deg) times (s^2 + p s + q), in place. */
static int times_quad(double *c, int deg, double p, double q) {
  c[deg + 2] = 0.0;
  c[deg + 1] = 0.0;
  for (int i = deg + 2; i >= 0; i--) {
    double v = i >= 2 ? c[i - 2] : 0.0;
    if (i >= 1)
      v += p * c[i - 1];
    v += q * c[i];
    c[i] = v;
  }
  return deg + 2;
}

/* The Butterworth denominator of order n and cutoff wc, expanded in double. */
static int butter_den(int n, double wc, double *den) {
  int deg = 0;
  den[0] = 1.0;
  for (int k = 0; k < n / 2; k++) {
    double th = PI * (2.0 * k + n + 1) / (2.0 * n);
    deg = times_quad(den, deg, -2.0 * wc * cos(th), wc * wc);
  }
  if (n % 2)
    deg = times_root(den, deg, -wc);
  return deg;
}

/* Realises num/den with the cascade, checks states, shape and frequency
 * response (relative tol, frequencies times scale); no warning expected. */
static void check_cascade(const double *num, int nd, const double *den, int dd, double scale,
                          double tol) {
  deco_ctx *ctx = deco_ctx_alloc();
  tfbuf t;
  deco_lti s;
  make_tf(&t, num, nd, den, dd);
  assert_int_equal(deco_realize_cascade(ctx, &t.tf, NULL, &s), DECO_OK);
  assert_int_equal(s.n, dd);
  assert_cascade_shape(&s.A);
  double e = freq_error(&s, &t, scale);
  if (!(e <= tol))
    print_error("degree %d/%d: frequency response off by %.3g\n", nd, dd, e);
  assert_true(e <= tol);
  assert_int_equal(deco_ctx_nwarnings(ctx), 0);
  deco_lti_clear(&s);
  deco_ctx_free(ctx);
}

/* c = prod over m copies of (s - r) times c, m times; returns the degree. */
static int times_root_m(double *c, int deg, double r, int m) {
  for (int i = 0; i < m; i++)
    deg = times_root(c, deg, r);
  return deg;
}

/* ---- Roots ---- */

static double roots_eta(const double *c, int deg, deco_rootset *r) {
  deco_ctx *ctx = deco_ctx_alloc();
  double eta = -1.0;
  assert_int_equal(deco_realize_roots(ctx, c, deg, r, &eta), DECO_OK);
  assert_int_equal(r->deg, deg);
  deco_ctx_free(ctx);
  return eta;
}

/* Degree the representatives make (a pair twice). */
static int rootset_degree(const deco_rootset *r) {
  int d = 0;
  for (int i = 0; i < r->count; i++)
    d += r->im[i] > 0.0 ? 2 : 1;
  return d;
}

static void test_roots(void **state) {
  (void)state;
  deco_rootset r;
  double c[64];
  /* Butterworth, order 20, 1 Hz: ten pairs on the circle |p| = wc */
  int deg = butter_den(20, 2 * PI, c);
  double eta = roots_eta(c, deg, &r);
  assert_int_equal(r.count, 10);
  for (int i = 0; i < r.count; i++) {
    assert_true(r.im[i] > 0.0);
    /* The expansion's rounding moves them by up to 1e-8 (condition 1e9) */
    assert_close(hypot(r.re[i], r.im[i]), 2 * PI, 1e-7, 0);
  }
  print_message("butterworth 20 roots: backward error %.2e\n", eta);
  assert_true(eta < 1e-13);
  deco_rootset_clear(&r);
  /* Wilkinson's (s + 1)...(s + 20) in double: its roots are badly
   * conditioned, but the ones found reproduce its coefficients */
  deg = 0;
  c[0] = 1.0;
  for (int i = 1; i <= 20; i++)
    deg = times_root(c, deg, -i);
  eta = roots_eta(c, deg, &r);
  assert_int_equal(rootset_degree(&r), 20);
  print_message("wilkinson 20 roots: backward error %.2e\n", eta);
  assert_true(eta < 1e-13);
  deco_rootset_clear(&r);
  /* A 6-fold root: the cluster dgeev finds keeps the coefficients */
  c[0] = 1.0;
  deg = times_root_m(c, 0, -1.0, 6);
  eta = roots_eta(c, deg, &r);
  assert_int_equal(rootset_degree(&r), 6);
  for (int i = 0; i < r.count; i++)
    assert_close(hypot(r.re[i] + 1.0, r.im[i]), 0.0, 0, 1e-2);
  assert_true(eta < 1e-13);
  deco_rootset_clear(&r);
  /* Exact zero roots are deflated: s^3 (s + 2) */
  c[0] = 1.0;
  deg = times_root_m(c, 0, 0.0, 3);
  deg = times_root(c, deg, -2.0);
  eta = roots_eta(c, deg, &r);
  assert_int_equal(r.count, 4);
  for (int i = 0; i < 3; i++) {
    assert_close(r.re[i], 0.0, 0, 0);
    assert_close(r.im[i], 0.0, 0, 0);
  }
  assert_close(r.re[3], -2.0, 0, 0);
  assert_close(eta, 0.0, 0, 0);
  deco_rootset_clear(&r);
  /* Degree 1 and a pure imaginary pair: 2 s - 6; s^2 + 4 */
  eta = roots_eta((double[]){-6, 2}, 1, &r);
  assert_int_equal(r.count, 1);
  assert_close(r.re[0], 3.0, 0, 0);
  deco_rootset_clear(&r);
  eta = roots_eta((double[]){4, 0, 1}, 2, &r);
  assert_int_equal(r.count, 1);
  assert_close(r.re[0], 0.0, 0, 1e-15);
  assert_close(r.im[0], 2.0, 1e-15, 0);
  deco_rootset_clear(&r);
  /* Poles spread over 12 decades, each found to full relative accuracy */
  deg = 0;
  c[0] = 1.0;
  for (int i = -6; i <= 6; i++)
    deg = times_root(c, deg, -pow(10.0, i));
  eta = roots_eta(c, deg, &r);
  assert_int_equal(r.count, 13);
  for (int i = 0; i < r.count; i++) {
    double v = -r.re[i], e = round(log10(v));
    assert_close(v, pow(10.0, e), 1e-14, 0);
  }
  assert_true(eta < 1e-14);
  deco_rootset_clear(&r);
  /* The backward error of a wrong set is large */
  deco_ctx *ctx = deco_ctx_alloc();
  assert_int_equal(deco_rootset_alloc(ctx, &r, 2), DECO_OK);
  r.count = 2;
  r.re[0] = -1.0, r.im[0] = 0.0, r.re[1] = -2.1, r.im[1] = 0.0;
  assert_int_equal(deco_realize_backward_error(ctx, (double[]){2, 3, 1}, 2, &r, &eta), DECO_OK);
  assert_close(eta, 0.1 / 2.1, 1e-12, 0); /* s^2 + 3.1 s + 2.1: the constant worst */
  deco_rootset_clear(&r);
  deco_ctx_free(ctx);
}

/* ---- The cascade against its transfer function ---- */

static void test_cascade_family(void **state) {
  (void)state;
  double num[64], den[64];
  int nd, dd;
  /* Butterworth low-pass, order 20, 1 Hz */
  dd = butter_den(20, 2 * PI, den);
  num[0] = pow(2 * PI, 20);
  check_cascade(num, 0, den, dd, 2 * PI, 1e-12);
  /* Butterworth high-pass, order 10: s^10 / B(s), biproper, zeros at 0 */
  dd = butter_den(10, 1.0, den);
  memset(num, 0, sizeof num);
  num[10] = 1.0;
  check_cascade(num, 10, den, dd, 1.0, 1e-12);
  /* Notch chain: zeros just inside the poles' circle, biproper */
  num[0] = den[0] = 1.0;
  nd = dd = 0;
  for (int k = 1; k <= 3; k++) {
    nd = times_quad(num, nd, 0.002 * k, k * k);
    dd = times_quad(den, dd, 0.04 * k, k * k);
  }
  check_cascade(num, nd, den, dd, 1.0, 1e-12);
  /* Right-half-plane zeros, poles real and complex */
  num[0] = den[0] = 1.0;
  nd = times_root(num, 0, 1.0);
  nd = times_root(num, nd, 2.0);
  nd = times_quad(num, nd, -1.0, 4.0);
  dd = times_root_m(den, 0, -1.0, 2);
  dd = times_root(den, dd, -3.0);
  dd = times_quad(den, dd, 1.0, 9.0);
  dd = times_root(den, dd, -0.5);
  check_cascade(num, nd, den, dd, 1.0, 1e-12);
  /* Integrators: (s + 2) / (s^3 (s + 1)(s + 5)) */
  num[0] = 2.0, num[1] = 1.0;
  den[0] = 1.0;
  dd = times_root_m(den, 0, 0.0, 3);
  dd = times_root(den, dd, -1.0);
  dd = times_root(den, dd, -5.0);
  check_cascade(num, 1, den, dd, 1.0, 1e-12);
  /* A 6-fold pole: (s + 3) / (s + 1)^6 */
  num[0] = 3.0, num[1] = 1.0;
  den[0] = 1.0;
  dd = times_root_m(den, 0, -1.0, 6);
  check_cascade(num, 1, den, dd, 1.0, 1e-12);
  /* Complex zeros over real poles (sections of two real poles) */
  num[0] = den[0] = 1.0;
  nd = times_quad(num, 0, 2.0, 5.0);
  nd = times_quad(num, nd, 0.0, 4.0);
  dd = 0;
  for (int k = 1; k <= 5; k++)
    dd = times_root(den, dd, -k);
  check_cascade(num, nd, den, dd, 1.0, 1e-12);
  /* More zeros than poles of either kind can hold alone: 3 complex zero
   * pairs, 1 real zero; 1 complex pole pair, 5 real poles */
  num[0] = den[0] = 1.0;
  nd = times_quad(num, 0, 1.0, 2.0);
  nd = times_quad(num, nd, -0.5, 3.0);
  nd = times_quad(num, nd, 0.2, 7.0);
  nd = times_root(num, nd, -0.3);
  dd = times_quad(den, 0, 0.4, 1.0);
  for (int k = 1; k <= 5; k++)
    dd = times_root(den, dd, -0.7 * k);
  check_cascade(num, nd, den, dd, 1.0, 1e-12);
  /* Poles over six decades, a zero at 0 */
  num[0] = 0.0, num[1] = 1e3;
  den[0] = 1.0;
  dd = 0;
  for (int k = -3; k <= 3; k++)
    dd = times_root(den, dd, -pow(10.0, k));
  check_cascade(num, 1, den, dd, 1.0, 1e-12);
  /* Lightly damped resonators: the example's chain */
  den[0] = 1.0;
  dd = 0;
  for (int k = 0; k < 8; k++) {
    double w = 2 * PI * 0.5 * pow(1.5, k);
    dd = times_quad(den, dd, 0.04 * w, w * w);
  }
  num[0] = den[0];
  check_cascade(num, 0, den, dd, 2 * PI, 1e-12);
}

/* G = 0: the states stay (no cancellation), C and D are zero. */
static void test_zero_numerator(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  tfbuf t;
  deco_lti s;
  double den[8] = {1.0};
  int dd = times_root_m(den, 0, -1.0, 3);
  dd = times_quad(den, dd, 1.0, 4.0);
  make_tf(&t, (double[]){0.0}, 0, den, dd);
  assert_int_equal(deco_realize_block(ctx, &t.tf, NULL, &s), DECO_OK);
  assert_int_equal(s.n, 5);
  assert_int_equal((int)s.C.rowptr[1], 0);
  assert_int_equal((int)s.D.rowptr[1], 0);
  assert_close((double)cabsl(lti_at(&s, 0.7)), 0.0, 0, 0);
  deco_lti_clear(&s);
  deco_ctx_free(ctx);
}

/* ---- The choice of realisation ---- */

static void test_choice(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  tfbuf t;
  deco_lti s;
  /* (s + 1.5) / (s^2 + 3 s + 2): the companion form, as test_model.c pins */
  make_tf(&t, (double[]){1.5, 1}, 1, (double[]){2, 3, 1}, 2);
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  assert_close(spm_at(&s.A, 0, 1), 1.0, 0, 0);
  assert_close(spm_at(&s.A, 1, 0), -2.0, 0, 0);
  assert_close(spm_at(&s.A, 1, 1), -3.0, 0, 0);
  deco_lti_clear(&s);
  /* The aircraft's denominator: companion (||A||_1 = 63.8 <= 1024 * 1.42) */
  double air[] = {4.09291, 28.6585, 62.7975, 1.1338, 1};
  make_tf(&t, (double[]){126.6, 313.91, 5.6, 5}, 3, air, 4);
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  for (int j = 0; j < 4; j++)
    assert_close(spm_at(&s.A, 3, j), -air[j], 0, 0);
  deco_lti_clear(&s);
  /* Butterworth of order 4 at 1 kHz: a0 = wc^4 = 1.6e15, the guard fails and
   * the cascade's entries are of the size of the poles */
  double den[8], wc = 2 * PI * 1000;
  int dd = butter_den(4, wc, den);
  make_tf(&t, (double[]){pow(wc, 4)}, 0, den, dd);
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  assert_cascade_shape(&s.A);
  assert_true(max_abs(&s.A) < 4 * wc);
  assert_true(freq_error(&s, &t, wc) < 1e-12);
  deco_lti_clear(&s);
  /* A pole at 0 and order 5: the cascade */
  make_tf(&t, (double[]){1}, 0, (double[]){0, 1, 1}, 2);
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  assert_close(spm_at(&s.A, 0, 1), 0.0, 0, 0);
  assert_true(freq_error(&s, &t, 1.0) < 1e-12);
  deco_lti_clear(&s);
  den[0] = 1.0;
  dd = times_root_m(den, 0, -1.0, 5);
  make_tf(&t, (double[]){1}, 0, den, dd);
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  assert_cascade_shape(&s.A);
  assert_close(spm_at(&s.A, 4, 4), -1.0, 1e-2, 0);
  deco_lti_clear(&s);
  /* A constant has no states */
  make_tf(&t, (double[]){5}, 0, (double[]){2}, 0);
  assert_int_equal(deco_realize_cascade(ctx, &t.tf, NULL, &s), DECO_OK);
  assert_int_equal(s.n, 0);
  assert_close(spm_at(&s.D, 0, 0), 2.5, 0, 0);
  deco_lti_clear(&s);
  deco_ctx_free(ctx);
}

/* ---- zpk roots as given ---- */

/* k / prod (jw - p) (poles as written, both members of each pair). */
static cld zpk_at(const double *pre, const double *pim, int np, const double *zre,
                  const double *zim, int nz, double k, double w) {
  cld s = cmplx(0.0L, w), g = k;
  for (int i = 0; i < nz; i++)
    g *= s - cmplx(zre[i], zim[i]);
  for (int i = 0; i < np; i++)
    g /= s - cmplx(pre[i], pim[i]);
  return g;
}

static void test_zpk_given(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  enum { N = 20 };
  double pre[N], pim[N], wc = 2 * PI, k = pow(wc, N);
  for (int i = 0; i < N; i++) {
    double th = PI * (2.0 * i + N + 1) / (2.0 * N);
    pre[i] = wc * cos(th);
    pim[i] = wc * sin(th);
  }
  /* Zeros: a real one, a pair, and a pair within 2^-27 of the real axis
   * (taken as a double real zero) */
  double zre[] = {3.0, -1.0, -1.0, -2.0, -2.0}, zim[] = {0.0, 2.0, -2.0, 1e-12, -1e-12};
  double den[N + 1];
  int dd = butter_den(N, wc, den);
  tfbuf t;
  make_tf(&t, (double[]){k}, 0, den, dd); /* only n is used with given roots */
  deco_realize_info info = {"Z", {"z.deco", 4, 7}, 1, zre, zim, pre, pim, 5, N, k};
  deco_lti s;
  assert_int_equal(deco_realize_block(ctx, &t.tf, &info, &s), DECO_OK);
  assert_int_equal(s.n, N);
  assert_cascade_shape(&s.A);
  static const double ws[] = {0.0, 0.5, 1.0, 3.0, 6.0, 6.3, 7.0, 20.0, 100.0};
  for (size_t i = 0; i < sizeof ws / sizeof ws[0]; i++) {
    cld g = zpk_at(pre, pim, N, zre, zim, 5, k, ws[i]), h = lti_at(&s, ws[i]);
    assert_true(cabsl(h - g) <= 1e-12 * cabsl(g));
  }
  assert_int_equal(deco_ctx_nwarnings(ctx), 0);
  deco_lti_clear(&s);
  /* Degrees that do not match, and a pair without its lower member */
  info.np = N - 1;
  assert_int_equal(deco_realize_block(ctx, &t.tf, &info, &s), DECO_EINVAL);
  info.np = N;
  info.nz = 2;
  assert_int_equal(deco_realize_block(ctx, &t.tf, &info, &s), DECO_EINVAL);
  assert_non_null(strstr(deco_ctx_message(ctx), "zeros"));
  /* A gain that cannot be represented: 1e308 over two poles near 1e-300
   * leaves the last section a gain of 5e607 */
  double tre[] = {-2e-300, -1e-300}, tim[] = {0.0, 0.0};
  make_tf(&t, (double[]){1}, 0, (double[]){0, 3e-300, 1}, 2); /* only n is used */
  deco_realize_info big = {"Z", {"z.deco", 4, 7}, 1, NULL, NULL, tre, tim, 0, 2, 1e308};
  assert_int_equal(deco_realize_block(ctx, &t.tf, &big, &s), DECO_EVALUE);
  assert_string_equal(deco_ctx_message(ctx), "realisation of block Z overflows: a section's "
                                             "coefficient is not finite");
  deco_ctx_free(ctx);
}

/* ---- The ill-conditioning warning ---- */

static void test_warning(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  /* (s + 1e-6)^6 (s + 1e6)^6 in double: 6-fold clusters twelve decades
   * apart, whose roots reproduce the coefficients only to about 1e-9 */
  double den[16] = {1.0};
  int dd = times_root_m(den, 0, -1e-6, 6);
  dd = times_root_m(den, dd, -1e6, 6);
  tfbuf t;
  make_tf(&t, (double[]){1}, 0, den, dd);
  deco_realize_info info = {"W", {"w.deco", 7, 9}, 0, NULL, NULL, NULL, NULL, 0, 0, 0.0};
  deco_lti s;
  assert_int_equal(deco_realize_block(ctx, &t.tf, &info, &s), DECO_OK);
  assert_int_equal(s.n, 12);
  deco_lti_clear(&s);
  assert_int_equal(deco_ctx_nwarnings(ctx), 1);
  const char *msg = deco_ctx_warning_message(ctx, 0);
  print_message("%s\n", msg);
  const char *head = "realisation of block W is ill-conditioned (the roots of its denominator "
                     "reproduce the coefficients only to ";
  assert_int_equal(strncmp(msg, head, strlen(head)), 0);
  const char *tail = " relative): expect reduced accuracy";
  assert_string_equal(msg + strlen(msg) - strlen(tail), tail);
  assert_string_equal(deco_ctx_warning_loc(ctx, 0).file, "w.deco");
  assert_int_equal(deco_ctx_warning_loc(ctx, 0).line, 7);
  assert_int_equal(deco_ctx_warning_loc(ctx, 0).col, 9);
  /* Without a name */
  assert_int_equal(deco_realize_tf(ctx, &t.tf, &s), DECO_OK);
  deco_lti_clear(&s);
  assert_int_equal(deco_ctx_nwarnings(ctx), 2);
  assert_int_equal(strncmp(deco_ctx_warning_message(ctx, 1),
                           "realisation of a transfer function is ill-conditioned", 50),
                   0);
  assert_int_equal(deco_ctx_warning_loc(ctx, 1).line, 0);
  deco_ctx_free(ctx);
}

/* ---- Allocation failures ---- */

static int realize_scenario(deco_ctx *ctx) {
  double num[24] = {1.0}, den[24];
  int dd = butter_den(20, 1.0, den), nd = times_quad(num, 0, 0.1, 4.0);
  nd = times_root(num, nd, -3.0);
  tfbuf t;
  deco_lti s;
  make_tf(&t, num, nd, den, dd);
  int st = deco_realize_block(ctx, &t.tf, NULL, &s);
  if (st)
    return st;
  deco_lti_clear(&s);
  double pre[] = {-1, -2, -2}, pim[] = {0, 1, -1};
  make_tf(&t, (double[]){1}, 0, (double[]){5, 9, 5, 1}, 3);
  deco_realize_info info = {"Z", DECO_NOLOC, 1, NULL, NULL, pre, pim, 0, 3, 2.0};
  if ((st = deco_realize_cascade(ctx, &t.tf, &info, &s)))
    return st;
  deco_lti_clear(&s);
  return DECO_OK;
}

static void test_alloc_failures(void **state) {
  (void)state;
  int n;
  for (n = 1; n < 1000; n++) {
    deco_ctx *ctx = deco_ctx_alloc();
    deco_ctx_fail_after(ctx, n);
    int st = realize_scenario(ctx);
    deco_ctx_free(ctx);
    if (st == DECO_OK)
      break;
    assert_int_equal(st, DECO_ENOMEM);
  }
  print_message("realisation succeeds from allocation %d on\n", n);
  assert_true(n > 5 && n < 1000);
}

/* ---- Acceptance: the examples against their mpmath references ---- */

/* The bound on max_rel_error (DESIGN section 4: the largest error
 * over the samples divided by the output's largest |y_exact|). */
#define BOUND 1e-8

typedef struct table {
  int rows, cols; /* column 0 is t */
  double *v;      /* v[r * cols + c] */
} table;

/* Numbers of a text file, one row a line: lines starting with '#' and the
 * first skip_lines lines are left out; cells separated by sep or blanks. */
static void read_table(const char *path, int skip_lines, char sep, table *t) {
  FILE *fp = fopen(path, "r");
  assert_non_null(fp);
  static char line[4096];
  double row[16];
  size_t cap = 1024;
  t->v = malloc(cap * sizeof(double));
  t->rows = t->cols = 0;
  for (int ln = 0; fgets(line, sizeof line, fp); ln++) {
    if (ln < skip_lines || line[0] == '#')
      continue;
    int c = 0;
    for (char *p = line; *p && *p != '\n' && c < 16;) {
      char *end;
      row[c++] = strtod(p, &end);
      assert_true(end != p);
      for (p = end; *p == sep || *p == ' ';)
        p++;
    }
    if (t->rows == 0)
      t->cols = c;
    assert_int_equal(c, t->cols);
    if ((size_t)(t->rows + 1) * (size_t)c > cap) {
      cap *= 2;
      t->v = realloc(t->v, cap * sizeof(double));
      assert_non_null(t->v);
    }
    memcpy(t->v + (size_t)t->rows * (size_t)c, row, (size_t)c * sizeof(double));
    t->rows++;
  }
  fclose(fp);
}

/* The largest |got - ref| over the largest |ref| in column c, ref's row r
 * against got's row r * stride, the times checked to agree. */
static double worst_rel(const table *got, const table *ref, int c, int stride) {
  assert_int_equal((got->rows - 1) / stride + 1, ref->rows);
  double err = 0.0, scale = 0.0;
  for (int r = 0; r < ref->rows; r++) {
    const double *g = got->v + (size_t)r * (size_t)stride * (size_t)got->cols;
    assert_close(g[0], ref->v[r * ref->cols], 0, 1e-12);
    err = fmax(err, fabs(g[c] - ref->v[r * ref->cols + c]));
    scale = fmax(scale, fabs(ref->v[r * ref->cols + c]));
  }
  return err / scale;
}

typedef struct example {
  deco_model *model;
  deco_env *env;
  deco_settings settings;
  deco_system *sys;
  table ref;
} example;

/* examples/NAME.deco, loaded and assembled; the reference from ref_path
 * (NULL: tests/data/realize_NAME.ref), skipping ref_skip lines. */
static void load_example(deco_ctx *ctx, const char *name, example *ex, const char *ref_path,
                         int ref_skip, char ref_sep) {
  char path[512];
  snprintf(path, sizeof path, "%s/examples/%s.deco", DECO_SOURCE_DIR, name);
  FILE *fp = fopen(path, "rb");
  assert_non_null(fp);
  static char buf[1 << 16];
  size_t len = fread(buf, 1, sizeof buf, fp);
  fclose(fp);
  int st = deco_lang_load(ctx, path, buf, len, DECO_SOURCE_DIR "/examples", &ex->model, &ex->env,
                          &ex->settings);
  if (st)
    print_error("%s\n", deco_ctx_message(ctx));
  assert_int_equal(st, DECO_OK);
  ex->sys = deco_system_assemble(ctx, ex->model);
  assert_non_null(ex->sys);
  snprintf(path, sizeof path, "%s/realize_%s.ref", DECO_TEST_DATA, name);
  read_table(ref_path ? ref_path : path, ref_skip, ref_sep, &ex->ref);
}

static void free_example(example *ex) {
  deco_system_free(ex->sys);
  deco_env_free(ex->env);
  deco_model_free(ex->model);
  free(ex->ref.v);
}

/* The same model with every tf/zpk block in the companion form (cascade
 * 0) or the cascade (1), one output per block in block order and each block
 * fed by the input it names (as the examples are written). */
static deco_system *form_system(deco_ctx *ctx, const deco_model *m, int cascade) {
  int nb = m->nblocks, n = 0;
  deco_lti s[4];
  assert_true(nb <= 4);
  for (int b = 0; b < nb; b++) {
    const deco_tfcoef *tf = &m->blocks[b].tf;
    int st = cascade ? deco_realize_cascade(ctx, tf, NULL, &s[b])
                     : deco_realize_companion(ctx, tf, &s[b]);
    assert_int_equal(st, DECO_OK);
    assert_int_equal(m->blocks[b].in[0].kind, DECO_SIG_INPUT);
    n += s[b].n;
  }
  deco_coo A, B, C;
  assert_int_equal(deco_coo_init(ctx, &A, n, n, (size_t)(n * n)), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &B, n, m->ninputs, (size_t)n), DECO_OK);
  assert_int_equal(deco_coo_init(ctx, &C, nb, n, (size_t)n), DECO_OK);
  for (int b = 0, o = 0; b < nb; o += s[b++].n) {
    for (int i = 0; i < s[b].n; i++) {
      for (size_t q = s[b].A.rowptr[i]; q < s[b].A.rowptr[i + 1]; q++) {
        A.row[A.nnz] = o + i, A.col[A.nnz] = o + s[b].A.col[q], A.val[A.nnz++] = s[b].A.val[q];
      }
      for (size_t q = s[b].B.rowptr[i]; q < s[b].B.rowptr[i + 1]; q++) {
        B.row[B.nnz] = o + i, B.col[B.nnz] = m->blocks[b].in[0].index;
        B.val[B.nnz++] = s[b].B.val[q];
      }
    }
    for (size_t q = 0; q < s[b].C.rowptr[1]; q++) {
      C.row[C.nnz] = b, C.col[C.nnz] = o + s[b].C.col[q], C.val[C.nnz++] = s[b].C.val[q];
    }
    assert_int_equal((int)s[b].D.rowptr[1], 0); /* strictly proper */
  }
  deco_system *sys = deco_system_from_coo(ctx, &A, &B, &C, NULL, NULL);
  assert_non_null(sys);
  deco_coo_clear(&A);
  deco_coo_clear(&B);
  deco_coo_clear(&C);
  for (int b = 0; b < nb; b++)
    deco_lti_clear(&s[b]);
  return sys;
}

/* Runs sys with the example's settings and method into dir/out.csv; returns
 * the worst error against the reference (every stride-th sample) over the
 * outputs, and in *reported the worst max_rel_error decosim itself reports
 * (NaN: none). */
static double run_case(deco_ctx *ctx, const deco_system *sys, example *ex, const char *method,
                       const char *dir, int stride, double *reported) {
  char csv[512];
  snprintf(csv, sizeof csv, "%s/out.csv", dir);
  deco_settings set = ex->settings;
  snprintf(set.method, sizeof set.method, "%s", method);
  assert_int_equal(deco_settings_resolve(ctx, &set), DECO_OK);
  deco_sink *sink = deco_sink_csv_alloc(ctx, csv);
  assert_non_null(sink);
  deco_result *res = deco_experiment_run(ctx, sys, ex->env, &set, &sink, 1);
  if (!res)
    print_error("%s\n", deco_ctx_message(ctx));
  assert_non_null(res);
  *reported = NAN;
  for (int i = 0; i < deco_result_noutputs(res); i++) {
    double e = deco_result_max_rel_error(res, i);
    if (!isnan(e))
      *reported = isnan(*reported) ? e : fmax(*reported, e);
  }
  deco_result_free(res);
  deco_sink_free(sink);
  table got;
  read_table(csv, 1, ',', &got);
  assert_int_equal(got.cols, ex->ref.cols);
  double worst = 0.0;
  for (int c = 1; c < got.cols; c++)
    worst = fmax(worst, worst_rel(&got, &ex->ref, c, stride));
  free(got.v);
  unlink(csv);
  return worst;
}

/* The acceptance test of one example: the cascade meets the bound with rk4
 * (decosim's CSV against the mpmath reference, and decosim's own
 * max_rel_error) and with the exact method; the companion form of the same
 * coefficients fails it. */
static void acceptance(const char *name) {
  deco_ctx *ctx = deco_ctx_alloc();
  char dir[] = "/tmp/deco_realize_XXXXXX";
  assert_non_null(mkdtemp(dir));
  example ex;
  load_example(ctx, name, &ex, NULL, 0, ' ');
  for (int b = 0; b < deco_model_nblocks(ex.model); b++)
    assert_int_equal(deco_model_block_nstates(ex.model, b), ex.model->blocks[b].tf.n);
  assert_int_equal(deco_ctx_nwarnings(ctx), 0);
  double rep, rk4 = run_case(ctx, ex.sys, &ex, "rk4", dir, 1, &rep);
  double ex_run = run_case(ctx, ex.sys, &ex, "exact", dir, 1, &(double){0});
  print_message("%s, cascade:   rk4 %.2e against the reference (reported max_rel_error "
                "%.2e), exact method %.2e\n",
                name, rk4, rep, ex_run);
  assert_true(rk4 <= BOUND);
  assert_true(rep <= BOUND);
  assert_true(ex_run <= BOUND);
  /* The companion form of the same coefficients: its rk4 steps are as good
   * (explicit steppers do not mind the scaling), but the matrix exponential
   * of its badly scaled matrix misses, so `--method exact` and the exact
   * reference behind every max_rel_error fail the bound. */
  deco_system *comp = form_system(ctx, ex.model, 0);
  double crep, crk4 = run_case(ctx, comp, &ex, "rk4", dir, 1, &crep);
  double cex = run_case(ctx, comp, &ex, "exact", dir, 1, &(double){0});
  print_message("%s, companion: rk4 %.2e against the reference (reported max_rel_error "
                "%.2e), exact method %.2e\n",
                name, crk4, crep, cex);
  assert_true(crk4 <= BOUND);
  assert_true(crep > BOUND);
  assert_true(cex > BOUND);
  deco_system_free(comp);
  free_example(&ex);
  rmdir(dir);
  deco_ctx_free(ctx);
}

static void test_acceptance_butterworth20(void **state) {
  (void)state;
  acceptance("butterworth20");
}

static void test_acceptance_resonators(void **state) {
  (void)state;
  acceptance("resonators");
}

/* Where the companion form is kept: the aircraft (order 4, ||A||_1 = 63.8)
 * gives the same accuracy in both forms against tests/data/
 * num_aircraft_ref.csv (mpmath; every 10th sample): the exact method to
 * 1e-12 of the peak, rk4 to its truncation error (5.8e-11, golden TOL). */
static void test_aircraft_both_forms(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  char dir[] = "/tmp/deco_realize_XXXXXX";
  assert_non_null(mkdtemp(dir));
  example ex;
  load_example(ctx, "aircraft", &ex, DECO_TEST_DATA "/num_aircraft_ref.csv", 1, ',');
  double err[2][2], rep;
  for (int form = 0; form < 2; form++) {
    deco_system *sys = form_system(ctx, ex.model, form);
    err[form][0] = run_case(ctx, sys, &ex, "rk4", dir, 10, &rep);
    err[form][1] = run_case(ctx, sys, &ex, "exact", dir, 10, &rep);
    deco_system_free(sys);
    print_message("aircraft, %s: rk4 %.2e, exact method %.2e\n", form ? "cascade  " : "companion",
                  err[form][0], err[form][1]);
    assert_true(err[form][0] < 1e-10);
    assert_true(err[form][1] < 1e-12);
  }
  assert_close(err[1][0], err[0][0], 0.01, 0); /* rk4: the same truncation error */
  free_example(&ex);
  rmdir(dir);
  deco_ctx_free(ctx);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_roots),
      cmocka_unit_test(test_cascade_family),
      cmocka_unit_test(test_zero_numerator),
      cmocka_unit_test(test_choice),
      cmocka_unit_test(test_zpk_given),
      cmocka_unit_test(test_warning),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_acceptance_butterworth20),
      cmocka_unit_test(test_acceptance_resonators),
      cmocka_unit_test(test_aircraft_both_forms),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
