/* The builder: syntax tree -> model, environment and settings
 * (deco_lang_load).
 *
 * Declarations may come in any order, so the work is done in passes over
 * the statements:
 *  1. declare every let, input and block name (one namespace; a second
 *     declaration is an error there) and every output label (their own
 *     namespace), so that any statement may refer to any name;
 *  2. order the lets by their references (an iterative depth-first search,
 *     so that a chain of 100000 lets cannot overflow the stack), reporting a
 *     cycle by naming it, and evaluate them in that order;
 *  3. build inputs, blocks, outputs, decompose requests and settings in
 *     source order (blocks.c);
 *  4. refuse a model without blocks ("no blocks", an error of the file as a
 *     whole: its loc has line 0).
 * Names are looked up in hash tables, because a generated model may have a
 * hundred thousand of them. */
#include "lang_impl.h"

#include <stdint.h>
#include <stdio.h>
#include <string.h>

deco_loc b_loc(const builder *b, int line, int col) {
  deco_loc l = {b->path, line, col};
  return l;
}

deco_loc node_loc(const builder *b, const node *n) {
  return b_loc(b, n->line, n->col);
}

const char *b_name(builder *b, span name) {
  size_t n = name.n < DECO_LANG_MAX_NAME ? name.n : DECO_LANG_MAX_NAME;
  memcpy(b->name, name.p, n);
  b->name[n] = '\0';
  return b->name;
}

/* ---- Name tables ---- */

/* FNV-1a (Fowler, Noll, Vo), 64 bits. */
static size_t hash_span(span s) {
  uint64_t h = 1469598103934665603u;
  for (size_t i = 0; i < s.n; i++)
    h = (h ^ (unsigned char)s.p[i]) * 1099511628211u;
  return (size_t)h;
}

static int span_same(span a, span b) {
  return a.n == b.n && memcmp(a.p, b.p, a.n) == 0;
}

/* A table for up to n entries, kept at most half full (linear probing). */
static int table_init(builder *b, symtab *t, int n) {
  size_t cap = 16;
  while (cap < 2 * (size_t)n + 2)
    cap *= 2;
  t->slot = deco_alloc(b->ctx, cap, sizeof(int));
  if (!t->slot)
    return DECO_ENOMEM;
  for (size_t i = 0; i < cap; i++)
    t->slot[i] = -1;
  t->cap = cap;
  t->count = 0;
  return DECO_OK;
}

/* The slot for name: the entry holding it, or the free slot where it goes.
 * name_of gives an entry's name. */
static size_t table_slot(const symtab *t, span name, const builder *b,
                         span (*name_of)(const builder *, int)) {
  size_t i = hash_span(name) & (t->cap - 1);
  while (t->slot[i] >= 0 && !span_same(name_of(b, t->slot[i]), name))
    i = (i + 1) & (t->cap - 1);
  return i;
}

static span sym_name(const builder *b, int e) {
  return b->syms[e].name;
}
static span out_name(const builder *b, int e) {
  return b->outs[e]->name;
}

sym *b_lookup(builder *b, span name) {
  size_t i = table_slot(&b->names, name, b, sym_name);
  return b->names.slot[i] >= 0 ? &b->syms[b->names.slot[i]] : NULL;
}

/* ---- Pass 1: declarations ---- */

static int duplicate(builder *b, const stmt *s, const stmt *first, const char *what) {
  const char *n = b_name(b, s->name);
  int rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, b_loc(b, s->nline, s->ncol),
                         "%s'%s' is already declared", what, n);
  deco_ctx_note(b->ctx, b_loc(b, first->nline, first->ncol), "%s'%s' was first declared here", what,
                n);
  return rc;
}

static int declare_output(builder *b, stmt *s) {
  size_t i = table_slot(&b->outnames, s->name, b, out_name);
  if (b->outnames.slot[i] >= 0)
    return duplicate(b, s, b->outs[b->outnames.slot[i]], "output ");
  b->outs[b->nouts] = s;
  b->outnames.slot[i] = b->nouts++;
  return DECO_OK;
}

