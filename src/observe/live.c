/* The live view (observe.h): a placeholder until the server is built. */
#include "observe_impl.h"

deco_sink *deco_sink_live_alloc(deco_ctx *ctx, const char *addr) {
  (void)addr;
  DECO_RAISE(ctx, DECO_EINVAL, "this build has no live view");
  return NULL;
}
const char *deco_sink_live_url(const deco_sink *s) {
  (void)s;
  return NULL;
}
int deco_sink_live_summary(deco_ctx *ctx, deco_sink *s, const char *json) {
  (void)ctx;
  (void)s;
  (void)json;
  return DECO_OK;
}
int deco_sink_live_hold(deco_ctx *ctx, deco_sink *s, double seconds) {
  (void)ctx;
  (void)s;
  (void)seconds;
  return DECO_OK;
}
