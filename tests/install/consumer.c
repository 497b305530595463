/* A program of a user of the installed library (tests/install/run_install.py builds
 * it with `pkg-config --cflags --libs --static decosim` against a fresh install):
 * it loads a model from text through lang.h, assembles it, and prints what a
 * closed form fixes, then loads a broken model and prints the error.
 *
 * The model is 1 / ((s + 1)(s + 2)): two states whatever the realisation, and
 * the trace of A is the sum of the poles, -3.  The broken one misses a ')'. */
#include <stdio.h>
#include <string.h>

#include <decosim/core.h>
#include <decosim/lang.h>
#include <decosim/model.h>

static const char good[] = "input u = step(1)\n"
                           "block P = tf(1 / (s^2 + 3 s + 2), in = u)\n"
                           "output y = P [m]\n"
                           "simulate t_end = 1\n";
static const char bad[] = "input u = step(1)\nblock P = tf(1 / (s + 1, in = u)\n";

/* Loads text, prints the error or returns the model (the env is freed). */
static deco_model *load(deco_ctx *ctx, const char *name, const char *text) {
  deco_model *m = NULL;
  deco_env *env = NULL;
  deco_settings set;
  deco_settings_init(&set);
  if (deco_lang_load(ctx, name, text, strlen(text), NULL, &m, &env, &set) != DECO_OK) {
    deco_loc at = deco_ctx_loc(ctx);
    printf("%s:%d:%d: %s: %s\n", name, at.line, at.col, deco_strerror(deco_ctx_status(ctx)),
           deco_ctx_message(ctx));
    return NULL;
  }
  deco_env_free(env);
  return m;
}

int main(void) {
  deco_ctx *ctx = deco_ctx_alloc();
  if (!ctx)
    return 1;
  deco_model *m = load(ctx, "good.deco", good);
  deco_system *sys = m ? deco_system_assemble(ctx, m) : NULL;
  if (!sys) {
    deco_model_free(m);
    deco_ctx_free(ctx);
    return 1;
  }
  deco_csr a = deco_system_A(sys);
  double trace = 0;
  for (int i = 0; i < a.rows; i++)
    for (size_t k = a.rowptr[i]; k < a.rowptr[i + 1]; k++)
      if (a.col[k] == i)
        trace += a.val[k];
  printf("states %zu inputs %d outputs %d\n", deco_system_nstates(sys), deco_system_ninputs(sys),
         deco_system_noutputs(sys));
  printf("output %s [%s]\n", deco_system_output_name(sys, 0), deco_system_output_unit(sys, 0));
  printf("trace %g\n", trace);
  deco_system_free(sys);
  deco_model_free(m);

  deco_ctx_clear(ctx);
  m = load(ctx, "bad.deco", bad);
  int loaded = m != NULL;
  deco_model_free(m);
  deco_ctx_free(ctx);
  return loaded;
}
