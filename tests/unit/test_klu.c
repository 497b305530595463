/* Unit tests of the sparse linear solver (src/integrate/linsolve_klu.c):
 * its solutions against dense LU's on the chain of bench/gen_chain.py and on
 * a random sparse matrix (rows with and without a diagonal entry, slots
 * refilled with another c), a singular I - c A, allocation failures, and
 * backward-euler runs on a 12 000-state chain of decoupled blocks through
 * deco_drive and the serial backend, in double and in single precision,
 * against the backward-Euler recursion of one 4-state block computed
 * densely by hand and against the 4-state run (which takes dense LU). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/core.h"
#include "decosim/dense.h"
#include "decosim/exec.h"
#include "decosim/integrate.h"
#include "decosim/model.h"
#include "decosim/signal.h"
#include "integrate/linsolve.h"
#include "testutil.h"

/* The last row of bench/gen_chain.py's block: -a0 -a1 -a2 -a3 of the
 * aircraft's D(s) = s^4 + 1.1338 s^3 + 62.7975 s^2 + 28.6585 s + 4.09291. */
static const double chain_last[4] = {-4.09291, -28.6585, -62.7975, -1.1338};

static void coo_put(deco_coo *m, int i, int j, double v) {
  m->row[m->nnz] = i;
  m->col[m->nnz] = j;
  m->val[m->nnz] = v;
  m->nnz++;
}

/* gen_chain.py's A for nb blocks, coupling eps (no coupling entries at all
 * when eps is 0, so that the blocks are decoupled in the pattern too). */
static void chain_A(deco_ctx *ctx, deco_coo *a, int nb, double eps) {
  int n = 4 * nb;
  memset(a, 0, sizeof *a);
  assert_int_equal(deco_coo_init(ctx, a, n, n, (size_t)15 * (size_t)nb), DECO_OK);
  for (int b = 0; b < nb; b++)
    for (int r = 0; r < 4; r++) {
      int i = 4 * b + r;
      if (b > 0 && eps != 0.0)
        coo_put(a, i, i - 4, eps);
      if (r < 3)
        coo_put(a, i, i + 1, 1.0);
      else
        for (int c = 0; c < 4; c++)
          coo_put(a, i, 4 * b + c, chain_last[c]);
      if (b < nb - 1 && eps != 0.0)
        coo_put(a, i, i + 4, eps);
    }
}

/* The chain with B = 1 into every block's last state and C reading the first
 * state of blocks 0, nb/2 and nb-1, as gen_chain.py writes it. */
static deco_system *chain_system(deco_ctx *ctx, int nb, double eps) {
  deco_coo a, b, c;
  chain_A(ctx, &a, nb, eps);
  memset(&b, 0, sizeof b);
  memset(&c, 0, sizeof c);
  assert_int_equal(deco_coo_init(ctx, &b, 4 * nb, 1, (size_t)nb), DECO_OK);
  for (int k = 0; k < nb; k++)
    coo_put(&b, 4 * k + 3, 0, 1.0);
  assert_int_equal(deco_coo_init(ctx, &c, 3, 4 * nb, 3), DECO_OK);
  coo_put(&c, 0, 0, 1.0);
  coo_put(&c, 1, 4 * (nb / 2), 1.0);
  coo_put(&c, 2, 4 * (nb - 1), 1.0);
  deco_system *sys = deco_system_from_coo(ctx, &a, &b, &c, NULL, NULL);
  deco_coo_clear(&a);
  deco_coo_clear(&b);
  deco_coo_clear(&c);
  assert_non_null(sys);
  return sys;
}

/* A reproducible uniform number in [-1, 1) (Knuth's MMIX LCG). */
static double uniform(unsigned long long *s) {
  *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
  return (double)(*s >> 11) / 4503599627370496.0 - 1.0;
}

/* Solve (I - c A) x = b with both solvers from the same b and compare:
 * max |x_klu - x_dense| <= 1e-12 max |x_dense|.  The KLU solver and its
 * slot are the caller's (already factored with c). */
