/* A system with its states renumbered: P A P^T, P B, C P^T, P x0, and new
 * state groups.  The partition stage needs it because the parts of a split
 * block must be contiguous ranges of states (each worker owns one index
 * range of the vector), while the graph partitioner assigns states to parts
 * in any pattern.
 *
 * Each row of the result is gathered from its original row and its columns
 * renumbered, then sorted again (a stable sort of pairs, deco_sort_pairs):
 * CSR rows keep sorted unique columns, so a row of the permuted system sums
 * its entries in the new column order, which is the order every backend
 * uses for the subsystem-ordered system.  Values are copied, never
 * recomputed, so every entry keeps its bits. */
#include <string.h>

#include "model/model_impl.h"

/* dst = the rows of src listed by rows (new row i is src's row rows[i]; NULL:
 * the same rows), with column c renamed cols[c] (NULL: unchanged). */
static int gather(deco_ctx *ctx, deco_spm *dst, const deco_spm *src, const size_t *rows,
                  const int *cols) {
  size_t nnz = src->rowptr ? src->rowptr[src->rows] : 0;
  int st = deco_spm_alloc(ctx, dst, src->rows, src->cols, nnz);
  if (st)
    return st;
  size_t q = 0;
  for (int i = 0; i < src->rows; i++) {
    size_t r = rows ? rows[i] : (size_t)i;
    size_t start = q;
    for (size_t p = src->rowptr[r]; p < src->rowptr[r + 1]; p++, q++) {
      dst->col[q] = cols ? cols[src->col[p]] : src->col[p];
      dst->val[q] = src->val[p];
    }
    dst->rowptr[i + 1] = q;
    if (cols && (st = deco_sort_pairs(ctx, dst->col + start, dst->val + start, q - start))) {
      deco_spm_clear(dst);
      return st;
    }
  }
  return DECO_OK;
}

/* Without new groups, s's groups must still be ranges of the result: perm
 * maps every group onto itself. */
static int keeps_groups(deco_ctx *ctx, const deco_system *s, const size_t *perm) {
  for (int g = 0; perm && g < s->ngroups; g++) {
    size_t first = s->groups[g].first, end = first + s->groups[g].count;
    for (size_t i = first; i < end; i++)
      if (perm[i] < first || perm[i] >= end)
        return DECO_RAISE(ctx, DECO_EINVAL,
                          "the state order moves states out of group %s: give the new groups",
                          s->groups[g].name);
  }
  return DECO_OK;
}

/* perm is a permutation of 0..n-1 (inv gets its inverse), group_first
 * starts at 0, increases strictly and ends at n, and every group has a
 * name. */
static int check_args(deco_ctx *ctx, const deco_system *s, const size_t *perm, int *inv,
                      int ngroups, const size_t *group_first, const char *const *group_names) {
  size_t n = s->n;
  for (size_t i = 0; i < n; i++)
    inv[i] = -1;
  for (size_t i = 0; i < n; i++) {
    size_t o = perm ? perm[i] : i;
    if (o >= n || inv[o] >= 0)
      return DECO_RAISE(ctx, DECO_EINVAL, "the state order is not a permutation of the %zu states",
                        n);
    inv[o] = (int)i;
  }
  if (!group_first)
    return keeps_groups(ctx, s, perm);
  if (ngroups < 1 && n > 0)
    return DECO_RAISE(ctx, DECO_EINVAL, "a system of %zu states needs a state group", n);
  if (ngroups < 0 || group_first[0] != 0 || group_first[ngroups] != n || !group_names)
    return DECO_RAISE(ctx, DECO_EINVAL, "the state groups do not cover the %zu states", n);
  for (int g = 0; g < ngroups; g++) {
    if (group_first[g + 1] <= group_first[g])
      return DECO_RAISE(ctx, DECO_EINVAL, "state group %d is empty or out of order", g + 1);
    if (!group_names[g])
      return DECO_RAISE(ctx, DECO_EINVAL, "state group %d has no name", g + 1);
  }
  return DECO_OK;
}

/* The groups: the new ones when given, else those of s (with their
 * decompose requests). */
static int fill_groups(deco_ctx *ctx, deco_system *t, const deco_system *s,
                       const size_t *group_first, const char *const *group_names) {
  for (int g = 0; g < t->ngroups; g++) {
    deco_sgroup *d = &t->groups[g];
    if (group_first) {
      d->first = group_first[g];
      d->count = group_first[g + 1] - group_first[g];
      d->name = deco_strdup(ctx, group_names[g]);
    } else {
      *d = s->groups[g];
      d->name = deco_strdup(ctx, s->groups[g].name);
    }
    if (!d->name)
      return DECO_ENOMEM;
  }
  return DECO_OK;
}

static int fill(deco_ctx *ctx, deco_system *t, const deco_system *s, const size_t *perm,
                const int *inv, int ngroups, const size_t *group_first,
                const char *const *group_names) {
  int st = gather(ctx, &t->A, &s->A, perm, perm ? inv : NULL);
  if (!st)
    st = gather(ctx, &t->B, &s->B, perm, NULL);
  if (!st)
    st = gather(ctx, &t->C, &s->C, NULL, perm ? inv : NULL);
  if (!st)
    st = gather(ctx, &t->D, &s->D, NULL, NULL);
  if (st)
    return st;
  t->n = s->n;
  if (!(t->x0 = deco_alloc(ctx, s->n, sizeof(double))))
    return DECO_ENOMEM;
  for (size_t i = 0; i < s->n; i++)
    t->x0[i] = s->x0[perm ? perm[i] : i];
  if ((st = deco_system_names_alloc(ctx, t, s->nin, s->nout, group_first ? ngroups : s->ngroups)))
    return st;
  if ((st = deco_system_copy_names(ctx, t->in_name, s->in_name, s->nin)))
    return st;
  if ((st = deco_system_copy_names(ctx, t->out_name, s->out_name, s->nout)))
    return st;
  if ((st = deco_system_copy_names(ctx, t->out_unit, s->out_unit, s->nout)))
    return st;
  return fill_groups(ctx, t, s, group_first, group_names);
}

deco_system *deco_system_permute(deco_ctx *ctx, const deco_system *s, const size_t *perm,
                                 int ngroups, const size_t *group_first,
                                 const char *const *group_names) {
  if (!s) {
    DECO_RAISE(ctx, DECO_EINVAL, "no system to permute");
    return NULL;
  }
  int *inv = deco_alloc(ctx, s->n + 1, sizeof(int));
  if (!inv)
    return NULL;
  deco_system *t = NULL;
  int st = check_args(ctx, s, perm, inv, ngroups, group_first, group_names);
  if (!st && !(t = deco_system_new(ctx)))
    st = DECO_ENOMEM;
  if (!st)
    st = fill(ctx, t, s, perm, inv, ngroups, group_first, group_names);
  deco_free(inv);
  if (st) {
    deco_system_free(t);
    return NULL;
  }
  return t;
}
