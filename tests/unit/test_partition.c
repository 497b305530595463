/* The partition stage (src/partition/) and the state renumbering it needs
 * (src/model/permute.c).  References are independent of the code under
 * test: the aircraft's and a feedback ring's subsystems and couplings by
 * hand; couplings of a METIS split counted again from A with a dense table;
 * the placement against a brute-force search over every contiguous split;
 * the permuted system entry by entry against the original under the order,
 * and its products against the original's, bit for bit (integer data, whose
 * sums are exact in any order; and real data summed in the new column
 * order).  Also errors, and every allocation failing. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "decosim/core.h"
#include "decosim/lang.h"
#include "decosim/model.h"
#include "decosim/partition.h"
#include "testutil.h"

/* ---- Models ---- */

typedef struct loaded {
  deco_ctx *ctx;
  deco_model *m;
  deco_env *env;
  deco_settings set;
  deco_system *sys;
} loaded;

/* Parse, build and assemble text, files relative to dir (may be NULL). */
static loaded load_in(const char *text, const char *dir) {
  loaded l;
  memset(&l, 0, sizeof l);
  l.ctx = deco_ctx_alloc();
  int rc = deco_lang_load(l.ctx, "t.deco", text, strlen(text), dir, &l.m, &l.env, &l.set);
  if (rc)
    print_error("%s\n", deco_ctx_message(l.ctx));
  assert_int_equal(rc, DECO_OK);
  l.sys = deco_system_assemble(l.ctx, l.m);
  if (!l.sys)
    print_error("%s\n", deco_ctx_message(l.ctx));
  assert_non_null(l.sys);
  return l;
}

static void done(loaded *l) {
  deco_system_free(l->sys);
  deco_env_free(l->env);
  deco_model_free(l->m);
  deco_ctx_free(l->ctx);
}

static char *read_text(const char *path) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  static char buf[1 << 16];
  size_t n = fread(buf, 1, sizeof buf - 1, f);
  fclose(f);
  buf[n] = '\0';
  return buf;
}

/* Eight blocks in a ring closed through a sum (g2 second order with a
 * numerator of two terms, so that g2 -> g3 has two entries), and h fed
 * by g4 outside the ring. */
static const char *const RING = "input r = step(1)\n"
                                "block e  = sum(r - g8)\n"
                                "block g1 = tf(1 / (s + 1), in = e)\n"
                                "block g2 = tf((s + 3) / (s^2 + 3 s + 2), in = g1)\n"
                                "block g3 = tf(1 / (s + 3), in = g2)\n"
                                "block g4 = tf(1 / (s + 4), in = g3)\n"
                                "block g5 = tf(1 / (s + 5), in = g4)\n"
                                "block g6 = tf(1 / (s + 6), in = g5)\n"
                                "block g7 = tf(1 / (s + 7), in = g6)\n"
                                "block g8 = tf(1 / (s + 8), in = g7)\n"
                                "block h  = tf(1 / (s + 1), in = g4)\n"
                                "output y = g8\n";

/* ---- Checks shared by the cases ---- */

/* Subsystems tile the permuted states in order, workers tile the
 * subsystems contiguously, every worker has one, and the loads add up. */
static void assert_consistent(const deco_partition *p) {
  int ns = deco_partition_nsub(p), nw = deco_partition_workers(p);
  size_t next = 0;
  for (int i = 0; i < ns; i++) {
    assert_int_equal(deco_partition_sub_first(p, i), next);
    assert_true(deco_partition_sub_count(p, i) > 0);
    assert_int_equal(deco_partition_sub_load(p, i),
                     deco_partition_sub_nnz(p, i) + deco_partition_sub_count(p, i));
    next += deco_partition_sub_count(p, i);
  }
  assert_int_equal(next, deco_partition_nstates(p));
  int sub = 0;
  size_t state = 0;
  for (int w = 0; w < nw; w++) {
    assert_int_equal(deco_partition_worker_sub_first(p, w), sub);
    assert_true(deco_partition_worker_nsub(p, w) >= 1);
    assert_int_equal(deco_partition_worker_first(p, w), state);
    for (int i = sub; i < sub + deco_partition_worker_nsub(p, w); i++)
      assert_int_equal(deco_partition_sub_worker(p, i), w);
    sub += deco_partition_worker_nsub(p, w);
    state += deco_partition_worker_count(p, w);
  }
  assert_int_equal(sub, ns);
  assert_int_equal(state, deco_partition_nstates(p));
  for (int k = 1; k < deco_partition_ncouplings(p); k++) {
    int t0 = deco_partition_coupling_to(p, k - 1), t1 = deco_partition_coupling_to(p, k);
    assert_true(t0 < t1 || (t0 == t1 && deco_partition_coupling_from(p, k - 1) <
                                            deco_partition_coupling_from(p, k)));
  }
}

