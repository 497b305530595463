/* The three helpers every JSON writer of the command uses (run, check, study,
 * compare, decompose, bode), defined once: a failed allocation or insertion
 * clears *ok, so a document is built in one pass and checked once at the
 * end; a number that is not finite is null. */
#ifndef DECO_CLI_JSON_UTIL_H
#define DECO_CLI_JSON_UTIL_H

#include <jansson.h>
#include <math.h>

static inline json_t *real_or_null(double v) {
  return isfinite(v) ? json_real(v) : json_null();
}

/* obj[key] = value (the reference taken); value NULL (out of memory) fails. */
static inline void put(json_t *obj, const char *key, json_t *value, int *ok) {
  if (!value || json_object_set_new(obj, key, value) != 0)
    *ok = 0;
}

/* arr += value (the reference taken); value NULL fails. */
static inline void append(json_t *arr, json_t *value, int *ok) {
  if (!value || json_array_append_new(arr, value) != 0)
    *ok = 0;
}

#endif
