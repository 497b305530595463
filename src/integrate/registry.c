/* The stepper types, known at compile time and chosen by name at run time
 * (libsoundio's backend list, applied to integration methods).  Compiled
 * once per precision (real.h): each build lists its own ops tables. */
#include "integrate/stepper_impl.h"

#include <string.h>

static const deco_stepper_type *const all_types[] = {
    &deco_stepper_euler, &deco_stepper_backward_euler, &deco_stepper_trapezoid,
    &deco_stepper_heun,  &deco_stepper_rk4,            &deco_stepper_ab2,
    &deco_stepper_ab3,   &deco_stepper_dopri5,          &deco_stepper_exact,
    &deco_stepper_taylor, &deco_stepper_chebyshev,
};

const deco_stepper_type *const *deco_stepper_types(int *n) {
  if (n) *n = (int)(sizeof all_types / sizeof all_types[0]);
  return all_types;
}

const deco_stepper_type *deco_stepper_type_lookup(const char *name) {
  if (!name) return NULL;
  for (size_t i = 0; i < sizeof all_types / sizeof all_types[0]; i++)
    if (strcmp(all_types[i]->name, name) == 0) return all_types[i];
  return NULL;
}

const char *deco_stepper_type_name(const deco_stepper_type *t) { return t->name; }
int deco_stepper_type_order(const deco_stepper_type *t) { return t->order; }
unsigned deco_stepper_type_flags(const deco_stepper_type *t) { return t->flags; }

int deco_stepper_type_tableau(const deco_stepper_type *t, int *s, const double **a,
                              const double **b, const double **c) {
  if (!t || !t->tab) return 0;
  if (s) *s = t->tab->s;
  if (a) *a = t->tab->a;
  if (b) *b = t->tab->b;
  if (c) *c = t->tab->c;
  return 1;
}
