#!/usr/bin/python3
"""Independent reference for examples/aircraft.deco (DESIGN section 3; the seed paper's
equations 15-24): four transfer functions N_ij(s) / D(s), each driven by a unit step.

Primary: partial fractions of Y(s) = N(s) / (s D(s)) at 40 digits (the roots of D by
mpmath's polyroots), numerators expanded exactly from the products as written.
Cross-check: the 16-state block-diagonal controllable canonical form augmented with the
step's exosystem, by mpmath's matrix exponential.  The method run: rk4, h = 1e-3.
Writes tests/golden/aircraft.ref.  Run: /usr/bin/python3 tests/golden/ref_aircraft.py
"""
import sys
from refcommon import P, padd, pscale, StepResponse, Step, LTI, companion, block_diag, \
    finish, matrix, mpf

D = P(1, "1.1338", "62.7975", "28.6585", "4.09291")
NUM = {
    "dV_fuel": pscale("5", P(1, "1.12", "62.782", "25.32")),
    "dV_elevator": padd(pscale("-0.11", P("9.81", "620.973")),
                        pscale("-0.42", P("-9.81", "-10.0062"))),
    "dalpha_fuel": pscale("5", P("0.002", "-0.2518", "-0.1")),
    "dalpha_elev": padd(pscale("-0.11", P(-1, "0.8862", "0.012422", "-2.4525")),
                        pscale("-0.42", P(-1, "-0.4138", "-0.02514"))),
}
OUTPUTS = list(NUM)
# Which input drives each output: fuel (0) or elevator (1); both are unit steps.
INPUT = {"dV_fuel": 0, "dV_elevator": 1, "dalpha_fuel": 0, "dalpha_elev": 1}
T_END, DT_OUT, H = 25, "0.01", 1e-3
TIMES = ["0.5", "1", "2.5", "5", "10", "15", "20", "25"]
# The values the project requires at t = 25 (correctly rounded doubles).
REQUIRED_25 = [31.011071419991595, -15.681761371885813, -0.1224807112418579,
               0.06858144127960825]


def main():
    resp = [StepResponse(NUM[k], D) for k in OUTPUTS]

    blocks = [companion(NUM[k], D) for k in OUTPUTS]
    A = block_diag(*[b[0] for b in blocks])
    B = matrix(16, 2)
    C = block_diag(*[b[2] for b in blocks])
    for i, k in enumerate(OUTPUTS):
        B[4 * i + 3, INPUT[k]] = blocks[i][1][3]
    lti = LTI(A, B, C, matrix(4, 2), None, [Step(1), Step(1)])

    rows, _ = finish("aircraft", "ref_aircraft.py", OUTPUTS, T_END, DT_OUT, TIMES, lti,
                     [("rk4", H)],
                     ["primary: residues of N(s)/(s D(s)); cross-check: expm of the "
                      "augmented 17-state system"],
                     exact_fn=lambda ts: [[r(t) for r in resp] for t in ts],
                     check_fn=lambda t: [mpf(v) for v in lti.exact([t], T_END)[0]])
    got = [float(v) for v in rows[-1]]
    if got != REQUIRED_25:
        sys.exit("y(25) = %r, required %r" % (got, REQUIRED_25))
    print("  y(25) reproduces the required values exactly:", " ".join(repr(v) for v in got))


if __name__ == "__main__":
    main()
