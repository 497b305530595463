/* The floating type of the integration kernels, and the renaming that lets
 * one source serve two precisions.
 *
 * Every file of src/integrate that holds or updates a state vector (the
 * field, the Runge-Kutta engine, each stepper, the linear solvers, the
 * driver and the step control, the stepper registry) is compiled twice from
 * the same text: once as it is, with deco_real = double, and once with
 * DECO_SINGLE defined (CMakeLists.txt), with deco_real = float and every
 * external name of those files renamed below with the suffix _s.  There are
 * no copied kernels: what differs between the precisions is the type, and
 * the type is a macro.  This is GSL's templates_on.h idea in its smallest
 * form (GSL builds its vector and matrix code once per element type the same
 * way).
 *
 * Conventions in the twice-compiled files: time (t, h, theta) stays double;
 * a double coefficient that multiplies a state is converted to deco_real
 * first (DECO_R), so that the single kernels compute in float throughout and
 * -Wconversion flags any double that would slip into a float expression.
 * The public entry point is deco_drive (double build), which hands single
 * runs to deco_drive_s.  Only src/integrate includes this file. */
#ifndef DECOSIM_REAL_H
#define DECOSIM_REAL_H

#ifdef DECO_SINGLE
typedef float deco_real;

#define deco_field deco_field_s
#define deco_field_init deco_field_init_s
#define deco_field_clear deco_field_clear_s
#define deco_field_part_max deco_field_part_max_s
#define deco_field_subsum_total deco_field_subsum_total_s
#define deco_vec_copy deco_vec_copy_s
#define deco_vec_max_abs deco_vec_max_abs_s
#define deco_vec_first_nonfinite deco_vec_first_nonfinite_s
#define deco_field_outputs_of deco_field_outputs_of_s
#define deco_field_set_step deco_field_set_step_s
#define deco_field_eval deco_field_eval_s
#define deco_field_forcing deco_field_forcing_s
#define deco_field_apply deco_field_apply_s
#define deco_field_taylor_term deco_field_taylor_term_s
#define deco_field_cheb_term deco_field_cheb_term_s
#define deco_rk deco_rk_s
#define deco_rk_init deco_rk_init_s
#define deco_rk_clear deco_rk_clear_s
#define deco_rk_stages deco_rk_stages_s
#define deco_rk_fsal deco_rk_fsal_s
#define deco_stepper_type deco_stepper_type_s
#define deco_stepper_types deco_stepper_types_s
#define deco_stepper_type_lookup deco_stepper_type_lookup_s
#define deco_stepper_type_name deco_stepper_type_name_s
#define deco_stepper_type_order deco_stepper_type_order_s
#define deco_stepper_type_flags deco_stepper_type_flags_s
#define deco_stepper_type_tableau deco_stepper_type_tableau_s
#define deco_stepper_type_stable_step deco_stepper_type_stable_step_s
#define deco_stepper_euler deco_stepper_euler_s
#define deco_stepper_backward_euler deco_stepper_backward_euler_s
#define deco_stepper_trapezoid deco_stepper_trapezoid_s
#define deco_stepper_heun deco_stepper_heun_s
#define deco_stepper_rk4 deco_stepper_rk4_s
#define deco_stepper_ab2 deco_stepper_ab2_s
#define deco_stepper_ab3 deco_stepper_ab3_s
#define deco_stepper_dopri5 deco_stepper_dopri5_s
#define deco_stepper_exact deco_stepper_exact_s
#define deco_stepper_taylor deco_stepper_taylor_s
#define deco_stepper_chebyshev deco_stepper_chebyshev_s
#define deco_bessel_j_seq deco_bessel_j_seq_s
#define deco_series_exo deco_series_exo_s
#define deco_series_exo_init deco_series_exo_init_s
#define deco_series_exo_clear deco_series_exo_clear_s
#define deco_series_exo_at deco_series_exo_at_s
#define deco_series_exo_inputs deco_series_exo_inputs_s
#define deco_linsolve_ops deco_linsolve_ops_s
#define deco_linsolve_dense deco_linsolve_dense_s
#define deco_linsolve_klu deco_linsolve_klu_s
#define deco_run deco_run_s
#define deco_run_sample deco_run_sample_s
#define deco_run_diverged deco_run_diverged_s
#define deco_run_first_nonfinite deco_run_first_nonfinite_s
#define deco_run_adaptive deco_run_adaptive_s
#define deco_run_reset deco_run_reset_s
#define deco_run_macro deco_run_macro_s
#define deco_run_stop deco_run_stop_s
#define deco_run_stop_passed deco_run_stop_passed_s
#define deco_drive_by_name deco_drive_by_name_s
#define DECO_RHS_APPLY apply_single
#define DECO_RHS_TAYLOR taylor_term_single
#define DECO_RHS_CHEB cheb_term_single
#define DECO_RHS_OUTPUTS_OF outputs_of_single
#define DECO_RHS_HOLD hold_single
#define DECO_ABSMAX deco_absmaxf /* integrate.h: the max-norm rule in float */
#define DECO_REAL_EPS 1.1920928955078125e-07 /* FLT_EPSILON */
#else
typedef double deco_real;
#define DECO_RHS_APPLY apply
#define DECO_RHS_TAYLOR taylor_term
#define DECO_RHS_CHEB cheb_term
#define DECO_RHS_OUTPUTS_OF outputs_of
#define DECO_RHS_HOLD hold
#define DECO_ABSMAX deco_absmax
#define DECO_REAL_EPS 2.220446049250313e-16 /* DBL_EPSILON */
#endif

/* A double (a coefficient, a step) as the kernel's type. */
#define DECO_R(x) ((deco_real)(x))

#endif