/* The couplings counted again from A: a dense table of entries per (to,
 * from), from each original state's subsystem. */
static void assert_couplings_recounted(const deco_partition *p, const deco_system *sys) {
  size_t n = deco_system_nstates(sys);
  int ns = deco_partition_nsub(p);
  const size_t *perm = deco_partition_perm(p);
  int *sub_of = calloc(n, sizeof(int));
  size_t *table = calloc((size_t)ns * (size_t)ns, sizeof(size_t));
  for (int i = 0; i < ns; i++)
    for (size_t j = deco_partition_sub_first(p, i);
         j < deco_partition_sub_first(p, i) + deco_partition_sub_count(p, i); j++)
      sub_of[perm ? perm[j] : j] = i;
  deco_csr A = deco_system_A(sys);
  for (int r = 0; r < A.rows; r++)
    for (size_t q = A.rowptr[r]; q < A.rowptr[r + 1]; q++)
      table[(size_t)sub_of[r] * (size_t)ns + (size_t)sub_of[A.col[q]]]++;
  int k = 0;
  for (int to = 0; to < ns; to++)
    for (int from = 0; from < ns; from++) {
      size_t e = table[(size_t)to * (size_t)ns + (size_t)from];
      if (from == to || e == 0)
        continue;
      assert_true(k < deco_partition_ncouplings(p));
      assert_int_equal(deco_partition_coupling_to(p, k), to);
      assert_int_equal(deco_partition_coupling_from(p, k), from);
      assert_int_equal(deco_partition_coupling_entries(p, k), e);
      k++;
    }
  assert_int_equal(k, deco_partition_ncouplings(p));
  free(sub_of);
  free(table);
}

/* The permuted system against the original under perm: every entry of A
 * (rows and columns), B (rows), C (columns), D, x0, the names; the groups
 * are the subsystems. */
