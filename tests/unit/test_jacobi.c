/* The system coupling = jacobi integrates (src/model/jacobi.c), checked
 * against the original system entry by entry with an independent table:
 * the outside states each group reads, counted again from a dense copy of
 * A; every entry of A found again in the new system (in its own group's
 * column, or in the held copy of its column), bit for bit; no entry
 * outside a group's range (block diagonal); held rows empty; B, C and x0
 * carried over.  The product of the new system with its held states equal
 * to their sources is the original product (to rounding: the row sums run
 * in another order).  Also deco_system_block, deco_system_homogeneous,
 * errors and every allocation failing. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "decosim/core.h"
#include "decosim/lang.h"
#include "decosim/model.h"
#include "testutil.h"
#include "testmodel.h"

/* Eight second-order blocks, each reading both neighbours (the ring of
 * tests/data/loop8.deco, shortened to its structure). */
static const char *const RING = "input r = step(1)\n"
                                "input d = sine(0.5, 3)\n"
                                "block e1 = sum(r + 0.3 G4 - 0.25 G2)\n"
                                "block G1 = tf(1.1 / (s^2 + 0.9 s + 1.2), in = e1)\n"
                                "block e2 = sum(d + 0.3 G1 - 0.25 G3)\n"
                                "block G2 = tf(1.2 / (s^2 + 1.0 s + 1.4), in = e2)\n"
                                "block e3 = sum(r + 0.3 G2 - 0.25 G4)\n"
                                "block G3 = tf(1.3 / (s^2 + 1.1 s + 1.6), in = e3)\n"
                                "block e4 = sum(d + 0.3 G3 - 0.25 G1)\n"
                                "block G4 = tf(1.4 / (s^2 + 1.2 s + 1.8), in = e4)\n"
                                "output y1 = G1\n"
                                "output y4 = G4\n";

static int group_of(const deco_system *s, size_t i) {
  for (int g = 0; g < deco_system_ngroups(s); g++)
    if (i >= deco_system_group_first(s, g) &&
        i < deco_system_group_first(s, g) + deco_system_group_count(s, g))
      return g;
  return -1;
}

/* A's entry (r, c) of the system, and whether it is stored. */
static int entry(const deco_system *s, size_t r, size_t c, double *v) {
  deco_csr A = deco_system_A(s);
  for (size_t k = A.rowptr[r]; k < A.rowptr[r + 1]; k++)
    if ((size_t)A.col[k] == c) {
      *v = A.val[k];
      return 1;
    }
  return 0;
}

