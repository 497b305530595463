/* DC gains and steady states: G(0) = D - C A^{-1} B (the final-value
 * theorem for a step: lim_{t->inf} y = lim_{s->0} s G(s) / s = G(0), valid
 * when every pole that the response contains has a negative real part;
 * Franklin, Powell & Emami-Naeini, Feedback Control of Dynamic Systems,
 * 3.1), by a dense LU solve (LAPACK dgetrf/dgetrs) over the subsystem that
 * matters: the states the input reaches and the output sees (structure.c).
 * The poles of that subsystem say whether the limit exists. */
#include <float.h>
#include <lapack.h>
#include <math.h>
#include <stdio.h>

#include "analysis_impl.h"

const char *deco_analysis_dc_note_text(int note) {
  switch (note) {
  case DECO_DC_ZERO:
    return "0: the computed gain is below its round-off bound (64 eps ||C|| ||A^-1|| ||B||)";
  case DECO_DC_UNDAMPED:
    return "undamped poles on the imaginary axis: the response oscillates without settling";
  case DECO_DC_TOO_LARGE:
    return "the subsystem is too large for the dense analysis";
  case DECO_DC_POLE_AT_ZERO:
    return "no finite steady state: pole at 0";
  case DECO_DC_UNSTABLE:
    return "unstable";
  case DECO_DC_STRUCTURAL:
    return "0 exactly: a structural zero of the block diagram at steady state";
  default:
    return NULL;
  }
}

/* The note from the subset's poles, and their extremes. */
static void classify(const deco_root *p, int k, deco_subset_gain *g) {
  double tol = deco_analysis_axis_tol(p, (size_t)k);
  g->note = DECO_DC_OK;
  for (int a = 0; a < k; a++) {
    double r = hypot(p[a].re, p[a].im);
    if (fabs(p[a].im) > g->max_im)
      g->max_im = fabs(p[a].im);
    if (r > g->max_abs)
      g->max_abs = r;
    int note = DECO_DC_OK;
    if (p[a].re > tol)
      note = DECO_DC_UNSTABLE;
    else if (r <= tol)
      note = DECO_DC_POLE_AT_ZERO;
    else if (fabs(p[a].re) <= tol)
      note = DECO_DC_UNDAMPED;
    if (note > g->note)
      g->note = note;
  }
}

/* x = A^{-1} b with A overwritten by its LU factors, and *inv1 the 1-norm
 * of A^{-1} from LAPACK's estimate (dgecon; work: 4k doubles, k ints); 0,
 * or 1 when A is exactly singular (not an error here: it is the note).
 * Cannot poll: a large one is bracketed as blocking. */
static int solve(deco_ctx *ctx, int k, double *A, int *ipiv, double *b, double *work,
                 lapack_int *iwork, double *inv1) {
  lapack_int n = k, lda = k, info = 0, one = 1;
  double anorm = 0.0, rcond = 0.0;
  for (int j = 0; j < k; j++) {
    double col = 0.0;
    for (int i = 0; i < k; i++) col += fabs(A[i + (size_t)j * k]);
    if (col > anorm) anorm = col;
  }
  int blocked = deco_block_large(ctx, k);
  LAPACK_dgetrf(&n, &n, A, &lda, ipiv, &info);
  if (info == 0) {
    char tr = 'N', norm = '1';
    LAPACK_dgetrs(&tr, &n, &one, A, &lda, ipiv, b, &lda, &info);
    lapack_int cinfo = 0;
    LAPACK_dgecon(&norm, &n, A, &lda, &anorm, &rcond, work, iwork, &cinfo);
  }
  deco_unblock(ctx, blocked);
  *inv1 = rcond > 0.0 && anorm > 0.0 ? 1.0 / (rcond * anorm) : INFINITY;
  return info != 0;
}

typedef struct gain_work {
  double *A, *B, *c, *d, *b, *work;
  deco_root *poles;
  int *ipiv;
  lapack_int *iwork;
} gain_work;

static void work_free(gain_work *w) {
  deco_free(w->A);
  deco_free(w->B);
  deco_free(w->c);
  deco_free(w->d);
  deco_free(w->b);
  deco_free(w->poles);
  deco_free(w->ipiv);
  deco_free(w->work);
  deco_free(w->iwork);
}

static int work_alloc(deco_ctx *ctx, gain_work *w, size_t k, size_t m) {
  w->A = deco_alloc(ctx, k * k, sizeof *w->A);
  w->B = deco_alloc(ctx, k * m + 1, sizeof *w->B);
  w->c = deco_alloc(ctx, k, sizeof *w->c);
  w->d = deco_alloc(ctx, m + 1, sizeof *w->d);
  w->b = deco_alloc(ctx, k, sizeof *w->b);
  w->poles = deco_alloc(ctx, k, sizeof *w->poles);
  w->ipiv = deco_alloc(ctx, k, sizeof *w->ipiv);
  w->work = deco_alloc(ctx, 4 * k, sizeof *w->work);
  w->iwork = deco_alloc(ctx, k, sizeof *w->iwork);
  if (!w->A || !w->B || !w->c || !w->d || !w->b || !w->poles || !w->ipiv || !w->work ||
      !w->iwork)
    return DECO_ENOMEM;
  return DECO_OK;
}

