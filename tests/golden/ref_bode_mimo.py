#!/usr/bin/python3
"""Independent reference for examples/bode_mimo.deco: a 3-state, 2-input, 2-output ss
block (a lightly damped oscillator, eigenvalues -0.2 +- 3j, and a pole at -0.5), both
inputs unit steps at t = 0, a feed-through from u2 to y2.

Primary: the augmented matrix exponential, z = [x; u1; u2], z' = [[A, B], [0, 0]] z
(mpmath, 40 digits).  Cross-check: the variation-of-constants formula with the modal
e^{At} and the convolution integrals by tanh-sinh quadrature.
The method run: rk4, h = 1e-3 (the default method).  Writes tests/golden/bode_mimo.ref.
"""
from refcommon import Step, LTI, finish, matrix, mpf

A = matrix([[mpf("-0.2"), 3, 0], [-3, mpf("-0.2"), 0], [0, 0, mpf("-0.5")]])
B = matrix([[1, 0], [0, 2], [mpf("0.5"), 1]])
C = matrix([[2, 0, 1], [0, 1, -1]])
D = matrix([[0, 0], [0, mpf("0.1")]])
T_END, DT_OUT, H = 20, "0.01", 1e-3
TIMES = ["0", "0.5", "1", "2", "5", "10", "20"]


def main():
    lti = LTI(A, B, C, D, None, [Step(1), Step(1)])
    finish("bode_mimo", "ref_bode_mimo.py", ["y1", "y2"], T_END, DT_OUT, TIMES, lti,
           [("rk4", H)],
           ["primary: expm of the augmented system; cross-check: convolution by quadrature"],
           check_fn=lti.quad_check)


if __name__ == "__main__":
    main()
