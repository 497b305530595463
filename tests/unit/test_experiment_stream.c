/* The references of a run made in chunks alongside it (src/experiment/
 * experiment.c, companion.c, src/analysis/reference.c).
 *
 * References: the whole exact reference (deco_exact_reference) and runs
 * of deco_drive made here, one after the other and stored, which is how
 * the errors were computed before the references came in chunks.  The
 * grids have more samples than one chunk (65536 values), so every chunk
 * boundary of the stream and every handover between the threads is
 * crossed.  Also: an output refused at open fails before any work, a stop
 * flag ends a run with its two companion threads cleanly, and every
 * allocation of a run with companions may fail. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "decosim/analysis.h"
#include "decosim/exec.h"
#include "decosim/experiment.h"
#include "decosim/integrate.h"
#include "decosim/lang.h"
#include "testmodel.h"
#include "testutil.h"

/* Two outputs, a sine, a pulse (two breakpoints) and a stable model;
 * 40001 samples: 2 chunks of 32768 samples for the two outputs. */
static const char MODEL[] = "input u = sine(1, 0.5)\n"
                            "input v = pulse(1, 0.3, 0.7)\n"
                            "block G = tf(1 / (s^2 + 0.4 s + 1), in = u)\n"
                            "block H = tf(2 / (s + 3), in = v)\n"
                            "simulate t_end = 40, dt_out = 1e-3, h = 1e-3\n";

/* What a sample callback of the test keeps: every output of every sample. */
typedef struct store {
  const deco_system *sys;
  size_t nt;
  int p;
  double *Y;
} store;

/* y = C x + D u, each row in column order (as the experiment). */
static int keep_sample(void *user, const deco_sample *smp) {
  size_t k = smp->k;
  double t = smp->t;
  const double *x = smp->x, *u = smp->u;
  store *s = user;
  (void)t;
  deco_csr C = deco_system_C(s->sys), D = deco_system_D(s->sys);
  assert_true(k < s->nt);
  for (int i = 0; i < s->p; i++) {
    double acc = 0.0;
    for (size_t j = C.rowptr[i]; j < C.rowptr[i + 1]; j++)
      acc += C.val[j] * x[C.col[j]];
    for (size_t j = D.rowptr[i]; j < D.rowptr[i + 1]; j++)
      acc += D.val[j] * u[D.col[j]];
    s->Y[k * (size_t)s->p + (size_t)i] = acc;
  }
  return DECO_OK;
}

/* A whole run of method at h in precision, stored. */
static double *whole_run(loaded *l, const char *method, double h, int precision) {
  store s = {l->sys, deco_grid_count(l->set.t_end, l->set.dt_out), deco_system_noutputs(l->sys),
             NULL};
  s.Y = calloc(s.nt * (size_t)s.p, sizeof(double));
  assert_non_null(s.Y);
  deco_backend *b = deco_backend_alloc(l->ctx, deco_backend_type_lookup("serial"), l->sys, NULL);
  assert_non_null(b);
  deco_drive_opts o;
  memset(&o, 0, sizeof o);
  o.t_end = l->set.t_end;
  o.dt_out = l->set.dt_out;
  o.h = h;
  o.rtol = 1e-6;
  o.atol = 1e-9;
  o.precision = precision;
  deco_drive_stats st;
  assert_int_equal(deco_drive(l->ctx, deco_stepper_type_lookup(method), l->sys, l->env,
                              deco_backend_rhs(b), &o, keep_sample, &s, &st),
                   DECO_OK);
  deco_backend_free(b);
  return s.Y;
}

/* max_k |a - b| and max_k |b| of output i, with a scale on the first. */
static void max_diff(const double *a, const double *b, size_t nt, int p, int i, double *diff,
                     double *peak) {
  *diff = *peak = 0.0;
  for (size_t k = 0; k < nt; k++) {
    double e = fabs(a[k * (size_t)p + (size_t)i] - b[k * (size_t)p + (size_t)i]);
    if (e > *diff)
      *diff = e;
    if (fabs(b[k * (size_t)p + (size_t)i]) > *peak)
      *peak = fabs(b[k * (size_t)p + (size_t)i]);
  }
}

