/* The split of one block into N parts by METIS (Karypis & Kumar, "A fast and
 * high quality multilevel scheme for partitioning irregular graphs", SIAM J.
 * Sci. Comput. 20(1), 1998; multi-constraint k-way: Karypis & Kumar,
 * "Multilevel algorithms for multi-constraint graph partitioning", SC 1998).
 *
 * The graph is the incidence graph of the block's diagonal block of A made
 * symmetric (METIS needs an undirected graph: x_r reading x_c and x_c reading
 * x_r both make the edge {r, c}), with no self loops.  Each vertex carries
 * two weights, 1 and the nonzeros of its whole row of A, so that the parts
 * are balanced in states (the vector a worker holds) and in the work of a
 * product at once; the edge cut, which METIS minimises, is the coupling
 * between the parts.  The seed is fixed: METIS then gives the same parts for
 * the same graph on every run.
 *
 * METIS 5.1 traps SIGABRT and SIGTERM with signal(2) during each call (its
 * error path longjmps out of the handler) and restores them with signal(2),
 * which would replace the program's handler flags (decosim's CLI installs
 * its handlers with sigaction, without SA_RESTART, so that an open(2) of a
 * FIFO ends with EINTR).  Around the call the two actions are saved and put
 * back with sigaction, and SIGTERM is blocked so that it reaches the
 * program's own handler once METIS has returned, not METIS' longjmp.
 * METIS' own error path raises SIGTERM too (gk_errexit); with SIGTERM
 * blocked that raise would stay pending and end the program as if a user
 * had sent it, so no option that can fail on valid input is used: in
 * particular not METIS_OPTION_CONTIG, which is an error for a graph of
 * several components (a block of uncoupled states).  It would not pay on
 * the chain benchmark either: 14 couplings instead of 16, but 74 entries
 * cut instead of 72 and parts of 412 to 515 states instead of 468 to 512. */
#include <metis.h>
#include <signal.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "partition/partition_impl.h"

/* The seed of METIS' random choices (any fixed value: determinism). */
#define SPLIT_SEED 20150601

static int cmp_idx(const void *a, const void *b) {
  idx_t x = *(const idx_t *)a, y = *(const idx_t *)b;
  return (x > y) - (x < y);
}

/* The graph in METIS' CSR form, for count vertices. */
typedef struct graph {
  idx_t *xadj, *adj, *vwgt;
  idx_t ncon;
} graph;

static void graph_free(graph *g) {
  deco_free(g->xadj);
  deco_free(g->adj);
  deco_free(g->vwgt);
}

/* Counts (pass 0) or fills (pass 1) both directions of every off-diagonal
 * entry of the block; xadj[i + 1] counts vertex i's edges in pass 0, and in
 * pass 1 xadj[i] is where its next edge goes. */
static void edges(deco_csr A, size_t first, size_t count, graph *g, int pass) {
  for (size_t i = 0; i < count; i++) {
    size_t r = first + i;
    for (size_t q = A.rowptr[r]; q < A.rowptr[r + 1]; q++) {
      size_t c = (size_t)A.col[q];
      if (c < first || c >= first + count || c == r)
        continue;
      size_t j = c - first;
      if (pass == 0) {
        g->xadj[i + 1]++;
        g->xadj[j + 1]++;
      } else {
        g->adj[g->xadj[i]++] = (idx_t)j;
        g->adj[g->xadj[j]++] = (idx_t)i;
      }
    }
  }
}

/* Sorts each vertex's neighbours and drops repeats (an entry and its
 * transpose give the same edge twice). */
static void dedupe(graph *g, size_t count) {
  size_t w = 0, start = 0;
  for (size_t i = 0; i < count; i++) {
    size_t end = (size_t)g->xadj[i + 1];
    qsort(g->adj + start, end - start, sizeof(idx_t), cmp_idx);
    g->xadj[i] = (idx_t)w;
    for (size_t q = start; q < end; q++)
      if (q == start || g->adj[q] != g->adj[q - 1])
        g->adj[w++] = g->adj[q];
    start = end;
  }
  g->xadj[count] = (idx_t)w;
}

static int build_graph(deco_ctx *ctx, deco_csr A, size_t first, size_t count, const char *name,
                       graph *g) {
  size_t entries = A.rowptr[first + count] - A.rowptr[first];
  if (count > (size_t)INT32_MAX / 2 || entries > (size_t)INT32_MAX / 2)
    return DECO_RAISE(ctx, DECO_ELIMIT,
                      "block %s is too large to split (%zu states, %zu nonzeros; METIS takes "
                      "at most %d of each)",
                      name, count, entries, INT32_MAX / 2);
  g->xadj = deco_alloc(ctx, count + 1, sizeof(idx_t));
  g->vwgt = g->xadj ? deco_alloc(ctx, 2 * count, sizeof(idx_t)) : NULL;
  if (!g->vwgt)
    return DECO_ENOMEM;
  edges(A, first, count, g, 0);
  for (size_t i = 0; i < count; i++)
    g->xadj[i + 1] += g->xadj[i];
  if (!(g->adj = deco_alloc(ctx, (size_t)g->xadj[count] + 1, sizeof(idx_t))))
    return DECO_ENOMEM;
  edges(A, first, count, g, 1);
  /* Pass 1 moved each xadj[i] to the end of vertex i's edges, which is
   * where vertex i + 1's start; shift back. */
  for (size_t i = count; i > 0; i--)
    g->xadj[i] = g->xadj[i - 1];
  g->xadj[0] = 0;
  dedupe(g, count);
  /* A block whose rows are all empty has nothing for the second weight to
   * balance (and METIS divides by each weight's total). */
  size_t total = 0;
  for (size_t i = 0; i < count; i++) {
    size_t nz = A.rowptr[first + i + 1] - A.rowptr[first + i];
    g->vwgt[2 * i] = 1;
    g->vwgt[2 * i + 1] = (idx_t)nz;
    total += nz;
  }
  g->ncon = 2;
  if (total == 0) {
    g->ncon = 1;
    for (size_t i = 0; i < count; i++)
      g->vwgt[i] = 1;
  }
  return DECO_OK;
}

