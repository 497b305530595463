/* decosim simulator internals: the stepper ops table, the field body, the
 * explicit Runge-Kutta engine, and the step-size cache that implicit and exact
 * steppers share.  Only src/integrate (and its tests) include this file. */
#ifndef DECOSIM_STEPPER_IMPL_H
#define DECOSIM_STEPPER_IMPL_H

#include "integrate/real.h"

#include <stddef.h>
#include "decosim/core.h"
#include "decosim/integrate.h"
#include "decosim/model.h"
#include "decosim/signal.h"

/* ---- The field (driver-owned) ---- */

/* f(tau, x) = A x + B u(tau) over the current step [ta, tb].  A stage time
 * tau >= tb is clamped to tb and takes u from the LEFT; every other stage time
 * takes u from the RIGHT (so a stage at ta sees the value after a breakpoint
 * at ta).  u is NULL when the system has no inputs. */
typedef struct deco_field deco_field;
struct deco_field {
  const deco_rhs *rhs;
  const deco_env *env;
  double *u;       /* ninputs entries, or NULL: the signals' values */
  deco_real *ur;   /* the same in the kernel's type (an alias of u in double) */
  deco_real *zero; /* n zeros: the state argument of a forcing-only product */
  double ta, tb;
  long evals;   /* rhs products made */
  /* The layout (integrate.h, deco_rhs), with the defaults of a hand-made
   * rhs filled in: n states, nsub subsystems at sfirst[0 .. nsub], nthreads
   * threads, thread w over subsystems [tsub[w], tsub[w + 1]) and states
   * [tfirst[w], tfirst[w + 1]). */
  size_t n;
  int nsub, nthreads;
  size_t *sfirst, *tfirst;
  int *tsub;
  double *part; /* DECO_PAR_SLOTS per thread: partial maxima */
  double *subsum; /* nsub: per-subsystem partial sums */
};

/* ---- Element-wise loops over the layout ---- */

#ifdef _OPENMP
#include <omp.h>
#define DECO_OMP_THREAD() omp_get_thread_num()
#define DECO_OMP_TEAM() omp_get_num_threads()
#else
#define DECO_OMP_THREAD() 0
#define DECO_OMP_TEAM() 1
#endif

/* Partial maxima a loop may keep per thread. */
#define DECO_PAR_SLOTS 4

/* Run the statements (the variadic part) over the field's thread ranges:
 * once over [0, n) with w = 0 on one thread, else for each range w on the
 * team (a smaller team than asked for, under OMP_THREAD_LIMIT, takes
 * several ranges a thread).  The statements see w, lo and hi, must write
 * only inside [lo, hi) or to slot w of a per-thread array, and must not
 * return or jump out.  Each element gets the same operations whatever the
 * ranges, so the bits do not depend on the thread count. */
#define DECO_PAR(f, w, lo, hi, ...)                                                  \
  do {                                                                               \
    const deco_field *par_f_ = (f);                                                  \
    if (par_f_->nthreads <= 1) {                                                     \
      const int w = 0;                                                               \
      const size_t lo = 0, hi = par_f_->n;                                           \
      (void)w;                                                                       \
      __VA_ARGS__                                                                    \
    } else {                                                                         \
      _Pragma("omp parallel num_threads(par_f_->nthreads)")                          \
      for (int w = DECO_OMP_THREAD(); w < par_f_->nthreads; w += DECO_OMP_TEAM()) { \
        const size_t lo = par_f_->tfirst[w], hi = par_f_->tfirst[w + 1];             \
        __VA_ARGS__                                                                  \
      }                                                                              \
    }                                                                                \
  } while (0)

/* The maximum of the per-thread slot j (part[w * DECO_PAR_SLOTS + j]) over
 * the threads (and the processes), with deco_absmax's rule. */
double deco_field_part_max(const deco_field *f, int j);
/* The sum of f->subsum over the subsystems, in subsystem order. */
double deco_field_subsum_total(const deco_field *f);

/* x := src (element-wise over the layout). */
void deco_vec_copy(deco_field *f, deco_real *dst, const deco_real *src);
/* max |v_i| over the layout (deco_absmax's rule). */
deco_real deco_vec_max_abs(deco_field *f, const deco_real *v);
/* No such index. */
#define DECO_NO_INDEX ((size_t)-1)
/* The index in the whole system (deco_rhs.first added) of the first
 * non-finite entry of v over every worker, or DECO_NO_INDEX. */
size_t deco_vec_first_nonfinite(deco_field *f, const deco_real *v);
/* cv = C v (p rows, each in column order) for the rows this worker
 * computes (deco_rhs.outputs_of), or with C when the rhs has none. */
