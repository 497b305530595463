/* Reading a whole file into memory, for the readers of model-side files
 * (Matrix Market, CSV tables) that parse from a buffer in one pass. */
#include "decosim/core.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

int deco_file_read(deco_ctx *ctx, const char *path, const char *what, deco_loc from,
                   size_t max_bytes, char **out, size_t *len) {
  *out = NULL;
  *len = 0;
  FILE *fp = fopen(path, "rb");
  if (!fp)
    return DECO_RAISE_AT(ctx, DECO_EIO, from, "cannot open %s file '%s': %s", what, path,
                         strerror(errno));
  struct stat st;
  size_t cap = 1 << 16, n = 0;
  if (fstat(fileno(fp), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0)
    cap = (size_t)st.st_size + 2; /* room to see the end without growing */
  if (cap > max_bytes + 2) cap = max_bytes + 2;
  char *buf = deco_alloc(ctx, cap, 1);
  int rc = buf ? DECO_OK : DECO_ENOMEM;
  while (rc == DECO_OK) {
    if (n + 1 >= cap) {
      if (cap >= max_bytes) {
        int gib = max_bytes % ((size_t)1 << 30) == 0;
        rc = DECO_RAISE_AT(ctx, DECO_ELIMIT, from, "%s file '%s' is larger than %zu %s", what,
                           path, gib ? max_bytes >> 30 : max_bytes >> 20, gib ? "GiB" : "MiB");
        break;
      }
      char *nb = deco_realloc(ctx, buf, cap * 2, 1);
      if (!nb) {
        rc = DECO_ENOMEM;
        break;
      }
      buf = nb;
      cap *= 2;
    }
    size_t got = fread(buf + n, 1, cap - 1 - n, fp);
    n += got;
    if (got == 0) {
      if (ferror(fp))
        rc = DECO_RAISE_AT(ctx, DECO_EIO, from, "cannot read %s file '%s': %s", what, path,
                           strerror(errno));
      break;
    }
  }
  fclose(fp);
  if (rc != DECO_OK) {
    deco_free(buf);
    return rc;
  }
  buf[n] = '\0';
  *out = buf;
  *len = n;
  return DECO_OK;
}
