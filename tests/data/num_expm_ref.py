#!/usr/bin/python3
"""Reference values for tests/unit/test_expm.c: exp(A) of three random 6x6
matrices (small, medium and large 1-norm, so that the low-degree Pade branches
and the scaled [13/13] branch are all exercised), from scipy.linalg.expm,
cross-checked against mpmath.expm at 40 digits.

Run:  /usr/bin/python3 tests/data/num_expm_ref.py > tests/data/num_expm_ref.txt
Output: for each case a line "case NAME", then the 36 entries of A and the 36
entries of exp(A), each row-major, one number per line (%.17g)."""
import sys
import numpy as np
import mpmath as mp
from scipy.linalg import expm

mp.mp.dps = 40
rng = np.random.default_rng(20240611)
cases = [("small", 0.02), ("medium", 0.3), ("large", 3.0)]
for name, scale in cases:
    a = rng.standard_normal((6, 6)) * scale
    e = expm(a)
    em = mp.expm(mp.matrix(a.tolist()))
    ref = np.array([[float(em[i, j]) for j in range(6)] for i in range(6)])
    err = np.max(np.abs(e - ref)) / np.max(np.abs(ref))
    assert err < 1e-13, (name, err)
    print(f"# {name}: 1-norm {np.max(np.sum(np.abs(a), axis=0)):.6g}, "
          f"scipy vs mpmath max rel diff {err:.2e}", file=sys.stderr)
    print("case", name)
    for v in a.ravel():
        print(f"{v:.17g}")
    for v in e.ravel():
        print(f"{v:.17g}")
