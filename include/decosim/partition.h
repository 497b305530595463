/* decosim partition: the subsystems of an assembled system, the coupling
 * between them, and their placement on workers.
 *
 * A subsystem is the unit a computing environment distributes: a contiguous
 * range of states with its own rows of A (the diagonal block A_ii and the
 * coupling blocks A_ij).  By default there is one per state group of the
 * system, that is one per dynamic block (the sections of one block's
 * realisation stay together).  A block with `decompose BLOCK into N`
 * (deco_system_group_parts N > 1) is split into N subsystems by a graph
 * partitioner (METIS, k-way, on the symmetrised incidence graph of that
 * block's diagonal block of A, balancing the states and the nonzeros of each
 * part and cutting as few entries as it can).  The parts of a split block are
 * not index ranges of the original system, so the partition renumbers the
 * states: deco_partition_perm gives the order, deco_partition_system the
 * renumbered system whose state groups are the subsystems.
 *
 * Subsystems come in the order of the groups; the N parts of a split group in
 * the order of their first (lowest-numbered) states, each part's states in
 * increasing original index.  Every index below (subsystem, coupling,
 * worker, component) is 0-based; states are numbered in the permuted order.
 *
 * Workers get contiguous runs of subsystems (worker w holds subsystems
 * [deco_partition_worker_sub_first(w), ... + deco_partition_worker_nsub(w))),
 * so that each worker's states are one index range of the permuted system.
 * The runs minimise the largest per-worker load, a subsystem's load being
 * the work of one product with A: its nonzeros plus its states. */
#ifndef DECOSIM_PARTITION_H
#define DECOSIM_PARTITION_H

#include <stddef.h>

#include "decosim/core.h"
#include "decosim/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct deco_partition deco_partition;

/* The subsystems of sys (borrowed for the call; the partition keeps no
 * pointer into it), their coupling and their placement on `workers`
 * workers.  A group with a decompose request of N > 1 parts is split by
 * METIS_PartGraphKway with a fixed seed, so the same system always gives
 * the same parts.  A part METIS leaves empty (it may, for a block of few
 * states split into nearly as many parts) gets the last state of the
 * largest part.  Should METIS fail other than for memory, that block is
 * split into N contiguous ranges of states instead, with a warning in ctx
 * ("METIS could not split block B into N parts; ..."); either way the
 * result is N non-empty subsystems.  A system without states has no
 * subsystems, and then any number of workers, each with nothing.  Errors:
 * DECO_EINVAL (sys NULL, workers < 1, groups that do not cover the states in
 * order, or more workers than subsystems: "4 workers but only 2
 * subsystems; ..."), DECO_ELIMIT (a block too large for METIS' 32-bit
 * indices), DECO_ENOMEM, DECO_EINTERRUPT (the watch's stop flag, polled
 * between blocks).  METIS cannot poll: its calls are bracketed by
 * deco_ctx_block_begin/_end, and SIGTERM (which METIS would otherwise take
 * over) is held back in the calling thread until each call returns.  METIS
 * sets process-wide SIGABRT and SIGTERM actions while it runs (they are put
 * back after), so a program with other threads should build partitions of
 * split blocks before starting them, or with SIGTERM blocked in them.
 * Returns a new partition owned by the caller (deco_partition_free), or
 * NULL.  Time O(n + nnz) plus METIS' work on the split blocks. */
deco_partition *deco_partition_build(deco_ctx *ctx, const deco_system *sys, int workers);
/* NULL is a no-op. */
void deco_partition_free(deco_partition *p);

/* The states of the partitioned system. */
size_t deco_partition_nstates(const deco_partition *p);
/* The state order: entry i is the original index of permuted state i
 * (nstates entries, borrowed from p), or NULL when the order is the
 * original one (no block was split, or every split kept the order). */
const size_t *deco_partition_perm(const deco_partition *p);
/* A new system equal to sys (the system p was built from: DECO_EINVAL
 * when its state count differs) with its states in the partition's order
 * (deco_system_permute) and one state group per subsystem, named after it,
 * with no decompose request.  Always a new system, also when perm is NULL,
 * so that callers have one path; owned by the caller (deco_system_free).
 * NULL on failure (DECO_EINVAL, DECO_ENOMEM). */
deco_system *deco_partition_system(deco_ctx *ctx, const deco_partition *p, const deco_system *sys);