/* A key given (as by a flag) with its word. */
static void set_word(deco_settings *s, int key, char *field, const char *word) {
  snprintf(field, DECO_WORD_MAX, "%s", word);
  s->given |= 1u << key;
}

static deco_result *run_with(loaded *l, const char *reference, const char *precision) {
  deco_settings s = l->set;
  set_word(&s, DECO_KEY_REFERENCE, s.reference, reference);
  set_word(&s, DECO_KEY_PRECISION, s.precision, precision);
  assert_int_equal(deco_settings_resolve(l->ctx, &s), DECO_OK);
  deco_result *res = deco_experiment_run(l->ctx, l->sys, l->env, &s, NULL, 0);
  if (!res)
    print_error("%s\n", deco_ctx_message(l->ctx));
  assert_non_null(res);
  return res;
}

/* The stream read in chunks of 1, 7 and 4096 samples gives the bits of the
 * whole reference, and its rewind gives them again; so does the chunked
 * access by sample (deco_exact_ref_at, 32768 samples a chunk here), over
 * two passes, the second started by asking for sample 0 again. */
static void test_stream_chunks(void **state) {
  (void)state;
  loaded l = load(MODEL);
  size_t nt = deco_grid_count(l.set.t_end, l.set.dt_out), p = 2;
  double *Y = calloc(nt * p, sizeof *Y), *Z = calloc(nt * p, sizeof *Z);
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, l.set.t_end, l.set.dt_out, Y, NULL),
                   DECO_OK);
  deco_exact_ref *r = deco_exact_ref_alloc(l.ctx, l.sys, l.env, l.set.t_end, l.set.dt_out, 1, 0);
  assert_non_null(r);
  assert_int_equal(deco_exact_ref_count(r), nt);
  const size_t sizes[] = {1, 7, 4096};
  for (int c = 0; c < 3; c++) {
    deco_exact_ref_rewind(r);
    memset(Z, 0, nt * p * sizeof *Z);
    size_t at = 0, got = 0;
    while (at < nt) {
      assert_int_equal(deco_exact_ref_read(l.ctx, r, sizes[c], Z + at * p, &got), DECO_OK);
      assert_true(got >= 1 && got <= sizes[c]);
      at += got;
      assert_int_equal(deco_exact_ref_position(r), at);
    }
    assert_int_equal(deco_exact_ref_read(l.ctx, r, 5, Z, &got), DECO_OK);
    assert_int_equal(got, 0);
    assert_memory_equal(Y, Z, nt * p * sizeof *Y);
  }
  /* The peaks: those of the whole reference's first pass. */
  double xpeak[3], xend[3], z[6]; /* 3 states, 2 + 1 for the sine and the pulse */
  assert_int_equal(
      deco_exact_reference_peaks(l.ctx, l.sys, l.env, l.set.t_end, l.set.dt_out, NULL, xend, xpeak),
      DECO_OK);
  assert_memory_equal(deco_exact_ref_peaks(r), xpeak, 3 * sizeof *xpeak);
  deco_exact_ref_state(r, z);
  assert_memory_equal(z, xend, 3 * sizeof *xend);
  assert_true(xpeak[0] > 0.0 && xpeak[2] > 0.0);
  deco_exact_ref_free(r);
  const double *row = NULL;
  r = deco_exact_ref_alloc(l.ctx, l.sys, l.env, l.set.t_end, l.set.dt_out, 0, 1);
  assert_non_null(r);
  assert_int_equal(deco_chunk_samples(nt, 2), 32768);
  for (int pass = 0; pass < 2; pass++)
    for (size_t k = 0; k < nt; k++) {
      assert_int_equal(deco_exact_ref_at(l.ctx, r, k, &row), DECO_OK);
      assert_memory_equal(row, Y + k * p, p * sizeof *Y);
    }
  assert_int_equal(deco_exact_ref_at(l.ctx, r, nt, &row), DECO_EINVAL);
  deco_exact_ref_free(r);
  free(Y);
  free(Z);
  done(&l);
}

