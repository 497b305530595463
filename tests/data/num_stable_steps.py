#!/usr/bin/env python3
"""Largest stable steps, independently of decosim (tests/unit/test_stability.c).

Everything in 50-digit mpmath.  Poles of the aircraft (examples/aircraft.deco):
the roots of its common denominator D(s) (mpmath.polyroots).  Stability
polynomials written out by hand from the textbook formulas (not from a
tableau): euler 1 + z, heun 1 + z + z^2/2, rk4 sum_{k<=4} z^k/k!, dopri5
sum_{k<=5} z^k/k! + z^6/600 (Hairer & Wanner II, IV.2).  For ab2 and ab3 the
roots of rho(zeta) - z sigma(zeta) by mpmath.polyroots.  Also each method's
limit for lambda = -1 (the real axis) and lambda = j (the imaginary axis).  Each limit is found by
walking h up from 0 in steps of 1e-4 of the pole's 1/|lambda| until the
stability test fails, then bisecting to 1e-30: a different algorithm from
decosim's (which works on |R|^2 - 1 as a polynomial and on the boundary locus).

Output: tests/data/num_stable_steps.txt, "name value" lines.
"""
import os
import mpmath as mp

mp.mp.dps = 50

D = [1, mp.mpf("1.1338"), mp.mpf("62.7975"), mp.mpf("28.6585"), mp.mpf("4.09291")]

RK = {
    "euler": [1, 1],
    "heun": [1, 1, mp.mpf(1) / 2],
    "rk4": [1, 1, mp.mpf(1) / 2, mp.mpf(1) / 6, mp.mpf(1) / 24],
    "dopri5": [1, 1, mp.mpf(1) / 2, mp.mpf(1) / 6, mp.mpf(1) / 24, mp.mpf(1) / 120,
               mp.mpf(1) / 600],
}
AB = {
    "ab2": [mp.mpf(3) / 2, mp.mpf(-1) / 2],
    "ab3": [mp.mpf(23) / 12, mp.mpf(-16) / 12, mp.mpf(5) / 12],
}


def rk_stable(coef, z):
    return abs(mp.polyval(list(reversed(coef)), z)) <= 1


def ab_stable(beta, z):
    k = len(beta)
    # zeta^k - zeta^(k-1) - z sum_j beta_j zeta^(k-1-j), highest power first.
    p = [mp.mpc(1), mp.mpc(-1) - z * beta[0]] + [-z * b for b in beta[1:]]
    return max(abs(r) for r in mp.polyroots(p, maxsteps=200, extraprec=200)) <= 1 + mp.mpf(10) ** -40


def limit(stable, lam):
    """0 when the first step already fails (no positive step is stable)."""
    scale = 1 / abs(lam)
    step = scale * mp.mpf("1e-4")
    h = step
    if not stable(h * lam):
        return mp.mpf(0)
    while stable(h * lam):
        h += step
        if h > 100 * scale:
            return mp.inf
    lo, hi = h - step, h
    for _ in range(120):
        mid = (lo + hi) / 2
        if stable(mid * lam):
            lo = mid
        else:
            hi = mid
    return lo


def system_limit(test, poles):
    return min(limit(test, p) for p in poles if mp.im(p) >= 0)


def main():
    poles = mp.polyroots(D, maxsteps=200, extraprec=200)
    out = []
    for p in sorted(poles, key=lambda p: (-mp.re(p), -mp.im(p))):
        out.append(("pole", p))
    for name, c in RK.items():
        out.append((name + "_aircraft", system_limit(lambda z, c=c: rk_stable(c, z), poles)))
        out.append((name + "_real", limit(lambda z, c=c: rk_stable(c, z), mp.mpf(-1))))
        out.append((name + "_imag", limit(lambda z, c=c: rk_stable(c, z), mp.mpc(0, 1))))
    for name, b in AB.items():
        out.append((name + "_aircraft", system_limit(lambda z, b=b: ab_stable(b, z), poles)))
        out.append((name + "_real", limit(lambda z, b=b: ab_stable(b, z), mp.mpf(-1))))
        out.append((name + "_imag", limit(lambda z, b=b: ab_stable(b, z), mp.mpc(0, 1))))
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "num_stable_steps.txt"), "w") as f:
        f.write("# written by num_stable_steps.py (mpmath, 50 digits)\n")
        for name, v in out:
            if isinstance(v, mp.mpc):
                f.write("%s %s %s\n" % (name, mp.nstr(mp.re(v), 20), mp.nstr(mp.im(v), 20)))
            else:
                f.write("%s %s\n" % (name, mp.nstr(v, 20)))


if __name__ == "__main__":
    main()
