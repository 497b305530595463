/* The partition of an assembled system into subsystems (see partition.h):
 * subsystems from the state groups (a split group through split.c), the
 * state order that makes every subsystem contiguous, the coupling between
 * subsystems with its strongly connected components, and the placement on
 * workers (place.c).
 *
 * Coupling counts stored entries, exact zeros included, because the
 * products read them: a coupling is a value one worker must receive from
 * another, whatever the entry's value.  The component structure comes from
 * the same graph, one vertex per subsystem, through deco_csr_scc. */
#include <stdio.h>
#include <string.h>

#include "partition/partition_impl.h"

void deco_partition_free(deco_partition *p) {
  if (!p)
    return;
  for (int i = 0; p->sub && i < p->nsub; i++)
    deco_free(p->sub[i].name);
  deco_free(p->sub);
  deco_free(p->perm);
  deco_free(p->coup);
  deco_free(p->comp_size);
  deco_free(p->wsub);
  deco_free(p);
}

/* The groups cover 0..n-1 in order, each non-empty, so that the
 * subsystems of a group are ranges of it; none asks for more parts than it
 * has states (assembly refuses that at the decompose statement). */
static int check_groups(deco_ctx *ctx, const deco_system *sys) {
  size_t next = 0;
  for (int g = 0; g < deco_system_ngroups(sys); g++) {
    if (deco_system_group_first(sys, g) != next || deco_system_group_count(sys, g) == 0)
      return DECO_RAISE(ctx, DECO_EINVAL, "state group %s does not follow the one before it",
                        deco_system_group_name(sys, g));
    if ((size_t)deco_system_group_parts(sys, g) > deco_system_group_count(sys, g))
      return DECO_RAISE(ctx, DECO_EINVAL, "cannot split the %zu states of %s into %d parts",
                        deco_system_group_count(sys, g), deco_system_group_name(sys, g),
                        deco_system_group_parts(sys, g));
    next += deco_system_group_count(sys, g);
  }
  if (next != deco_system_nstates(sys))
    return DECO_RAISE(ctx, DECO_EINVAL, "the state groups cover %zu of the %zu states", next,
                      deco_system_nstates(sys));
  return DECO_OK;
}

/* The subsystem count: 1 per group, N per split group. */
static int count_subs(const deco_system *sys) {
  int n = 0;
  for (int g = 0; g < deco_system_ngroups(sys); g++) {
    int parts = deco_system_group_parts(sys, g);
    n += parts > 1 ? parts : 1;
  }
  return n;
}

static int name_sub(deco_ctx *ctx, deco_psub *s, const char *block) {
  if (s->part == 0) {
    s->name = deco_strdup(ctx, block);
  } else {
    size_t len = strlen(block) + 16;
    if ((s->name = deco_alloc(ctx, len, 1)))
      snprintf(s->name, len, "%s#%d", block, s->part);
  }
  return s->name ? DECO_OK : DECO_ENOMEM;
}

/* Group g, N > 1 parts at perm[first ..], subsystems from *k on: the
 * states of each part in increasing original index (a counting sort by
 * part), parts in part order. */
static int split_group(deco_ctx *ctx, deco_partition *p, const deco_system *sys, int g, int *k,
                       int *part) {
  size_t first = deco_system_group_first(sys, g), count = deco_system_group_count(sys, g);
  int nparts = deco_system_group_parts(sys, g);
  const char *name = deco_system_group_name(sys, g);
  int st = deco_partition_split(ctx, deco_system_A(sys), first, count, nparts, name, part);
  if (st)
    return st;
  size_t at = first;
  for (int q = 0; q < nparts; q++) {
    deco_psub *s = &p->sub[*k + q];
    s->first = at;
    for (size_t i = 0; i < count; i++)
      if (part[i] == q)
        p->perm[at++] = first + i;
    s->count = at - s->first;
  }
  for (int q = 0; q < nparts; q++) {
    deco_psub *s = &p->sub[(*k)++];
    s->group = g;
    s->part = q + 1;
    if ((st = name_sub(ctx, s, name)))
      return st;
  }
  return DECO_OK;
}