static void test_ring_structure(void **state) {
  (void)state;
  loaded l = load(RING);
  size_t n = deco_system_nstates(l.sys);
  int ng = deco_system_ngroups(l.sys);
  assert_int_equal(ng, 4);
  /* The independent count: a dense table of which outside states each
   * group reads. */
  deco_csr A = deco_system_A(l.sys);
  unsigned char *reads = calloc((size_t)ng * n, 1);
  for (size_t r = 0; r < n; r++)
    for (size_t k = A.rowptr[r]; k < A.rowptr[r + 1]; k++) {
      size_t c = (size_t)A.col[k];
      int g = group_of(l.sys, r);
      if (group_of(l.sys, c) != g) reads[(size_t)g * n + c] = 1;
    }
  size_t want_held = 0;
  for (size_t i = 0; i < (size_t)ng * n; i++) want_held += reads[i];
  assert_true(want_held >= 8); /* each block reads two neighbours */

  deco_jacobi_map map;
  deco_system *j = deco_system_jacobi(l.ctx, l.sys, &map);
  assert_non_null(j);
  size_t N = deco_system_nstates(j);
  assert_int_equal(map.nheld, want_held);
  assert_int_equal(N, n + want_held);
  assert_int_equal(deco_system_ngroups(j), ng);
  assert_int_equal(deco_system_ninputs(j), deco_system_ninputs(l.sys));
  assert_int_equal(deco_system_noutputs(j), deco_system_noutputs(l.sys));
  /* Held states: increasing, each inside the group that reads its source,
   * its source an own state of another group. */
  unsigned char *is_held = calloc(N, 1);
  for (size_t h = 0; h < map.nheld; h++) {
    if (h > 0) assert_true(map.held[h] > map.held[h - 1]);
    is_held[map.held[h]] = 1;
    assert_int_not_equal(group_of(j, map.held[h]), group_of(j, map.source[h]));
  }
  for (size_t h = 0; h < map.nheld; h++) assert_false(is_held[map.source[h]]);
  for (size_t i = 0; i < n; i++) {
    assert_int_equal(group_of(j, map.state_of[i]), group_of(l.sys, i));
    assert_false(is_held[map.state_of[i]]);
    if (i > 0) assert_true(map.state_of[i] > map.state_of[i - 1]);
  }
  /* Block diagonal, held rows empty. */
  deco_csr J = deco_system_A(j), JB = deco_system_B(j), B = deco_system_B(l.sys);
  size_t nnz = 0;
  for (size_t r = 0; r < N; r++) {
    for (size_t k = J.rowptr[r]; k < J.rowptr[r + 1]; k++)
      assert_int_equal(group_of(j, (size_t)J.col[k]), group_of(j, r));
    if (is_held[r]) {
      assert_int_equal(J.rowptr[r + 1], J.rowptr[r]);
      assert_int_equal(JB.rowptr[r + 1], JB.rowptr[r]);
    }
    nnz += J.rowptr[r + 1] - J.rowptr[r];
  }
  assert_int_equal(nnz, A.rowptr[n]);
  /* Every entry found again with its bits. */
  for (size_t r = 0; r < n; r++)
    for (size_t k = A.rowptr[r]; k < A.rowptr[r + 1]; k++) {
      size_t c = (size_t)A.col[k], col = map.state_of[c];
      if (group_of(l.sys, c) != group_of(l.sys, r)) {
        col = N;
        for (size_t h = 0; h < map.nheld; h++)
          if (map.source[h] == map.state_of[c] && group_of(j, map.held[h]) == group_of(l.sys, r))
            col = map.held[h];
        assert_true(col < N);
      }
      double v = 0;
      assert_true(entry(j, map.state_of[r], col, &v));
      assert_memory_equal(&v, &A.val[k], sizeof v);
    }
  /* B rows and x0. */
  const double *x0 = deco_system_x0(l.sys), *jx0 = deco_system_x0(j);
  for (size_t r = 0; r < n; r++) {
    size_t q = map.state_of[r];
    assert_int_equal(JB.rowptr[q + 1] - JB.rowptr[q], B.rowptr[r + 1] - B.rowptr[r]);
    for (size_t k = 0; k < B.rowptr[r + 1] - B.rowptr[r]; k++) {
      assert_int_equal(JB.col[JB.rowptr[q] + k], B.col[B.rowptr[r] + k]);
      assert_memory_equal(&JB.val[JB.rowptr[q] + k], &B.val[B.rowptr[r] + k], sizeof(double));
    }
    assert_memory_equal(&jx0[q], &x0[r], sizeof(double));
  }
  /* The product with held = source equals A x (row sums reordered). */
  double *x = calloc(n, sizeof *x), *y = calloc(n, sizeof *y);
  double *xj = calloc(N, sizeof *xj), *yj = calloc(N, sizeof *yj);
  for (size_t i = 0; i < n; i++) x[i] = sin(1.0 + (double)i);
  for (size_t i = 0; i < n; i++) xj[map.state_of[i]] = x[i];
  for (size_t h = 0; h < map.nheld; h++) xj[map.held[h]] = xj[map.source[h]];
  for (size_t r = 0; r < n; r++)
    for (size_t k = A.rowptr[r]; k < A.rowptr[r + 1]; k++) y[r] += A.val[k] * x[A.col[k]];
  for (size_t r = 0; r < N; r++)
    for (size_t k = J.rowptr[r]; k < J.rowptr[r + 1]; k++) yj[r] += J.val[k] * xj[J.col[k]];
  for (size_t r = 0; r < n; r++) assert_true(fabs(yj[map.state_of[r]] - y[r]) <= 1e-15 * 4);
  /* C reads the same states. */
  deco_csr C = deco_system_C(l.sys), JC = deco_system_C(j);
  for (int i = 0; i < deco_system_noutputs(l.sys); i++)
    for (size_t k = C.rowptr[i]; k < C.rowptr[i + 1]; k++) {
      assert_int_equal((size_t)JC.col[k], map.state_of[C.col[k]]);
      assert_memory_equal(&JC.val[k], &C.val[k], sizeof(double));
    }

  /* One group alone as a system, and a range that is not one. */
  size_t f = deco_system_group_first(j, 1), cnt = deco_system_group_count(j, 1);
  deco_system *b = deco_system_block(l.ctx, j, f, f + cnt);
  assert_non_null(b);
  assert_int_equal(deco_system_nstates(b), cnt);
  assert_string_equal(deco_system_group_name(b, 0), deco_system_group_name(j, 1));
  deco_csr BA = deco_system_A(b);
  for (size_t r = 0; r < cnt; r++)
    for (size_t k = BA.rowptr[r]; k < BA.rowptr[r + 1]; k++) {
      double v = 0;
      assert_true(entry(j, f + r, f + (size_t)BA.col[k], &v));
      assert_memory_equal(&v, &BA.val[k], sizeof v);
    }
  deco_system_free(b);
  assert_null(deco_system_block(l.ctx, l.sys, 0, 2 + 1));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  deco_ctx_clear(l.ctx);

  /* Without inputs: A, x0 and the groups. */
  deco_system *h0 = deco_system_homogeneous(l.ctx, j);
  assert_non_null(h0);
  assert_int_equal(deco_system_ninputs(h0), 0);
  assert_int_equal(deco_system_ngroups(h0), ng);
  assert_int_equal(deco_system_A(h0).rowptr[N], nnz);
  deco_system_free(h0);

  free(x);
  free(y);
  free(xj);
  free(yj);
  free(is_held);
  free(reads);
  deco_system_free(j);
  deco_jacobi_map_clear(&map);
  done(&l);
}

