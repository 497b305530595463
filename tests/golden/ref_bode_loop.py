#!/usr/bin/python3
"""Independent reference for examples/bode_loop.deco: the open loop
L(s) = K (s + 2) / (s (s + 1) (s + 5) (s + 10)), K = 20, driven by a unit step (an
integrator: the response ramps).

Primary: the controllable canonical form of L, its denominator expanded by hand to
s^4 + 16 s^3 + 65 s^2 + 50 s, and the augmented matrix exponential (mpmath, 40 digits).
Cross-check: partial fractions of L(s)/s, worked by hand: with the double pole at 0,
y(t) = 0.8 t + c0 + c1 e^{-t} + c5 e^{-5t} + c10 e^{-10t}, the residues computed below
from L's factors, not from the realisation.
The method run: rk4, h = 1e-3.  Writes tests/golden/bode_loop.ref.
"""
from refcommon import P, Step, LTI, companion, finish, mpf, mp

K = 20
NUM, DEN = P(K, 2 * K), P(1, 16, 65, 50, 0)   # 20 s + 40;  s(s+1)(s+5)(s+10)
T_END, DT_OUT, H = 20, "0.01", 1e-3
TIMES = ["0.5", "1", "2", "5", "10", "20"]


def fractions(t):
    """L(s)/s = K (s+2) / (s^2 (s+1)(s+5)(s+10))."""
    t = mpf(t)
    k = mpf(K)
    y = mpf(0)
    for p in (-1, -5, -10):
        others = [q for q in (-1, -5, -10) if q != p]
        r = k * (p + 2) / (p * p * (p - others[0]) * (p - others[1]))
        y += r * mp.exp(p * t)
    # double pole at 0: f(s) = K (s+2)/((s+1)(s+5)(s+10)); y = f(0) t + f'(0)
    f0 = k * 2 / 50
    # f'(0) = f(0) * (1/2 - 1/1 - 1/5 - 1/10) by the logarithmic derivative
    f1 = f0 * (mpf(1) / 2 - 1 - mpf(1) / 5 - mpf(1) / 10)
    return [f0 * t + f1 + y]


def main():
    A, B, C, D = companion(NUM, DEN)
    lti = LTI(A, B, C, D, None, [Step(1)])
    finish("bode_loop", "ref_bode_loop.py", ["y"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["primary: expm of the companion form; cross-check: partial fractions by hand"],
           check_fn=fractions)


if __name__ == "__main__":
    main()
