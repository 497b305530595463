/* Butcher tableaux of the explicit Runge-Kutta methods, as const data for the
 * one engine in rk.c.  Rows of a are stored in full (s-by-s, row-major); the
 * engine skips the zeros.
 *
 * Sources:
 *  euler   forward Euler, the one-stage method (Hairer, Norsett & Wanner,
 *          Solving Ordinary Differential Equations I, 2nd ed., II.1).
 *  heun    Heun's second-order method, the explicit trapezoid rule (ibid.,
 *          II.1, Table 1.1).
 *  rk4     the classical fourth-order method of Kutta 1901 (ibid., II.1,
 *          Table 1.2 left).
 *  dopri5  Dormand & Prince 1980, "A family of embedded Runge-Kutta
 *          formulae", J. Comput. Appl. Math. 6(1), 19-26: RK5(4)7M, with the
 *          first-same-as-last property; the error coefficients e = b - bhat
 *          and the dense output coefficients d are those of Hairer's DOPRI5
 *          code (ibid., II.5 Table 5.2 and II.6, the continuous extension of
 *          order 4 due to Shampine 1986). */
#include "integrate/stepper_impl.h"

static const double euler_a[1] = {0.0};
static const double euler_b[1] = {1.0};
static const double euler_c[1] = {0.0};

const deco_tableau deco_tableau_euler = {1, 1, euler_a, euler_b, euler_c, NULL, NULL, 0};

static const double heun_a[4] = {
    0.0, 0.0,
    1.0, 0.0,
};
static const double heun_b[2] = {0.5, 0.5};
static const double heun_c[2] = {0.0, 1.0};

const deco_tableau deco_tableau_heun = {2, 2, heun_a, heun_b, heun_c, NULL, NULL, 0};

static const double rk4_a[16] = {
    0.0, 0.0, 0.0, 0.0,
    0.5, 0.0, 0.0, 0.0,
    0.0, 0.5, 0.0, 0.0,
    0.0, 0.0, 1.0, 0.0,
};
static const double rk4_b[4] = {1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0};
static const double rk4_c[4] = {0.0, 0.5, 0.5, 1.0};

const deco_tableau deco_tableau_rk4 = {4, 4, rk4_a, rk4_b, rk4_c, NULL, NULL, 0};

static const double dp5_a[49] = {
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0,
    19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0, 0.0,
    9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0,
    0.0,
    35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0,
};
static const double dp5_b[7] = {
    35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0,
};
static const double dp5_c[7] = {0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0};
/* b - bhat, bhat the fourth-order weights 5179/57600, 0, 7571/16695, 393/640,
 * -92097/339200, 187/2100, 1/40. */
static const double dp5_e[7] = {
    71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0,
    -1.0 / 40.0,
};
static const double dp5_d[7] = {
    -12715105075.0 / 11282082432.0, 0.0, 87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0,
};

const deco_tableau deco_tableau_dopri5 = {7, 5, dp5_a, dp5_b, dp5_c, dp5_e, dp5_d, 1};