int deco_subset_gain_eval(deco_ctx *ctx, const deco_reach *r, int i, const double *u,
                          deco_subset_gain *g) {
  int k = r->count, m = deco_system_ninputs(r->sys);
  g->value = NAN;
  g->note = DECO_DC_OK;
  g->max_im = g->max_abs = 0.0;
  if (k > DECO_DENSE_MAX) {
    g->note = DECO_DC_TOO_LARGE;
    return DECO_OK;
  }
  gain_work w = {0};
  int rc = work_alloc(ctx, &w, (size_t)(k > 0 ? k : 1), (size_t)(m > 0 ? m : 0));
  if (rc == DECO_OK) {
    deco_reach_dense(r, i, w.A, w.B, w.c, w.d);
    /* deco_analysis_eig brackets its own large eigenvalue solves. */
    rc = k > 0 ? deco_analysis_eig(ctx, k, w.A, w.poles) : DECO_OK;
  }
  if (rc == DECO_OK) {
    classify(w.poles, k, g);
    for (int a = 0; a < k; a++) {
      double acc = 0.0;
      for (int j = 0; j < m; j++)
        acc += w.B[a + (size_t)j * k] * u[j];
      w.b[a] = acc;
    }
    double bnorm = 0.0, inv1 = 0.0;
    for (int a = 0; a < k; a++)
      bnorm += fabs(w.b[a]);
    int singular = g->note < DECO_DC_POLE_AT_ZERO && k > 0
                       ? solve(ctx, k, w.A, w.ipiv, w.b, w.work, w.iwork, &inv1)
                       : 0;
    if (singular && g->note < DECO_DC_POLE_AT_ZERO)
      g->note = DECO_DC_POLE_AT_ZERO;
    if (g->note < DECO_DC_TOO_LARGE) {
      double y = 0.0, du = 0.0, cnorm = 0.0;
      for (int j = 0; j < m; j++)
        du += w.d[j] * u[j];
      y = du;
      for (int a = 0; a < k; a++) {
        y -= w.c[a] * w.b[a];
        cnorm += fabs(w.c[a]);
      }
      /* What the solve leaves of an exact 0 (analysis.h, DECO_DC_ZERO). */
      double bound = 64.0 * DBL_EPSILON * (cnorm * inv1 * bnorm + fabs(du));
      if (y != 0.0 && fabs(y) <= bound && g->note == DECO_DC_OK) {
        y = 0.0;
        g->note = DECO_DC_ZERO;
      }
      g->value = y;
    }
  }
  work_free(&w);
  return rc;
}

int deco_analysis_dc_gain(deco_ctx *ctx, const deco_system *sys, double *G, int *note) {
  int p = deco_system_noutputs(sys), m = deco_system_ninputs(sys);
  if (p == 0 || m == 0)
    return DECO_OK;
  deco_reach r;
  if (deco_reach_init(ctx, &r, sys) != DECO_OK)
    return DECO_ENOMEM;
  double *u = deco_alloc(ctx, (size_t)m, sizeof *u);
  int rc = u ? DECO_OK : DECO_ENOMEM, phase = deco_ctx_set_phase(ctx, DECO_PHASE_ANALYSIS);
  for (int i = 0; rc == DECO_OK && i < p; i++)
    for (int j = 0; rc == DECO_OK && j < m; j++) {
      /* One pair can take a dense eigenvalue solve of its subsystem. */
      if ((rc = deco_ctx_poll(ctx)) != DECO_OK)
        break;
      deco_reach_reset(&r);
      deco_reach_from_input(&r, j);
      deco_reach_to_output(&r, i);
      deco_reach_subset(&r);
      for (int q = 0; q < m; q++)
        u[q] = q == j ? 1.0 : 0.0;
      deco_subset_gain g;
      rc = deco_subset_gain_eval(ctx, &r, i, u, &g);
      G[(size_t)i * m + j] = g.value;
      note[(size_t)i * m + j] = g.note;
    }
  if (rc == DECO_OK)
    deco_ctx_set_phase(ctx, phase);
  deco_free(u);
  deco_reach_clear(&r);
  return rc;
}