static void assert_permuted(const deco_system *t, const deco_system *s, const deco_partition *p) {
  size_t n = deco_system_nstates(s);
  const size_t *perm = deco_partition_perm(p);
  assert_int_equal(deco_system_nstates(t), n);
  deco_csr A = deco_system_A(s), At = deco_system_A(t);
  assert_int_equal(At.rowptr[n], A.rowptr[n]);
  for (size_t i = 0; i < n; i++) {
    size_t r = perm ? perm[i] : i;
    assert_int_equal(At.rowptr[i + 1] - At.rowptr[i], A.rowptr[r + 1] - A.rowptr[r]);
    for (size_t q = At.rowptr[i]; q < At.rowptr[i + 1]; q++) {
      if (q > At.rowptr[i])
        assert_true(At.col[q - 1] < At.col[q]);
      size_t c = perm ? perm[At.col[q]] : (size_t)At.col[q];
      size_t a = A.rowptr[r];
      while (a < A.rowptr[r + 1] && (size_t)A.col[a] != c)
        a++;
      assert_true(a < A.rowptr[r + 1]);
      assert_memory_equal(&At.val[q], &A.val[a], sizeof(double));
    }
  }
  deco_csr B = deco_system_B(s), Bt = deco_system_B(t);
  for (size_t i = 0; i < n; i++) {
    size_t r = perm ? perm[i] : i, len = B.rowptr[r + 1] - B.rowptr[r];
    assert_int_equal(Bt.rowptr[i + 1] - Bt.rowptr[i], len);
    assert_memory_equal(&Bt.col[Bt.rowptr[i]], &B.col[B.rowptr[r]], len * sizeof(int));
    assert_memory_equal(&Bt.val[Bt.rowptr[i]], &B.val[B.rowptr[r]], len * sizeof(double));
  }
  deco_csr C = deco_system_C(s), Ct = deco_system_C(t);
  assert_int_equal(Ct.rows, C.rows);
  for (int o = 0; o < C.rows; o++) {
    assert_int_equal(Ct.rowptr[o + 1] - Ct.rowptr[o], C.rowptr[o + 1] - C.rowptr[o]);
    for (size_t q = Ct.rowptr[o]; q < Ct.rowptr[o + 1]; q++) {
      size_t c = perm ? perm[Ct.col[q]] : (size_t)Ct.col[q];
      size_t a = C.rowptr[o];
      while (a < C.rowptr[o + 1] && (size_t)C.col[a] != c)
        a++;
      assert_true(a < C.rowptr[o + 1]);
      assert_memory_equal(&Ct.val[q], &C.val[a], sizeof(double));
    }
  }
  deco_csr D = deco_system_D(s), Dt = deco_system_D(t);
  assert_int_equal(Dt.rowptr[Dt.rows], D.rowptr[D.rows]);
  assert_memory_equal(Dt.val, D.val, D.rowptr[D.rows] * sizeof(double));
  for (size_t i = 0; i < n; i++)
    assert_memory_equal(&deco_system_x0(t)[i], &deco_system_x0(s)[perm ? perm[i] : i],
                        sizeof(double));
  assert_int_equal(deco_system_ninputs(t), deco_system_ninputs(s));
  assert_int_equal(deco_system_noutputs(t), deco_system_noutputs(s));
  for (int o = 0; o < deco_system_noutputs(s); o++) {
    assert_string_equal(deco_system_output_name(t, o), deco_system_output_name(s, o));
    assert_string_equal(deco_system_output_unit(t, o), deco_system_output_unit(s, o));
  }
  for (int u = 0; u < deco_system_ninputs(s); u++)
    assert_string_equal(deco_system_input_name(t, u), deco_system_input_name(s, u));
  assert_int_equal(deco_system_ngroups(t), deco_partition_nsub(p));
  for (int g = 0; g < deco_partition_nsub(p); g++) {
    assert_int_equal(deco_system_group_first(t, g), deco_partition_sub_first(p, g));
    assert_int_equal(deco_system_group_count(t, g), deco_partition_sub_count(p, g));
    assert_string_equal(deco_system_group_name(t, g), deco_partition_sub_name(p, g));
    assert_int_equal(deco_system_group_parts(t, g), 0);
  }
}

/* y = A x, each row in its column order. */
static void product(deco_csr A, const double *x, double *y) {
  for (int r = 0; r < A.rows; r++) {
    double s = 0.0;
    for (size_t q = A.rowptr[r]; q < A.rowptr[r + 1]; q++)
      s += A.val[q] * x[A.col[q]];
    y[r] = s;
  }
}

/* ---- The aircraft and a feedback ring ---- */

static void test_aircraft(void **state) {
  (void)state;
  loaded l = load_in(read_text(DECO_SOURCE_DIR "/examples/aircraft.deco"), NULL);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 1);
  assert_non_null(p);
  assert_consistent(p);
  static const char *const names[] = {"A11", "A12", "A21", "A22"};
  assert_int_equal(deco_partition_nsub(p), 4);
  assert_null(deco_partition_perm(p));
  assert_int_equal(deco_partition_ncouplings(p), 0);
  assert_int_equal(deco_partition_ncomponents(p), 4);
  for (int i = 0; i < 4; i++) {
    assert_string_equal(deco_partition_sub_name(p, i), names[i]);
    assert_int_equal(deco_partition_sub_count(p, i), 4);
    assert_int_equal(deco_partition_sub_block_group(p, i), i);
    assert_int_equal(deco_partition_sub_part(p, i), 0);
    assert_true(deco_partition_sub_independent(p, i));
    assert_int_equal(deco_partition_sub_coupling(p, i), DECO_SUB_INDEPENDENT);
    assert_int_equal(deco_partition_component_size(p, deco_partition_sub_component(p, i)), 1);
  }
  deco_system *t = deco_partition_system(l.ctx, p, l.sys);
  assert_non_null(t);
  assert_permuted(t, l.sys, p);
  deco_system_free(t);
  deco_partition_free(p);
  /* Four workers: one subsystem each. */
  p = deco_partition_build(l.ctx, l.sys, 4);
  assert_non_null(p);
  assert_consistent(p);
  for (int i = 0; i < 4; i++)
    assert_int_equal(deco_partition_sub_worker(p, i), i);
  deco_partition_free(p);
  /* Five: refused, naming both numbers. */
  assert_null(deco_partition_build(l.ctx, l.sys, 5));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  assert_non_null(strstr(deco_ctx_message(l.ctx), "5 workers but only 4 subsystems"));
  assert_null(deco_partition_build(l.ctx, l.sys, 0));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  done(&l);
}

