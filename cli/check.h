/* `decosim check`'s state, shared by its parts: check.c (loading, the
 * analysis, the tables, the figure) and check_json.c (the JSON).  Private
 * to cli/check*.c. */
#ifndef DECO_CLI_CHECK_H
#define DECO_CLI_CHECK_H

#include "cli.h"
#include "load.h"

#include <jansson.h>

#include "decosim/analysis.h"
#include "decosim/integrate.h"

#define MAX_METHODS 16
#define POLES_SHOWN 40
/* The ball of Byers' test when the pole bounds leave the stability undecided:
 * a relative size far above any backward error of the eigenvalues (a few
 * eps ||A||) and below any uncertainty a model's coefficients mean. */
#define ROBUST_REL 1e-8
/* Poles a hidden mode is matched against (check.c, snap_modes). */
#define POLES_SNAP 4096
/* Extreme poles asked of ARPACK per set (largest magnitude, rightmost). */
#define EXTREME_NEV 8

/* Samples of each exact response in the figure: 64 a period of the fastest
 * pole, at least FIG_SAMPLES_MIN, at most FIG_SAMPLES_MAX and FIG_WORK /
 * dim^2 (each sample costs dim^2 of the exact propagation). */
#define FIG_SAMPLES_MIN 1000
#define FIG_SAMPLES_MAX 20000
#define FIG_WORK 2e9
/* h within this of the largest stable step counts as inside (as run's
 * warning counts it). */
#define STEP_RTOL 1e-12

/* The zeros and poles of one tf or zpk block, and the modes its own
 * realisation hides (deco_analysis_block_hidden); an ss block is listed
 * with kind only (its matrices are not available through model.h). */
typedef struct block_roots {
  int block, kind, nz, np;
  deco_root *z, *p;
  int hidden_done; /* the hidden modes were computed */
  int ss_done;     /* an ss block analysed from its own matrices (z: transmission zeros) */
  int nhu, nho;
  deco_root *hu, *ho; /* uncontrollable, unobservable: in z's and p's allocation */
} block_roots;

typedef struct check_state {
  const cli_check_opts *o;
  deco_ctx *ctx;
  cli_model mf; /* the model file and what was built from it */
  deco_system *sys;
  size_t n;
  int p, m;
  int dense;        /* the poles are all of them, by LAPACK */
  int extreme;      /* the poles are the extreme ones, by ARPACK */
  int complete;     /* ARPACK converged fully (1 for dense) */
  deco_root *poles; /* npoles: n (dense) or at most 2 EXTREME_NEV + 2 */
  double *err;      /* npoles, in the poles' allocation: bounds (dense), residuals (ARPACK) */
  size_t npoles;
  int accurate; /* every bound within 1e-6 of its pole (dense only) */
  double anorm; /* ||A||_F, the scale of that test */
  int stability;
  cli_delay_error *derr; /* per block, the delays' step errors (with t_end) */
  int robust;        /* the stability decided by Byers' test (robust_tau) */
  double robust_tau; /* the radius of its ball */
  int nmethods;
  const deco_stepper_type *const *methods;
  double steps[MAX_METHODS];
  block_roots *blocks;
  int nblocks;
  double *G;            /* p * m */
  int *note;            /* p * m */
  char *dc_why;         /* p * DECO_DC_WHY_LEN: the reason of a structural zero, or "" */
  double t_end;         /* 0: none given */
  deco_step_info *info; /* p, for the figure (--plot), else NULL */
  deco_step_info *pinfo; /* p * m: per input-output pair, or NULL without t_end */
  /* The hidden modes of the whole system (deco_analysis_hidden): when
   * hidden_done; hidden_skip says why not ("not computed: N states > 2000"). */
  int hidden_done;
  char hidden_skip[96];
  deco_root *unc, *unobs, *minpoles, *tzeros; /* n each, one allocation (unc) */
  int nunc, nunobs, nmin, ntz;
  int stability_io;
  cli_outputs outs;
  deco_outfile *json_out; /* --json, borrowed from outs */
  deco_outfile *plot_out; /* --plot, borrowed from outs */
  /* The method and step checked (step_check). */
  const deco_stepper_type *mtype; /* NULL: method auto */
  double h;                       /* NaN: no step */
  const char *h_source;           /* "option", "model", "default" */
  int resolved;                   /* t_end known: the settings resolved as run's */
  double run_h;                   /* the step run takes (resolved), else NaN */
  int step_done;                  /* the check below was made */
  double limit;                   /* the method's largest stable step (NaN: unknown) */
  double growth;                  /* the largest growth over the poles that limit a step */
  size_t worst;                   /* which pole, when growth is not NaN */
  size_t outside;                 /* how many of them lie outside the region */
  int running;                    /* the analysis has started (exit codes) */
  /* The subsystems (deco_partition) and the eigenvalues of each one's own
   * diagonal block of A, without the coupling: NULL poles above the dense
   * limit. */
  int nsub;
  char **sub_name;
  size_t *sub_states;
  deco_root **sub_poles;
} check_state;

/* The note of output i: the strongest over its inputs (enum deco_dc_note). */
int check_output_note(const check_state *c, int i);
/* The text of output i's DC note (the structural reason, the note's text),
 * or NULL when it has none. */
const char *check_output_note_text(const check_state *c, int i);
/* The text of block b's tf(...) call with minreal( ) around its transfer
 * function, as the block is written ("tf(minreal(L / (1 + L)), in = r)"),
 * or "" when it is not found. */
void check_minreal_text(const check_state *c, int b, char *buf, size_t size);
/* check_text.c: every table of the text summary, in order, to out. */
void check_print_text(FILE *out, const check_state *c);
/* The step information of output i for input j, or NULL without t_end. */
const deco_step_info *check_pair_info(const check_state *c, int i, int j);
/* 1 when h is within the method's largest stable step, 0 when not, -1 when
 * that is not known (no poles found, a region not known). */
int check_step_verdict(const check_state *c, double h);
/* What qualifies the verdict, in words ("" when nothing does). */
void check_step_note(const check_state *c, char *buf, size_t size);
/* The JSON summary to --json (check_json.c): CLI_OK, or the exit status of a
 * failed write (printed). */
int check_write_json(check_state *c);

#endif