static void agree_one(deco_ctx *ctx, const deco_csr *A, void *klu, int slot, double c,
                      unsigned long long seed) {
  int n = A->rows, nd = 0;
  void *dense = deco_linsolve_dense.alloc(ctx, A, &nd);
  assert_non_null(dense);
  assert_int_equal(deco_linsolve_dense.factor(ctx, dense, 0, c), DECO_OK);
  double *xk = malloc(sizeof(double) * (size_t)n), *xd = malloc(sizeof(double) * (size_t)n);
  assert_non_null(xk);
  assert_non_null(xd);
  for (int i = 0; i < n; i++)
    xk[i] = xd[i] = uniform(&seed);
  deco_linsolve_klu.solve(klu, slot, xk);
  deco_linsolve_dense.solve(dense, 0, xd);
  double dmax = 0.0, scale = 0.0;
  for (int i = 0; i < n; i++) {
    if (!(fabs(xk[i] - xd[i]) <= dmax))
      dmax = fabs(xk[i] - xd[i]);
    if (fabs(xd[i]) > scale)
      scale = fabs(xd[i]);
  }
  assert_true(scale > 0.0);
  assert_close(dmax, 0.0, 0.0, 1e-12 * scale);
  free(xk);
  free(xd);
  deco_linsolve_dense.free(dense);
}

/* The 500-state chain (125 blocks, coupling 0.05), at three step sizes. */
static void test_chain_agrees(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  deco_system *sys = chain_system(ctx, 125, 0.05);
  deco_csr A = deco_system_A(sys);
  int nslots = 0;
  void *klu = deco_linsolve_klu.alloc(ctx, &A, &nslots);
  assert_non_null(klu);
  assert_true(nslots >= 2);
  static const double cs[] = {1e-3, 0.1, 1.0};
  for (int k = 0; k < 3; k++) {
    int slot = k % nslots;
    assert_int_equal(deco_linsolve_klu.factor(ctx, klu, slot, cs[k]), DECO_OK);
    agree_one(ctx, &A, klu, slot, cs[k], 17u + (unsigned)k);
  }
  deco_linsolve_klu.free(klu);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* A random sparse A of 400 states, 5 off-diagonal entries a row in [-1, 1):
 * a third of the rows have the diagonal -10, a third none (the solver inserts
 * it), a third an explicit 0.  For c <= 0.15, I - c A is strictly diagonally
 * dominant (off-diagonal sums <= 0.75 < 1), so well conditioned.  Two slots
 * are filled, then the first is refilled with a third c. */
static void test_random_agrees(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  int n = 400;
  deco_coo a;
  memset(&a, 0, sizeof a);
  assert_int_equal(deco_coo_init(ctx, &a, n, n, (size_t)6 * (size_t)n), DECO_OK);
  unsigned long long seed = 2024;
  for (int i = 0; i < n; i++) {
    if (i % 3 == 0)
      coo_put(&a, i, i, -10.0);
    if (i % 3 == 2)
      coo_put(&a, i, i, 0.0);
    int cols[5], m = 0;
    while (m < 5) {
      int j = (int)((uniform(&seed) + 1.0) * 0.5 * n);
      int fresh = j != i && j >= 0 && j < n;
      for (int q = 0; q < m && fresh; q++)
        fresh = cols[q] != j;
      if (fresh)
        cols[m++] = j;
    }
    for (int q = 0; q < 5; q++)
      coo_put(&a, i, cols[q], uniform(&seed));
  }
  deco_system *sys = deco_system_from_coo(ctx, &a, NULL, NULL, NULL, NULL);
  deco_coo_clear(&a);
  assert_non_null(sys);
  deco_csr A = deco_system_A(sys);
  int nslots = 0;
  void *klu = deco_linsolve_klu.alloc(ctx, &A, &nslots);
  assert_non_null(klu);
  assert_true(nslots >= 2);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 0, 0.1), DECO_OK);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 1, 0.15), DECO_OK);
  agree_one(ctx, &A, klu, 0, 0.1, 5);
  agree_one(ctx, &A, klu, 1, 0.15, 6);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 0, 0.05), DECO_OK);
  agree_one(ctx, &A, klu, 0, 0.05, 7);
  agree_one(ctx, &A, klu, 1, 0.15, 8);
  deco_linsolve_klu.free(klu);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* A with the eigenvalue 2 = 1/c for c = 0.5: states 2 and 3 form the block
 * [1 1; 1 1] (eigenvalues 0 and 2), coupled one way to the stable states
 * around it, so I - c A is singular and both solvers say so.  The slot is
 * then refilled with a regular c, and agrees with dense LU. */
