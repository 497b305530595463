#!/usr/bin/python3
"""Independent reference for examples/stiff.deco: the actuator 5000/(s + 5000) in series
with the plant 2.5/((s + 0.5)(s + 5)), unit step command.

Primary: partial fractions of the step responses, act = L^-1{5000 / (s (s + 5000))} and
y = L^-1{12500 / (s (s + 5000)(s + 0.5)(s + 5))} (series connection: the product of the
transfer functions).  Cross-check: the augmented matrix exponential of the 3-state
series realisation.  The method run: backward-euler, h = 1e-3, whose first-order error
on the slow modes is about h |lambda| / 2 of their amplitude (a few 1e-3): the golden test
compares decosim with this script's step-by-step backward Euler tightly and with the
exact solution within the method's error.  Writes tests/golden/stiff.ref.
"""
from refcommon import P, pmul, StepResponse, Step, LTI, companion, finish, matrix, mpf

ACT_NUM, ACT_DEN = P(5000), P(1, 5000)
PLANT_NUM, PLANT_DEN = P("2.5"), pmul(P(1, "0.5"), P(1, 5))
T_END, DT_OUT, H = 10, "0.01", 1e-3
TIMES = ["0.01", "0.1", "0.5", "1", "2", "5", "10"]


def main():
    act = StepResponse(ACT_NUM, ACT_DEN)
    y = StepResponse(pmul(ACT_NUM, PLANT_NUM), pmul(ACT_DEN, PLANT_DEN))
    # Series realisation: x = [actuator state; plant states]; u_plant = actuator output.
    Aa, Ba, Ca, _ = companion(ACT_NUM, ACT_DEN)
    Ap, Bp, Cp, _ = companion(PLANT_NUM, PLANT_DEN)
    A = matrix(3, 3)
    A[0, 0] = Aa[0, 0]
    for i in range(2):
        for j in range(2):
            A[1 + i, 1 + j] = Ap[i, j]
        A[1 + i, 0] = Bp[i, 0] * Ca[0, 0]
    B = matrix([[Ba[0, 0]], [0], [0]])
    C = matrix([[Ca[0, 0], 0, 0], [0, Cp[0, 0], Cp[0, 1]]])
    lti = LTI(A, B, C, matrix(2, 1), None, [Step(1)])
    finish("stiff", "ref_stiff.py", ["act", "y"], T_END, DT_OUT, TIMES, lti,
           [("backward-euler", H)],
           ["primary: residues of the series transfer functions; cross-check: expm of the "
            "3-state series realisation"],
           exact_fn=lambda ts: [[act(t), y(t)] for t in ts],
           check_fn=lambda t: [mpf(v) for v in lti.exact([t], T_END)[0]])


if __name__ == "__main__":
    main()