/* The exact reference in chunks: the errors and exact_final of a run
 * against the whole reference. */
static void test_exact_in_chunks(void **state) {
  (void)state;
  loaded l = load(MODEL);
  size_t nt = deco_grid_count(l.set.t_end, l.set.dt_out);
  int p = 2;
  double *Y = calloc(nt * (size_t)p, sizeof *Y);
  assert_int_equal(deco_exact_reference(l.ctx, l.sys, l.env, l.set.t_end, l.set.dt_out, Y, NULL),
                   DECO_OK);
  double *y = whole_run(&l, "rk4", 1e-3, DECO_PRECISION_DOUBLE);
  deco_result *res = run_with(&l, "exact", "double");
  assert_int_equal(deco_result_nsamples(res), nt);
  for (int i = 0; i < p; i++) {
    double diff, peak;
    max_diff(y, Y, nt, p, i, &diff, &peak);
    assert_true(diff > 0.0);
    assert_close(deco_result_max_abs_error(res, i), diff, 1e-15, 0.0);
    assert_close(deco_result_max_rel_error(res, i), diff / peak, 1e-15, 0.0);
    assert_close(deco_result_exact_final(res, i), Y[(nt - 1) * (size_t)p + (size_t)i], 0.0, 0.0);
    assert_close(deco_result_final(res, i), y[(nt - 1) * (size_t)p + (size_t)i], 0.0, 0.0);
  }
  deco_result_free(res);
  free(Y);
  free(y);
  done(&l);
}

/* The estimate at h/2 made alongside: 16/15 max |y_h - y_{h/2}| (rk4). */
static void test_estimate_alongside(void **state) {
  (void)state;
  loaded l = load(MODEL);
  size_t nt = deco_grid_count(l.set.t_end, l.set.dt_out);
  int p = 2;
  double *y = whole_run(&l, "rk4", 1e-3, DECO_PRECISION_DOUBLE);
  double *yh = whole_run(&l, "rk4", 0.5e-3, DECO_PRECISION_DOUBLE);
  deco_result *res = run_with(&l, "estimate", "double");
  assert_int_equal(deco_result_reference(res), DECO_REF_ESTIMATE);
  for (int i = 0; i < p; i++) {
    double diff, peak;
    max_diff(y, yh, nt, p, i, &diff, &peak);
    assert_true(diff > 0.0);
    assert_close(deco_result_max_abs_error(res, i), 16.0 / 15.0 * diff, 1e-15, 0.0);
    assert_close(deco_result_max_rel_error(res, i), 16.0 / 15.0 * diff / peak, 1e-15, 0.0);
    assert_true(isnan(deco_result_exact_final(res, i)));
  }
  deco_result_free(res);
  free(y);
  free(yh);
  done(&l);
}

/* A single run beside its double twin (and the exact reference, or the
 * estimate: two companions at once): the round-off is max |y_s - y_d|. */
