#!/usr/bin/python3
"""Independent reference for examples/mimo.deco: a 2-state, 2-input, 2-output ss block with
an initial state, driven by a unit step and by a step of -0.5 at t = 2.

Primary: the augmented matrix exponential, z = [x; u1; u2], z' = [[A, B], [0, 0]] z,
restarted at the breakpoint t = 2 (mpmath, 40 digits).
Cross-check: the variation-of-constants formula with the modal e^{At} and the
convolution integrals by tanh-sinh quadrature.
The method run: rk4, h = 1e-3 (the default method).  Writes tests/golden/mimo.ref.
"""
from refcommon import Step, LTI, finish, matrix, mpf

A = matrix([[mpf("-0.5"), 2], [-2, mpf("-0.5")]])
B = matrix([[1, 0], [mpf("0.5"), 1]])
C = matrix([[1, 0], [0, 1]])
D = matrix([[0, 0], [0, mpf("0.2")]])
X0 = matrix([[1], [mpf("-0.5")]])
T_END, DT_OUT, H = 10, "0.01", 1e-3
TIMES = ["0", "0.5", "1.99", "2", "2.5", "4", "7", "10"]


def main():
    lti = LTI(A, B, C, D, X0, [Step(1), Step("-0.5", 2)])
    finish("mimo", "ref_mimo.py", ["y1", "y2"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["primary: expm of the augmented system; cross-check: convolution by quadrature"],
           check_fn=lti.quad_check)


if __name__ == "__main__":
    main()
