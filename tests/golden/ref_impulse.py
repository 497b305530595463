#!/usr/bin/python3
"""Independent reference for examples/impulse.deco: the oscillator
w^2 / (s^2 + 2 z w s + w^2), w = 3, z = 0.2, struck by impulse(2, 0.5), read through
the sensor 10 / (s + 10).

An impulse of area a at t0 is a jump of the state, x(t0+) = x(t0-) + B a, and the
input is 0 elsewhere, so every output is a times the impulse response g(t - t0) from
t0 on (0 before; the sample at t0 is from the right: g(0) = C B).
Primary: g by partial fractions (residues), g(t) = sum_p N(p) / D'(p) e^{p t} over the
poles of each output's transfer function.  Cross-check: y = C e^{A (t - t0)} B a with
the cascade in companion form and mpmath's matrix exponential.
The method run: rk4, h = 1e-3, float64, the jump added to the state at step 500
(t = 0.5) before that step's sample.  Writes tests/golden/impulse.ref.
"""
import numpy as np

from refcommon import (P, companion, exp, expm, finish, from_roots, grid, matrix, mpf,
                       pderiv, pmul, pval, roots)
import refcommon

W, Z = mpf(3), mpf("0.2")
AREA, T0 = mpf(2), mpf("0.5")
T_END, DT_OUT, H = 6, "0.01", 1e-3
TIMES = ["0.49", "0.5", "0.51", "1", "2", "3.5", "6"]
PLANT_NUM, PLANT_DEN = [W * W], [mpf(1), 2 * Z * W, W * W]
SENSOR_NUM, SENSOR_DEN = [mpf(10)], [mpf(1), mpf(10)]
TFS = [(PLANT_NUM, PLANT_DEN), (pmul(PLANT_NUM, SENSOR_NUM), pmul(PLANT_DEN, SENSOR_DEN))]


def impulse_response(num, den, t):
    """L^-1{num / den}(t) for a strictly proper num/den with distinct poles."""
    dd = pderiv(den)
    return mpf(sum(pval(num, p) / pval(dd, p) * exp(p * t) for p in roots(den)).real)


def exact_rows(ts):
    return [[AREA * impulse_response(n, d, t - T0) if t >= T0 else mpf(0) for n, d in TFS]
            for t in ts]


def cascade():
    """The plant and the sensor in one state space: A, B (the hammer), C (x, reading)."""
    Ap, Bp, Cp, _ = companion(PLANT_NUM, PLANT_DEN)
    A = matrix(3, 3)
    for i in range(2):
        for j in range(2):
            A[i, j] = Ap[i, j]
    for j in range(2):
        A[2, j] = 10 * Cp[0, j]
    A[2, 2] = -10
    B = matrix([[Bp[0]], [Bp[1]], [0]])
    C = matrix([[Cp[0, 0], Cp[0, 1], 0], [0, 0, 1]])
    return A, B, C


A, B, C = cascade()


def check_row(t):
    if t < T0:
        return [mpf(0), mpf(0)]
    y = C * expm(A * (t - T0)) * B * AREA
    return [y[0], y[1]]


def run_rk4(lti, method, h, t_end, times):
    """rk4 in float64 on x' = A x (the input is 0), the jump B a at t0."""
    assert method == "rk4"
    Af = np.array(A.tolist(), dtype=float)
    Bf = np.array(B.tolist(), dtype=float).reshape(-1)
    Cf = np.array(C.tolist(), dtype=float)
    x = np.zeros(3)
    nsteps = int(round(float(t_end) / h))
    k0 = int(round(float(T0) / h))
    want = {int(round(float(t) / h)): i for i, t in enumerate(times)}
    out = [None] * len(times)
    jump = Bf * float(AREA)
    for k in range(nsteps + 1):
        if k == k0:
            x = x + jump
        if k in want:
            out[want[k]] = Cf @ x
        if k == nsteps:
            break
        k1 = Af @ x
        k2 = Af @ (x + 0.5 * h * k1)
        k3 = Af @ (x + 0.5 * h * k2)
        k4 = Af @ (x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return out


def main():
    refcommon.run_method = run_rk4          # the impulse's scheme: a jump, no input
    finish("impulse", "ref_impulse.py", ["x", "reading"], T_END, DT_OUT, TIMES, None,
           [("rk4", H)],
           ["primary: impulse responses by partial fractions; cross-check: C e^{A t} B "
            "by the matrix exponential"],
           exact_fn=exact_rows, check_fn=check_row)


if __name__ == "__main__":
    main()