/* ---- Structural zeros ----
 *
 * At an equilibrium x' = A x + B u = 0, so every row of [A B] is a linear
 * form of (x, u) that is 0 there, exactly, whatever the numbers: in the
 * controllable companion form of a tf block (src/model/realize.c), the
 * rows x_k' = x_{k+1} make x_2 .. x_n 0, and then the last row reads
 * -a0 x_1 + (the block's input) = 0, so the input of an integrator
 * (a0 = 0) is 0; a block fed by a zero signal with a0 != 0 has x_1 = 0
 * too.  The search below finds such facts from the rows themselves,
 * restricted to the states input and output share (the subsystem whose
 * DC gain it is, nonsingular by the callers' test, so an equilibrium
 * exists): a state is 0 when a row, or the difference of a row and a
 * multiple of another, leaves it alone once the states known to be 0 are
 * dropped; an output is 0 when its row [C_i D_i] is empty after that, or
 * a multiple of one row (a gain on a zero signal).  Multiples are matched
 * entry by entry to 4 eps of the entries, the rounding of the one product
 * that a gain or a block's input coefficient makes.  A sum of two zero
 * signals with different gains is not found (it would take the span of
 * the rows, which is rank, which is rounding again): those stay with the
 * round-off rule. */

/* Rows of the search, dense over the subset's states then the inputs. */
#define STRUCT_MAX 400    /* subset states searched */
#define STRUCT_WORK 2e7   /* entry operations of the pair search, at most */

typedef struct zsearch {
  int k, m, w;        /* states, inputs, width k + m */
  double *F;          /* k rows of width w, row-major */
  unsigned char *zero; /* k: the state is 0 at equilibrium */
  double budget;
} zsearch;

/* Entries of f - alpha g (g NULL: f) outside the zero states that are not
 * rounding (4 eps of the terms); *last gets the column of the last one. */
static int residual(const zsearch *z, const double *f, const double *g, double alpha, int *last) {
  int count = 0;
  for (int c = 0; c < z->w; c++) {
    if (c < z->k && z->zero[c])
      continue;
    double a = f[c], b = g ? alpha * g[c] : 0.0, r = a - b;
    if (fabs(r) <= 4.0 * DBL_EPSILON * (fabs(a) + fabs(b)))
      continue;
    *last = c;
    count++;
  }
  return count;
}

/* alpha = f[c] / g[c] at the first column c >= *from that both hold
 * (outside the zero states), *from moved past it; 0 when none is left.
 * Each such alpha is a candidate multiple: the one that cancels f against
 * g is the ratio at some column they share. */
static double ratio(const zsearch *z, const double *f, const double *g, int *from) {
  for (int c = *from; c < z->w; c++)
    if (!(c < z->k && z->zero[c]) && f[c] != 0.0 && g[c] != 0.0) {
      *from = c + 1;
      return f[c] / g[c];
    }
  *from = z->w;
  return 0.0;
}

/* Marks the zero states until nothing changes (or the budget is spent). */
static void find_zero_states(zsearch *z) {
  for (int changed = 1; changed;) {
    changed = 0;
    for (int a = 0; a < z->k; a++) {
      const double *f = z->F + (size_t)a * (size_t)z->w;
      int col = -1;
      if (residual(z, f, NULL, 0.0, &col) == 1 && col < z->k && !z->zero[col]) {
        z->zero[col] = 1;
        changed = 1;
        continue;
      }
      for (int b = 0; b < z->k && z->budget > 0.0; b++) {
        if (b == a)
          continue;
        const double *g = z->F + (size_t)b * (size_t)z->w;
        for (int from = 0; from < z->w && z->budget > 0.0;) {
          double alpha = ratio(z, f, g, &from);
          z->budget -= 2.0 * z->w;
          if (alpha != 0.0 && residual(z, f, g, alpha, &col) == 1 && col < z->k &&
              !z->zero[col]) {
            z->zero[col] = 1;
            changed = 1;
            break;
          }
        }
      }
    }
  }
}

/* The group (block) holding state s of sys: its name, or NULL. */
static const char *state_block(const deco_system *sys, size_t s) {
  for (int g = 0; g < deco_system_ngroups(sys); g++) {
    size_t first = deco_system_group_first(sys, g);
    if (s >= first && s < first + deco_system_group_count(sys, g))
      return deco_system_group_name(sys, g);
  }
  return NULL;
}

/* 1 when block name of m is a tf or zpk block with a pole at 0 (a0 = 0) and
 * a numerator nonzero there: an integrator. */
static int is_integrator(const deco_model *m, const char *name) {
  int kind = 0, b = m && name ? deco_model_lookup(m, name, &kind) : -1;
  if (b < 0 || kind != DECO_SIG_BLOCK)
    return 0;
  const double *a = NULL, *bn = NULL;
  double d = 0.0;
  int n = deco_model_block_tf(m, b, &a, &bn, &d);
  return n > 0 && a[0] == 0.0 && bn[0] != 0.0;
}

/* Output i over r's subset: 1 and why when its steady state is 0 by the
 * structure, else 0.  Allocates inside the call. */