static void test_ring(void **state) {
  (void)state;
  loaded l = load_in(RING, NULL);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 3);
  assert_non_null(p);
  assert_consistent(p);
  assert_couplings_recounted(p, l.sys);
  assert_int_equal(deco_partition_nsub(p), 9);
  assert_string_equal(deco_partition_sub_name(p, 8), "h");
  assert_int_equal(deco_partition_sub_count(p, 1), 2);
  /* Sorted by (to, from): g8 -> g1, then g_{k-1} -> g_k, then g4 -> h;
   * g2's output reads both of its states (numerator s + 3). */
  static const int expect[][3] = {{7, 0, 1}, {0, 1, 1}, {1, 2, 2}, {2, 3, 1}, {3, 4, 1},
                                  {4, 5, 1}, {5, 6, 1}, {6, 7, 1}, {3, 8, 1}};
  assert_int_equal(deco_partition_ncouplings(p), 9);
  for (int k = 0; k < 9; k++) {
    assert_int_equal(deco_partition_coupling_from(p, k), expect[k][0]);
    assert_int_equal(deco_partition_coupling_to(p, k), expect[k][1]);
    assert_int_equal(deco_partition_coupling_entries(p, k), (size_t)expect[k][2]);
  }
  /* The eight form one loop; h only reads it. */
  int ring = deco_partition_sub_component(p, 0);
  assert_int_equal(deco_partition_component_size(p, ring), 8);
  for (int i = 0; i < 8; i++) {
    assert_int_equal(deco_partition_sub_component(p, i), ring);
    assert_int_equal(deco_partition_sub_coupling(p, i), DECO_SUB_LOOP);
    assert_false(deco_partition_sub_independent(p, i));
  }
  assert_int_equal(deco_partition_sub_coupling(p, 8), DECO_SUB_ONE_WAY);
  assert_true(deco_partition_sub_component(p, 8) > ring); /* it depends on the ring */
  assert_int_equal(deco_partition_ncomponents(p), 2);
  /* Loads 3 6 4 3 3 3 3 3 3 on three workers: at best 9 | 10 | 12. */
  size_t worst = 0;
  for (int w = 0; w < 3; w++)
    if (deco_partition_worker_load(p, w) > worst)
      worst = deco_partition_worker_load(p, w);
  assert_int_equal(worst, 12);
  deco_partition_free(p);
  done(&l);
}

/* ---- Placement against brute force ---- */

static unsigned long long lcg = 88172645463325252ull;
static size_t rnd(size_t m) {
  lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
  return (size_t)((lcg >> 33) % m);
}

/* The least largest load over every split of load[0..n) into k
 * non-empty contiguous runs (recursion over the first run's end). */
static size_t brute(const size_t *load, int n, int k) {
  if (k == 1) {
    size_t s = 0;
    for (int i = 0; i < n; i++)
      s += load[i];
    return s;
  }
  size_t best = (size_t)-1, first = 0;
  for (int end = 1; end <= n - (k - 1); end++) {
    first += load[end - 1];
    size_t rest = brute(load + end, n - end, k - 1);
    size_t worst = first > rest ? first : rest;
    best = worst < best ? worst : best;
  }
  return best;
}