static void test_singular(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  int n = 6;
  deco_coo a;
  memset(&a, 0, sizeof a);
  assert_int_equal(deco_coo_init(ctx, &a, n, n, 16), DECO_OK);
  for (int i = 0; i < n; i++)
    if (i != 2 && i != 3)
      coo_put(&a, i, i, -1.0);
  coo_put(&a, 2, 2, 1.0);
  coo_put(&a, 2, 3, 1.0);
  coo_put(&a, 3, 2, 1.0);
  coo_put(&a, 3, 3, 1.0);
  coo_put(&a, 0, 2, 0.3); /* other states read the block; nothing feeds it */
  coo_put(&a, 4, 3, 0.2);
  coo_put(&a, 5, 0, 0.7);
  deco_system *sys = deco_system_from_coo(ctx, &a, NULL, NULL, NULL, NULL);
  deco_coo_clear(&a);
  assert_non_null(sys);
  deco_csr A = deco_system_A(sys);
  int nslots = 0;
  void *klu = deco_linsolve_klu.alloc(ctx, &A, &nslots);
  assert_non_null(klu);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 0, 0.5), DECO_ELAPACK);
  assert_string_equal(deco_ctx_message(ctx),
                      "klu factor: the 6-by-6 matrix is singular (a zero pivot at row 4)");
  int nd = 0;
  void *dense = deco_linsolve_dense.alloc(ctx, &A, &nd);
  assert_non_null(dense);
  assert_int_equal(deco_linsolve_dense.factor(ctx, dense, 0, 0.5), DECO_ELAPACK);
  deco_linsolve_dense.free(dense);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 0, 0.25), DECO_OK);
  agree_one(ctx, &A, klu, 0, 0.25, 9);
  deco_linsolve_klu.free(klu);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* Every allocation of alloc failing in turn: NULL and DECO_ENOMEM, nothing
 * leaked (the sanitizer build checks), then a solver that works. */