/* Independent blocks: no held state, the same system. */
static void test_independent(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock a = tf(1 / (s + 1), in = u)\n"
                  "block b = tf(2 / (s^2 + s + 3), in = u)\noutput ya = a\noutput yb = b\n");
  deco_jacobi_map map;
  deco_system *j = deco_system_jacobi(l.ctx, l.sys, &map);
  assert_non_null(j);
  assert_int_equal(map.nheld, 0);
  assert_int_equal(deco_system_nstates(j), deco_system_nstates(l.sys));
  deco_csr A = deco_system_A(l.sys), J = deco_system_A(j);
  assert_memory_equal(J.rowptr, A.rowptr, (deco_system_nstates(j) + 1) * sizeof(size_t));
  assert_memory_equal(J.val, A.val, A.rowptr[A.rows] * sizeof(double));
  deco_system_free(j);
  deco_jacobi_map_clear(&map);
  done(&l);
}

static void test_alloc_failures(void **state) {
  (void)state;
  loaded l = load(RING);
  int succeeded = 0;
  for (long k = 1; k < 200 && !succeeded; k++) {
    deco_jacobi_map map;
    deco_ctx_fail_after(l.ctx, k);
    deco_system *j = deco_system_jacobi(l.ctx, l.sys, &map);
    deco_ctx_fail_after(l.ctx, 0);
    if (j) {
      succeeded = 1;
      assert_true(map.nheld > 0);
    } else {
      assert_int_equal(deco_ctx_status(l.ctx), DECO_ENOMEM);
      assert_null(map.held);
      deco_ctx_clear(l.ctx);
    }
    deco_system_free(j);
    deco_jacobi_map_clear(&map);
  }
  assert_true(succeeded);
  assert_null(deco_system_jacobi(l.ctx, NULL, NULL));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINVAL);
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ring_structure),
      cmocka_unit_test(test_independent),
      cmocka_unit_test(test_alloc_failures),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