static void test_placement(void **state) {
  (void)state;
  deco_ctx *ctx = deco_ctx_alloc();
  size_t load[10];
  int first[11];
  for (int trial = 0; trial < 400; trial++) {
    int n = 1 + (int)rnd(10), k = 1 + (int)rnd((size_t)n);
    size_t spread = trial % 2 ? 1000 : 10; /* ties are common with 10 */
    for (int i = 0; i < n; i++)
      load[i] = 1 + rnd(spread);
    assert_int_equal(deco_partition_place(ctx, load, n, k, first), DECO_OK);
    assert_int_equal(first[0], 0);
    assert_int_equal(first[k], n);
    size_t worst = 0;
    for (int w = 0; w < k; w++) {
      assert_true(first[w] < first[w + 1]);
      size_t s = 0;
      for (int i = first[w]; i < first[w + 1]; i++)
        s += load[i];
      worst = s > worst ? s : worst;
    }
    assert_int_equal(worst, brute(load, n, k));
  }
  assert_int_equal(deco_partition_place(ctx, load, 2, 3, first), DECO_EINVAL);
  assert_non_null(strstr(deco_ctx_message(ctx), "3 workers but only 2 subsystems"));
  assert_int_equal(deco_partition_place(ctx, load, 1, 2, first), DECO_EINVAL);
  assert_non_null(strstr(deco_ctx_message(ctx), "2 workers but only 1 subsystem;"));
  assert_int_equal(deco_partition_place(ctx, load, 2, 0, first), DECO_EINVAL);
  deco_ctx_free(ctx);
}

/* ---- A METIS split ---- */

/* A scratch directory, removed by rm_dir. */
static void make_dir(char *dir, size_t size) {
  snprintf(dir, size, "%s/deco_partition_XXXXXX", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp");
  assert_non_null(mkdtemp(dir));
}

static void rm_dir(const char *dir) {
  char cmd[600];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  assert_int_equal(system(cmd), 0);
}

/* The chain benchmark of 1000 blocks (4000 states) as one ss block split
 * into 8 by `decompose chain into 8`, written by bench/gen_chain.py. */
static void test_chain_split(void **state) {
  (void)state;
  char dir[512], cmd[1200], path[600];
  make_dir(dir, sizeof dir);
  snprintf(cmd, sizeof cmd, "python3 '%s/bench/gen_chain.py' 1000 '%s' --decompose 8",
           DECO_SOURCE_DIR, dir);
  assert_int_equal(system(cmd), 0);
  snprintf(path, sizeof path, "%s/chain_1000.deco", dir);
  loaded l = load_in(read_text(path), dir);
  assert_int_equal(deco_system_ngroups(l.sys), 1);
  assert_int_equal(deco_system_group_parts(l.sys, 0), 8);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 3);
  assert_non_null(p);
  assert_int_equal(deco_ctx_nwarnings(l.ctx), 0); /* METIS split it: no fallback */
  assert_consistent(p);
  assert_couplings_recounted(p, l.sys);
  assert_int_equal(deco_partition_nsub(p), 8);
  const size_t *perm = deco_partition_perm(p);
  assert_non_null(perm);
  /* A permutation; each part's states in increasing original index; parts
   * within METIS' default imbalance (1.03) of the 500 states each. */
  unsigned char *hit = calloc(4000, 1);
  for (int i = 0; i < 8; i++) {
    char name[16];
    snprintf(name, sizeof name, "chain#%d", i + 1);
    assert_string_equal(deco_partition_sub_name(p, i), name);
    assert_int_equal(deco_partition_sub_part(p, i), i + 1);
    assert_int_equal(deco_partition_sub_block_group(p, i), 0);
    size_t f = deco_partition_sub_first(p, i), c = deco_partition_sub_count(p, i);
    assert_true(c <= 515 && c >= 400);
    for (size_t j = f; j < f + c; j++) {
      assert_true(perm[j] < 4000 && !hit[perm[j]]);
      hit[perm[j]] = 1;
      if (j > f)
        assert_true(perm[j - 1] < perm[j]);
    }
  }
  free(hit);
  /* One loop: a chain coupled both ways is one component. */
  assert_int_equal(deco_partition_ncomponents(p), 1);
  assert_int_equal(deco_partition_sub_coupling(p, 0), DECO_SUB_LOOP);
  deco_system *t = deco_partition_system(l.ctx, p, l.sys);
  assert_non_null(t);
  assert_permuted(t, l.sys, p);
  /* The product of the permuted system is the original's rows summed in
   * the new column order, bit for bit. */
  size_t n = 4000;
  double *x = malloc(n * sizeof(double)), *xt = malloc(n * sizeof(double));
  double *yt = malloc(n * sizeof(double));
  int *inv = malloc(n * sizeof(int));
  for (size_t i = 0; i < n; i++) {
    x[i] = 1.0 / (double)(i + 3) - 0.25;
    inv[perm[i]] = (int)i;
  }
  for (size_t i = 0; i < n; i++)
    xt[i] = x[perm[i]];
  product(deco_system_A(t), xt, yt);
  deco_csr A = deco_system_A(l.sys);
  for (size_t i = 0; i < n; i++) {
    size_t r = perm[i];
    double s = 0.0;
    for (int next = -1;;) { /* the row's entries by increasing new column */
      int best = -1;
      size_t at = 0;
      for (size_t q = A.rowptr[r]; q < A.rowptr[r + 1]; q++)
        if (inv[A.col[q]] > next && (best < 0 || inv[A.col[q]] < best)) {
          best = inv[A.col[q]];
          at = q;
        }
      if (best < 0)
        break;
      s += A.val[at] * x[A.col[at]];
      next = best;
    }
    assert_memory_equal(&yt[i], &s, sizeof(double));
  }
  free(x);
  free(xt);
  free(yt);
  free(inv);
  /* The same system gives the same split. */
  deco_partition *q = deco_partition_build(l.ctx, l.sys, 3);
  assert_non_null(q);
  assert_memory_equal(deco_partition_perm(q), perm, n * sizeof(size_t));
  deco_partition_free(q);
  deco_system_free(t);
  deco_partition_free(p);
  done(&l);
  rm_dir(dir);
}