/* METIS_PartGraphKway with the program's SIGABRT and SIGTERM actions kept
 * (see the opening comment). */
static int call_metis(deco_ctx *ctx, graph *g, size_t count, int nparts, idx_t *part) {
  idx_t nv = (idx_t)count, np = (idx_t)nparts, objval = 0;
  idx_t options[METIS_NOPTIONS];
  METIS_SetDefaultOptions(options);
  options[METIS_OPTION_SEED] = SPLIT_SEED;
  options[METIS_OPTION_NUMBERING] = 0;
  struct sigaction old_abrt, old_term;
  sigset_t term, old_mask;
  sigemptyset(&term);
  sigaddset(&term, SIGTERM);
  int masked = pthread_sigmask(SIG_BLOCK, &term, &old_mask) == 0;
  sigaction(SIGABRT, NULL, &old_abrt);
  sigaction(SIGTERM, NULL, &old_term);
  deco_ctx_block_begin(ctx);
  int rc = METIS_PartGraphKway(&nv, &g->ncon, g->xadj, g->adj, g->vwgt, NULL, NULL, &np, NULL, NULL,
                               options, &objval, part);
  deco_ctx_block_end(ctx);
  sigaction(SIGABRT, &old_abrt, NULL);
  sigaction(SIGTERM, &old_term, NULL);
  if (masked)
    pthread_sigmask(SIG_SETMASK, &old_mask, NULL);
  return rc;
}

/* Fills every empty part with one state taken from the largest part (the
 * first such part, its last state): a block of few states split into
 * nearly as many parts is where METIS' k-way refinement leaves parts empty
 * (about one small random case in six), and there a state more or less in
 * a part is all the balance there is.  The largest part has two states or
 * more while a part is empty, as nparts <= count. */
static void fill_empty(size_t count, int nparts, idx_t *part, int *size) {
  for (int q = 0; q < nparts; q++) {
    if (size[q] > 0)
      continue;
    int big = 0;
    for (int k = 1; k < nparts; k++)
      big = size[k] > size[big] ? k : big;
    size_t i = count;
    while (i > 0 && part[i - 1] != big)
      i--;
    part[i - 1] = q;
    size[big]--;
    size[q]++;
  }
}

/* Renumbers the parts in the order of their first states.  METIS' part
 * numbers are arbitrary labels; in this order part 1 holds the block's first
 * state, and parts that start near each other (on a chain or a grid, mostly
 * neighbours) are numbered near each other, which is what the placement's
 * contiguous runs of subsystems keep together.  map has nparts entries. */
static void relabel(size_t count, int nparts, idx_t *part, int *map) {
  int next = 0;
  for (int q = 0; q < nparts; q++)
    map[q] = -1;
  for (size_t i = 0; i < count; i++) {
    if (map[part[i]] < 0)
      map[part[i]] = next++;
    part[i] = map[part[i]];
  }
}

/* N contiguous ranges of as equal sizes as can be: state i in part
 * floor(i N / count), each part non-empty as N <= count. */
static void contiguous(size_t count, int nparts, int *part) {
  for (size_t i = 0; i < count; i++)
    part[i] = (int)(i * (size_t)nparts / count);
}

int deco_partition_split(deco_ctx *ctx, deco_csr A, size_t first, size_t count, int nparts,
                         const char *name, int *part) {
  graph g;
  memset(&g, 0, sizeof g);
  int st = build_graph(ctx, A, first, count, name, &g);
  idx_t *mp = st ? NULL : deco_alloc(ctx, count, sizeof(idx_t));
  int *size = mp ? deco_alloc(ctx, (size_t)nparts, sizeof(int)) : NULL;
  if (!st && !size)
    st = DECO_ENOMEM;
  int rc = st ? METIS_OK : call_metis(ctx, &g, count, nparts, mp);
  if (!st && rc == METIS_ERROR_MEMORY)
    st = DECO_RAISE(ctx, DECO_ENOMEM, "out of memory splitting block %s", name);
  if (!st) {
    int failed = rc != METIS_OK;
    for (size_t i = 0; !failed && i < count; i++) {
      if (mp[i] < 0 || mp[i] >= nparts)
        failed = 1;
      else
        size[mp[i]]++;
    }
    if (failed) {
      deco_ctx_warn(ctx, DECO_NOLOC,
                    "METIS could not split block %s into %d parts; split into %d ranges of "
                    "consecutive states instead",
                    name, nparts, nparts);
      contiguous(count, nparts, part);
    } else {
      fill_empty(count, nparts, mp, size);
      relabel(count, nparts, mp, size);
      for (size_t i = 0; i < count; i++)
        part[i] = (int)mp[i];
    }
  }
  deco_free(size);
  deco_free(mp);
  graph_free(&g);
  return st;
}