static int declare(builder *b, stmt *s) {
  if (s->kind == S_OUTPUT)
    return declare_output(b, s);
  if (s->kind != S_LET && s->kind != S_INPUT && s->kind != S_BLOCK)
    return DECO_OK;
  size_t i = table_slot(&b->names, s->name, b, sym_name);
  if (b->names.slot[i] >= 0)
    return duplicate(b, s, b->syms[b->names.slot[i]].st, "");
  sym *y = &b->syms[b->nsyms];
  y->name = s->name;
  y->st = s;
  deco_loc at = b_loc(b, s->nline, s->ncol);
  if (s->kind == S_LET) {
    y->kind = SYM_LET;
    y->index = b->nlets;
    b->lets[b->nlets++].st = s;
  } else {
    y->kind = s->kind == S_INPUT ? SYM_INPUT : SYM_BLOCK;
    y->index = s->kind == S_INPUT ? deco_model_declare_input(b->ctx, b->m, b_name(b, s->name), at)
                                  : deco_model_declare_block(b->ctx, b->m, b_name(b, s->name), at);
    if (y->index < 0)
      return y->index;
  }
  b->names.slot[i] = b->nsyms++;
  return DECO_OK;
}

static int pass_declare(builder *b) {
  int nsym = 0, nlet = 0, nout = 0;
  for (stmt *s = b->t.first; s; s = s->next) {
    nsym += s->kind == S_LET || s->kind == S_INPUT || s->kind == S_BLOCK;
    nlet += s->kind == S_LET;
    nout += s->kind == S_OUTPUT;
  }
  b->syms = deco_alloc(b->ctx, (size_t)nsym, sizeof *b->syms);
  b->lets = deco_alloc(b->ctx, (size_t)nlet, sizeof *b->lets);
  b->outs = deco_alloc(b->ctx, (size_t)nout, sizeof *b->outs);
  if (!b->syms || !b->lets || !b->outs)
    return DECO_ENOMEM;
  if (table_init(b, &b->names, nsym) || table_init(b, &b->outnames, nout))
    return DECO_ENOMEM;
  for (stmt *s = b->t.first; s; s = s->next) {
    int rc = declare(b, s);
    if (rc)
      return rc;
  }
  b->env = deco_env_alloc(b->ctx, deco_model_ninputs(b->m));
  return b->env ? DECO_OK : deco_ctx_status(b->ctx);
}

/* ---- Pass 2: lets ---- */

static int push_dep(builder *b, int let) {
  if (b->ndeps == b->cap_deps) {
    int cap = b->cap_deps ? 2 * b->cap_deps : 64;
    int *d = deco_realloc(b->ctx, b->deps, (size_t)cap, sizeof *d);
    if (!d)
      return DECO_ENOMEM;
    b->deps = d;
    b->cap_deps = cap;
  }
  b->deps[b->ndeps++] = let;
  return DECO_OK;
}

/* Collects the lets an expression refers to, checking every name on the
 * way (the recursion depth is bounded by the bracket nesting). */
static int collect(builder *b, const node *n) {
  for (; n; n = n->next) {
    if (n->kind == N_NAME) {
      sym *y = b_lookup(b, n->name);
      if (!y)
        return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n), "unknown name '%s'",
                             b_name(b, n->name));
      if (y->kind != SYM_LET)
        return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                             "'%s' is %s (a signal); a let can use only numbers, 's' and "
                             "other lets",
                             b_name(b, n->name), y->kind == SYM_INPUT ? "an input" : "a block");
      if (n->ival)
        return DECO_RAISE_AT(b->ctx, DECO_EMODEL, node_loc(b, n),
                             "'%s' is a let; only a block has outputs NAME.y[k]",
                             b_name(b, n->name));
      if (push_dep(b, y->index))
        return DECO_ENOMEM;
    }
    if (n->kids) {
      int rc = collect(b, n->kids);
      if (rc)
        return rc;
    }
  }
  return DECO_OK;
}

/* Raises the error for the cycle stack[from .. top].  A long cycle (a
 * generated model may have thousands of lets) is listed as far as the
 * message has room, then counted: "a0 -> ... -> a60 -> (9939 more) -> a0";
 * the notes likewise end with one that counts the rest. */
