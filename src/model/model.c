/* The model container: declarations, names, outputs, decompose requests and
 * accessors.  Block definitions are in blocks.c, assembly in assemble.c.
 *
 * Names go into open-addressing hash tables (linear probing, kept at most
 * half full) because a model may have a hundred thousand blocks and the
 * builder looks every reference up.  Source file names in locs are interned
 * (one copy per distinct file), so the model borrows nothing after a call. */
#include <stdint.h>
#include <string.h>

#include "model/model_impl.h"

#define NAME_MAX_BYTES 255

/* ---- Growable arrays ---- */

/* Makes room for need elements of elsize bytes in *p (capacity *cap),
 * zeroing the new part.  On failure *p and *cap are unchanged. */
static int grow(deco_ctx *ctx, void **p, int *cap, int need, size_t elsize) {
  if (need <= *cap)
    return DECO_OK;
  int ncap = *cap > 0 ? *cap : 8;
  while (ncap < need)
    ncap = ncap > INT32_MAX / 2 ? need : ncap * 2;
  char *q = deco_realloc(ctx, *p, (size_t)ncap, elsize);
  if (!q)
    return DECO_ENOMEM;
  memset(q + (size_t)*cap * elsize, 0, (size_t)(ncap - *cap) * elsize);
  *p = q;
  *cap = ncap;
  return DECO_OK;
}

/* ---- Name tables ---- */

/* Entries of the shared input/block table are 2 index + (1 for a block);
 * entries of the output table are output indices. */
typedef const char *(*name_of)(const deco_model *m, int entry);

static const char *sym_name(const deco_model *m, int e) {
  return e & 1 ? m->blocks[e >> 1].name : m->inputs[e >> 1].name;
}

static const char *out_name(const deco_model *m, int e) {
  return m->outputs[e].name;
}

/* FNV-1a (Fowler, Noll, Vo), 64 bits. */
static size_t hash_str(const char *s) {
  uint64_t h = 1469598103934665603u;
  for (; *s; s++)
    h = (h ^ (unsigned char)*s) * 1099511628211u;
  return (size_t)h;
}

static int names_find(const deco_names *t, const deco_model *m, name_of f, const char *name) {
  if (!t->cap)
    return -1;
  for (size_t i = hash_str(name) & (t->cap - 1);; i = (i + 1) & (t->cap - 1)) {
    if (t->slot[i] < 0)
      return -1;
    if (strcmp(f(m, t->slot[i]), name) == 0)
      return t->slot[i];
  }
}

static void names_place(deco_names *t, const deco_model *m, name_of f, int e) {
  size_t i = hash_str(f(m, e)) & (t->cap - 1);
  while (t->slot[i] >= 0)
    i = (i + 1) & (t->cap - 1);
  t->slot[i] = e;
  t->count++;
}

/* Inserts entry e (whose name the table does not hold yet). */
static int names_insert(deco_ctx *ctx, deco_names *t, const deco_model *m, name_of f, int e) {
  if (2 * (t->count + 1) > t->cap) {
    size_t ncap = t->cap ? 2 * t->cap : 64;
    int *ns = deco_alloc(ctx, ncap, sizeof(int));
    if (!ns)
      return DECO_ENOMEM;
    for (size_t i = 0; i < ncap; i++)
      ns[i] = -1;
    deco_names old = *t;
    t->slot = ns;
    t->cap = ncap;
    t->count = 0;
    for (size_t i = 0; i < old.cap; i++)
      if (old.slot[i] >= 0)
        names_place(t, m, f, old.slot[i]);
    deco_free(old.slot);
  }
  names_place(t, m, f, e);
  return DECO_OK;
}

/* ---- Interned file names ---- */