/* The subsystems and the state order. */
static int make_subs(deco_ctx *ctx, deco_partition *p, const deco_system *sys) {
  int k = 0, st = DECO_OK, *part = NULL;
  size_t largest = 0;
  for (int g = 0; g < deco_system_ngroups(sys); g++)
    if (deco_system_group_parts(sys, g) > 1 && deco_system_group_count(sys, g) > largest)
      largest = deco_system_group_count(sys, g);
  if (largest && !(part = deco_alloc(ctx, largest, sizeof(int))))
    return DECO_ENOMEM;
  for (size_t i = 0; i < p->n; i++)
    p->perm[i] = i;
  for (int g = 0; g < deco_system_ngroups(sys) && !st; g++) {
    if (deco_system_group_parts(sys, g) > 1) {
      st = split_group(ctx, p, sys, g, &k, part);
    } else {
      deco_psub *s = &p->sub[k++];
      s->first = deco_system_group_first(sys, g);
      s->count = deco_system_group_count(sys, g);
      s->group = g;
      st = name_sub(ctx, s, deco_system_group_name(sys, g));
    }
    if (!st)
      st = deco_ctx_poll(ctx);
  }
  deco_free(part);
  return st;
}

/* Drops the order when it is the identity (no split moved a state). */
static void drop_identity(deco_partition *p) {
  for (size_t i = 0; i < p->n; i++)
    if (p->perm[i] != i)
      return;
  deco_free(p->perm);
  p->perm = NULL;
}

/* Each subsystem's nonzeros, and for every original state its subsystem
 * (sub_of, n entries). */
static void count_nnz(deco_partition *p, deco_csr A, int *sub_of) {
  for (int i = 0; i < p->nsub; i++) {
    deco_psub *s = &p->sub[i];
    for (size_t j = s->first; j < s->first + s->count; j++) {
      size_t r = p->perm ? p->perm[j] : j;
      s->nnz += A.rowptr[r + 1] - A.rowptr[r];
      sub_of[r] = i;
    }
  }
}

static int push_coupling(deco_ctx *ctx, deco_partition *p, int *cap, int from, int to,
                         size_t entries) {
  if (p->ncoup == *cap) {
    int next = *cap ? 2 * *cap : 16;
    deco_pcoupling *c = deco_realloc(ctx, p->coup, (size_t)next, sizeof *c);
    if (!c)
      return DECO_ENOMEM;
    p->coup = c;
    *cap = next;
  }
  p->coup[p->ncoup].from = from;
  p->coup[p->ncoup].to = to;
  p->coup[p->ncoup++].entries = entries;
  return DECO_OK;
}

/* The couplings into each subsystem `to`, by increasing `from`: a count per
 * source subsystem and the list of sources touched (seen, nsub entries;
 * count, nsub entries, zero between targets). */
static int find_couplings(deco_ctx *ctx, deco_partition *p, deco_csr A, const int *sub_of,
                          int *seen, size_t *count) {
  int cap = 0, st = DECO_OK;
  for (int to = 0; to < p->nsub && !st; to++) {
    const deco_psub *s = &p->sub[to];
    int nseen = 0;
    for (size_t j = s->first; j < s->first + s->count; j++) {
      size_t r = p->perm ? p->perm[j] : j;
      for (size_t q = A.rowptr[r]; q < A.rowptr[r + 1]; q++) {
        int from = sub_of[A.col[q]];
        if (from != to && count[from]++ == 0)
          seen[nseen++] = from;
      }
    }
    /* Few sources per target as a rule: insertion sort. */
    for (int a = 1; a < nseen; a++)
      for (int b = a; b > 0 && seen[b - 1] > seen[b]; b--) {
        int t = seen[b];
        seen[b] = seen[b - 1];
        seen[b - 1] = t;
      }
    for (int a = 0; a < nseen && !st; a++) {
      st = push_coupling(ctx, p, &cap, seen[a], to, count[seen[a]]);
      count[seen[a]] = 0;
    }
    if (!st && (to & 1023) == 1023)
      st = deco_ctx_poll(ctx);
  }
  return st;
}

/* The components of the subsystem graph (an edge to -> from per coupling,
 * the couplings' order being CSR order already) and each subsystem's kind. */