/* An integer-valued ring of 48 states (entries to the neighbours at
 * distance 1 and 12) split into 4: with integers every product and sum is
 * exact, so the permuted products equal the original's under the order bit
 * for bit, whatever order the rows sum in. */
static void test_integer_products(void **state) {
  (void)state;
  char dir[512], path[600];
  make_dir(dir, sizeof dir);
  snprintf(path, sizeof path, "%s/ring_A.mtx", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  enum { N = 48 };
  fprintf(f, "%%%%MatrixMarket matrix coordinate real general\n%d %d %d\n", N, N, 5 * N);
  for (int i = 0; i < N; i++) {
    int nb[5] = {i, (i + 1) % N, (i + N - 1) % N, (i + 12) % N, (i + N - 12) % N};
    for (int k = 0; k < 5; k++)
      fprintf(f, "%d %d %d\n", i + 1, nb[k] + 1, k == 0 ? -7 : k);
  }
  fclose(f);
  snprintf(path, sizeof path, "%s/ring_B.mtx", dir);
  assert_non_null(f = fopen(path, "w"));
  fprintf(f, "%%%%MatrixMarket matrix coordinate real general\n%d 1 %d\n", N, N);
  for (int i = 0; i < N; i++)
    fprintf(f, "%d 1 1\n", i + 1);
  fclose(f);
  snprintf(path, sizeof path, "%s/ring_C.mtx", dir);
  assert_non_null(f = fopen(path, "w"));
  fprintf(f, "%%%%MatrixMarket matrix coordinate real general\n1 %d 2\n1 1 1\n1 30 2\n", N);
  fclose(f);
  loaded l = load_in("input u = step(1)\n"
                     "block ring = ss(A = mtx(\"ring_A.mtx\"), B = mtx(\"ring_B.mtx\"), "
                     "C = mtx(\"ring_C.mtx\"), in = u)\n"
                     "decompose ring into 4\n",
                     dir);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 2);
  assert_non_null(p);
  assert_consistent(p);
  assert_couplings_recounted(p, l.sys);
  assert_int_equal(deco_partition_nsub(p), 4);
  deco_system *t = deco_partition_system(l.ctx, p, l.sys);
  assert_non_null(t);
  assert_permuted(t, l.sys, p);
  const size_t *perm = deco_partition_perm(p);
  double x[N], xt[N], y[N], yt[N];
  for (int i = 0; i < N; i++)
    x[i] = (double)((i * 7) % 13 - 6);
  for (int i = 0; i < N; i++)
    xt[i] = x[perm ? perm[i] : (size_t)i];
  product(deco_system_A(l.sys), x, y);
  product(deco_system_A(t), xt, yt);
  for (int i = 0; i < N; i++)
    assert_memory_equal(&yt[i], &y[perm ? perm[i] : (size_t)i], sizeof(double));
  deco_system_free(t);
  deco_partition_free(p);
  done(&l);
  rm_dir(dir);
}

