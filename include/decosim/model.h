/* decosim model: blocks (tf, zpk, ss, gain, sum), their connections, the
 * recorded outputs, and assembly into one sparse LTI system.
 *
 * A model is built in two phases so that signals may name blocks declared
 * later: deco_model_declare_* gives every input and block its index, then
 * deco_model_set_* gives each block its definition, with its input signals as
 * deco_sigref values.  Every declaration carries the deco_loc of its statement
 * so that assembly errors (algebraic loops, dimension mismatches) point at the
 * model file.  The model copies everything it is given (it borrows nothing
 * after a call returns). */
#ifndef DECOSIM_MODEL_H
#define DECOSIM_MODEL_H

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/dense.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct deco_model deco_model;

enum deco_sigkind { DECO_SIG_INPUT = 1, DECO_SIG_BLOCK = 2 };

/* A signal: an environment input (index into the model's inputs), or output
 * port (0-based) of a block.  loc is where the reference is written. */
typedef struct deco_sigref {
  int kind;  /* enum deco_sigkind */
  int index; /* input or block index */
  int port;  /* 0-based output of a block; 0 for inputs */
  deco_loc loc;
} deco_sigref;

/* Largest number of states a model may assemble to, and the largest dimension
 * a matrix may have (DECO_ELIMIT beyond). */
#define DECO_MAX_STATES 20000000

deco_model *deco_model_alloc(deco_ctx *ctx);
void deco_model_free(deco_model *m);

/* Declare an input (the signal itself lives in the environment, at the same
 * index).  Returns the index (>= 0) or a negative status. */
int deco_model_declare_input(deco_ctx *ctx, deco_model *m, const char *name, deco_loc loc);
/* Declare a block; its definition follows with a deco_model_set_* call.
 * Inputs and blocks share one namespace: a name declared twice is
 * DECO_EMODEL "u is already declared" at the second loc, with a note at the
 * first; an empty name is DECO_EINVAL, one over 255 bytes DECO_ELIMIT. */
int deco_model_declare_block(deco_ctx *ctx, deco_model *m, const char *name, deco_loc loc);
/* Index of an input or block by name, and its kind; -1 when unknown. */
int deco_model_lookup(const deco_model *m, const char *name, int *kind);

/* Every setter: block must be a declared, not yet defined block (DECO_EINVAL
 * for a bad index, DECO_EMODEL "block G is already defined" with a note at
 * the first definition).  A setter that fails leaves the block undefined, so
 * it may be set again.  Signal references are checked for form here and for
 * range at assembly. */

/* tf: num/den ascending coefficients.  Errors: improper (deg num > deg den,
 * DECO_EMODEL at loc: "transfer function is improper: numerator degree 3 >
 * denominator degree 2"), zero denominator, non-finite coefficient.  Leading
 * zero coefficients are trimmed first. */
int deco_model_set_tf(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                      const double *num, int num_deg, const double *den, int den_deg,
                      deco_sigref in);
/* zpk: k * prod(s - z) / prod(s - p).  Complex values come in conjugate pairs
 * (DECO_EMODEL otherwise); more zeros than poles is improper. */
int deco_model_set_zpk(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                       const double *zre, const double *zim, int nz,
                       const double *pre, const double *pim, int np, double k,
                       deco_sigref in);
/* ss: A n-by-n, B n-by-nin, C nout-by-n, D nout-by-nin or NULL (zero), x0 with
 * n entries or NULL (zero).  Dimension mismatches are DECO_EMODEL errors at the
 * loc of the offending matrix (aloc, bloc, cloc, dloc), naming both sizes
 * ("B has 3 rows but A is 2-by-2", "B has 1 column but the block has 2 input
 * signals", "C has 3 columns but A is 2-by-2", "D has 2 rows but C has 1");
 * an entry outside its matrix is DECO_EMODEL, a non-finite value
 * DECO_EVALUE, a dimension beyond DECO_MAX_STATES DECO_ELIMIT, each at that
 * matrix's loc.  Triplets are copied (duplicates summed). */
