/* Internals of the partition stage shared by its files: the partition's
 * insides (partition.c) and the split of one block by METIS (split.c).
 * Nothing outside src/partition includes this. */
#ifndef DECOSIM_PARTITION_IMPL_H
#define DECOSIM_PARTITION_IMPL_H

#include <stddef.h>

#include "decosim/core.h"
#include "decosim/model.h"
#include "decosim/partition.h"

typedef struct deco_psub {
  size_t first, count, nnz; /* permuted states [first, first + count) */
  char *name;
  int group, part; /* original group; part 1..N of a split, 0 for whole */
  int worker, comp, coupling;
} deco_psub;

typedef struct deco_pcoupling {
  int from, to;
  size_t entries;
} deco_pcoupling;

struct deco_partition {
  size_t n;
  size_t *perm; /* n entries, or NULL for the identity */
  deco_psub *sub;
  int nsub;
  deco_pcoupling *coup;
  int ncoup;
  int *comp_size; /* ncomp */
  int ncomp;
  int workers;
  int *wsub; /* workers + 1: worker w has subsystems [wsub[w], wsub[w + 1]) */
};

/* Splits the count states of a group starting at first into nparts parts
 * (1 < nparts <= count): part[i] in 0..nparts-1 for state first + i, every
 * part non-empty.  By METIS_PartGraphKway on the symmetrised incidence graph
 * of A's diagonal block over those states (exact zeros stored in A count as
 * entries, as they do for the products), two vertex weights (1 and the
 * row's nonzeros in A), a fixed seed; parts are numbered in the order of
 * their first states.  A part METIS leaves empty gets a
 * state of the largest part; when METIS fails other than for memory, the
 * parts are contiguous ranges, with a warning naming the block (name).
 * Errors: DECO_ENOMEM, DECO_ELIMIT. */
int deco_partition_split(deco_ctx *ctx, deco_csr A, size_t first, size_t count, int nparts,
                         const char *name, int *part);

#endif