static int output_structural(deco_ctx *ctx, const deco_model *mod, const deco_reach *r, int i,
                             char *why, int *found) {
  const deco_system *sys = r->sys;
  zsearch z = {r->count, deco_system_ninputs(sys), r->count + deco_system_ninputs(sys), NULL,
               NULL, STRUCT_WORK};
  *found = 0;
  if (z.k > STRUCT_MAX)
    return DECO_OK;
  size_t w = (size_t)z.w;
  z.F = deco_alloc(ctx, ((size_t)z.k + 1) * w, sizeof *z.F);
  z.zero = deco_alloc(ctx, (size_t)z.k + 1, 1);
  if (!z.F || !z.zero) {
    deco_free(z.F);
    deco_free(z.zero);
    return DECO_ENOMEM;
  }
  double *o = z.F + (size_t)z.k * w;
  deco_csr A = deco_system_A(sys), B = deco_system_B(sys), C = deco_system_C(sys),
           D = deco_system_D(sys);
  for (int a = 0; a < z.k; a++) {
    int s = r->idx[a];
    double *f = z.F + (size_t)a * w;
    for (size_t e = A.rowptr[s]; e < A.rowptr[s + 1]; e++)
      if (r->pos[A.col[e]] >= 0)
        f[r->pos[A.col[e]]] += A.val[e];
    for (size_t e = B.rowptr[s]; e < B.rowptr[s + 1]; e++)
      f[z.k + B.col[e]] += B.val[e];
  }
  for (size_t e = C.rowptr[i]; e < C.rowptr[i + 1]; e++)
    if (r->pos[C.col[e]] >= 0)
      o[r->pos[C.col[e]]] += C.val[e];
  for (size_t e = D.rowptr[i]; e < D.rowptr[i + 1]; e++)
    o[z.k + D.col[e]] += D.val[e];
  find_zero_states(&z);
  int col = -1;
  if (residual(&z, o, NULL, 0.0, &col) == 0) {
    *found = 1;
    snprintf(why, DECO_DC_WHY_LEN, "0 exactly: it reads only states that are 0 at steady state");
  }
  for (int b = 0; b < z.k && !*found; b++) {
    const double *g = z.F + (size_t)b * w;
    int from = 0;
    double alpha = ratio(&z, o, g, &from);
    /* A multiple matches at every column, so the first shared one tells. */
    if (alpha == 0.0 || residual(&z, o, g, alpha, &col) != 0)
      continue;
    *found = 1;
    const char *name = state_block(sys, (size_t)r->idx[b]);
    int unit = fabs(alpha - 1.0) <= 4.0 * DBL_EPSILON;
    if (is_integrator(mod, name))
      snprintf(why, DECO_DC_WHY_LEN, "0 exactly: %sthe input of integrator %s at steady state",
               unit ? "" : "a multiple of ", name);
    else
      snprintf(why, DECO_DC_WHY_LEN,
               "0 exactly: a multiple of the derivative of a state of %s%s, 0 at steady state",
               name ? "block " : "the model", name ? name : "");
  }
  deco_free(z.F);
  deco_free(z.zero);
  return DECO_OK;
}

int deco_analysis_dc_structural(deco_ctx *ctx, const deco_model *mod, const deco_system *sys,
                                double *G, int *note, char *why) {
  int p = deco_system_noutputs(sys), m = deco_system_ninputs(sys);
  for (int i = 0; i < p; i++)
    why[(size_t)i * DECO_DC_WHY_LEN] = '\0';
  if (p == 0 || m == 0)
    return DECO_OK;
  deco_reach r;
  if (deco_reach_init(ctx, &r, sys) != DECO_OK)
    return DECO_ENOMEM;
  int rc = DECO_OK;
  for (int i = 0; rc == DECO_OK && i < p; i++) {
    /* The gain must exist: every pair finite and settling (a nonsingular
     * subsystem, so the equilibrium the rows describe exists). */
    int exists = 1;
    for (int j = 0; j < m; j++) {
      int nj = note[(size_t)i * m + j];
      exists &= nj == DECO_DC_OK || nj == DECO_DC_ZERO;
    }
    if (!exists || (rc = deco_ctx_poll(ctx)) != DECO_OK)
      continue;
    deco_reach_reset(&r);
    for (int j = 0; j < m; j++)
      deco_reach_from_input(&r, j);
    deco_reach_to_output(&r, i);
    deco_reach_subset(&r);
    int found = 0;
    rc = output_structural(ctx, mod, &r, i, why + (size_t)i * DECO_DC_WHY_LEN, &found);
    for (int j = 0; found && j < m; j++) {
      G[(size_t)i * m + j] = 0.0;
      note[(size_t)i * m + j] = DECO_DC_STRUCTURAL;
    }
  }
  deco_reach_clear(&r);
  return rc;
}