typedef struct deco_ss_def {
  const deco_coo *A, *B, *C, *D;
  const double *x0;
  deco_loc aloc, bloc, cloc, dloc, x0loc;
  int nin;
  const deco_sigref *in;
  /* Entries in x0 when the caller knows them, checked against n
   * (DECO_EMODEL at x0loc: "x0 has 3 entries but A is 2-by-2"); 0 means
   * "n entries, unchecked".  Last, so that initialisers written without it
   * leave it 0. */
  int x0_len;
} deco_ss_def;
int deco_model_set_ss(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                      const deco_ss_def *def);
/* The polynomials of zpk(zeros, poles, gain = k), as a zpk block stores
 * them: num = k prod(s - z) (nz + 1 ascending coefficients) and
 * den = prod(s - p) (np + 1), each conjugate pair as the real quadratic
 * s^2 - 2 Re(z) s + |z|^2 of the pair's mean (caller's storage).  Errors at
 * loc, as deco_model_set_zpk's: a non-finite value, a complex value without
 * its conjugate, more zeros than poles, a degree beyond the limit;
 * DECO_ENOMEM. */
int deco_zpk_polys(deco_ctx *ctx, deco_loc loc, const double *zre, const double *zim, int nz,
                   const double *pre, const double *pim, int np, double k, double *num,
                   double *den);

/* Initial conditions of a tf or zpk block given as its output and
 * derivatives at t = 0-, y0 = [y, y', y'', ...] (len entries, 1 <= len <= n,
 * the block's order; the derivatives not given are 0): the state x0 with
 * C A^k x0 = y0[k], k = 0..n-1, for the block's realisation (A, C), so the
 * response does not depend on the realisation chosen.  At 0- the inputs
 * are 0, so D does not enter.  Call after deco_model_set_tf/_zpk.  Errors
 * (DECO_EMODEL at loc): a block that is not tf/zpk or has no states, a
 * length that does not fit its order, and a realisation that is not
 * observable (its observability matrix has reciprocal condition number
 * below 1e-13 in the 1-norm: numerator and denominator share a factor) with
 * a note suggesting minreal; DECO_EVALUE for a non-finite entry. */
int deco_model_set_y0(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, const double *y0,
                      int len);

/* A dead time inside a block's transfer function, replaced there by its
 * [order/order] Pade approximant (the language's delay(T, order = N)): kept
 * so that check can say what the approximation costs.  loc is the call. */
typedef struct deco_model_delay {
  double T;
  int order;
  deco_loc loc;
} deco_model_delay;
/* Records one for a defined block (copied; loc interned). */
int deco_model_add_delay(deco_ctx *ctx, deco_model *m, int block, const deco_model_delay *d);
/* The delays recorded for block b (borrowed; *n of them, 0 and NULL when none). */
const deco_model_delay *deco_model_block_delays(const deco_model *m, int b, int *n);
/* The block's transfer function without its delays, R, when the block is R
 * times the delays' Pade factors (so that the true response is R's
 * shifted by the total dead time); not set when a delay sits inside a loop
 * or a sum.  Coefficients ascending, copied.  The getter returns 0 and
 * leaves its arguments alone when none was set, else 1 with borrowed
 * arrays. */
int deco_model_set_delay_free(deco_ctx *ctx, deco_model *m, int block, const double *num, int nd,
                              const double *den, int dd);
int deco_model_block_delay_free(const deco_model *m, int b, const double **num, int *nd,
                                const double **den, int *dd);

int deco_model_set_gain(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                        double k, deco_sigref in);
/* sum: y = sum_i coef[i] * sig[i].  n >= 1. */
int deco_model_set_sum(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, int n,
                       const double *coef, const deco_sigref *sig);

/* An output: a label (unique among outputs: a repeat is DECO_EMODEL "output
 * y is already defined" with a note at the first), an optional unit ("" or
 * NULL for none). */
