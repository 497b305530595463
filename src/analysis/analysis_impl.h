/* Internal layout of the exact-reference object, shared by the files of
 * src/analysis. */
#ifndef DECO_ANALYSIS_IMPL_H
#define DECO_ANALYSIS_IMPL_H

#include "decosim/analysis.h"

struct deco_exact {
  const deco_system *sys;
  const deco_env *env;
  int n, k, dim, nin;
  int *off;     /* nin + 1: offset of each input's exosystem in w */
  double *M;    /* dim * dim, column-major */
  double *work; /* deco_expm_work_size(dim) */
  int *iwork;
  long double *ework; /* deco_exact_expm_ext workspace + result, dim <= DECO_EXACT_EXT_MAX */
};

/* Augmented systems up to this dimension get their output-step exponential
 * in extended precision (deco_exact_expm_ext); larger ones in double. */
#define DECO_EXACT_EXT_MAX 256

/* Workspace (long doubles) that deco_exact_expm_ext needs for dimension n. */
size_t deco_exact_expm_ext_work_size(int n);
/* E = e^{t M} in long double: Taylor series of degree 17 on t M / 2^s with
 * ||t M / 2^s||_1 <= 1/2, then s squarings, all in long double.  M is n-by-n
 * double, E n-by-n long double; M and t must be finite.  Does not allocate. */
void deco_exact_expm_ext(int n, const double *M, double t, long double *E, long double *work);

#endif