int deco_model_intern(deco_ctx *ctx, deco_model *m, deco_loc *loc) {
  if (!loc->file)
    return DECO_OK;
  for (int i = 0; i < m->nfiles; i++)
    if (m->files[i] == loc->file || strcmp(m->files[i], loc->file) == 0) {
      loc->file = m->files[i];
      return DECO_OK;
    }
  void *p = m->files;
  if (grow(ctx, &p, &m->cap_files, m->nfiles + 1, sizeof(char *)))
    return DECO_ENOMEM;
  m->files = p;
  if (!(m->files[m->nfiles] = deco_strdup(ctx, loc->file)))
    return DECO_ENOMEM;
  loc->file = m->files[m->nfiles++];
  return DECO_OK;
}

/* ---- Lifetime ---- */

deco_model *deco_model_alloc(deco_ctx *ctx) {
  return deco_alloc(ctx, 1, sizeof(deco_model));
}

static void block_clear(deco_mblock *b) {
  deco_free(b->name);
  deco_free(b->in);
  deco_free(b->x0);
  deco_free(b->tf.a);
  deco_free(b->tf.b);
  deco_free(b->delays);
  deco_free(b->free_num);
  deco_free(b->free_den);
  deco_lti_clear(&b->lti);
}

void deco_model_free(deco_model *m) {
  if (!m)
    return;
  for (int i = 0; i < m->ninputs; i++)
    deco_free(m->inputs[i].name);
  for (int b = 0; b < m->nblocks; b++)
    block_clear(&m->blocks[b]);
  for (int i = 0; i < m->noutputs; i++) {
    deco_free(m->outputs[i].name);
    deco_free(m->outputs[i].unit);
  }
  for (int i = 0; i < m->nfiles; i++)
    deco_free(m->files[i]);
  deco_free(m->inputs);
  deco_free(m->blocks);
  deco_free(m->outputs);
  deco_free(m->decomp);
  deco_free(m->files);
  deco_free(m->names.slot);
  deco_free(m->outnames.slot);
  deco_free(m);
}

/* ---- Declarations ---- */

static int check_name(deco_ctx *ctx, const char *name, deco_loc loc) {
  if (!name || !*name)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "empty name");
  if (strlen(name) > NAME_MAX_BYTES)
    return DECO_RAISE_AT(ctx, DECO_ELIMIT, loc, "name is longer than %d bytes", NAME_MAX_BYTES);
  return DECO_OK;
}

static deco_loc sym_loc(const deco_model *m, int e) {
  return e & 1 ? m->blocks[e >> 1].decl : m->inputs[e >> 1].loc;
}

/* Checks the name is new in the shared namespace of inputs and blocks. */
static int check_new_symbol(deco_ctx *ctx, const deco_model *m, const char *name, deco_loc loc) {
  int st = check_name(ctx, name, loc);
  if (st)
    return st;
  int e = names_find(&m->names, m, sym_name, name);
  if (e < 0)
    return DECO_OK;
  st = DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "%s is already declared", name);
  deco_ctx_note(ctx, sym_loc(m, e), "%s was first declared here", name);
  return st;
}

int deco_model_declare_input(deco_ctx *ctx, deco_model *m, const char *name, deco_loc loc) {
  int st = check_new_symbol(ctx, m, name, loc);
  if (st)
    return st;
  void *p = m->inputs;
  if ((st = grow(ctx, &p, &m->cap_inputs, m->ninputs + 1, sizeof *m->inputs)))
    return st;
  m->inputs = p;
  deco_minput *in = &m->inputs[m->ninputs];
  if ((st = deco_model_intern(ctx, m, &loc)))
    return st;
  if (!(in->name = deco_strdup(ctx, name)))
    return DECO_ENOMEM;
  in->loc = loc;
  if ((st = names_insert(ctx, &m->names, m, sym_name, 2 * m->ninputs))) {
    deco_free(in->name);
    in->name = NULL;
    return st;
  }
  return m->ninputs++;
}

