#!/usr/bin/python3
"""Independent reference for examples/signals.deco: u = r + w + 2 p with a ramp (slope 0.5
from t = 1), a sine (0.2 sin(2 pi 0.5 t + 0.3)) and a pulse (1 on [2, 3.5)), into
G(s) = (13/3)(s + 3) / ((s + 1)(s + 2 - 3j)(s + 2 + 3j)).

Primary: the model augmented with each signal's exosystem (ramp: [r; slope], sine: the
harmonic oscillator [w; w'], pulse: a constant), propagated by mpmath's matrix
exponential and restarted at the breakpoints 1, 2 and 3.5.  Cross-check: the
convolution integral by tanh-sinh quadrature, split at the breakpoints.
The method run: rk4, h = 1e-3.  Writes tests/golden/signals.ref.
"""
from refcommon import Ramp, Sine, Pulse, LTI, companion, from_roots, finish, matrix, mpf, mpc

K = mpf(13) / 3
ZEROS = [mpf(-3)]
POLES = [mpc(-1), mpc(-2, 3), mpc(-2, -3)]
T_END, DT_OUT, H = 8, "0.01", 1e-3
TIMES = ["0.5", "1", "2", "3", "3.5", "5", "8"]


def main():
    Ag, Bg, Cg, _ = companion(from_roots(ZEROS, K), from_roots(POLES))
    mix = [1, 1, 2]                           # u = r + w + 2 p
    B = matrix(3, 3)
    C = matrix(2, 3)
    Dm = matrix(2, 3)
    for j, c in enumerate(mix):
        for i in range(3):
            B[i, j] = Bg[i, 0] * c
        Dm[1, j] = c
    for i in range(3):
        C[0, i] = Cg[0, i]
    lti = LTI(Ag, B, C, Dm, None, [Ramp("0.5", 1), Sine("0.2", "0.5", "0.3"),
                                   Pulse(1, 2, "1.5")])
    finish("signals", "ref_signals.py", ["y", "u"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["primary: expm with the signals' exosystems; cross-check: convolution by "
            "quadrature"],
           check_fn=lti.quad_check)


if __name__ == "__main__":
    main()