static void test_single_alongside(void **state) {
  (void)state;
  loaded l = load(MODEL);
  size_t nt = deco_grid_count(l.set.t_end, l.set.dt_out);
  int p = 2;
  double *ys = whole_run(&l, "rk4", 1e-3, DECO_PRECISION_SINGLE);
  double *yd = whole_run(&l, "rk4", 1e-3, DECO_PRECISION_DOUBLE);
  double *yh = whole_run(&l, "rk4", 0.5e-3, DECO_PRECISION_DOUBLE);
  const char *refs[] = {"exact", "estimate"};
  for (int c = 0; c < 2; c++) {
    deco_result *res = run_with(&l, refs[c], "single");
    assert_int_equal(deco_result_single(res), 1);
    for (int i = 0; i < p; i++) {
      double diff, peak;
      max_diff(ys, yd, nt, p, i, &diff, &peak);
      assert_true(diff > 1e-9); /* float round-off, far above double's */
      assert_close(deco_result_roundoff_error(res, i), diff, 0.0, 0.0);
      assert_close(deco_result_final(res, i), ys[(nt - 1) * (size_t)p + (size_t)i], 0.0, 0.0);
      if (c == 1) {
        max_diff(ys, yh, nt, p, i, &diff, &peak);
        assert_close(deco_result_max_abs_error(res, i), 16.0 / 15.0 * diff, 1e-15, 0.0);
      }
    }
    deco_result_free(res);
  }
  free(ys);
  free(yd);
  free(yh);
  done(&l);
}

/* Divergence: euler at h = 0.03 beyond its 0.02 on the pole at -100, over
 * 133334 samples (three chunks).  With the exact reference the growth test
 * stops the run; with the estimate (h/2 = 0.015, stable) the main run
 * fails while its companion waits mid-run with a chunk ready, and unwinds
 * (no hang; ASan: no leak); in single, the double twin diverges while it
 * makes its first chunk, before the main run starts. */
static void test_divergence_with_companions(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(100 / (s + 100), in = u)\n"
                  "simulate t_end = 4000, dt_out = 0.03, h = 0.03, method = euler\n");
  const char *refs[] = {"exact", "estimate", "estimate"}, *precs[] = {"double", "double", "single"};
  const char *why[] = {"grew beyond 1e6 times its exact peak", "is not finite", "is not finite"};
  for (int c = 0; c < 3; c++) {
    deco_settings s = l.set;
    set_word(&s, DECO_KEY_REFERENCE, s.reference, refs[c]);
    set_word(&s, DECO_KEY_PRECISION, s.precision, precs[c]);
    assert_int_equal(deco_settings_resolve(l.ctx, &s), DECO_OK);
    deco_ctx_clear(l.ctx);
    assert_null(deco_experiment_run(l.ctx, l.sys, l.env, &s, NULL, 0));
    assert_int_equal(deco_ctx_status(l.ctx), DECO_EDIVERGE);
    if (!strstr(deco_ctx_message(l.ctx), why[c]))
      print_error("%s\n", deco_ctx_message(l.ctx));
    assert_non_null(strstr(deco_ctx_message(l.ctx), why[c]));
  }
  done(&l);
}

/* Every allocation of a run with two companions (estimate, single) may
 * fail: ENOMEM, never a hang or another status, until one succeeds. */
static void test_alloc_failures(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(1 / (s^2 + s + 1), in = u)\n"
                  "simulate t_end = 2, dt_out = 1e-2\n");
  deco_settings s = l.set;
  set_word(&s, DECO_KEY_REFERENCE, s.reference, "estimate");
  set_word(&s, DECO_KEY_PRECISION, s.precision, "single");
  assert_int_equal(deco_settings_resolve(l.ctx, &s), DECO_OK);
  int ok = 0;
  for (long k = 1; k < 1000 && !ok; k++) {
    deco_ctx_clear(l.ctx);
    deco_ctx_fail_after(l.ctx, k);
    deco_result *res = deco_experiment_run(l.ctx, l.sys, l.env, &s, NULL, 0);
    deco_ctx_fail_after(l.ctx, 0);
    if (!res)
      assert_int_equal(deco_ctx_status(l.ctx), DECO_ENOMEM);
    ok = res != NULL;
    deco_result_free(res);
  }
  assert_true(ok);
  done(&l);
}

/* An output refused at open costs nothing: a CSV of 1e8 samples of ten
 * outputs (1.1e9 cells) is refused before the first pass over its
 * reference (minutes), and the phase stays where it was. */