static int cycle_error(builder *b, const int *stack, int from, int top) {
  const stmt *first = b->lets[stack[from]].st;
  deco_loc at = b_loc(b, first->nline, first->ncol);
  if (from == top)
    return DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "let '%s' refers to itself",
                         b_name(b, first->name));
  /* Room for one more name, the count and the closing name after the
   * budget, and for "let cycle: " within the context's message. */
  char msg[1000];
  size_t n = 0, budget = sizeof msg - 2 * (DECO_LANG_MAX_NAME + 4) - 32;
  int i = from;
  for (; i <= top && n < budget; i++) {
    const stmt *s = b->lets[stack[i]].st;
    n += (size_t)snprintf(msg + n, sizeof msg - n, "%s%.*s", i > from ? " -> " : "", (int)s->name.n,
                          s->name.p);
  }
  if (i <= top)
    n += (size_t)snprintf(msg + n, sizeof msg - n, " -> (%d more)", top - i + 1);
  snprintf(msg + n, sizeof msg - n, " -> %.*s", (int)first->name.n, first->name.p);
  int rc = DECO_RAISE_AT(b->ctx, DECO_EMODEL, at, "let cycle: %s", msg);
  int last = top - from <= DECO_MAX_NOTES ? top : from + DECO_MAX_NOTES - 1;
  for (i = from + 1; i <= last; i++) {
    const stmt *s = b->lets[stack[i]].st;
    deco_ctx_note(b->ctx, b_loc(b, s->nline, s->ncol), "'%s' is part of the cycle",
                  b_name(b, s->name));
  }
  if (last < top) {
    const stmt *s = b->lets[stack[last + 1]].st;
    deco_ctx_note(b->ctx, b_loc(b, s->nline, s->ncol),
                  "'%s' and %d more lets are part of the cycle", b_name(b, s->name),
                  top - last - 1);
  }
  return rc;
}

/* Depth-first search from let root with an explicit stack; appends the lets
 * it finishes to order (so every let comes after the lets it uses). */
static int visit(builder *b, int root, int *stack, int *iter, int *order, int *norder) {
  int top = 0;
  stack[0] = root;
  iter[0] = 0;
  b->lets[root].state = LET_ACTIVE;
  while (top >= 0) {
    letval *v = &b->lets[stack[top]];
    if (v->dep0 + iter[top] < v->dep1) {
      int w = b->deps[v->dep0 + iter[top]++];
      if (b->lets[w].state == LET_DONE)
        continue;
      if (b->lets[w].state == LET_ACTIVE) {
        int from = top;
        while (stack[from] != w)
          from--;
        return cycle_error(b, stack, from, top);
      }
      stack[++top] = w;
      iter[top] = 0;
      b->lets[w].state = LET_ACTIVE;
    } else {
      v->state = LET_DONE;
      order[(*norder)++] = stack[top--];
    }
  }
  return DECO_OK;
}

static int eval_let(builder *b, letval *lv) {
  node *e = lv->st->arg[0];
  if (lv->set) {
    const deco_lang_set *o = &b->over[lv->set - 1];
    if (!node_is_const(b, e))
      return DECO_RAISE_AT(b->ctx, DECO_EMODEL, b_loc(b, lv->st->nline, lv->st->ncol),
                           "--set %s: '%s' is a let in s (a transfer function), not a number",
                           o->name, o->name);
    lv->c = o->value;
    lv->is_const = 1;
    lv->done = 1;
    return DECO_OK;
  }
  if (node_is_const(b, e)) {
    int rc = eval_real(b, e, &lv->c);
    lv->is_const = rc == DECO_OK;
    lv->done = 1;
    return rc;
  }
  b->dly = lv->dly;
  b->ndly = &lv->ndly;
  int rc = eval_ratfn(b, e, &lv->r);
  b->dly = NULL;
  b->ndly = NULL;
  lv->done = 1;
  return rc;
}

/* Marks the lets that --set overrides; a name that is no let, or one given
 * twice, is an error of the command line. */
static int mark_overrides(builder *b) {
  for (int j = 0; j < b->nover; j++) {
    const char *name = b->over[j].name;
    for (int k = 0; k < j; k++)
      if (strcmp(b->over[k].name, name) == 0)
        return DECO_RAISE(b->ctx, DECO_EMODEL, "--set %s is given twice", name);
    int found = 0;
    for (int i = 0; i < b->nlets && !found; i++)
      if (strcmp(b_name(b, b->lets[i].st->name), name) == 0) {
        b->lets[i].set = j + 1;
        found = 1;
      }
    if (!found)
      return DECO_RAISE(b->ctx, DECO_EMODEL, "--set %s: the model has no let '%s'", name, name);
  }
  return DECO_OK;
}