int deco_model_declare_block(deco_ctx *ctx, deco_model *m, const char *name, deco_loc loc) {
  int st = check_new_symbol(ctx, m, name, loc);
  if (st)
    return st;
  void *p = m->blocks;
  if ((st = grow(ctx, &p, &m->cap_blocks, m->nblocks + 1, sizeof *m->blocks)))
    return st;
  m->blocks = p;
  deco_mblock *b = &m->blocks[m->nblocks];
  if ((st = deco_model_intern(ctx, m, &loc)))
    return st;
  memset(b, 0, sizeof *b);
  if (!(b->name = deco_strdup(ctx, name)))
    return DECO_ENOMEM;
  b->decl = b->def = loc;
  if ((st = names_insert(ctx, &m->names, m, sym_name, 2 * m->nblocks + 1))) {
    deco_free(b->name);
    b->name = NULL;
    return st;
  }
  return m->nblocks++;
}

int deco_model_lookup(const deco_model *m, const char *name, int *kind) {
  int e = names_find(&m->names, m, sym_name, name);
  if (e < 0)
    return -1;
  if (kind)
    *kind = e & 1 ? DECO_SIG_BLOCK : DECO_SIG_INPUT;
  return e >> 1;
}

/* ---- Shared by the block setters ---- */

int deco_model_begin_set(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, deco_mblock **out) {
  int st;
  if (block < 0 || block >= m->nblocks)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "no block with index %d", block);
  deco_mblock *b = &m->blocks[block];
  if (b->kind != DECO_BLOCK_UNDEFINED) {
    st = DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "block %s is already defined", b->name);
    deco_ctx_note(ctx, b->def, "block %s was first defined here", b->name);
    return st;
  }
  *out = b;
  return DECO_OK;
}

int deco_model_copy_sig(deco_ctx *ctx, deco_model *m, deco_sigref *dst, const deco_sigref *src) {
  int ok = (src->kind == DECO_SIG_INPUT && src->port == 0) ||
           (src->kind == DECO_SIG_BLOCK && src->port >= 0);
  if (!ok || src->index < 0)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, src->loc, "invalid signal reference (kind %d, %d.%d)",
                         src->kind, src->index, src->port);
  *dst = *src;
  return deco_model_intern(ctx, m, &dst->loc);
}

/* ---- Outputs and decompose requests ---- */

int deco_model_add_output(deco_ctx *ctx, deco_model *m, const char *name, const char *unit,
                          deco_sigref sig, deco_loc loc) {
  int st = check_name(ctx, name, loc);
  if (st)
    return st;
  int e = names_find(&m->outnames, m, out_name, name);
  if (e >= 0) {
    st = DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "output %s is already defined", name);
    deco_ctx_note(ctx, m->outputs[e].loc, "output %s was first defined here", name);
    return st;
  }
  void *p = m->outputs;
  if ((st = grow(ctx, &p, &m->cap_outputs, m->noutputs + 1, sizeof *m->outputs)))
    return st;
  m->outputs = p;
  deco_moutput *o = &m->outputs[m->noutputs];
  memset(o, 0, sizeof *o);
  if ((st = deco_model_copy_sig(ctx, m, &o->sig, &sig)))
    return st;
  if ((st = deco_model_intern(ctx, m, &loc)))
    return st;
  o->loc = loc;
  o->name = deco_strdup(ctx, name);
  o->unit = o->name ? deco_strdup(ctx, unit ? unit : "") : NULL;
  if (!o->unit || names_insert(ctx, &m->outnames, m, out_name, m->noutputs)) {
    deco_free(o->name);
    deco_free(o->unit);
    memset(o, 0, sizeof *o);
    return DECO_ENOMEM;
  }
  m->noutputs++;
  return DECO_OK;
}

