/* The system that coupling = jacobi integrates, and one subsystem of it as
 * a system of its own (model.h).
 *
 * Jacobi coupling (co-simulation, the block Jacobi waveform iteration of
 * Lelarasmee, Ruehli & Sangiovanni-Vincentelli, "The waveform relaxation
 * method for time-domain analysis of large scale integrated circuits",
 * IEEE Trans. CAD 1(3), 1982, taken once per macro step): each subsystem
 * integrates its own states, reading the other subsystems' states as they
 * were at the start of the macro step.  Here that is a linear system too:
 * every state another subsystem's rows read gets a copy inside the reading
 * subsystem, a held state with no dynamics (a zero row), refreshed from
 * its source at each macro step's start.  The subsystems then read nothing
 * of each other between two refreshes, so every method runs on each of
 * them alone, and the products, factorisations and exponentials are those
 * of the subsystem whichever worker holds it. */
#include <string.h>

#include "model/model_impl.h"

void deco_jacobi_map_clear(deco_jacobi_map *m) {
  if (!m)
    return;
  deco_free(m->held);
  deco_free(m->source);
  deco_free(m->state_of);
  memset(m, 0, sizeof *m);
}

/* The groups of s cover its states in order. */
static int check_groups(deco_ctx *ctx, const deco_system *s) {
  size_t at = 0;
  for (int g = 0; g < s->ngroups; g++) {
    if (s->groups[g].first != at)
      break;
    at += s->groups[g].count;
  }
  if (at != s->n)
    return DECO_RAISE(ctx, DECO_EINVAL,
                      "coupling = jacobi needs state groups that cover the %zu states in order",
                      s->n);
  return DECO_OK;
}

/* For group g ([f, e)): the sorted distinct columns outside [f, e) that its
 * rows read, into cols (scratch of n marks in mark, left cleared); returns
 * their count. */
static size_t outside_reads(const deco_system *s, size_t f, size_t e, unsigned char *mark,
                            size_t *cols) {
  size_t m = 0;
  for (size_t r = f; r < e; r++)
    for (size_t p = s->A.rowptr[r]; p < s->A.rowptr[r + 1]; p++) {
      size_t c = (size_t)s->A.col[p];
      if ((c < f || c >= e) && !mark[c]) {
        mark[c] = 1;
        cols[m++] = c;
      }
    }
  /* Sort (insertion: a subsystem reads few outside states). */
  for (size_t i = 1; i < m; i++) {
    size_t v = cols[i], j = i;
    while (j > 0 && cols[j - 1] > v) {
      cols[j] = cols[j - 1];
      j--;
    }
    cols[j] = v;
  }
  for (size_t i = 0; i < m; i++)
    mark[cols[i]] = 0;
  return m;
}

/* Pass 1 sizes everything; the layout: group g at first[g], its own states
 * then its held ones (nh[g], sources in hcols from hoff[g]). */
typedef struct jlayout {
  size_t *first, *nh, *hoff, *hcols;
  size_t nheld, total;
} jlayout;

static void jlayout_clear(jlayout *l) {
  deco_free(l->first);
  deco_free(l->nh);
  deco_free(l->hoff);
  deco_free(l->hcols);
}

static int jlayout_build(deco_ctx *ctx, const deco_system *s, jlayout *l) {
  int ng = s->ngroups;
  size_t n = s->n, nnz = s->A.rowptr ? s->A.rowptr[n] : 0;
  l->first = deco_alloc(ctx, (size_t)ng + 1, sizeof(size_t));
  l->nh = deco_alloc(ctx, (size_t)ng + 1, sizeof(size_t));
  l->hoff = deco_alloc(ctx, (size_t)ng + 1, sizeof(size_t));
  /* No more held states than entries of A. */
  l->hcols = deco_alloc(ctx, nnz + 1, sizeof(size_t));
  unsigned char *mark = deco_alloc(ctx, n + 1, 1);
  if (!l->first || !l->nh || !l->hoff || !l->hcols || !mark) {
    deco_free(mark);
    return DECO_ENOMEM;
  }
  size_t at = 0, h = 0;
  for (int g = 0; g < ng; g++) {
    size_t f = s->groups[g].first, e = f + s->groups[g].count;
    l->first[g] = at;
    l->hoff[g] = h;
    l->nh[g] = outside_reads(s, f, e, mark, l->hcols + h);
    h += l->nh[g];
    at += s->groups[g].count + l->nh[g];
  }
  l->first[ng] = at;
  l->hoff[ng] = h;
  l->nheld = h;
  l->total = at;
  deco_free(mark);
  return DECO_OK;
}