static int components(deco_ctx *ctx, deco_partition *p) {
  size_t ns = (size_t)p->nsub;
  size_t *rowptr = deco_alloc(ctx, ns + 1, sizeof(size_t));
  int *col = deco_alloc(ctx, (size_t)p->ncoup + 1, sizeof(int));
  double *val = deco_alloc(ctx, (size_t)p->ncoup + 1, sizeof(double));
  int *order = deco_alloc(ctx, ns + 1, sizeof(int)), *start = deco_alloc(ctx, ns + 1, sizeof(int));
  int *deg = deco_alloc(ctx, ns + 1, sizeof(int));
  int st = rowptr && col && val && order && start && deg ? DECO_OK : DECO_ENOMEM;
  for (int k = 0; !st && k < p->ncoup; k++) {
    rowptr[p->coup[k].to + 1]++;
    col[k] = p->coup[k].from;
    val[k] = 1.0;
    deg[p->coup[k].to]++;
    deg[p->coup[k].from]++;
  }
  for (size_t i = 0; !st && i < ns; i++)
    rowptr[i + 1] += rowptr[i];
  deco_csr g = {p->nsub, p->nsub, rowptr, col, val};
  int nc = st ? 0 : deco_csr_scc(ctx, g, order, start);
  if (!st && nc < 0)
    st = nc;
  if (!st && !(p->comp_size = deco_alloc(ctx, (size_t)nc + 1, sizeof(int))))
    st = DECO_ENOMEM;
  for (int k = 0; !st && k < nc; k++) {
    p->comp_size[k] = start[k + 1] - start[k];
    for (int q = start[k]; q < start[k + 1]; q++) {
      deco_psub *s = &p->sub[order[q]];
      s->comp = k;
      s->coupling = p->comp_size[k] > 1 ? DECO_SUB_LOOP
                    : deg[order[q]] > 0 ? DECO_SUB_ONE_WAY
                                        : DECO_SUB_INDEPENDENT;
    }
  }
  p->ncomp = st ? 0 : nc;
  deco_free(rowptr);
  deco_free(col);
  deco_free(val);
  deco_free(order);
  deco_free(start);
  deco_free(deg);
  return st;
}

static int couple(deco_ctx *ctx, deco_partition *p, const deco_system *sys) {
  deco_csr A = deco_system_A(sys);
  int *sub_of = deco_alloc(ctx, p->n + 1, sizeof(int));
  int *seen = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof(int));
  size_t *count = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof(size_t));
  int st = sub_of && seen && count ? DECO_OK : DECO_ENOMEM;
  if (!st) {
    count_nnz(p, A, sub_of);
    st = find_couplings(ctx, p, A, sub_of, seen, count);
  }
  deco_free(sub_of);
  deco_free(seen);
  deco_free(count);
  return st ? st : components(ctx, p);
}

static int place(deco_ctx *ctx, deco_partition *p, int workers) {
  size_t *load = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof(size_t));
  p->wsub = deco_alloc(ctx, (size_t)workers + 1, sizeof(int));
  int st = load && p->wsub ? DECO_OK : DECO_ENOMEM;
  for (int i = 0; !st && i < p->nsub; i++)
    load[i] = deco_partition_sub_load(p, i);
  if (!st)
    st = deco_partition_place(ctx, load, p->nsub, workers, p->wsub);
  for (int w = 0; !st && w < workers; w++)
    for (int i = p->wsub[w]; i < p->wsub[w + 1]; i++)
      p->sub[i].worker = w;
  if (!st)
    p->workers = workers;
  deco_free(load);
  return st;
}

deco_partition *deco_partition_build(deco_ctx *ctx, const deco_system *sys, int workers) {
  if (!sys) {
    DECO_RAISE(ctx, DECO_EINVAL, "no system to partition");
    return NULL;
  }
  if (workers < 1) {
    DECO_RAISE(ctx, DECO_EINVAL, "the number of workers must be at least 1, not %d", workers);
    return NULL;
  }
  int st = check_groups(ctx, sys);
  if (st)
    return NULL;
  deco_partition *p = deco_alloc(ctx, 1, sizeof *p);
  if (!p)
    return NULL;
  p->n = deco_system_nstates(sys);
  p->nsub = count_subs(sys);
  p->sub = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof *p->sub);
  p->perm = p->sub ? deco_alloc(ctx, p->n + 1, sizeof(size_t)) : NULL;
  st = p->perm ? DECO_OK : DECO_ENOMEM;
  if (!st)
    st = make_subs(ctx, p, sys);
  if (!st) {
    drop_identity(p);
    st = couple(ctx, p, sys);
  }
  if (!st)
    st = place(ctx, p, workers);
  if (st) {
    deco_partition_free(p);
    return NULL;
  }
  return p;
}

