#!/usr/bin/python3
"""Independent reference for examples/resonators.deco: eight resonators (zeta = 0.02,
0.5 .. 8.5 Hz) in series, written as one expanded 16th-order tf, unit step input.

Primary: residues of Y(s) = G(s)/s with the roots of the denominator as written (mpmath
polyroots).  Cross-check: the augmented matrix exponential of the companion realisation (mpmath,
40 digits).
The method run: rk4, h = 5e-4, on the companion realisation in float64.
Writes tests/golden/resonators.ref.
"""
from refcommon import P, StepResponse, Step, LTI, companion, finish, mpf

N = "6.538956830774118e+17"
DEN = P("1", "6.189919275276139", "5193.3265787098435", "23281.46878812572", "8274920.93759694", "26015359.782591738", "5128644790.136581", "10933642105.72347", "1327015475357.2244", "1843755855884.9988", "145841035231329.6", "124751424307802.64", "6691416888550586.0", "3174703491556864.0", "1.1941997788681238e+17", "2.400241258670093e+16", "6.538956830774118e+17")
T_END, DT_OUT, H = 20, "0.02", 5e-4
TIMES = ["0.5", "1", "2", "4", "8", "12", "20"]



def main():
    y = StepResponse(P(N), DEN)
    A, B, C, D = companion(P(N), DEN)
    lti = LTI(A, B, C, D, None, [Step(1)])
    finish("resonators", "ref_resonators.py", ["y"], T_END, DT_OUT, TIMES, lti, [("rk4", H)],
           ["primary: residues of the expanded tf (roots of its denominator)"],
           exact_fn=lambda ts: [[y(t)] for t in ts],
           check_fn=lambda t: [mpf(v) for v in lti.exact([t], T_END)[0]])


if __name__ == "__main__":
    main()