static int fill_jacobi(deco_ctx *ctx, deco_system *t, const deco_system *s, const jlayout *l,
                       deco_jacobi_map *map) {
  size_t n = s->n, N = l->total;
  int ng = s->ngroups, st;
  if (N > (size_t)DECO_MAX_STATES)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "coupling = jacobi adds %zu held states to the %zu: more than %d", l->nheld,
                      n, DECO_MAX_STATES);
  map->nheld = l->nheld;
  map->held = deco_alloc(ctx, l->nheld + 1, sizeof(size_t));
  map->source = deco_alloc(ctx, l->nheld + 1, sizeof(size_t));
  map->state_of = deco_alloc(ctx, n + 1, sizeof(size_t));
  if (!map->held || !map->source || !map->state_of)
    return DECO_ENOMEM;
  for (int g = 0; g < ng; g++)
    for (size_t i = 0; i < s->groups[g].count; i++)
      map->state_of[s->groups[g].first + i] = l->first[g] + i;
  for (int g = 0; g < ng; g++)
    for (size_t k = 0; k < l->nh[g]; k++) {
      size_t h = l->hoff[g] + k;
      map->held[h] = l->first[g] + s->groups[g].count + k;
      map->source[h] = map->state_of[l->hcols[h]];
    }
  size_t annz = s->A.rowptr[n];
  size_t bnnz = s->B.rowptr ? s->B.rowptr[n] : 0;
  if ((st = deco_spm_alloc(ctx, &t->A, (int)N, (int)N, annz)) ||
      (st = deco_spm_alloc(ctx, &t->B, (int)N, s->B.cols, bnnz)))
    return st;
  size_t qa = 0, qb = 0, row = 0;
  for (int g = 0; g < ng; g++) {
    size_t f = s->groups[g].first, e = f + s->groups[g].count;
    const size_t *hc = l->hcols + l->hoff[g];
    size_t nh = l->nh[g], own_end = l->first[g] + (e - f);
    for (size_t r = f; r < e; r++, row++) {
      /* Columns: the own ones (ascending), then the held copies (after
       * the own states, in the order of their sources): both already
       * sorted, the own ones first. */
      for (size_t p = s->A.rowptr[r]; p < s->A.rowptr[r + 1]; p++) {
        size_t c = (size_t)s->A.col[p];
        if (c >= f && c < e) {
          t->A.col[qa] = (int)map->state_of[c];
          t->A.val[qa++] = s->A.val[p];
        }
      }
      for (size_t p = s->A.rowptr[r]; p < s->A.rowptr[r + 1]; p++) {
        size_t c = (size_t)s->A.col[p];
        if (c < f || c >= e) {
          t->A.col[qa] = (int)(own_end + deco_sorted_find(hc, nh, c));
          t->A.val[qa++] = s->A.val[p];
        }
      }
      t->A.rowptr[row + 1] = qa;
      if (s->B.rowptr)
        for (size_t p = s->B.rowptr[r]; p < s->B.rowptr[r + 1]; p++) {
          t->B.col[qb] = s->B.col[p];
          t->B.val[qb++] = s->B.val[p];
        }
      t->B.rowptr[row + 1] = qb;
    }
    for (size_t k = 0; k < nh; k++, row++) {
      t->A.rowptr[row + 1] = qa;
      t->B.rowptr[row + 1] = qb;
    }
  }
  /* C reads own states only: their new indices keep the order. */
  size_t cnnz = s->C.rowptr ? s->C.rowptr[s->C.rows] : 0;
  if ((st = deco_spm_alloc(ctx, &t->C, s->C.rows, (int)N, cnnz)))
    return st;
  for (int i = 0; i < s->C.rows; i++) {
    for (size_t p = s->C.rowptr[i]; p < s->C.rowptr[i + 1]; p++) {
      t->C.col[p] = (int)map->state_of[s->C.col[p]];
      t->C.val[p] = s->C.val[p];
    }
    t->C.rowptr[i + 1] = s->C.rowptr[i + 1];
  }
  size_t dnnz = s->D.rowptr ? s->D.rowptr[s->D.rows] : 0;
  if ((st = deco_spm_alloc(ctx, &t->D, s->D.rows, s->D.cols, dnnz)))
    return st;
  for (int i = 0; i < s->D.rows; i++)
    t->D.rowptr[i + 1] = s->D.rowptr[i + 1];
  if (dnnz > 0) {
    memcpy(t->D.col, s->D.col, dnnz * sizeof(int));
    memcpy(t->D.val, s->D.val, dnnz * sizeof(double));
  }
  t->n = N;
  if (!(t->x0 = deco_alloc(ctx, N + 1, sizeof(double))))
    return DECO_ENOMEM;
  for (size_t i = 0; i < n; i++)
    t->x0[map->state_of[i]] = s->x0[i];
  for (size_t h = 0; h < l->nheld; h++)
    t->x0[map->held[h]] = t->x0[map->source[h]];
  if ((st = deco_system_names_alloc(ctx, t, s->nin, s->nout, ng)) ||
      (st = deco_system_copy_names(ctx, t->in_name, s->in_name, s->nin)) ||
      (st = deco_system_copy_names(ctx, t->out_name, s->out_name, s->nout)) ||
      (st = deco_system_copy_names(ctx, t->out_unit, s->out_unit, s->nout)))
    return st;
  for (int g = 0; g < ng; g++) {
    t->groups[g].first = l->first[g];
    t->groups[g].count = l->first[g + 1] - l->first[g];
    t->groups[g].nparts = 0;
    if (!(t->groups[g].name = deco_strdup(ctx, s->groups[g].name)))
      return DECO_ENOMEM;
  }
  return DECO_OK;
}