int deco_model_add_output(deco_ctx *ctx, deco_model *m, const char *name, const char *unit,
                          deco_sigref sig, deco_loc loc);
/* decompose BLOCK into N: kept for the partition stage. */
int deco_model_add_decompose(deco_ctx *ctx, deco_model *m, int block, int nparts, deco_loc loc);

int deco_model_ninputs(const deco_model *m);
int deco_model_nblocks(const deco_model *m);
int deco_model_noutputs(const deco_model *m);
const char *deco_model_input_name(const deco_model *m, int i);
const char *deco_model_block_name(const deco_model *m, int b);
int deco_model_ndecompose(const deco_model *m);

/* Kinds of blocks; a declared block that was never set is DECO_BLOCK_UNDEFINED. */
enum deco_block_kind {
  DECO_BLOCK_UNDEFINED = 0,
  DECO_BLOCK_TF = 1,
  DECO_BLOCK_ZPK = 2,
  DECO_BLOCK_SS = 3,
  DECO_BLOCK_GAIN = 4,
  DECO_BLOCK_SUM = 5
};
int deco_model_block_kind(const deco_model *m, int b);
/* States of a block as realised (0 for gain and sum), its input ports and
 * outputs; 0 for an undefined block. */
int deco_model_block_nstates(const deco_model *m, int b);
int deco_model_block_ninputs(const deco_model *m, int b);
int deco_model_block_noutputs(const deco_model *m, int b);
deco_loc deco_model_block_loc(const deco_model *m, int b);
/* A tf or zpk block's transfer function as stored: normalised to a monic
 * denominator with the feed-through split off,
 *   G(s) = d + (b[0] + ... + b[n-1] s^(n-1)) / (a[0] + ... + a[n-1] s^(n-1) + s^n).
 * *a and *b are borrowed (n entries, valid while the model lives).  Returns
 * n, or -1 (outputs untouched) when the block is not a tf or zpk. */
int deco_model_block_tf(const deco_model *m, int b, const double **a, const double **bnum,
                        double *d);
/* The i-th decompose request (i < deco_model_ndecompose): its block, N and
 * place. */
int deco_model_decompose_block(const deco_model *m, int i);
int deco_model_decompose_parts(const deco_model *m, int i);
deco_loc deco_model_decompose_loc(const deco_model *m, int i);

/* ---- The assembled system ---- */

typedef struct deco_system deco_system;

/* Assemble: every tf/zpk block realised when it was set (companion form up to
 * order 4 when well scaled, else a cascade of first- and second-order
 * sections: src/model/realize.c),
 * eliminate gains and sums, resolve every connection, and build
 *   x' = A x + B u,  y = C x + D u
 * with u the model's inputs (in declaration order) and y the outputs (the
 * output statements in order, or every block's first output when there are
 * none).  States are grouped per dynamic block, contiguous, in declaration
 * order.  Errors, each at the offending statement: an undefined block, a port
 * beyond a block's outputs, an input count mismatch, an algebraic loop (a cycle
 * of feed-through paths; the error names the first block, notes name the
 * others), no blocks, more than DECO_MAX_STATES states. */
/* Details of the contract:
 * - Feed-through is tracked per output port: an edge runs from a signal to
 *   an output whose D row is nonzero on the port it feeds (gains and sums
 *   always, with a nonzero coefficient).  A cycle is reported as DECO_EMODEL
 *   "algebraic loop through blocks C, A, B" at the first of its blocks in
 *   declaration order, the others listed in signal-flow order from there,
 *   each with a note "block A is part of the loop" at its declaration.
 * - "block Q is declared but never defined" at Q's declaration;
 *   "block P has 2 outputs; y[3] does not exist" at the reference;
 *   "no blocks"; a decompose of a block that is not ss, or into more parts
 *   than it has states, is DECO_EMODEL at the decompose statement.
 * - Inputs are named as declared.  Without output statements the outputs
 *   are named after their blocks with unit "".  Blocks without states (gain,
 *   sum, a constant tf) have no state group.
 * - A, B, C, D are CSR with sorted unique columns; exact zeros produced by
 *   cancellation may be stored.  Nothing dense is formed; time and memory
 *   are linear in the size of the blocks and of the result.
 * Returns a new system owned by the caller (deco_system_free), or NULL. */