deco_system *deco_partition_system(deco_ctx *ctx, const deco_partition *p, const deco_system *sys) {
  if (!p || !sys || deco_system_nstates(sys) != p->n) {
    DECO_RAISE(ctx, DECO_EINVAL, "the system is not the one the partition was built from");
    return NULL;
  }
  size_t *first = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof(size_t));
  const char **names = deco_alloc(ctx, (size_t)p->nsub + 1, sizeof(char *));
  deco_system *t = NULL;
  if (first && names) {
    for (int i = 0; i < p->nsub; i++) {
      first[i] = p->sub[i].first;
      names[i] = p->sub[i].name;
    }
    first[p->nsub] = p->n;
    t = deco_system_permute(ctx, sys, p->perm, p->nsub, first, names);
  }
  deco_free(first);
  deco_free(names);
  return t;
}

/* ---- Queries ---- */

size_t deco_partition_nstates(const deco_partition *p) {
  return p->n;
}
const size_t *deco_partition_perm(const deco_partition *p) {
  return p->perm;
}
int deco_partition_nsub(const deco_partition *p) {
  return p->nsub;
}
size_t deco_partition_sub_first(const deco_partition *p, int i) {
  return p->sub[i].first;
}
size_t deco_partition_sub_count(const deco_partition *p, int i) {
  return p->sub[i].count;
}
size_t deco_partition_sub_nnz(const deco_partition *p, int i) {
  return p->sub[i].nnz;
}
size_t deco_partition_sub_load(const deco_partition *p, int i) {
  return p->sub[i].nnz + p->sub[i].count;
}
const char *deco_partition_sub_name(const deco_partition *p, int i) {
  return p->sub[i].name;
}
int deco_partition_sub_block_group(const deco_partition *p, int i) {
  return p->sub[i].group;
}
int deco_partition_sub_part(const deco_partition *p, int i) {
  return p->sub[i].part;
}
int deco_partition_sub_worker(const deco_partition *p, int i) {
  return p->sub[i].worker;
}
int deco_partition_sub_coupling(const deco_partition *p, int i) {
  return p->sub[i].coupling;
}
int deco_partition_sub_independent(const deco_partition *p, int i) {
  return p->sub[i].coupling == DECO_SUB_INDEPENDENT;
}
int deco_partition_sub_component(const deco_partition *p, int i) {
  return p->sub[i].comp;
}
int deco_partition_ncomponents(const deco_partition *p) {
  return p->ncomp;
}
int deco_partition_component_size(const deco_partition *p, int k) {
  return p->comp_size[k];
}

int deco_partition_ncouplings(const deco_partition *p) {
  return p->ncoup;
}
int deco_partition_coupling_from(const deco_partition *p, int k) {
  return p->coup[k].from;
}
int deco_partition_coupling_to(const deco_partition *p, int k) {
  return p->coup[k].to;
}
size_t deco_partition_coupling_entries(const deco_partition *p, int k) {
  return p->coup[k].entries;
}

int deco_partition_workers(const deco_partition *p) {
  return p->workers;
}
int deco_partition_worker_sub_first(const deco_partition *p, int w) {
  return p->wsub[w];
}
int deco_partition_worker_nsub(const deco_partition *p, int w) {
  return p->wsub[w + 1] - p->wsub[w];
}
size_t deco_partition_worker_first(const deco_partition *p, int w) {
  return p->wsub[w] < p->nsub ? p->sub[p->wsub[w]].first : p->n;
}
size_t deco_partition_worker_count(const deco_partition *p, int w) {
  if (p->wsub[w + 1] == p->wsub[w])
    return 0; /* only in a system without states */
  const deco_psub *last = &p->sub[p->wsub[w + 1] - 1];
  return last->first + last->count - p->sub[p->wsub[w]].first;
}
size_t deco_partition_worker_nnz(const deco_partition *p, int w) {
  size_t nnz = 0;
  for (int i = p->wsub[w]; i < p->wsub[w + 1]; i++)
    nnz += p->sub[i].nnz;
  return nnz;
}
size_t deco_partition_worker_load(const deco_partition *p, int w) {
  return deco_partition_worker_nnz(p, w) + deco_partition_worker_count(p, w);
}