deco_system *deco_system_jacobi(deco_ctx *ctx, const deco_system *s, deco_jacobi_map *map) {
  if (map)
    memset(map, 0, sizeof *map);
  if (!s || !map) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_system_jacobi: no system or map");
    return NULL;
  }
  if (check_groups(ctx, s) != DECO_OK)
    return NULL;
  jlayout l;
  memset(&l, 0, sizeof l);
  deco_system *t = NULL;
  int st = jlayout_build(ctx, s, &l);
  if (!st && !(t = deco_system_new(ctx)))
    st = DECO_ENOMEM;
  if (!st)
    st = fill_jacobi(ctx, t, s, &l, map);
  jlayout_clear(&l);
  if (st) {
    if (st == DECO_ENOMEM && deco_ctx_status(ctx) == DECO_OK)
      DECO_RAISE(ctx, DECO_ENOMEM, "coupling = jacobi: out of memory");
    deco_system_free(t);
    deco_jacobi_map_clear(map);
    return NULL;
  }
  return t;
}

deco_system *deco_system_block(deco_ctx *ctx, const deco_system *s, size_t lo, size_t hi) {
  if (!s || lo >= hi || hi > s->n) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_system_block: no states [%zu, %zu)", lo, hi);
    return NULL;
  }
  for (size_t r = lo; r < hi; r++)
    for (size_t p = s->A.rowptr[r]; p < s->A.rowptr[r + 1]; p++)
      if ((size_t)s->A.col[p] < lo || (size_t)s->A.col[p] >= hi) {
        DECO_RAISE(ctx, DECO_EINVAL,
                   "deco_system_block: state %zu reads state %zu, outside [%zu, %zu)", r + 1,
                   (size_t)s->A.col[p] + 1, lo + 1, hi);
        return NULL;
      }
  deco_system *t = deco_system_new(ctx);
  if (!t)
    return NULL;
  size_t m = hi - lo, annz = s->A.rowptr[hi] - s->A.rowptr[lo];
  size_t bnnz = s->B.rowptr ? s->B.rowptr[hi] - s->B.rowptr[lo] : 0;
  const char *name = "sys";
  for (int g = 0; g < s->ngroups; g++)
    if (lo >= s->groups[g].first && lo < s->groups[g].first + s->groups[g].count)
      name = s->groups[g].name;
  int st = deco_spm_alloc(ctx, &t->A, (int)m, (int)m, annz);
  if (!st)
    st = deco_spm_alloc(ctx, &t->B, (int)m, s->B.cols, bnnz);
  if (!st)
    st = deco_spm_alloc(ctx, &t->C, 0, (int)m, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &t->D, 0, s->nin, 0);
  if (!st && !(t->x0 = deco_alloc(ctx, m, sizeof(double))))
    st = DECO_ENOMEM;
  if (!st) {
    size_t qa = 0, qb = 0;
    for (size_t i = 0; i < m; i++) {
      size_t r = lo + i;
      for (size_t p = s->A.rowptr[r]; p < s->A.rowptr[r + 1]; p++) {
        t->A.col[qa] = s->A.col[p] - (int)lo;
        t->A.val[qa++] = s->A.val[p];
      }
      t->A.rowptr[i + 1] = qa;
      if (s->B.rowptr)
        for (size_t p = s->B.rowptr[r]; p < s->B.rowptr[r + 1]; p++) {
          t->B.col[qb] = s->B.col[p];
          t->B.val[qb++] = s->B.val[p];
        }
      t->B.rowptr[i + 1] = qb;
      t->x0[i] = s->x0[r];
    }
    t->n = m;
    st = deco_system_names_alloc(ctx, t, s->nin, 0, 1);
  }
  if (!st)
    st = deco_system_copy_names(ctx, t->in_name, s->in_name, s->nin);
  if (!st) {
    t->groups[0].first = 0;
    t->groups[0].count = m;
    if (!(t->groups[0].name = deco_strdup(ctx, name)))
      st = DECO_ENOMEM;
  }
  if (st) {
    deco_system_free(t);
    return NULL;
  }
  return t;
}

