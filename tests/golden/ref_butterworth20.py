#!/usr/bin/python3
"""Independent reference for examples/butterworth20.deco: a 20th-order Butterworth low-pass
(1 Hz) written as a tf (expanded coefficients, y_tf) and as a zpk (its poles, y_zpk), unit
step input.

Primary: residues of Y(s) = G(s)/s, for the tf with the roots of the denominator as written
(mpmath polyroots), for the zpk with the poles as written.  Cross-check: the augmented
matrix exponential of the two companion realisations (mpmath, 40 digits).  The method run: rk4, h = 1e-3, on the
companion realisations in float64 (any realisation of the same transfer functions gives the
same rk4 outputs up to round-off).  Writes tests/golden/butterworth20.ref.
"""
from refcommon import (P, StepResponse, Step, LTI, companion, block_diag, finish, matrix, mpf,
                       mpc, from_roots)

K = "9195966217409206.0"
DEN = P("1", "80.08230593141668", "3206.5878616465075", "85242.79598595228", "1685336.809367008", "26316809.67388029", "336497381.4915873", "3605432254.706", "32861267397.63518", "257203815146.26358", "1737872007004.0596", "10153999623778.146", "51215778998863.06", "221838310901900.3", "817373655324021.1", "2523666269960787.5", "6380359161384381.0", "1.2740188192689672e+16", "1.8919995900692224e+16", "1.8654095696993e+16", "9195966217409206.0")
POLES = [mpc("-0.492973037491792", "+6.2638163437846375"),
         mpc("-1.4667804802086173", "+6.109580396986066"),
         mpc("-2.404470919537385", "+5.804906304278862"),
         mpc("-3.282955304845672", "+5.35729615298082"),
         mpc("-4.080602435044668", "+4.77777159054982"),
         mpc("-4.77777159054982", "+4.080602435044668"),
         mpc("-5.35729615298082", "+3.282955304845672"),
         mpc("-5.804906304278862", "+2.404470919537385"),
         mpc("-6.109580396986066", "+1.4667804802086173"),
         mpc("-6.2638163437846375", "+0.492973037491792"),
         mpc("-6.2638163437846375", "-0.492973037491792"),
         mpc("-6.109580396986066", "-1.4667804802086173"),
         mpc("-5.804906304278862", "-2.404470919537385"),
         mpc("-5.35729615298082", "-3.282955304845672"),
         mpc("-4.77777159054982", "-4.080602435044668"),
         mpc("-4.080602435044668", "-4.77777159054982"),
         mpc("-3.282955304845672", "-5.35729615298082"),
         mpc("-2.404470919537385", "-5.804906304278862"),
         mpc("-1.4667804802086173", "-6.109580396986066"),
         mpc("-0.492973037491792", "-6.2638163437846375")]
T_END, DT_OUT, H = 10, "0.01", 1e-3
TIMES = ["0.5", "1", "1.5", "2", "3", "5", "10"]



def main():
    zden = from_roots(POLES)
    y_tf = StepResponse(P(K), DEN)
    y_zpk = StepResponse(P(K), zden)
    A1, B1, C1, D1 = companion(P(K), DEN)
    A2, B2, C2, D2 = companion(P(K), zden)
    B = matrix(40, 1)
    for i in range(20):
        B[i, 0], B[20 + i, 0] = B1[i, 0], B2[i, 0]
    C = block_diag(C1, C2)
    lti = LTI(block_diag(A1, A2), B, C, matrix(2, 1), None, [Step(1)])
    finish("butterworth20", "ref_butterworth20.py", ["y_tf", "y_zpk"], T_END, DT_OUT, TIMES, lti,
           [("rk4", H)],
           ["primary: residues of the tf (roots of the expanded denominator) and of the zpk "
            "(its poles)"],
           exact_fn=lambda ts: [[y_tf(t), y_zpk(t)] for t in ts],
           check_fn=lambda t: [mpf(v) for v in lti.exact([t], T_END)[0]])


if __name__ == "__main__":
    main()