deco_system *deco_system_assemble(deco_ctx *ctx, const deco_model *m);

/* A system straight from matrices, for tests and benchmarks: one state group
 * named "sys", inputs named u1..um, outputs named y1..yp with no unit.  D may
 * be NULL (zero), and so may B (no inputs), C (no outputs) and x0 (zero).
 * Sizes that do not fit are DECO_EINVAL ("B has 3 rows but A is 2-by-2"),
 * entries outside their matrix DECO_EMODEL, non-finite values DECO_EVALUE.
 * Copies (the triplets may be unsorted; duplicates are summed). */
deco_system *deco_system_from_coo(deco_ctx *ctx, const deco_coo *A, const deco_coo *B,
                                  const deco_coo *C, const deco_coo *D, const double *x0);

void deco_system_free(deco_system *s);

/* A borrowed view of a CSR matrix owned by the system (valid while it lives).
 * Column indices are sorted within each row; duplicates are summed. */
typedef struct deco_csr {
  int rows, cols;
  const size_t *rowptr; /* rows + 1 */
  const int *col;
  const double *val;
} deco_csr;

/* An ss block's own matrices as set (borrowed views, valid while the model
 * lives).  Returns 0, or -1 (outputs untouched) when b is not an ss block. */
int deco_model_block_ss(const deco_model *m, int b, deco_csr *A, deco_csr *B, deco_csr *C,
                        deco_csr *D);

size_t deco_system_nstates(const deco_system *s);
int deco_system_ninputs(const deco_system *s);
int deco_system_noutputs(const deco_system *s);
deco_csr deco_system_A(const deco_system *s);
deco_csr deco_system_B(const deco_system *s);
deco_csr deco_system_C(const deco_system *s);
deco_csr deco_system_D(const deco_system *s);
/* Initial state (n entries). */
const double *deco_system_x0(const deco_system *s);

/* State groups: one per dynamic block, [first, first + count). */
int deco_system_ngroups(const deco_system *s);
size_t deco_system_group_first(const deco_system *s, int g);
size_t deco_system_group_count(const deco_system *s, int g);
const char *deco_system_group_name(const deco_system *s, int g);
/* The N of a `decompose BLOCK into N` for the group's block; 0 when none. */
int deco_system_group_parts(const deco_system *s, int g);

const char *deco_system_output_name(const deco_system *s, int i);
const char *deco_system_output_unit(const deco_system *s, int i);
const char *deco_system_input_name(const deco_system *s, int i);

/* ---- Renumbering the states (permute.c) ---- */

/* A new system equal to s with its states renumbered: state i of the result
 * is state perm[i] of s (perm has n entries, a permutation of 0..n-1; NULL
 * keeps the order, giving a copy).  A becomes P A P^T (rows and columns), B
 * P B (rows), C C P^T (columns), x0 P x0; D, the inputs, the outputs, their
 * names and units are kept.  Every value is copied with its bits; columns
 * stay sorted in each row (so a row's sum runs in the new column order).
 * Groups: with group_first (ngroups + 1 entries: 0 = group_first[0] <
 * group_first[1] < ... < group_first[ngroups] = n) and group_names (ngroups
 * names, copied), the result has those groups, each with no decompose
 * request (deco_system_group_parts 0); with group_first NULL it keeps s's
 * groups, which perm must then map each onto itself.  Errors: DECO_EINVAL
 * (s NULL, perm not a permutation, groups that do not cover 0..n-1 in
 * order or have no name, a perm that moves states out of s's groups),
 * DECO_ENOMEM.  Borrows its arguments for the call; returns a new system
 * owned by the caller (deco_system_free), or NULL.  Time and memory
 * O(n + nnz) plus the sort of the rows. */