deco_system *deco_system_homogeneous(deco_ctx *ctx, const deco_system *s) {
  if (!s) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_system_homogeneous: no system");
    return NULL;
  }
  deco_system *t = deco_system_new(ctx);
  if (!t)
    return NULL;
  size_t n = s->n, annz = s->A.rowptr ? s->A.rowptr[n] : 0;
  int st = deco_spm_alloc(ctx, &t->A, (int)n, (int)n, annz);
  if (!st)
    st = deco_spm_alloc(ctx, &t->B, (int)n, 0, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &t->C, 0, (int)n, 0);
  if (!st)
    st = deco_spm_alloc(ctx, &t->D, 0, 0, 0);
  if (!st && !(t->x0 = deco_alloc(ctx, n + 1, sizeof(double))))
    st = DECO_ENOMEM;
  if (!st) {
    memcpy(t->A.rowptr, s->A.rowptr, (n + 1) * sizeof(size_t));
    if (annz > 0) {
      memcpy(t->A.col, s->A.col, annz * sizeof(int));
      memcpy(t->A.val, s->A.val, annz * sizeof(double));
    }
    memcpy(t->x0, s->x0, n * sizeof(double));
    t->n = n;
    st = deco_system_names_alloc(ctx, t, 0, 0, s->ngroups);
  }
  for (int g = 0; !st && g < s->ngroups; g++) {
    t->groups[g] = s->groups[g];
    if (!(t->groups[g].name = deco_strdup(ctx, s->groups[g].name)))
      st = DECO_ENOMEM;
  }
  if (st) {
    deco_system_free(t);
    return NULL;
  }
  return t;
}
