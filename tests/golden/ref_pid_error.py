#!/usr/bin/python3
"""Independent reference for examples/pid_error.deco: a PID controller
C(s) = Kp + Ki/s + Kd s/(Tf s + 1) (Kp = 2, Ki = 1, Kd = 0.5, Tf = 0.05) around the
plant P(s) = 1.5/(4 s + 1), unity negative feedback, unit step reference.

By block-diagram algebra, with C = nC/dC (nC = (Kp Tf + Kd) s^2 + (Kp + Ki Tf) s + Ki,
dC = Tf s^2 + s) and P = nP/dP:
  Y(s)/R(s) = nC nP / (dC dP + nC nP),   E(s)/R(s) = dC dP / (dC dP + nC nP).
E has a zero at s = 0 (the integrator): its steady state is exactly 0.
Primary: partial fractions of Y/s and E/s.  Cross-check: mpmath's numerical inverse
Laplace transform (Talbot's method) of Y/s and E/s, a different computation.
The method run: rk4, h = 1e-3.  Writes tests/golden/pid_error.ref.
"""
from refcommon import P, StepResponse, Step, LTI, companion, finish, matrix, pmul, padd, pval, mp

KP, KI, KD, TF = mp.mpf(2), mp.mpf(1), mp.mpf("0.5"), mp.mpf("0.05")
NC = [KP * TF + KD, KP + KI * TF, KI]
DC = [TF, mp.mpf(1), mp.mpf(0)]
NP, DP = P("1.5"), P(4, 1)
Y_NUM = pmul(NC, NP)
E_NUM = pmul(DC, DP)
DEN = padd(E_NUM, Y_NUM)
T_END, DT_OUT, H = 20, "0.01", 1e-3
TIMES = ["0.5", "1", "2", "5", "10", "20"]


def talbot(t):
    t = mp.mpf(t)
    y = mp.invertlaplace(lambda s: pval(Y_NUM, s) / (pval(DEN, s) * s), t, method="talbot")
    e = mp.invertlaplace(lambda s: pval(E_NUM, s) / (pval(DEN, s) * s), t, method="talbot")
    return [y, e]


def main():
    y, e = StepResponse(Y_NUM, DEN), StepResponse(E_NUM, DEN)
    # The closed loop realised for the step-by-step method: y from the states, and
    # e = r - y as a second output (D = 1).
    A, B, C, _ = companion(Y_NUM, DEN)
    n = A.rows
    Cs = matrix([[C[0, j] for j in range(n)], [-C[0, j] for j in range(n)]])
    lti = LTI(A, B, Cs, matrix([[0], [1]]), None, [Step(1)])
    finish("pid_error", "ref_pid_error.py", ["y", "e"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["closed loop Y = nC nP/(dC dP + nC nP), E = dC dP/(dC dP + nC nP) by block-diagram "
            "algebra; residues; cross-check: Talbot's numerical inverse Laplace transform"],
           exact_fn=lambda ts: [[y(t), e(t)] for t in ts], check_fn=talbot)


if __name__ == "__main__":
    main()