void deco_field_outputs_of(deco_field *f, const deco_csr *C, int p, const deco_real *v,
                           double *cv);

/* Set up f (allocates u and zero); deco_field_clear frees them.  env may be
 * NULL only when rhs->ninputs == 0. */
int deco_field_init(deco_ctx *ctx, deco_field *f, const deco_rhs *rhs, const deco_env *env);
void deco_field_clear(deco_field *f);
/* The step the next evaluations belong to. */
void deco_field_set_step(deco_field *f, double ta, double tb);
/* dx = A x + B u(tau) with u from the side inside the current step.  Does
 * not allocate. */
void deco_field_eval(deco_field *f, double tau, const deco_real *x, deco_real *dx);
/* bu = B u(tau) (the forcing alone), for implicit and exact steppers. */
void deco_field_forcing(deco_field *f, double tau, deco_real *bu);
/* dx = A x + B u for a given u (ninputs entries in the kernel's type; NULL:
 * 0), without the signals: the Taylor stepper passes its scaled input
 * derivatives there. */
void deco_field_apply(deco_field *f, const deco_real *x, const deco_real *u, deco_real *dx);
/* One Taylor term (integrate.h, deco_rhs.taylor_term): ynext = s (A y + B u),
 * acc += ynext, norms = {max |ynext|, max |acc|}; fused when the rhs offers
 * it, else apply and a loop with the same operations in the same order. */
void deco_field_taylor_term(deco_field *f, const deco_real *y, const deco_real *u, deco_real s,
                            deco_real *ynext, deco_real *acc, deco_real *norms);
/* One Chebyshev term (integrate.h, deco_rhs.cheb_term): pn = 2 ((A p + B u)
 * - c p) ib + pm, acc += a pn, norms = {max |pn|, max |acc|}; fused when the
 * rhs offers it. */
void deco_field_cheb_term(deco_field *f, const deco_real *p, const deco_real *u,
                          const deco_real *pm, deco_real c, deco_real ib, deco_real a,
                          deco_real *pn, deco_real *acc, deco_real *norms);

/* ---- Butcher tableaux (const data, tableau.c) ---- */

#define DECO_RK_MAX_STAGES 7

/* s stages; a is s-by-s row-major (strictly lower triangular), b and c have s
 * entries.  e (or NULL) holds b - bhat of an embedded pair, d (or NULL) the
 * dense-output coefficients of Hairer's DOPRI5 code.  fsal: the last stage is
 * evaluated at the new state (its a row equals b), so it is the next step's
 * first stage. */
typedef struct deco_tableau {
  int s;
  int order;
  const double *a, *b, *c;
  const double *e;
  const double *d;
  int fsal;
} deco_tableau;

extern const deco_tableau deco_tableau_euler;
extern const deco_tableau deco_tableau_heun;
extern const deco_tableau deco_tableau_rk4;
extern const deco_tableau deco_tableau_dopri5;

/* ---- Stepper types ---- */

/* What a stepper's alloc may use.  sys and env are borrowed for the stepper's
 * life; h is the usual (nominal) step of the run. */
typedef struct deco_stepper_setup {
  const deco_system *sys;
  const deco_env *env;
  size_t n;
  double h;
  double rtol, atol;
  int full_dense; /* FREE steppers: dense() will be called (keep full states) */
  double center, halfwidth; /* chebyshev: the spectrum's ellipse (deco_drive_opts) */
  /* coupling = jacobi: the implicit and exact steppers treat each
   * subsystem of the layout alone (the system is block diagonal by
   * subsystem, model.h deco_system_jacobi): their matrices are the
   * subsystems' diagonal blocks, so a subsystem's bits do not depend on
   * where it runs.  first: the slice's first state in sys; layout: the
   * field, whose subsystems and threads the stepper uses (borrowed). */
  int jacobi;
  size_t first;
  const deco_field *layout;
} deco_stepper_setup;

/* The ops table.  Required for every type: alloc, free, reset, step.
 * Adaptive types also: try_step, accept, dense.  The driver checks them once
 * before it allocates anything.
 *
 * reset: forget history at time t with state x (the start of the run, and
 *   after every breakpoint).
 * step: advance x in place by one step of nominal size h from t; the field's
 *   interval is already set to [t, t_end of the step] (which equals t + h up to
 *   the rounding of time).
 * try_step: attempt a step into xnew and return the scaled error norm in
 *   *err (accept when <= 1; may be inf or NaN).  x is left alone.
 * accept: the attempt was accepted; prepare dense output over [t, t + h].
 * dense: the state at t + theta h of the last accepted step (0 <= theta <= 1);
 *   for FREE types, of the last step.
 * dense_outputs (FREE types): C x(t + theta h) of the last step, p entries.
 * first_stage (optional): f = f(t, x) at the start of the next step, which
 *   the driver computed for its Hermite interpolant; the stepper may take it
 *   as its first stage instead of evaluating it again. */
