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
/* Declare a block; its definition follows with a deco_model_set_* call. */
int deco_model_declare_block(deco_ctx *ctx, deco_model *m, const char *name, deco_loc loc);
/* Index of an input or block by name, and its kind; -1 when unknown. */
int deco_model_lookup(const deco_model *m, const char *name, int *kind);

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
 * loc of the offending matrix (aloc, bloc, cloc, dloc).  Triplets are copied. */
typedef struct deco_ss_def {
  const deco_coo *A, *B, *C, *D;
  const double *x0;
  deco_loc aloc, bloc, cloc, dloc, x0loc;
  int nin;
  const deco_sigref *in;
} deco_ss_def;
int deco_model_set_ss(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                      const deco_ss_def *def);
int deco_model_set_gain(deco_ctx *ctx, deco_model *m, int block, deco_loc loc,
                        double k, deco_sigref in);
/* sum: y = sum_i coef[i] * sig[i].  n >= 1. */
int deco_model_set_sum(deco_ctx *ctx, deco_model *m, int block, deco_loc loc, int n,
                       const double *coef, const deco_sigref *sig);

/* An output: a label (unique among outputs), an optional unit ("" for none). */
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

/* ---- The assembled system ---- */

typedef struct deco_system deco_system;

/* Assemble: realise every tf/zpk block (controllable canonical form for now),
 * eliminate gains and sums, resolve every connection, and build
 *   x' = A x + B u,  y = C x + D u
 * with u the model's inputs (in declaration order) and y the outputs (the
 * output statements in order, or every block's first output when there are
 * none).  States are grouped per dynamic block, contiguous, in declaration
 * order.  Errors, each at the offending statement: an undefined block, a port
 * beyond a block's outputs, an input count mismatch, an algebraic loop (a cycle
 * of feed-through paths; the error names the first block, notes name the
 * others), no blocks, more than DECO_MAX_STATES states. */
deco_system *deco_system_assemble(deco_ctx *ctx, const deco_model *m);

/* A system straight from matrices, for tests and benchmarks: one state group
 * named "sys", outputs named y1..yp with no unit.  D may be NULL.  Copies. */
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

const char *deco_system_output_name(const deco_system *s, int i);
const char *deco_system_output_unit(const deco_system *s, int i);
const char *deco_system_input_name(const deco_system *s, int i);

#ifdef __cplusplus
}
#endif
#endif
