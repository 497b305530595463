/* Internals of the model module shared by its files: owned sparse matrices,
 * the per-block realisation, and the insides of deco_model and deco_system.
 * Nothing outside src/model includes this. */
#ifndef DECOSIM_MODEL_IMPL_H
#define DECOSIM_MODEL_IMPL_H

#include <stddef.h>

#include "decosim/core.h"
#include "decosim/model.h"

/* ---- Owned CSR matrices (spm.c) ---- */

/* A rows-by-cols CSR matrix that owns its arrays: rowptr has rows + 1
 * entries, col/val have rowptr[rows] entries, columns sorted within a row and
 * unique.  A zeroed struct is a valid empty 0-by-0 matrix. */
typedef struct deco_spm {
  int rows, cols;
  size_t *rowptr;
  int *col;
  double *val;
} deco_spm;

/* Storage for a rows-by-cols matrix with room for nnz entries; rowptr is
 * zeroed (an empty matrix until the caller fills it).  Raises DECO_ENOMEM. */
int deco_spm_alloc(deco_ctx *ctx, deco_spm *m, int rows, int cols, size_t nnz);
/* Frees the arrays and zeroes the struct; safe on a zeroed struct. */
void deco_spm_clear(deco_spm *m);
/* Builds m from nnz triplets (row, col, val), 0-based and in range (the
 * caller checks).  Sorts columns within each row and sums duplicates in the
 * order the triplets are given (so the result's bits depend only on that
 * order): a counting sort into rows, then a stable sort of each row.
 * Exact zeros are kept.  Allocates; on failure m is zeroed. */
int deco_spm_from_triplets(deco_ctx *ctx, deco_spm *m, int rows, int cols, size_t nnz,
                           const int *row, const int *col, const double *val);
/* Stable sort of len (index, value) pairs by index: insertion for short
 * runs, a bottom-up merge sort (scratch allocated) for long ones; already
 * sorted input costs one scan. */
int deco_sort_pairs(deco_ctx *ctx, int *idx, double *val, size_t len);
/* Sorts every row of m (rowptr, col, val filled, columns in any order) by
 * column, stably, then sums equal columns in that order and closes the gaps
 * (rowptr[rows] may shrink). */
int deco_spm_finish_rows(deco_ctx *ctx, deco_spm *m);
/* Checks a deco_coo (dimensions within 0..max_dim, indices in range, values
 * finite) and builds m from it.  Errors are raised at loc naming the matrix
 * (what, e.g. "A"): DECO_ELIMIT, DECO_EMODEL for an index out of range,
 * DECO_EVALUE for a non-finite value. */
int deco_spm_from_coo(deco_ctx *ctx, deco_spm *m, const deco_coo *c, const char *what, deco_loc loc,
                      int max_dim);
/* The borrowed view of m. */
deco_csr deco_spm_view(const deco_spm *m);

/* ---- A block's realisation (realize.c) ---- */

/* A block as a local LTI system: n states, nin input ports, nout outputs,
 *   x' = A x + B u,  y = C x + D u.
 * gain and sum blocks have n = 0 and only D. */
typedef struct deco_lti {
  int n, nin, nout;
  deco_spm A, B, C, D;
} deco_lti;

void deco_lti_clear(deco_lti *s);

/* A proper transfer function normalised to a monic denominator:
 *   G(s) = d + (b[0] + ... + b[n-1] s^(n-1)) / (a[0] + ... + a[n-1] s^(n-1) + s^n). */
typedef struct deco_tfcoef {
  int n;
  double *a, *b; /* n entries each; owned */
  double d;
} deco_tfcoef;

/* Realises a normalised transfer function as a one-input one-output LTI
 * system.  The one place that chooses the realisation (today the
 * controllable canonical form), so that another can be swapped in. */
int deco_realize_tf(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out);

/* ---- The model's insides (model.c) ---- */

typedef struct deco_mblock {
  char *name;
  deco_loc decl, def;
  int kind;        /* enum deco_block_kind */
  deco_sigref *in; /* lti.nin signals feeding the input ports */
  deco_lti lti;
  double *x0;     /* lti.n entries (ss only; NULL means zero) */
  deco_tfcoef tf; /* tf and zpk */
} deco_mblock;

typedef struct deco_minput {
  char *name;
  deco_loc loc;
} deco_minput;

typedef struct deco_moutput {
  char *name, *unit;
  deco_sigref sig;
  deco_loc loc;
} deco_moutput;

typedef struct deco_mdecomp {
  int block, nparts;
  deco_loc loc;
} deco_mdecomp;

/* Open-addressing hash table of names to indices (kind in the high bit). */
typedef struct deco_names {
  size_t cap, count;
  int *slot; /* cap entries: -1 empty, else an encoded entry */
} deco_names;

struct deco_model {
  deco_minput *inputs;
  int ninputs, cap_inputs;
  deco_mblock *blocks;
  int nblocks, cap_blocks;
  deco_moutput *outputs;
  int noutputs, cap_outputs;
  deco_mdecomp *decomp;
  int ndecomp, cap_decomp;
  deco_names names;    /* inputs and blocks */
  deco_names outnames; /* outputs */
  char **files;        /* interned source file names for locs */
  int nfiles, cap_files;
};

/* Replaces loc->file with the model's own copy of the string. */
int deco_model_intern(deco_ctx *ctx, deco_model *m, deco_loc *loc);
/* The block about to be defined, in *out: checks the index and that it is
 * not yet defined. */
int deco_model_begin_set(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, deco_mblock **out);
/* Checks a signal reference's form (kind, non-negative index, port 0 for an
 * input) and copies it with its loc interned.  Ranges are checked at
 * assembly, when every declaration is known. */
int deco_model_copy_sig(deco_ctx *ctx, deco_model *m, deco_sigref *dst, const deco_sigref *src);

/* ---- The system's insides (system.c) ---- */

typedef struct deco_sgroup {
  size_t first, count;
  char *name;
  int nparts; /* requested by decompose; 0 when none */
} deco_sgroup;

struct deco_system {
  size_t n;
  int nin, nout;
  deco_spm A, B, C, D;
  double *x0;
  deco_sgroup *groups;
  int ngroups;
  char **out_name, **out_unit; /* nout each */
  char **in_name;              /* nin */
};

/* An empty system (all zero) to be filled by from_coo or assembly. */
deco_system *deco_system_new(deco_ctx *ctx);
/* Allocates the name arrays (nin inputs, nout outputs) and the groups. */
int deco_system_names_alloc(deco_ctx *ctx, deco_system *s, int nin, int nout, int ngroups);

#endif
