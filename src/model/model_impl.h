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

/* What a realisation knows about its block beyond the coefficients: the
 * name and place for a warning, and for zpk the roots as given.  Borrowed
 * for the call.  Zeros and poles are given as the user wrote them: real
 * values (im == 0) and complete conjugate pairs (deco_model_set_zpk checks
 * the pairing); the member with im > 0 of each pair is used. */
typedef struct deco_realize_info {
  const char *name; /* the block's name; NULL: "a transfer function" */
  deco_loc loc;     /* where a warning points */
  int roots_given;  /* nonzero: zre/zim/nz, pre/pim/np and k below */
  const double *zre, *zim, *pre, *pim;
  int nz, np; /* np must equal tf->n */
  double k;   /* gain of k prod(s - z) / prod(s - p) */
} deco_realize_info;

/* Realises a normalised transfer function as a one-input one-output LTI
 * system (n = tf->n states, always: no cancellation).  The one place that
 * chooses the realisation:
 * - the controllable canonical (companion) form when n <= 4 and its matrix
 *   is well scaled (||A||_1 <= 1024 |a0|^(1/n), which bounds ||A||_1 by
 *   1024 times the spectral radius); realize.c explains why it is kept there;
 * - otherwise a cascade of first- and second-order sections built from the
 *   poles and zeros (deco_realize_cascade).
 * info may be NULL (no name, roots found from the coefficients); the
 * companion form, where chosen, uses the coefficients only.  Warns
 * (deco_ctx_warn at info->loc) when the roots found reproduce the
 * coefficients poorly: "realisation of block G is ill-conditioned (...):
 * expect reduced accuracy".  Allocates out's matrices (and scratch freed
 * before return); on failure out is cleared.  Errors: DECO_ENOMEM,
 * DECO_ELAPACK (the QR algorithm did not converge), DECO_EVALUE (a section
 * gain overflows), DECO_EINVAL (info's roots do not match tf). */
int deco_realize_block(deco_ctx *ctx, const deco_tfcoef *tf, const deco_realize_info *info,
                       deco_lti *out);
/* deco_realize_block without info. */
int deco_realize_tf(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out);
/* The two realisations, whatever the order (for tests and comparisons).
 * Companion (Kailath 1980, 2.1): x_i' = x_{i+1}, x_n' = -a.x + u,
 * y = b.x + d u.  Cascade: sections in series, A block lower-triangular,
 * each section's input the previous section's output including its
 * feed-through; the last section's output is y. */
int deco_realize_companion(deco_ctx *ctx, const deco_tfcoef *tf, deco_lti *out);
int deco_realize_cascade(deco_ctx *ctx, const deco_tfcoef *tf, const deco_realize_info *info,
                         deco_lti *out);

/* ---- Roots of real polynomials (realize_roots.c) ---- */

/* Roots as representatives: entry i is the real root re[i] when im[i] == 0,
 * the pair re[i] +- j im[i] when im[i] > 0.  deg counts the roots (a pair
 * twice); count <= deg entries are used.  The arrays are owned. */
typedef struct deco_rootset {
  int deg, count;
  double *re, *im;
} deco_rootset;

/* Room for deg roots, none yet.  Raises DECO_ENOMEM (r is then empty). */
int deco_rootset_alloc(deco_ctx *ctx, deco_rootset *r, int deg);
/* Frees the arrays and zeroes the struct; safe on a zeroed struct. */
void deco_rootset_clear(deco_rootset *r);
/* The roots of c[0] + c[1] s + ... + c[deg] s^deg (finite, c[deg] != 0)
 * into out (allocated here): exact zero roots deflated first, then the
 * eigenvalues of the balanced companion matrix (LAPACK dgeev), the simple
 * ones polished by Newton steps on the polynomial with residuals from the
 * compensated Horner scheme in long double.  *backward (may be NULL)
 * gets the backward error of the result as a factorisation of c:
 *   max_i |coef_i(c[deg] prod(s - r)) - c[i]| / coef_i(|c[deg]| prod(s + |r|)),
 * each coefficient measured against the size its rounding has in a
 * product of linear factors (1e-16 for Butterworth's of order 20).  Time
 * O(deg^3) (dgeev) plus O(deg^2) per polishing sweep; 1 s at degree 1000.
 * Errors: DECO_ENOMEM, DECO_ELAPACK. */
int deco_realize_roots(deco_ctx *ctx, const double *c, int deg, deco_rootset *out,
                       double *backward);
/* The backward error above of the root set r against c, into *eta.
 * Allocates scratch (DECO_ENOMEM). */
int deco_realize_backward_error(deco_ctx *ctx, const double *c, int deg, const deco_rootset *r,
                                double *eta);

/* ---- The model's insides (model.c) ---- */

typedef struct deco_mblock {
  char *name;
  deco_loc decl, def;
  int kind;        /* enum deco_block_kind */
  deco_sigref *in; /* lti.nin signals feeding the input ports */
  deco_lti lti;
  double *x0;     /* lti.n entries (ss, or tf/zpk given y0; NULL means zero) */
  deco_tfcoef tf; /* tf and zpk */
  deco_model_delay *delays; /* the Pade delays inside its transfer function */
  int ndelays;
  double *free_num, *free_den; /* its delay-free part, when the delays are factors */
  int free_nd, free_dd;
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
/* dst[i] = a copy of src[i] for i < n (the names of another system). */
int deco_system_copy_names(deco_ctx *ctx, char **dst, char *const *src, int n);

#endif