/* ---- Subsystems ----
 * The queries below read p (borrowed) and take indices in range, unchecked,
 * as the system's accessors do; strings are borrowed from p. */

int deco_partition_nsub(const deco_partition *p);
/* Its states [first, first + count), in the permuted order. */
size_t deco_partition_sub_first(const deco_partition *p, int i);
size_t deco_partition_sub_count(const deco_partition *p, int i);
/* The nonzeros of A stored in its rows (exact zeros stored by cancellation
 * included: a product touches them). */
size_t deco_partition_sub_nnz(const deco_partition *p, int i);
/* Its load for the placement: nnz + count. */
size_t deco_partition_sub_load(const deco_partition *p, int i);
/* Its name (borrowed from p): the block's name for a whole block, "B#k"
 * for part k (1-based) of a split block B. */
const char *deco_partition_sub_name(const deco_partition *p, int i);
/* The state group of the original system it comes from (its block). */
int deco_partition_sub_block_group(const deco_partition *p, int i);
/* Part number within a split block, 1..N; 0 for a whole block. */
int deco_partition_sub_part(const deco_partition *p, int i);
/* The worker it is placed on, 0..workers-1. */
int deco_partition_sub_worker(const deco_partition *p, int i);

/* How a subsystem is coupled to the others. */
enum deco_sub_coupling {
  DECO_SUB_INDEPENDENT = 0, /* no coupling in or out: it runs on its own */
  DECO_SUB_ONE_WAY = 1,     /* coupled, but in no loop: it feeds or is fed only */
  DECO_SUB_LOOP = 2         /* in a feedback loop with other subsystems */
};
int deco_partition_sub_coupling(const deco_partition *p, int i);
/* Whether it has no coupling in or out. */
int deco_partition_sub_independent(const deco_partition *p, int i);
/* The strongly connected component of the subsystem graph it belongs to
 * (deco_csr_scc over the graph with an edge to -> from for every coupling):
 * components are numbered so that each depends only on itself and earlier
 * ones; a component of two or more subsystems is a feedback loop. */
int deco_partition_sub_component(const deco_partition *p, int i);
int deco_partition_ncomponents(const deco_partition *p);
/* Subsystems in component k. */
int deco_partition_component_size(const deco_partition *p, int k);

/* ---- Coupling ---- */

/* One coupling per ordered pair (from, to) of distinct subsystems with at
 * least one stored entry of A in a row of `to` and a column of `from` (the
 * states of `to` read those of `from`), sorted by (to, from). */
int deco_partition_ncouplings(const deco_partition *p);
int deco_partition_coupling_from(const deco_partition *p, int k);
int deco_partition_coupling_to(const deco_partition *p, int k);
/* The entries of A in that block A_to,from. */
size_t deco_partition_coupling_entries(const deco_partition *p, int k);

/* ---- Placement ---- */

int deco_partition_workers(const deco_partition *p);
/* Worker w's subsystems [sub_first, sub_first + nsub) (nsub >= 1, except
 * in a system without states, where every worker has none). */
int deco_partition_worker_sub_first(const deco_partition *p, int w);
int deco_partition_worker_nsub(const deco_partition *p, int w);
/* Its states [first, first + count) in the permuted order. */
size_t deco_partition_worker_first(const deco_partition *p, int w);
size_t deco_partition_worker_count(const deco_partition *p, int w);
/* Its nonzeros of A and its load (the sums over its subsystems). */
size_t deco_partition_worker_nnz(const deco_partition *p, int w);
size_t deco_partition_worker_load(const deco_partition *p, int w);

/* The placement rule on its own: splits nsub items of the given loads (nsub
 * entries) into `workers` contiguous runs, each of at least one item, that
 * minimise the largest run's load (a binary search on that load, each
 * candidate tested greedily; among optimal splits, the one that fills the
 * earlier workers first).  first gets workers + 1 entries: run w is items
 * [first[w], first[w + 1]), first[0] = 0, first[workers] = nsub; nsub == 0
 * gives `workers` empty runs.  Errors: DECO_EINVAL (workers < 1, nsub < 0,
 * 0 < nsub < workers: "4 workers but only 2 subsystems; ..."), raised in
 * ctx.  Borrows its arrays; allocates nothing.  Time O(nsub log(total
 * load)). */
int deco_partition_place(deco_ctx *ctx, const size_t *load, int nsub, int workers, int *first);

#ifdef __cplusplus
}
#endif
#endif
