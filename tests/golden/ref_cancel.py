#!/usr/bin/python3
"""Independent reference for examples/cancel.deco: T = L / (1 + L) with C = 2 + 1/s,
P = 1/(s (s + 1)), L = C P = (2 s + 1)/(s^2 (s + 1)), unit step input.

By hand, T = (2 s + 1)/(s^3 + s^2 + 2 s + 1) once the common factor s^2 (s + 1) of the
written-out L / (1 + L) is cancelled; the model keeps it (six states, three of them
unobservable), which changes nothing in the output.
Primary: partial fractions of T/s (the minimal T).  Cross-check: mpmath's numerical
inverse Laplace transform (Talbot's method) of the unreduced T/s, a different
computation.  The method run: rk4, h = 1e-3, on the unreduced companion realisation
(six states, as the model).  Writes tests/golden/cancel.ref.
"""
from refcommon import P, StepResponse, Step, LTI, companion, finish, pmul, pval, mp

NUM = P(2, 1)
DEN = P(1, 1, 2, 1)
HIDDEN = P(1, 1, 0, 0)  # s^2 (s + 1)
T_END, DT_OUT, H = 20, "0.02", 1e-3
TIMES = ["0.5", "1", "2", "5", "10", "20"]


def talbot(t):
    t = mp.mpf(t)
    num, den = pmul(NUM, HIDDEN), pmul(DEN, HIDDEN)
    return [mp.invertlaplace(lambda s: pval(num, s) / (pval(den, s) * s), t, method="talbot")]


def main():
    y = StepResponse(NUM, DEN)
    A, B, C, D = companion(pmul(NUM, HIDDEN), pmul(DEN, HIDDEN))
    lti = LTI(A, B, C, D, None, [Step(1)])
    finish("cancel", "ref_cancel.py", ["y"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["T = (2 s + 1)/(s^3 + s^2 + 2 s + 1) after cancelling s^2 (s + 1) by hand; "
            "residues; cross-check: Talbot's numerical inverse Laplace transform of the "
            "unreduced T"],
           exact_fn=lambda ts: [[y(t)] for t in ts], check_fn=talbot)


if __name__ == "__main__":
    main()
