/* The assembled system: storage, accessors, and construction straight from
 * triplet matrices (for tests and benchmarks). */
#include <stdio.h>
#include <string.h>

#include "model/model_impl.h"

deco_system *deco_system_new(deco_ctx *ctx) {
  return deco_alloc(ctx, 1, sizeof(deco_system));
}

int deco_system_names_alloc(deco_ctx *ctx, deco_system *s, int nin, int nout, int ngroups) {
  s->in_name = deco_alloc(ctx, (size_t)nin, sizeof(char *));
  s->out_name = s->in_name ? deco_alloc(ctx, (size_t)nout, sizeof(char *)) : NULL;
  s->out_unit = s->out_name ? deco_alloc(ctx, (size_t)nout, sizeof(char *)) : NULL;
  s->groups = s->out_unit ? deco_alloc(ctx, (size_t)ngroups, sizeof(deco_sgroup)) : NULL;
  if (!s->groups)
    return DECO_ENOMEM;
  s->nin = nin;
  s->nout = nout;
  s->ngroups = ngroups;
  return DECO_OK;
}

int deco_system_copy_names(deco_ctx *ctx, char **dst, char *const *src, int n) {
  for (int i = 0; i < n; i++)
    if (!(dst[i] = deco_strdup(ctx, src[i])))
      return DECO_ENOMEM;
  return DECO_OK;
}

static void free_strings(char **v, int n) {
  if (!v)
    return;
  for (int i = 0; i < n; i++)
    deco_free(v[i]);
  deco_free(v);
}

void deco_system_free(deco_system *s) {
  if (!s)
    return;
  deco_spm_clear(&s->A);
  deco_spm_clear(&s->B);
  deco_spm_clear(&s->C);
  deco_spm_clear(&s->D);
  deco_free(s->x0);
  if (s->groups)
    for (int g = 0; g < s->ngroups; g++)
      deco_free(s->groups[g].name);
  deco_free(s->groups);
  free_strings(s->out_name, s->nout);
  free_strings(s->out_unit, s->nout);
  free_strings(s->in_name, s->nin);
  deco_free(s);
}

/* "<prefix><i+1>" for i in 0..n-1 into v (n entries, NULL-initialised). */
static int number_names(deco_ctx *ctx, char **v, int n, const char *prefix) {
  char buf[32];
  for (int i = 0; i < n; i++) {
    snprintf(buf, sizeof buf, "%s%d", prefix, i + 1);
    if (!(v[i] = deco_strdup(ctx, buf)))
      return DECO_ENOMEM;
  }
  return DECO_OK;
}

/* "B has 3 rows but A is 2-by-2" and its kin. */
static int check_dims(deco_ctx *ctx, const deco_coo *A, int nin, int nout, const deco_coo *B,
                      const deco_coo *C, const deco_coo *D) {
  int n = A->rows;
  if (A->cols != n)
    return DECO_RAISE(ctx, DECO_EINVAL, "A is %d-by-%d; it must be square", A->rows, A->cols);
  if (B && B->rows != n)
    return DECO_RAISE(ctx, DECO_EINVAL, "B has %d rows but A is %d-by-%d", B->rows, n, n);
  if (C && C->cols != n)
    return DECO_RAISE(ctx, DECO_EINVAL, "C has %d columns but A is %d-by-%d", C->cols, n, n);
  if (D && (D->rows != nout || D->cols != nin))
    return DECO_RAISE(ctx, DECO_EINVAL, "D is %d-by-%d but C has %d rows and B %d columns", D->rows,
                      D->cols, nout, nin);
  return DECO_OK;
}

/* An empty rows-by-cols matrix. */
static int spm_zero(deco_ctx *ctx, deco_spm *m, int rows, int cols) {
  return deco_spm_alloc(ctx, m, rows, cols, 0);
}

