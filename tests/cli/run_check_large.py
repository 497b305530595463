#!/usr/bin/env python3
"""`decosim check` above the dense limit: the extreme poles by ARPACK.

The model is the chain benchmark with N = 1000 blocks (bench/gen_chain.py; 4000
states, twice the dense limit).  Its poles are known in closed form from the modal
decomposition: A = I (x) A0 + T (x) EPS I with T the path graph's adjacency, so the
poles are those of D(s) (the eigenvalues of the 4x4 companion A0) shifted by
2 EPS cos(k pi / (N + 1)), k = 1 .. N.  They are computed here with numpy, and the
largest stable rk4 step from them by bisection on |R(h lambda)| <= 1,
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (independent of decosim's stability.c).

Tolerances, and why:
- Each reported pole is a Ritz value whose residual is at most 1e-3 of the spectral
  scale (deco_analysis_poles_extreme's acceptance test); the spectrum is two tight
  clusters of 1000 pairs each, which ARPACK does not resolve to its own 1e-10 in
  bounded time, so the poles are checked against the closed form to 1e-3 of the
  spectral radius (they are in fact far closer; the observed error is printed).
- The spectral radius and the rightmost real part: to 1e-4 relative / of rho.
- rk4's stable step: the step is estimated from the extreme poles only (largest
  magnitude, rightmost).  The pole that limits rk4 is the fast pole nearest the
  imaginary axis, -0.2377 + 7.8936j, which is neither: the largest-magnitude fast
  poles sit at the other end of their cluster (-0.4377 + 7.8936j), so the estimate
  is about 1.04 % above the true limit.  The test says so: it checks the estimate
  against the closed-form limit of the largest-magnitude pole to 1e-3, and against
  the true limit (over all 4000 poles) only to be above it by less than 1.1 %.

Usage: run_check_large.py --decosim PATH --source SRCDIR
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from clitest import check, finish

N = 1000
EPS = 0.05
A_LAST = [-4.09291, -28.6585, -62.7975, -1.1338]  # gen_chain.py's -a0 .. -a3

def closed_form_poles():
    a0 = np.zeros((4, 4))
    a0[0, 1] = a0[1, 2] = a0[2, 3] = 1.0
    a0[3, :] = A_LAST
    lam = np.linalg.eigvals(a0)
    mu = 2 * EPS * np.cos(np.arange(1, N + 1) * np.pi / (N + 1))
    return (lam[None, :] + mu[:, None]).ravel()


def rk4_limit(poles):
    """The end of the first interval (0, h] with |R(h lambda)| <= 1, per pole:
    scanned on a grid of h |lambda| in (0, 4], then 60 bisections."""
    r = np.abs(poles)
    direction = poles / r

    def stable(x):
        z = x * direction
        return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1.0

    grid = np.linspace(1e-3, 4.0, 4000)
    lo = np.zeros(len(poles))
    hi = np.full(len(poles), np.inf)
    for x in grid:
        bad = ~stable(np.full(len(poles), x)) & np.isinf(hi)
        hi[bad] = x
        lo[np.isinf(hi)] = x
    for _ in range(60):
        mid = (lo + hi) / 2
        ok = stable(mid)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    return lo / r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    exe = os.path.abspath(a.decosim)
    gen = os.path.join(os.path.abspath(a.source), "bench", "gen_chain.py")
    with tempfile.TemporaryDirectory(prefix="deco_check_large_") as d:
        subprocess.run([sys.executable, gen, str(N), d], check=True)
        model = os.path.join(d, "chain_%d.deco" % N)
        p = subprocess.run([exe, "check", model, "--json", "-"], capture_output=True, text=True,
                           timeout=120)
    check("check exits 0", p.returncode == 0, p.stderr)
    try:
        doc = json.loads(p.stdout)
    except ValueError as e:
        check("check --json - gives JSON", False, "%s: %r" % (e, p.stdout[:200]))
        finish()
    err = p.stderr
    check("the table names ARPACK and the count",
          "poles      (extreme, by ARPACK: %d of %d" % (len(doc["poles"]), 4 * N) in err, err)
    check("the table says the steps are estimates",
          "largest stable step (estimated from the extreme poles)" in err, err)
    check("poles_method arpack", doc.get("poles_method") == "arpack", str(doc.get("poles_method")))
    check("poles_complete is a boolean", isinstance(doc.get("poles_complete"), bool))
    check("stability stable", doc.get("stability") == "stable" and doc.get("stable") is True,
          str(doc.get("stability")))

    exact = closed_form_poles()
    rho = np.abs(exact).max()
    got = np.array([complex(q["re"], q["im"]) for q in doc["poles"]])
    check("between 2 and 2 * 8 + 2 poles", 2 <= len(got) <= 18, str(len(got)))
    if len(got) == 0:
        finish()
    dist = np.array([np.abs(exact - g).min() for g in got])
    print("     largest distance to a closed-form pole: %.3g (rho %.6g)" % (dist.max(), rho))
    check("every pole is a closed-form pole to 1e-3 rho", dist.max() <= 1e-3 * rho,
          "%.3g" % dist.max())
    check("conjugate pairs", np.allclose(np.sort_complex(got), np.sort_complex(got.conj()),
                                         rtol=0, atol=0))
    grho = np.abs(got).max()
    print("     spectral radius %.15g, closed form %.15g" % (grho, rho))
    check("spectral radius to 1e-4", abs(grho - rho) <= 1e-4 * rho, "%.15g" % grho)
    gre, ere = got.real.max(), exact.real.max()
    print("     rightmost real part %.15g, closed form %.15g" % (gre, ere))
    check("rightmost real part to 1e-4 rho", abs(gre - ere) <= 1e-4 * rho, "%.15g" % gre)

    h = doc["stable_step"]["rk4"]
    limits = rk4_limit(exact)
    true_h = limits.min()
    lm_h = limits[np.argmax(np.abs(exact))]
    print("     rk4: decosim %.9g, largest-magnitude pole %.9g, all poles %.9g (limited by %s)"
          % (h, lm_h, true_h, exact[np.argmin(limits)]))
    check("rk4 step = the largest-magnitude pole's limit to 1e-3",
          h is not None and abs(h - lm_h) <= 1e-3 * lm_h, str(h))
    check("rk4 step above the true limit by less than 1.1 % (a missed pole limits it)",
          h is not None and true_h <= h <= 1.011 * true_h, "%r vs %r" % (h, true_h))
    finish()


if __name__ == "__main__":
    main()
