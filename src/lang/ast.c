/* The arena behind the syntax tree: bump allocation from chunks, freed in
 * one go.  A tree for a 1 MB model has hundreds of thousands of nodes, and
 * freeing them one by one (or following a 100000-long list recursively)
 * would be both slow and fragile; an arena makes ownership trivial. */
#include "lang_impl.h"

#include <string.h>

#define CHUNK_BYTES 65536

struct arena_chunk {
  arena_chunk *next;
  size_t used, cap;
  /* Storage follows, aligned for any object (max_align_t is C11). */
  max_align_t data[];
};

void arena_init(arena *a, deco_ctx *ctx) {
  a->ctx = ctx;
  a->head = NULL;
}

void *arena_alloc(arena *a, size_t size) {
  size_t align = sizeof(max_align_t);
  size = (size + align - 1) / align * align;
  arena_chunk *c = a->head;
  if (!c || c->cap - c->used < size) {
    size_t cap = size > CHUNK_BYTES ? size : CHUNK_BYTES;
    c = deco_alloc(a->ctx, 1, sizeof(arena_chunk) + cap);
    if (!c)
      return NULL;
    c->cap = cap;
    c->next = a->head;
    a->head = c;
  }
  void *p = (char *)c->data + c->used;
  c->used += size;
  memset(p, 0, size);
  return p;
}

void arena_free(arena *a) {
  arena_chunk *c = a->head;
  while (c) {
    arena_chunk *next = c->next;
    deco_free(c);
    c = next;
  }
  a->head = NULL;
}

void ast_free(ast *t) {
  arena_free(&t->mem);
  t->first = NULL;
  t->nstmts = 0;
}