static int from_coo_or_zero(deco_ctx *ctx, deco_spm *m, const deco_coo *c, const char *what,
                            int rows, int cols) {
  if (!c)
    return spm_zero(ctx, m, rows, cols);
  return deco_spm_from_coo(ctx, m, c, what, DECO_NOLOC, DECO_MAX_STATES);
}

static int fill_from_coo(deco_ctx *ctx, deco_system *s, const deco_coo *A, const deco_coo *B,
                         const deco_coo *C, const deco_coo *D, const double *x0) {
  int n = A->rows, nin = B ? B->cols : 0, nout = C ? C->rows : 0;
  int st = check_dims(ctx, A, nin, nout, B, C, D);
  if (!st)
    st = deco_spm_from_coo(ctx, &s->A, A, "A", DECO_NOLOC, DECO_MAX_STATES);
  if (!st)
    st = from_coo_or_zero(ctx, &s->B, B, "B", n, nin);
  if (!st)
    st = from_coo_or_zero(ctx, &s->C, C, "C", nout, n);
  if (!st)
    st = from_coo_or_zero(ctx, &s->D, D, "D", nout, nin);
  if (st)
    return st;
  s->n = (size_t)n;
  if (!(s->x0 = deco_alloc(ctx, (size_t)n, sizeof(double))))
    return DECO_ENOMEM;
  if (x0)
    memcpy(s->x0, x0, (size_t)n * sizeof(double));
  if ((st = deco_system_names_alloc(ctx, s, nin, nout, 1)))
    return st;
  if ((st = number_names(ctx, s->in_name, nin, "u")))
    return st;
  if ((st = number_names(ctx, s->out_name, nout, "y")))
    return st;
  for (int i = 0; i < nout; i++)
    if (!(s->out_unit[i] = deco_strdup(ctx, "")))
      return DECO_ENOMEM;
  s->groups[0].first = 0;
  s->groups[0].count = (size_t)n;
  s->groups[0].name = deco_strdup(ctx, "sys");
  return s->groups[0].name ? DECO_OK : DECO_ENOMEM;
}

deco_system *deco_system_from_coo(deco_ctx *ctx, const deco_coo *A, const deco_coo *B,
                                  const deco_coo *C, const deco_coo *D, const double *x0) {
  deco_system *s;
  if (!A) {
    DECO_RAISE(ctx, DECO_EINVAL, "deco_system_from_coo needs A");
    return NULL;
  }
  if (!(s = deco_system_new(ctx)))
    return NULL;
  if (fill_from_coo(ctx, s, A, B, C, D, x0)) {
    deco_system_free(s);
    return NULL;
  }
  return s;
}

size_t deco_system_nstates(const deco_system *s) {
  return s->n;
}
int deco_system_ninputs(const deco_system *s) {
  return s->nin;
}
int deco_system_noutputs(const deco_system *s) {
  return s->nout;
}
deco_csr deco_system_A(const deco_system *s) {
  return deco_spm_view(&s->A);
}
deco_csr deco_system_B(const deco_system *s) {
  return deco_spm_view(&s->B);
}
deco_csr deco_system_C(const deco_system *s) {
  return deco_spm_view(&s->C);
}
deco_csr deco_system_D(const deco_system *s) {
  return deco_spm_view(&s->D);
}
const double *deco_system_x0(const deco_system *s) {
  return s->x0;
}

int deco_system_ngroups(const deco_system *s) {
  return s->ngroups;
}
size_t deco_system_group_first(const deco_system *s, int g) {
  return s->groups[g].first;
}
size_t deco_system_group_count(const deco_system *s, int g) {
  return s->groups[g].count;
}
const char *deco_system_group_name(const deco_system *s, int g) {
  return s->groups[g].name;
}
int deco_system_group_parts(const deco_system *s, int g) {
  return s->groups[g].nparts;
}

const char *deco_system_output_name(const deco_system *s, int i) {
  return s->out_name[i];
}
const char *deco_system_output_unit(const deco_system *s, int i) {
  return s->out_unit[i];
}
const char *deco_system_input_name(const deco_system *s, int i) {
  return s->in_name[i];
}