/* ---- Small splits, errors, allocation failures ---- */

/* decompose into as many parts as states, and a block without any
 * coupling inside: every part non-empty.  The last block is one where
 * METIS 5.1 leaves a part empty (found by a random search); the part gets
 * a state of the largest one, without a warning. */
static void test_small_splits(void **state) {
  (void)state;
  loaded l = load_in("input u = step(1)\n"
                     "block a = ss(A = [-1 0 0; 0 -2 0; 0 0 -3], B = [1; 1; 1], C = [1 1 1], "
                     "in = u)\n"
                     "block b = ss(A = [-1 1; 1 -2], B = [1; 0], C = [0 1], in = a)\n"
                     "block c = ss(A = [0 4 0 0; 0 0 0 0; 0 0 5 2; 0 4 0 0], "
                     "B = [1; 1; 1; 1], C = [1 1 1 1], in = u)\n"
                     "decompose a into 3\n"
                     "decompose b into 2\n"
                     "decompose c into 4\n",
                     NULL);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 5);
  assert_non_null(p);
  assert_consistent(p);
  assert_couplings_recounted(p, l.sys);
  assert_int_equal(deco_ctx_nwarnings(l.ctx), 0);
  assert_int_equal(deco_partition_nsub(p), 9);
  for (int i = 0; i < 9; i++)
    assert_int_equal(deco_partition_sub_count(p, i), 1);
  assert_string_equal(deco_partition_sub_name(p, 8), "c#4");
  assert_string_equal(deco_partition_sub_name(p, 0), "a#1");
  assert_string_equal(deco_partition_sub_name(p, 4), "b#2");
  /* a's parts are independent of each other; b's two read each other. */
  for (int i = 0; i < 3; i++)
    assert_int_equal(deco_partition_sub_coupling(p, i), DECO_SUB_ONE_WAY);
  assert_int_equal(deco_partition_sub_coupling(p, 3), DECO_SUB_LOOP);
  assert_int_equal(deco_partition_sub_component(p, 3), deco_partition_sub_component(p, 4));
  deco_system *t = deco_partition_system(l.ctx, p, l.sys);
  assert_non_null(t);
  assert_permuted(t, l.sys, p);
  deco_system_free(t);
  deco_partition_free(p);
  done(&l);
}

