#!/usr/bin/python3
"""Independent reference for examples/feedback.deco: the plant G(s) = 1/(s (s + 2)) under
proportional control K = 4 with unity negative feedback, unit step reference.

By block-diagram algebra the closed loop is T(s) = K G / (1 + K G) = 4 / (s^2 + 2 s + 4)
and the error is E(s) / R(s) = 1 - T(s) = (s^2 + 2 s) / (s^2 + 2 s + 4).
Primary: partial fractions of T(s)/s and E(s)/s (closed loop poles -1 +- j sqrt(3)).
Cross-check: the textbook closed form of the underdamped second-order step response,
y(t) = 1 - e^{-zeta wn t} (cos(wd t) + zeta / sqrt(1 - zeta^2) sin(wd t)),
wn = 2, zeta = 0.5, wd = sqrt(3) (Ogata 2010, section 5-3), and e = 1 - y.
The method run: rk4, h = 1e-3.  Writes tests/golden/feedback.ref.
"""
from refcommon import P, StepResponse, Step, LTI, companion, finish, matrix, mpf, mp

K = 4
DEN = P(1, 2, K)                     # s^2 + 2 s + K
T_NUM, E_NUM = P(K), P(1, 2, 0)      # K and s^2 + 2 s
T_END, DT_OUT, H = 10, "0.01", 1e-3
TIMES = ["0.5", "1", "1.81", "3", "5", "10"]


def textbook(t):
    wn, z = mpf(2), mpf("0.5")
    wd = wn * mp.sqrt(1 - z * z)
    y = 1 - mp.exp(-z * wn * t) * (mp.cos(wd * t) + z / mp.sqrt(1 - z * z) * mp.sin(wd * t))
    return [y, 1 - y]


def main():
    y, e = StepResponse(T_NUM, DEN), StepResponse(E_NUM, DEN)
    # A realisation of the closed loop for the step-by-step method: states of T, with
    # e = r - y as a second output (D = 1).
    A, B, C, _ = companion(T_NUM, DEN)
    Cs = matrix([[C[0, 0], C[0, 1]], [-C[0, 0], -C[0, 1]]])
    lti = LTI(A, B, Cs, matrix([[0], [1]]), None, [Step(1)])
    finish("feedback", "ref_feedback.py", ["y", "e"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["closed loop T = 4/(s^2 + 2 s + 4) by block-diagram algebra; residues; "
            "cross-check: the textbook second-order step response"],
           exact_fn=lambda ts: [[y(t), e(t)] for t in ts], check_fn=textbook)


if __name__ == "__main__":
    main()