deco_system *deco_system_permute(deco_ctx *ctx, const deco_system *s, const size_t *perm,
                                 int ngroups, const size_t *group_first,
                                 const char *const *group_names);

/* ---- Jacobi coupling (jacobi.c) ---- */

/* Where the held states of a jacobi system are (deco_system_jacobi). */
typedef struct deco_jacobi_map {
  size_t nheld;
  size_t *held;     /* nheld: the held states, increasing */
  size_t *source;   /* nheld: the state held[i] copies at a macro step's start */
  size_t *state_of; /* n of the original: where its state i went */
} deco_jacobi_map;

/* The system coupling = jacobi integrates, from s whose state groups are
 * its subsystems (covering its states in order; deco_experiment_split
 * makes them so).  Each group g keeps its states, in order, and is
 * followed by a held state for every state of another group that its rows
 * read (in increasing order of the state read): a state with no dynamics
 * (a zero row of A and B) that the run sets to its source at each macro
 * step's start (deco_rhs.hold).  A row of g reads g's own states (in
 * their column order) and then its held states (in the order of the
 * states they copy), so no group reads another: A is block diagonal by
 * group.  B's rows, C (its columns renumbered; C reads no held state), D,
 * the names and units are kept; x0 of a held state is its source's.
 * Groups keep their names (no decompose requests).  map (caller's, cleared
 * with deco_jacobi_map_clear) gets the held states, their sources and the
 * new index of every old state.  Errors: DECO_EINVAL (groups that do not
 * cover the states in order), DECO_ELIMIT (more than DECO_MAX_STATES with
 * the held ones), DECO_ENOMEM.  Returns a new system (deco_system_free) or
 * NULL.  Time and memory O(n + nnz). */
deco_system *deco_system_jacobi(deco_ctx *ctx, const deco_system *s, deco_jacobi_map *map);
void deco_jacobi_map_clear(deco_jacobi_map *m);

/* The states [lo, hi) of s as a system of their own, for a stepper that
 * treats each subsystem alone: A's rows and columns there (every entry of
 * those rows must lie there: DECO_EINVAL otherwise), B's rows, all the
 * inputs (names kept), no outputs, x0's entries, one group named as the
 * group holding state lo.  Returns a new system or NULL. */
deco_system *deco_system_block(deco_ctx *ctx, const deco_system *s, size_t lo, size_t hi);

/* s without inputs and outputs (its A, x0 and groups), for analyses of its
 * free response. */
deco_system *deco_system_homogeneous(deco_ctx *ctx, const deco_system *s);

/* ---- Strongly connected components (scc.c) ---- */

/* The strongly connected components of the incidence graph of the square
 * matrix g (Tarjan 1972, iterative): an edge r -> c for every stored entry
 * g(r, c) != 0 (x_r depends on x_c; exact zeros stored by cancellation make
 * no edge).  For the system's A (deco_system_A) a component is usually one
 * block's state group, a feedback loop of blocks, or one section of a
 * cascade.  Component k is order[start[k]] .. order[start[k + 1] - 1], its
 * states in increasing index; the components come in an order in which each
 * depends only on itself and earlier ones (so A permuted by order is block
 * lower triangular, and its eigenvalues are those of the diagonal blocks).
 * order has g.rows entries and start g.rows + 1 (caller's storage; start[0]
 * is 0 and start[count] is g.rows).  Returns the number of components
 * (>= 0; 0 for a 0-by-0 matrix) or a negative status: DECO_EINVAL (g not
 * square, or order or start NULL for a nonempty g), DECO_ENOMEM.  Borrows g
 * for the call; allocates O(n) scratch, freed before return.  Time
 * O(n + nnz). */
int deco_csr_scc(deco_ctx *ctx, deco_csr g, int *order, int *start);

#ifdef __cplusplus
}
#endif
#endif
