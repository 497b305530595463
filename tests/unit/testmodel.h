/* A model loaded from text and assembled, for the tests of the analysis.
 * Include after testutil.h (it uses cmocka's asserts). */
#ifndef DECO_TESTMODEL_H
#define DECO_TESTMODEL_H

#include <string.h>

#include "decosim/lang.h"

typedef struct loaded {
  deco_ctx *ctx;
  deco_model *m;
  deco_env *env;
  deco_settings set;
  deco_system *sys;
} loaded;

/* Parse, build and assemble text (files relative to the current directory);
 * fails the test on any error. */
static inline loaded load(const char *text) {
  loaded l;
  memset(&l, 0, sizeof l);
  l.ctx = deco_ctx_alloc();
  int rc = deco_lang_load(l.ctx, "t.deco", text, strlen(text), NULL, &l.m, &l.env, &l.set);
  if (rc)
    print_error("%s\n", deco_ctx_message(l.ctx));
  assert_int_equal(rc, DECO_OK);
  l.sys = deco_system_assemble(l.ctx, l.m);
  assert_non_null(l.sys);
  return l;
}

static inline void done(loaded *l) {
  deco_system_free(l->sys);
  deco_env_free(l->env);
  deco_model_free(l->m);
  deco_ctx_free(l->ctx);
}

#endif
