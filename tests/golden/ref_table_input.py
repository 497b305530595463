#!/usr/bin/python3
"""Independent reference for examples/table_input.deco: two tables from
examples/data/profile.csv (piecewise linear, constant outside its points), into
4/(s^2 + 2.8 s + 4) and into the biproper (0.2 s + 1)/(0.5 s + 1).

Primary: piecewise exact propagation.  On each interval between table points the input
is u(t) = v_i + slope_i (t - t_i), generated exactly by the exosystem [u; slope]' =
[[0, 1], [0, 0]] [u; slope]; the model plus that exosystem is propagated by mpmath's
matrix exponential and the exosystem is set anew at every point.  Cross-check: the
convolution integral by tanh-sinh quadrature, split at the points.
The method run: rk4, h = 1e-3.  Writes tests/golden/table_input.ref.
"""
import os
from refcommon import P, Table, LTI, companion, block_diag, finish, read_table, HERE

CSV = os.path.join(HERE, "..", "..", "examples", "data", "profile.csv")
T_END, DT_OUT, H = 10, "0.01", 1e-3
TIMES = ["0.5", "1.5", "2", "3", "5.5", "6", "7.25", "9", "10"]


def main():
    sp = Table(*read_table(CSV, "setpoint"))
    dist = Table(*read_table(CSV, "disturbance"))
    A1, B1, C1, D1 = companion(P(4), P(1, "2.8", 4))
    A2, B2, C2, D2 = companion(P("0.2", 1), P("0.5", 1))
    lti = LTI(block_diag(A1, A2), block_diag(B1, B2), block_diag(C1, C2), block_diag(D1, D2),
              None, [sp, dist])
    finish("table_input", "ref_table_input.py", ["position", "load_out"], T_END, DT_OUT, TIMES,
           lti, [("rk4", H)],
           ["primary: piecewise exact propagation (expm with the ramp exosystem); "
            "cross-check: convolution by quadrature"],
           check_fn=lti.quad_check)


if __name__ == "__main__":
    main()
