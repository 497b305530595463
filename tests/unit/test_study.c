/* The error against step (src/experiment/study.c).
 * References: the classical orders of the methods (Hairer, Norsett & Wanner,
 * Solving ODEs I: 1 euler and backward-euler, 2 trapezoid, heun and ab2, 3
 * ab3, 4 rk4, 5 dopri5); a closed form of euler's error on the lag 1/(s+1)
 * driven by a unit step (y_k = 1 - (1 - h)^k against 1 - e^{-t}); and runs of
 * deco_experiment_run (an independent computation of max_rel_error, with its
 * own reference) at the step found for a target, at twice it and at the next
 * larger step dt_out/(m - 1). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "decosim/experiment.h"
#include "decosim/lang.h"
#include "testutil.h"

typedef struct loaded {
  deco_ctx *ctx;
  deco_model *m;
  deco_env *env;
  deco_settings set;
  deco_system *sys;
  char *text;
} loaded;

static loaded load_text(const char *text) {
  loaded l;
  memset(&l, 0, sizeof l);
  l.ctx = deco_ctx_alloc();
  int rc = deco_lang_load(l.ctx, "t.deco", text, strlen(text), DECO_SOURCE_DIR "/examples", &l.m,
                          &l.env, &l.set);
  if (rc) print_error("%s\n", deco_ctx_message(l.ctx));
  assert_int_equal(rc, DECO_OK);
  assert_int_equal(deco_settings_resolve(l.ctx, &l.set), DECO_OK);
  l.sys = deco_system_assemble(l.ctx, l.m);
  assert_non_null(l.sys);
  return l;
}

static loaded load_file(const char *path) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  static char buf[1 << 16];
  size_t n = fread(buf, 1, sizeof buf - 1, f);
  fclose(f);
  buf[n] = '\0';
  return load_text(buf);
}

static void unload(loaded *l) {
  deco_system_free(l->sys);
  deco_env_free(l->env);
  deco_model_free(l->m);
  deco_ctx_free(l->ctx);
}

static const char LAG[] = "input u = step(1)\n"
                          "block lag = tf(1 / (s + 1), in = u)\n"
                          "output y = lag\n"
                          "simulate t_end = 10, dt_out = 0.5\n";

/* Every method's fitted order within 0.15 of its classical order. */
static void check_orders(loaded *l) {
  deco_study *st = deco_study_alloc(l->ctx, l->sys, l->env, &l->set);
  assert_non_null(st);
  const char *names[16];
  int n = deco_study_methods(names, 16);
  assert_int_equal(n, 8);
  for (int i = 0; i < n; i++) {
    deco_study_entry e;
    assert_int_equal(deco_study_method(l->ctx, st, names[i], 0.002, DECO_STUDY_FULL, &e),
                     DECO_OK);
    print_message("%-15s order %.4f (theory %d) over %d points\n", e.method, e.order,
                  e.theory_order, e.nfit);
    assert_true(e.nfit >= 2);
    assert_close(e.order, (double)e.theory_order, 0.0, 0.15);
  }
  deco_study_free(st);
}

static void test_orders_lag(void **state) {
  (void)state;
  loaded l = load_text(LAG);
  check_orders(&l);
  unload(&l);
}

static void test_orders_aircraft(void **state) {
  (void)state;
  loaded l = load_file(DECO_SOURCE_DIR "/examples/aircraft.deco");
  check_orders(&l);
  unload(&l);
}

/* Euler's points on the lag against the closed form of its error. */
static void test_euler_closed_form(void **state) {
  (void)state;
  loaded l = load_text(LAG);
  deco_study *st = deco_study_alloc(l.ctx, l.sys, l.env, &l.set);
  assert_non_null(st);
  deco_study_entry e;
  assert_int_equal(deco_study_method(l.ctx, st, "euler", 1e-3, DECO_STUDY_FULL, &e), DECO_OK);
  assert_true(e.npoints >= 8);
  for (int k = 0; k < e.npoints; k++) {
    double h = e.points[k].h, worst = 0.0;
    assert_close(h * (double)e.points[k].m, 0.5, 1e-15, 0.0);
    for (int j = 0; j <= 20; j++) {
      double t = 0.5 * j, yk = 1.0 - pow(1.0 - h, (double)(j * e.points[k].m));
      double d = fabs(yk - (1.0 - exp(-t)));
      if (d > worst) worst = d;
    }
    assert_close(e.points[k].max_rel_error, worst / (1.0 - exp(-10.0)), 1e-8, 1e-15);
  }
  deco_study_free(st);
  unload(&l);
}

/* max_rel_error of a run of method at step h (worst output), by
 * deco_experiment_run. */
static double run_error(loaded *l, const char *method, double h) {
  deco_settings s = l->set;
  snprintf(s.method, sizeof s.method, "%s", method);
  s.h = h;
  s.fixed_step = 1;
  deco_result *r = deco_experiment_run(l->ctx, l->sys, l->env, &s, NULL, 0);
  if (!r) return INFINITY; /* diverged: misses any target */
  double w = 0.0;
  for (int i = 0; i < deco_result_noutputs(r); i++)
    if (deco_result_max_rel_error(r, i) > w) w = deco_result_max_rel_error(r, i);
  deco_result_free(r);
  return w;
}