static void test_permute_errors(void **state) {
  (void)state;
  loaded l = load_in(RING, NULL);
  size_t n = deco_system_nstates(l.sys);
  size_t perm[10], first[3] = {0, 4, 10};
  const char *names[2] = {"a", "b"};
  assert_int_equal(n, 10);
  for (size_t i = 0; i < n; i++)
    perm[i] = n - 1 - i;
  deco_system *t = deco_system_permute(l.ctx, l.sys, perm, 2, first, names);
  assert_non_null(t);
  assert_int_equal(deco_system_ngroups(t), 2);
  assert_string_equal(deco_system_group_name(t, 1), "b");
  assert_int_equal(deco_system_group_count(t, 1), 6);
  deco_system_free(t);
  /* A copy keeps the groups. */
  t = deco_system_permute(l.ctx, l.sys, NULL, 0, NULL, NULL);
  assert_non_null(t);
  assert_int_equal(deco_system_ngroups(t), deco_system_ngroups(l.sys));
  assert_string_equal(deco_system_group_name(t, 1), "g2");
  deco_system_free(t);
  /* Errors. */
  assert_null(deco_system_permute(l.ctx, l.sys, perm, 0, NULL, NULL));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  perm[3] = perm[4];
  assert_null(deco_system_permute(l.ctx, l.sys, perm, 2, first, names));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  assert_non_null(strstr(deco_ctx_message(l.ctx), "not a permutation"));
  first[2] = 9;
  assert_null(deco_system_permute(l.ctx, l.sys, NULL, 2, first, names));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  first[2] = 10;
  first[1] = 0;
  assert_null(deco_system_permute(l.ctx, l.sys, NULL, 2, first, names));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  assert_null(deco_partition_build(l.ctx, NULL, 1));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  deco_partition_free(NULL);
  done(&l);
}

/* A model of gains only has no states and no subsystems: any number of
 * workers, each with nothing, and an empty permuted system. */
static void test_no_states(void **state) {
  (void)state;
  loaded l = load_in("input u = step(1)\nblock k = gain(2, in = u)\noutput y = k\n", NULL);
  deco_partition *p = deco_partition_build(l.ctx, l.sys, 3);
  assert_non_null(p);
  assert_int_equal(deco_partition_nsub(p), 0);
  assert_int_equal(deco_partition_ncouplings(p), 0);
  assert_int_equal(deco_partition_workers(p), 3);
  for (int w = 0; w < 3; w++) {
    assert_int_equal(deco_partition_worker_nsub(p, w), 0);
    assert_int_equal(deco_partition_worker_first(p, w), 0);
    assert_int_equal(deco_partition_worker_count(p, w), 0);
    assert_int_equal(deco_partition_worker_load(p, w), 0);
  }
  deco_system *t = deco_partition_system(l.ctx, p, l.sys);
  assert_non_null(t);
  assert_int_equal(deco_system_nstates(t), 0);
  assert_int_equal(deco_system_ngroups(t), 0);
  assert_int_equal(deco_system_noutputs(t), 1);
  deco_system_free(t);
  deco_partition_free(p);
  size_t none[1] = {0};
  int first[3];
  assert_int_equal(deco_partition_place(l.ctx, none, 0, 2, first), DECO_OK);
  assert_true(first[0] == 0 && first[1] == 0 && first[2] == 0);
  done(&l);
}

/* Every allocation of build and of the permuted system failing in turn:
 * DECO_ENOMEM each time, nothing leaked (the ASan build checks). */
static void test_alloc_failures(void **state) {
  (void)state;
  loaded l = load_in("input u = step(1)\n"
                     "block a = ss(A = [-1 1 0 0; 1 -2 1 0; 0 1 -3 1; 0 0 1 -4], "
                     "B = [1; 0; 0; 0], C = [0 0 0 1], in = u)\n"
                     "block g = tf(1 / (s + 1), in = a)\n"
                     "block e = sum(u - g)\n"
                     "decompose a into 2\n",
                     NULL);
  int succeeded = 0;
  for (long k = 1; k < 500 && !succeeded; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    deco_partition *p = deco_partition_build(l.ctx, l.sys, 2);
    deco_system *t = p ? deco_partition_system(l.ctx, p, l.sys) : NULL;
    deco_ctx_fail_after(l.ctx, 0);
    if (t) {
      succeeded = 1;
      assert_int_equal(deco_partition_nsub(p), 3);
    } else {
      assert_int_equal(deco_ctx_status(l.ctx), DECO_ENOMEM);
    }
    deco_system_free(t);
    deco_partition_free(p);
  }
  assert_true(succeeded);
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_aircraft),         cmocka_unit_test(test_ring),
      cmocka_unit_test(test_placement),        cmocka_unit_test(test_chain_split),
      cmocka_unit_test(test_integer_products), cmocka_unit_test(test_small_splits),
      cmocka_unit_test(test_permute_errors),   cmocka_unit_test(test_no_states),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
