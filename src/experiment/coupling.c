/* The stability of coupling = jacobi before a run: the spectral radius of
 * the macro-step map (experiment_impl.h).
 *
 * Over one macro step with the inputs at zero, the jacobi scheme maps the
 * state at its start to the state at its end linearly: x_{k+1} = Phi x_k,
 * Phi the refresh of the held states followed by the run's own steps on
 * each subsystem.  The coupled scheme is stable when the spectral radius
 * of Phi is at most 1.  A stage scheme that is stable can become unstable
 * under jacobi when the macro step is long beside the coupling's time
 * scale (Kuebler & Schiehlen, "Two methods of simulator coupling", Math.
 * and Computer Modelling of Dynamical Systems 6(2), 2000, analyse the
 * same map for co-simulation).  Phi is not formed from formulas but by
 * running the actual steppers (deco_map, integrate.h), so it is the map
 * of the run's method at its step, shortened steps and restarts included:
 * column by column up to COUPLING_DENSE_MAX states, its eigenvalues from
 * deco_analysis_poles; above, ARPACK on the map (power iteration was
 * tried first: on the 400-state chain split in 4 its 40 iterations gave
 * 1.024 for a radius of 0.99987, the transient of a cluster of modes near
 * 1 that a short power iteration cannot see past). */
#include "experiment_impl.h"
#include "decosim/analysis.h"
#include "decosim/exec.h"

#include <math.h>
#include <string.h>

/* Phi is formed column by column, one macro step each, and its eigenvalues
 * are a dense problem: measured here (Debian 12, 2-core EPYC, OpenBLAS),
 * 8 blocks of 50 states in a loop with rk4: 400 states take 0.3 s for the
 * columns and the eigenvalues together; the eigenvalue part grows as n^3. */
#define COUPLING_DENSE_MAX 400

typedef struct cmap {
  deco_system *hsys;
  deco_backend *be;
  deco_map *map;
  deco_drive_opts o;
} cmap;

static void cmap_clear(cmap *c) {
  deco_map_free(c->map);
  deco_backend_free(c->be);
  deco_system_free(c->hsys);
}

/* The macro step the run takes (driver.c): a whole number q of regular
 * steps for the fixed walks, the coupling step itself for the others. */
static double macro_step(const deco_settings *s, const deco_stepper_type *type, double h_eff) {
  unsigned fl = deco_stepper_type_flags(type);
  int fixed = !(fl & DECO_STEPPER_FREE) && !s->free_steps &&
              (!(fl & DECO_STEPPER_ADAPTIVE) || s->fixed_step);
  if (!fixed) return s->coupling_step;
  double q = nearbyint(s->coupling_step / h_eff);
  return (q < 1.0 ? 1.0 : q) * h_eff;
}

static int cmap_init(deco_ctx *ctx, cmap *c, const deco_system *jsys,
                     const deco_jacobi_map *jm, const deco_stepper_type *type,
                     const deco_settings *s, double h_eff, double *H) {
  memset(c, 0, sizeof *c);
  *H = macro_step(s, type, h_eff);
  if (!(c->hsys = deco_system_homogeneous(ctx, jsys))) return deco_ctx_status(ctx);
  deco_backend_opts bo;
  memset(&bo, 0, sizeof bo);
  bo.threads = 1;
  bo.nheld = jm->nheld;
  bo.held = jm->held;
  bo.source = jm->source;
  if (!(c->be = deco_backend_alloc(ctx, deco_backend_type_lookup("serial"), c->hsys, &bo)))
    return deco_ctx_status(ctx);
  c->o.t_end = c->o.dt_out = *H;
  /* The regular step of the run inside the macro step: with dt_out = H a
   * fixed walk cuts it into q steps of h_eff. */
  c->o.h = h_eff < *H ? h_eff : *H;
  c->o.rtol = s->rtol;
  c->o.atol = s->atol;
  c->o.fixed_step = 1; /* an adaptive run's map at its first step */
  c->o.free_steps = s->free_steps;
  c->o.spectrum_center = s->spectrum_center;
  c->o.spectrum_halfwidth = s->spectrum_halfwidth;
  c->o.coupling_step = *H;
  if (!(c->map = deco_map_alloc(ctx, type, c->hsys, deco_backend_rhs(c->be), &c->o)))
    return deco_ctx_status(ctx);
  return DECO_OK;
}

/* The eigenvalues of the n-by-n column-major Phi: the largest modulus. */
static int dense_radius(deco_ctx *ctx, size_t n, const double *phi, double *rho) {
  deco_coo A;
  memset(&A, 0, sizeof A);
  int rc = deco_coo_from_dense(ctx, &A, (int)n, (int)n, phi);
  deco_system *m = rc == DECO_OK ? deco_system_from_coo(ctx, &A, NULL, NULL, NULL, NULL) : NULL;
  deco_coo_clear(&A);
  deco_root *p = m ? deco_alloc(ctx, n, sizeof *p) : NULL;
  if (p) rc = deco_analysis_poles(ctx, m, p);
  else rc = deco_ctx_status(ctx) != DECO_OK ? deco_ctx_status(ctx) : DECO_ENOMEM;
  double r = 0.0;
  for (size_t i = 0; rc == DECO_OK && i < n; i++) r = fmax(r, hypot(p[i].re, p[i].im));
  deco_free(p);
  deco_system_free(m);
  *rho = r;
  return rc;
}

static int map_op(void *user, const double *x, double *y) {
  return deco_map_apply(user, x, y);
}

int deco_coupling_radius(deco_ctx *ctx, const deco_system *jsys, const deco_jacobi_map *jm,
                         const deco_stepper_type *type, const deco_settings *s, double h_eff,
                         double *rho, int *dense, double *H) {
  cmap c;
  *rho = NAN;
  *dense = 0;
  int rc = cmap_init(ctx, &c, jsys, jm, type, s, h_eff, H);
  size_t n = deco_system_nstates(jsys);
  double *v = NULL, *w = NULL, *phi = NULL;
  if (rc == DECO_OK) {
    v = deco_alloc(ctx, n + 1, sizeof *v);
    w = deco_alloc(ctx, n + 1, sizeof *w);
    if (!v || !w) rc = DECO_ENOMEM;
  }
  if (rc == DECO_OK && n <= COUPLING_DENSE_MAX) {
    *dense = 1;
    if (!(phi = deco_alloc(ctx, n * n + 1, sizeof *phi))) rc = DECO_ENOMEM;
    for (size_t j = 0; rc == DECO_OK && j < n; j++) {
      memset(v, 0, n * sizeof *v);
      v[j] = 1.0;
      rc = deco_map_apply(c.map, v, phi + j * n);
    }
    if (rc == DECO_OK) rc = dense_radius(ctx, n, phi, rho);
  } else if (rc == DECO_OK) {
    int complete = 0;
    rc = deco_analysis_operator_radius(ctx, (int)n, map_op, c.map, rho, &complete);
  }
  deco_free(phi);
  deco_free(v);
  deco_free(w);
  cmap_clear(&c);
  return rc;
}