static void test_refused_output_first(void **state) {
  (void)state;
  char text[512] = "input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n"
                   "simulate t_end = 1e4, dt_out = 1e-4, h = 1e-4\n";
  for (int i = 0; i < 10; i++)
    snprintf(text + strlen(text), sizeof text - strlen(text), "output o%d = G\n", i);
  loaded l = load(text);
  char dir[] = "/tmp/deco_stream_XXXXXX", path[64];
  assert_non_null(mkdtemp(dir));
  snprintf(path, sizeof path, "%s/out.csv", dir);
  deco_watch w;
  memset(&w, 0, sizeof w);
  deco_ctx_watch(l.ctx, &w);
  deco_settings s = l.set;
  assert_int_equal(deco_settings_resolve(l.ctx, &s), DECO_OK);
  deco_sink *sink = deco_sink_csv_alloc(l.ctx, path);
  assert_non_null(sink);
  clock_t t0 = clock();
  assert_null(deco_experiment_run(l.ctx, l.sys, l.env, &s, &sink, 1));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_ELIMIT);
  assert_true((double)(clock() - t0) / CLOCKS_PER_SEC < 5.0);
  assert_int_equal(deco_ctx_phase(l.ctx), DECO_PHASE_IDLE);
  deco_sink_free(sink);
  assert_int_equal(access(path, F_OK), -1); /* nothing left behind */
  assert_int_equal(rmdir(dir), 0);
  deco_ctx_watch(l.ctx, NULL);
  done(&l);
}

static void *stop_later(void *arg) {
  struct timespec ts = {0, 100 * 1000 * 1000};
  nanosleep(&ts, NULL);
  ((deco_watch *)arg)->stop = SIGINT;
  return NULL;
}

/* The stop flag, set during a long run with both companions: the run ends
 * with DECO_EINTERRUPT and the threads are joined.  Set before the run,
 * the run stops at its first poll: in the analysis or the first pass of
 * the exact reference, which would take hours. */
static void test_stop(void **state) {
  (void)state;
  loaded l = load("input u = step(1)\nblock G = tf(1 / (s^2 + s + 1), in = u)\n"
                  "simulate t_end = 1e4, dt_out = 1e-4, h = 1e-4\n");
  deco_watch w;
  memset(&w, 0, sizeof w);
  deco_ctx_watch(l.ctx, &w);
  deco_settings s = l.set;
  set_word(&s, DECO_KEY_REFERENCE, s.reference, "estimate");
  set_word(&s, DECO_KEY_PRECISION, s.precision, "single");
  assert_int_equal(deco_settings_resolve(l.ctx, &s), DECO_OK);
  pthread_t th;
  assert_int_equal(pthread_create(&th, NULL, stop_later, &w), 0);
  assert_null(deco_experiment_run(l.ctx, l.sys, l.env, &s, NULL, 0));
  assert_int_equal(pthread_join(th, NULL), 0);
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINTERRUPT);
  assert_true(w.phase == DECO_PHASE_INTEGRATION || w.phase == DECO_PHASE_REFERENCE);

  s = l.set;
  assert_int_equal(deco_settings_resolve(l.ctx, &s), DECO_OK);
  deco_ctx_clear(l.ctx);
  w.phase = DECO_PHASE_IDLE;
  assert_null(deco_experiment_run(l.ctx, l.sys, l.env, &s, NULL, 0));
  assert_int_equal(deco_ctx_status(l.ctx), DECO_EINTERRUPT);
  assert_true(w.phase == DECO_PHASE_ANALYSIS || w.phase == DECO_PHASE_REFERENCE);
  assert_non_null(strstr(deco_ctx_message(l.ctx), deco_phase_name((int)w.phase)));
  deco_ctx_watch(l.ctx, NULL);
  done(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_stream_chunks),
      cmocka_unit_test(test_exact_in_chunks),
      cmocka_unit_test(test_estimate_alongside),
      cmocka_unit_test(test_single_alongside),
      cmocka_unit_test(test_divergence_with_companions),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_refused_output_first),
      cmocka_unit_test(test_stop),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