int deco_model_add_decompose(deco_ctx *ctx, deco_model *m, int block, int nparts, deco_loc loc) {
  int st;
  if (block < 0 || block >= m->nblocks)
    return DECO_RAISE_AT(ctx, DECO_EINVAL, loc, "no block with index %d", block);
  if (nparts < 1)
    return DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "cannot decompose block %s into %d parts",
                         m->blocks[block].name, nparts);
  for (int i = 0; i < m->ndecomp; i++)
    if (m->decomp[i].block == block) {
      st = DECO_RAISE_AT(ctx, DECO_EMODEL, loc, "block %s is already decomposed",
                         m->blocks[block].name);
      deco_ctx_note(ctx, m->decomp[i].loc, "the first decompose of %s is here",
                    m->blocks[block].name);
      return st;
    }
  void *p = m->decomp;
  if ((st = grow(ctx, &p, &m->cap_decomp, m->ndecomp + 1, sizeof *m->decomp)))
    return st;
  m->decomp = p;
  if ((st = deco_model_intern(ctx, m, &loc)))
    return st;
  m->decomp[m->ndecomp].block = block;
  m->decomp[m->ndecomp].nparts = nparts;
  m->decomp[m->ndecomp].loc = loc;
  m->ndecomp++;
  return DECO_OK;
}

/* ---- Accessors ---- */

int deco_model_ninputs(const deco_model *m) {
  return m->ninputs;
}
int deco_model_nblocks(const deco_model *m) {
  return m->nblocks;
}
int deco_model_noutputs(const deco_model *m) {
  return m->noutputs;
}
const char *deco_model_input_name(const deco_model *m, int i) {
  return m->inputs[i].name;
}
const char *deco_model_block_name(const deco_model *m, int b) {
  return m->blocks[b].name;
}
int deco_model_ndecompose(const deco_model *m) {
  return m->ndecomp;
}
int deco_model_block_kind(const deco_model *m, int b) {
  return m->blocks[b].kind;
}
int deco_model_block_nstates(const deco_model *m, int b) {
  return m->blocks[b].lti.n;
}
int deco_model_block_ninputs(const deco_model *m, int b) {
  return m->blocks[b].lti.nin;
}
int deco_model_block_noutputs(const deco_model *m, int b) {
  return m->blocks[b].lti.nout;
}
deco_loc deco_model_block_loc(const deco_model *m, int b) {
  return m->blocks[b].decl;
}
int deco_model_decompose_block(const deco_model *m, int i) {
  return m->decomp[i].block;
}
int deco_model_decompose_parts(const deco_model *m, int i) {
  return m->decomp[i].nparts;
}
deco_loc deco_model_decompose_loc(const deco_model *m, int i) {
  return m->decomp[i].loc;
}

int deco_model_block_ss(const deco_model *m, int b, deco_csr *A, deco_csr *B, deco_csr *C,
                        deco_csr *D) {
  const deco_mblock *k = &m->blocks[b];
  if (k->kind != DECO_BLOCK_SS)
    return -1;
  *A = deco_spm_view(&k->lti.A);
  *B = deco_spm_view(&k->lti.B);
  *C = deco_spm_view(&k->lti.C);
  *D = deco_spm_view(&k->lti.D);
  return 0;
}

int deco_model_block_delay_free(const deco_model *m, int b, const double **num, int *nd,
                                const double **den, int *dd) {
  const deco_mblock *k = &m->blocks[b];
  if (!k->free_num)
    return 0;
  *num = k->free_num;
  *nd = k->free_nd;
  *den = k->free_den;
  *dd = k->free_dd;
  return 1;
}

const deco_model_delay *deco_model_block_delays(const deco_model *m, int b, int *n) {
  *n = m->blocks[b].ndelays;
  return m->blocks[b].ndelays ? m->blocks[b].delays : NULL;
}

int deco_model_block_tf(const deco_model *m, int b, const double **a, const double **bnum,
                        double *d) {
  const deco_mblock *blk = &m->blocks[b];
  if (blk->kind != DECO_BLOCK_TF && blk->kind != DECO_BLOCK_ZPK)
    return -1;
  if (a)
    *a = blk->tf.a;
  if (bnum)
    *bnum = blk->tf.b;
  if (d)
    *d = blk->tf.d;
  return blk->tf.n;
}