static void test_alloc_failures(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  deco_system *sys = chain_system(ctx, 4, 0.05);
  deco_csr A = deco_system_A(sys);
  void *klu = NULL;
  int n = 1, nslots = 0;
  for (; !klu && n < 100; n++) {
    deco_ctx_clear(ctx);
    deco_ctx_fail_after(ctx, n);
    klu = deco_linsolve_klu.alloc(ctx, &A, &nslots);
    deco_ctx_fail_after(ctx, 0);
    if (!klu)
      assert_int_equal(deco_ctx_status(ctx), DECO_ENOMEM);
  }
  assert_non_null(klu);
  assert_true(n > 3);
  assert_int_equal(deco_linsolve_klu.factor(ctx, klu, 0, 0.1), DECO_OK);
  agree_one(ctx, &A, klu, 0, 0.1, 11);
  deco_linsolve_klu.free(klu);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* ---- backward-euler through deco_drive ---- */

#define RUN_STEPS 64     /* t_end = 1, h = 1/64: binary fractions, no adjusted step */
#define RUN_PER_SAMPLE 8 /* dt_out = 1/8 */
#define RUN_SAMPLES (RUN_STEPS / RUN_PER_SAMPLE + 1)

/* The reference: x_{j+1} = (I - h A0)^{-1} (x_j + h e4 u), u = 1, x_0 = 0, for
 * the 4-state block A0, at every sample, by dense LU of the 4-by-4 matrix. */
static void block_recursion(double h, double ref[RUN_SAMPLES][4]) {
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  double m[16] = {0}, x[4] = {0};
  int ipiv[4];
  for (int i = 0; i < 4; i++)
    m[i + 4 * i] = 1.0;
  for (int i = 0; i < 3; i++)
    m[i + 4 * (i + 1)] = -h * 1.0;
  for (int c = 0; c < 4; c++)
    m[3 + 4 * c] = (c == 3 ? 1.0 : 0.0) - h * chain_last[c];
  assert_int_equal(deco_lu_factor(ctx, 4, m, ipiv), DECO_OK);
  memcpy(ref[0], x, sizeof x);
  for (int j = 1; j <= RUN_STEPS; j++) {
    x[3] += h;
    deco_lu_solve(4, m, ipiv, x, 1);
    if (j % RUN_PER_SAMPLE == 0)
      memcpy(ref[j / RUN_PER_SAMPLE], x, sizeof x);
  }
  deco_ctx_free(ctx);
}

typedef struct run_rec {
  size_t n, count;
  double x[RUN_SAMPLES][4];             /* block 0's states at each sample */
  const double (*ref)[4];               /* a reference for every block, or NULL */
  double maxdiff_blocks, maxerr, scale; /* over every block and sample */
} run_rec;

static int on_sample(void *user, const deco_sample *s) {
  run_rec *r = user;
  if (s->k >= RUN_SAMPLES || !s->x)
    return DECO_EINVAL;
  r->count++;
  memcpy(r->x[s->k], s->x, sizeof r->x[s->k]);
  for (size_t i = 0; i < r->n; i++) {
    double d = fabs(s->x[i] - s->x[i % 4]);
    if (!(d <= r->maxdiff_blocks))
      r->maxdiff_blocks = d;
    if (r->ref) {
      double e = fabs(s->x[i] - r->ref[s->k][i % 4]);
      if (!(e <= r->maxerr))
        r->maxerr = e;
      if (fabs(r->ref[s->k][i % 4]) > r->scale)
        r->scale = fabs(r->ref[s->k][i % 4]);
    }
  }
  return DECO_OK;
}

/* backward-euler on the chain of nb decoupled blocks, u a unit step. */
static void run_chain(int nb, int precision, run_rec *rec) {
  deco_ctx *ctx = deco_ctx_alloc();
  assert_non_null(ctx);
  deco_system *sys = chain_system(ctx, nb, 0.0);
  deco_env *env = deco_env_alloc(ctx, 1);
  assert_non_null(env);
  assert_int_equal(deco_env_set(ctx, env, 0, deco_signal_step(ctx, 1.0, 0.0)), DECO_OK);
  deco_backend *be = deco_backend_alloc(ctx, deco_backend_type_lookup("serial"), sys, NULL);
  assert_non_null(be);
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = 1.0;
  o.dt_out = 1.0 / RUN_PER_SAMPLE;
  o.h = 1.0 / RUN_STEPS;
  o.precision = precision;
  rec->n = deco_system_nstates(sys);
  deco_drive_stats st;
  int rc = deco_drive(ctx, deco_stepper_type_lookup("backward-euler"), sys, env,
                      deco_backend_rhs(be), &o, on_sample, rec, &st);
  if (rc != DECO_OK)
    print_error("%s\n", deco_ctx_message(ctx));
  assert_int_equal(rc, DECO_OK);
  assert_int_equal(rec->count, RUN_SAMPLES);
  assert_int_equal(st.steps, RUN_STEPS);
  deco_backend_free(be);
  deco_env_free(env);
  deco_system_free(sys);
  deco_ctx_free(ctx);
}

/* 3000 blocks, 12 000 states (KLU): every block equals the hand recursion and
 * the 4-state run (dense LU) to 1e-12 relative. */
static void test_backward_euler_chain(void **state) {
  (void)state;
  static double ref[RUN_SAMPLES][4];
  block_recursion(1.0 / RUN_STEPS, ref);
  static run_rec small, big;
  memset(&small, 0, sizeof small);
  small.ref = (const double(*)[4])ref;
  run_chain(1, DECO_PRECISION_DOUBLE, &small);
  assert_true(small.scale > 0.0);
  assert_close(small.maxerr, 0.0, 0.0, 1e-12 * small.scale);
  memset(&big, 0, sizeof big);
  big.ref = (const double(*)[4])small.x;
  run_chain(3000, DECO_PRECISION_DOUBLE, &big);
  assert_int_equal(big.n, 12000);
  assert_close(big.maxdiff_blocks, 0.0, 0.0, 1e-12 * big.scale);
  assert_close(big.maxerr, 0.0, 0.0, 1e-12 * big.scale);
  /* the hand recursion too, and the run moved well away from 0 */
  for (int k = 0; k < RUN_SAMPLES; k++)
    for (int r = 0; r < 4; r++)
      assert_close(big.x[k][r], ref[k][r], 1e-12, 1e-12 * big.scale);
  assert_true(big.scale > 1e-2);
}

/* The same in single precision: KLU solves in double, the rest of the step
 * is float; the states stay within float rounding of the double recursion. */
static void test_backward_euler_chain_single(void **state) {
  (void)state;
  static double ref[RUN_SAMPLES][4];
  block_recursion(1.0 / RUN_STEPS, ref);
  static run_rec rec;
  memset(&rec, 0, sizeof rec);
  rec.ref = (const double(*)[4])ref;
  run_chain(3000, DECO_PRECISION_SINGLE, &rec);
  assert_true(rec.scale > 1e-2);
  assert_close(rec.maxerr, 0.0, 0.0, 1e-5 * rec.scale);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_chain_agrees),
      cmocka_unit_test(test_random_agrees),
      cmocka_unit_test(test_singular),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_backward_euler_chain),
      cmocka_unit_test(test_backward_euler_chain_single),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