struct deco_stepper_type {
  const char *name;
  int order;
  unsigned flags;
  const deco_tableau *tab; /* explicit RK types; NULL for the others */
  double param;            /* implicit: theta; multistep: steps k */
  void *(*alloc)(deco_ctx *ctx, const deco_stepper_type *type, const deco_stepper_setup *s);
  void (*free)(void *st);
  int (*reset)(deco_ctx *ctx, void *st, deco_field *f, double t, const deco_real *x);
  int (*step)(deco_ctx *ctx, void *st, deco_field *f, double t, double h, deco_real *x);
  int (*try_step)(deco_ctx *ctx, void *st, deco_field *f, double t, double h,
                  const deco_real *x, deco_real *xnew, double *err);
  void (*accept)(void *st, deco_field *f, const deco_real *x, const deco_real *xnew, double h);
  void (*dense)(const void *st, deco_field *f, double theta, deco_real *xout);
  void (*dense_outputs)(const void *st, double theta, double *cx);
  void (*first_stage)(void *st, const deco_real *f);
};

extern const deco_stepper_type deco_stepper_euler;
extern const deco_stepper_type deco_stepper_backward_euler;
extern const deco_stepper_type deco_stepper_trapezoid;
extern const deco_stepper_type deco_stepper_heun;
extern const deco_stepper_type deco_stepper_rk4;
extern const deco_stepper_type deco_stepper_ab2;
extern const deco_stepper_type deco_stepper_ab3;
extern const deco_stepper_type deco_stepper_dopri5;
extern const deco_stepper_type deco_stepper_exact;
extern const deco_stepper_type deco_stepper_taylor;
extern const deco_stepper_type deco_stepper_chebyshev;

/* The most terms a Chebyshev step may take. */
#define DECO_CHEB_MAX_TERMS 600
/* J_0(x) .. J_K(x) (x >= 0) into j (K + 1 entries), by Miller's backward
 * recurrence; does not allocate (chebyshev.c). */
void deco_bessel_j_seq(double x, int K, double *j);

/* The most terms a Taylor step may take before it gives up. */
#define DECO_TAYLOR_MAX_TERMS 120

/* ---- The explicit Runge-Kutta engine (rk.c) ---- */

/* Stage derivatives k[0..s-1] and the stage argument.  k1_valid says k[0]
 * already holds f(t, x) for the next step (FSAL, or supplied by a caller such
 * as the multistep starter); the engine then skips that evaluation. */
typedef struct deco_rk {
  const deco_tableau *tab;
  size_t n;
  deco_real *k[DECO_RK_MAX_STAGES];
  deco_real *arg;
  int k1_valid;
} deco_rk;

/* Allocates the stage arrays; on failure frees what it took. */
int deco_rk_init(deco_ctx *ctx, deco_rk *rk, const deco_tableau *tab, size_t n);
void deco_rk_clear(deco_rk *rk);
/* All stages of one step of size h from (t, x); xnew (distinct from x) gets
 * x + h sum b_j k_j.  For an FSAL tableau k[s-1] = f(t + h, xnew).  Does not
 * allocate. */
void deco_rk_stages(deco_rk *rk, deco_field *f, double t, double h, const deco_real *x,
                    deco_real *xnew);
/* After an accepted step of an FSAL tableau: the last stage becomes the next
 * step's first. */
void deco_rk_fsal(deco_rk *rk);

/* ---- Step-size cache (hcache.c) ---- */

/* Which precomputed object (an LU factorisation, a matrix exponential) holds
 * which step size.  Slot roles: 0 is the usual step, 1 .. nroles-2 the kept
 * shortened steps, nroles-1 the scratch that every other step size is redone
 * into.  A scratch entry used more often than the least used kept one takes
 * its place (the storage is not moved: roles swap physical slots). */
#define DECO_HCACHE_MAX 5
typedef struct deco_hcache {
  int nroles;
  struct {
    int phys;
    double h;
    long uses;
    int valid;
  } role[DECO_HCACHE_MAX];
} deco_hcache;

/* Number of slots (2 .. DECO_HCACHE_MAX) that fit a fixed memory budget. */
int deco_hcache_slots(size_t slot_bytes);
void deco_hcache_init(deco_hcache *c, int nslots, double h_usual);
/* The physical slot for h; *fresh = 1 when the caller must compute it there
 * (and call deco_hcache_drop if that fails). */
int deco_hcache_find(deco_hcache *c, double h, int *fresh);
void deco_hcache_drop(deco_hcache *c, int phys);

#endif