/* step_for_target meets the target; twice it, and dt_out / (m - 1), do not. */
static void test_step_for_target(void **state) {
  (void)state;
  static const struct {
    const char *method;
    double target;
  } cases[] = {{"euler", 2e-3},  {"backward-euler", 2e-3}, {"trapezoid", 1e-5},
               {"heun", 1e-5},   {"rk4", 1e-9},            {"ab2", 2e-3},
               {"ab3", 1e-5},    {"dopri5", 1e-11}};
  loaded l = load_file(DECO_SOURCE_DIR "/examples/aircraft.deco");
  deco_study *st = deco_study_alloc(l.ctx, l.sys, l.env, &l.set);
  assert_non_null(st);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    deco_study_entry e;
    assert_int_equal(deco_study_method(l.ctx, st, cases[i].method, cases[i].target,
                                       DECO_STUDY_TO_TARGET, &e),
                     DECO_OK);
    print_message("%-15s target %g: h = dt_out/%ld, error %.3g\n", e.method, cases[i].target,
                  e.m_for_target, e.error_at_step);
    assert_true(e.found);
    assert_false(e.limited_by_dt_out);
    assert_true(e.m_for_target >= 2);
    double h = e.step_for_target;
    assert_close(h, l.set.dt_out / (double)e.m_for_target, 1e-15, 0.0);
    double at = run_error(&l, e.method, h);
    assert_close(at, e.error_at_step, 1e-9, 0.0);
    assert_true(at <= cases[i].target);
    assert_true(run_error(&l, e.method, 2.0 * h) > cases[i].target);
    assert_true(run_error(&l, e.method, l.set.dt_out / (double)(e.m_for_target - 1)) >
                cases[i].target);
  }
  deco_study_free(st);
  unload(&l);
}

/* A target below round-off is not found; the best point is reported. */
static void test_unreachable(void **state) {
  (void)state;
  loaded l = load_file(DECO_SOURCE_DIR "/examples/aircraft.deco");
  deco_study *st = deco_study_alloc(l.ctx, l.sys, l.env, &l.set);
  assert_non_null(st);
  deco_study_entry e;
  assert_int_equal(deco_study_method(l.ctx, st, "rk4", 1e-17, DECO_STUDY_TO_TARGET, &e), DECO_OK);
  assert_false(e.found);
  assert_true(isnan(e.step_for_target));
  assert_true(e.best_error > 1e-17 && e.best_error < 1e-12);
  assert_int_equal(deco_study_method(l.ctx, st, "exact", 1e-3, DECO_STUDY_FULL, &e), DECO_EINVAL);
  deco_study_free(st);
  unload(&l);
}

/* A fast pole: the sweep starts inside ab3's stable region (6/11 / 100 for
 * the pole -100, the real end of ab3's region), below dt_out. */
static void test_stable_start(void **state) {
  (void)state;
  loaded l = load_text("input u = step(1)\n"
                       "block fast = tf(100 / (s + 100), in = u)\n"
                       "output y = fast\n"
                       "simulate t_end = 10, dt_out = 0.1\n");
  deco_study *st = deco_study_alloc(l.ctx, l.sys, l.env, &l.set);
  assert_non_null(st);
  deco_study_entry e;
  assert_int_equal(deco_study_method(l.ctx, st, "ab3", 2e-3, DECO_STUDY_FULL, &e), DECO_OK);
  assert_close(e.stable_step, 6.0 / 11.0 / 100.0, 1e-6, 0.0);
  assert_true(e.points[0].h <= e.stable_step && e.points[0].h > 0.5 * e.stable_step);
  assert_true(e.found);
  assert_true(e.step_for_target <= e.stable_step);
  assert_close(e.order, 3.0, 0.0, 0.15);
  deco_study_free(st);
  unload(&l);
}

/* Method auto: the chosen method meets the target, and no other method
 * meets it with fewer right-hand-side evaluations. */
static void test_choose(void **state) {
  (void)state;
  loaded l = load_file(DECO_SOURCE_DIR "/examples/aircraft.deco");
  deco_study *st = deco_study_alloc(l.ctx, l.sys, l.env, &l.set);
  assert_non_null(st);
  deco_study_entry best, e;
  assert_int_equal(deco_study_choose(l.ctx, st, 1e-6, &best), DECO_OK);
  assert_true(best.found);
  const char *names[16];
  int n = deco_study_methods(names, 16);
  for (int i = 0; i < n; i++) {
    assert_int_equal(deco_study_method(l.ctx, st, names[i], 1e-6, DECO_STUDY_TO_TARGET, &e),
                     DECO_OK);
    if (e.found) assert_true(e.rhs_evals_at_step >= best.rhs_evals_at_step);
  }
  assert_true(run_error(&l, best.method, best.step_for_target) <= 1e-6);
  deco_study_free(st);
  unload(&l);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_orders_lag),      cmocka_unit_test(test_orders_aircraft),
      cmocka_unit_test(test_euler_closed_form), cmocka_unit_test(test_step_for_target),
      cmocka_unit_test(test_unreachable),     cmocka_unit_test(test_stable_start),
      cmocka_unit_test(test_choose),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