static int pass_lets(builder *b) {
  int rc = mark_overrides(b);
  if (rc)
    return rc;
  for (int i = 0; i < b->nlets && !rc; i++) {
    b->lets[i].dep0 = b->ndeps;
    rc = collect(b, b->lets[i].st->arg[0]);
    b->lets[i].dep1 = b->ndeps;
  }
  if (rc || b->nlets == 0)
    return rc;
  int *stack = deco_alloc(b->ctx, (size_t)b->nlets * 3, sizeof(int));
  if (!stack)
    return DECO_ENOMEM;
  int *iter = stack + b->nlets, *order = iter + b->nlets, norder = 0;
  for (int i = 0; i < b->nlets && !rc; i++)
    if (b->lets[i].state == LET_TODO)
      rc = visit(b, i, stack, iter, order, &norder);
  for (int i = 0; i < norder && !rc; i++)
    rc = eval_let(b, &b->lets[order[i]]);
  deco_free(stack);
  return rc;
}

/* ---- Pass 3: everything else, in source order ---- */

static int pass_build(builder *b) {
  if (b->nsyms && !(b->active = deco_alloc(b->ctx, (size_t)b->nsyms, 1)))
    return DECO_ENOMEM;
  for (stmt *s = b->t.first; s; s = s->next) {
    int rc = DECO_OK;
    switch (s->kind) {
    case S_INPUT:
      rc = build_input(b, s, b_lookup(b, s->name));
      break;
    case S_BLOCK:
      rc = build_block(b, s, b_lookup(b, s->name));
      break;
    case S_OUTPUT:
      rc = build_output(b, s);
      break;
    case S_DECOMPOSE:
      rc = build_decompose(b, s);
      break;
    case S_SIMULATE:
      rc = build_simulate(b, s);
      break;
    default:
      break;
    }
    if (rc)
      return rc;
  }
  return DECO_OK;
}

static void builder_free(builder *b) {
  for (int i = 0; i < b->nlets; i++)
    deco_ratfn_clear(&b->lets[i].r);
  deco_free(b->syms);
  deco_free(b->lets);
  deco_free(b->outs);
  deco_free(b->deps);
  deco_free(b->active);
  deco_free(b->names.slot);
  deco_free(b->outnames.slot);
  ast_free(&b->t);
}

int deco_lang_load(deco_ctx *ctx, const char *path, const char *buf, size_t len,
                   const char *base_dir, deco_model **model, deco_env **env,
                   deco_settings *settings) {
  return deco_lang_load_set(ctx, path, buf, len, base_dir, NULL, 0, model, env, settings);
}

int deco_lang_load_set(deco_ctx *ctx, const char *path, const char *buf, size_t len,
                       const char *base_dir, const deco_lang_set *set, int nset,
                       deco_model **model, deco_env **env, deco_settings *settings) {
  builder b;
  memset(&b, 0, sizeof b);
  if (model)
    *model = NULL;
  if (env)
    *env = NULL;
  if (settings)
    deco_settings_init(settings);
  if (!model || !env || !settings || (!buf && len))
    return DECO_RAISE(ctx, DECO_EINVAL, "deco_lang_load needs a buffer and three outputs");
  b.ctx = ctx;
  b.path = path;
  b.base_dir = base_dir;
  b.over = set;
  b.nover = nset > 0 && set ? nset : 0;
  deco_settings_init(&b.set);
  int rc = parse_model(ctx, path, buf, len, &b.t);
  if (!rc)
    rc = (b.m = deco_model_alloc(ctx)) ? DECO_OK : deco_ctx_status(ctx);
  if (!rc)
    rc = pass_declare(&b);
  if (!rc)
    rc = pass_lets(&b);
  if (!rc)
    rc = pass_build(&b);
  /* A file without blocks (an empty one, say) is refused here, after every
   * other check, as an error of the whole file (line 0): the model stage
   * would refuse it too, but only after the settings are resolved, and "no
   * end time" would hide the real problem. */
  if (!rc && deco_model_nblocks(b.m) == 0)
    rc = DECO_RAISE_AT(ctx, DECO_EMODEL, b_loc(&b, 0, 0), "no blocks");
  builder_free(&b);
  if (rc) {
    deco_model_free(b.m);
    deco_env_free(b.env);
    return rc;
  }
  *model = b.m;
  *env = b.env;
  *settings = b.set;
  return DECO_OK;
}
