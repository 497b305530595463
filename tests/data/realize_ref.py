#!/usr/bin/python3
"""Models and independent references for the cascade realisation.

usage: realize_ref.py            (writes the four files below, from the repository root
                                  found relative to this script)

Writes
    examples/butterworth20.deco        a 20th-order Butterworth low-pass, cutoff 1 Hz,
                                       as a tf (expanded coefficients) and as a zpk (poles)
    examples/resonators.deco           8 resonators (zeta = 0.02, 0.5 .. 8.5 Hz) in
                                       series, written as one expanded tf
    tests/data/realize_butterworth20.ref
    tests/data/realize_resonators.ref  the unit-step responses at the output times

The coefficients are computed here with mpmath at 60 digits and rounded once to
doubles; the .deco files carry those doubles in their shortest round-trip form (repr),
so decosim parses exactly the values the references are computed from.  The references
never use decosim: for the tf, the roots p_i of the denominator come from
mpmath.polyroots at 50 digits and the step response is the inverse Laplace transform of
Y(s) = G(s)/s by residues,
    y(t) = G(0) + sum_i N(p_i) / (p_i D'(p_i)) exp(p_i t)      (simple poles, none at 0);
for the zpk, the same sum with the poles as written and N = k, D = prod (s - p_j).
Checks: every root's residual, the distance between roots, and y(0) = 0 (G strictly
proper), each printed and asserted.

The sample times are t_k = k dt_out computed as the product in double, as decosim's
output grid does (DESIGN section 5), with t_end the last one.
"""
import os
import sys

import mpmath as mp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

# Butterworth: order, cutoff (rad/s), run.
BW_ORDER = 20
BW_WC = 2 * mp.pi  # 1 Hz
BW_RUN = dict(t_end=10.0, h=1e-3, dt_out=0.01)
# Resonators: zeta, frequencies in Hz (a factor 1.5 apart), run.
RES_ZETA = mp.mpf("0.02")
RES_HZ = [mp.mpf("0.5") * mp.mpf("1.5") ** i for i in range(8)]
RES_RUN = dict(t_end=20.0, h=5e-4, dt_out=0.02)


def polymul(a, b):
    """Product of two ascending coefficient lists."""
    r = [mp.mpf(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            r[i + j] += x * y
    return r


def butterworth():
    """Poles (upper half plane first of each pair), gain and expanded denominator."""
    with mp.workdps(60):
        n, wc = BW_ORDER, BW_WC
        poles = [wc * mp.exp(1j * mp.pi * (2 * k + n + 1) / (2 * n)) for k in range(n)]
        den = [mp.mpf(1)]
        for p in poles:
            if mp.im(p) > 0:
                den = polymul(den, [abs(p) ** 2, -2 * mp.re(p), mp.mpf(1)])
        gain = wc ** n
        return poles, [float(c) for c in den], float(gain)


def resonators():
    """Expanded denominator and numerator (unit DC gain) of the chain."""
    with mp.workdps(60):
        den = [mp.mpf(1)]
        for f in RES_HZ:
            w = 2 * mp.pi * f
            den = polymul(den, [w * w, 2 * RES_ZETA * w, mp.mpf(1)])
        return [float(c) for c in den], float(den[0])


def pval(c, s):
    """Ascending coefficients c at s."""
    v = mp.mpf(0)
    for x in reversed(c):
        v = v * s + x
    return v


def check_roots(roots, residual):
    sep = min(abs(a - b) for i, a in enumerate(roots) for b in roots[i + 1:])
    assert sep > mp.mpf("1e-6"), "roots too close for simple-pole residues"
    assert max(residual) < mp.mpf("1e-35"), "roots not converged"
    print("  %d roots, smallest distance %s, largest residual %s"
          % (len(roots), mp.nstr(sep, 3), mp.nstr(max(residual), 3)))


def step_tf(num, den, ts):
    """Unit-step response of num/den (ascending doubles, den monic) at ts."""
    num = [mp.mpf(x) for x in num]
    den = [mp.mpf(x) for x in den]
    roots = mp.polyroots(list(reversed(den)), maxsteps=400, extraprec=400)
    check_roots(roots, [abs(pval(den, p)) / pval([abs(x) for x in den], abs(p)) for p in roots])
    dden = [i * den[i] for i in range(1, len(den))]
    g0 = pval(num, 0) / pval(den, 0)
    res = [pval(num, p) / (p * pval(dden, p)) for p in roots]
    return evaluate(g0, res, roots, ts)


def step_zpk(poles, k, ts):
    """Unit-step response of k / prod(s - p) at ts."""
    k = mp.mpf(k)
    g0 = k / mp.fprod([-p for p in poles])
    res = [k / (p * mp.fprod([p - q for j, q in enumerate(poles) if j != i]))
           for i, p in enumerate(poles)]
    return evaluate(g0, res, poles, ts)


def evaluate(g0, res, roots, ts):
    y0 = g0 + mp.fsum(res)
    assert abs(y0) < mp.mpf("1e-30") * abs(g0), "y(0) is not 0"
    print("  y(0) = %s (strictly proper: 0)" % mp.nstr(y0, 3))
    return [mp.re(g0 + mp.fsum(r * mp.exp(p * mp.mpf(t)) for r, p in zip(res, roots)))
            for t in ts]


def grid(run):
    """Output times as decosim computes them (products; t_end last)."""
    t_end, dt = run["t_end"], run["dt_out"]
    count = int(round(t_end / dt)) + 1
    return [float(k) * dt for k in range(count - 1)] + [t_end]


def fmt_sum(coefs):
    """'c_n s^n + ... + c_0' over lines of at most a few terms."""
    terms = []
    for i in range(len(coefs) - 1, -1, -1):
        c = coefs[i]
        mag = "" if (c == 1.0 and i > 0) else repr(abs(c))
        var = "" if i == 0 else (" s" if i == 1 else " s^%d" % i) if mag else ("s" if i == 1 else "s^%d" % i)
        terms.append(("-" if c < 0 else "+", (mag + var).strip()))
    out, line = [], ""
    for j, (sign, t) in enumerate(terms):
        piece = (t if sign == "+" else "-" + t) if j == 0 else " %s %s" % (sign, t)
        if len(line) + len(piece) > 80:
            out.append(line)
            line = "      " + piece.strip()
        else:
            line += piece
    out.append(line)
    return "\n".join(out)


def simulate_line(run):
    return "simulate t_end = %r, h = %r, dt_out = %r, method = rk4\n" % (
        run["t_end"], run["h"], run["dt_out"])


def write_butterworth(poles, den, gain):
    pole_txt = ",\n".join("      %r%s%rj" % (float(mp.re(p)), "+" if mp.im(p) >= 0 else "-",
                                            abs(float(mp.im(p)))) for p in poles)
    text = (
        "# A 20th-order Butterworth low-pass filter, cutoff 1 Hz (wc = 2 pi rad/s), unit DC\n"
        "# gain, written twice: as a tf with the expanded denominator, whose coefficients\n"
        "# span 16 orders of magnitude (1 .. 1.9e16), and as a zpk with its poles\n"
        "# wc exp(j pi (2k + 21) / 40), k = 0..19.  Both are realised as a cascade of\n"
        "# second-order sections (src/model/realize_cascade.c); the numbers come from\n"
        "# tests/data/realize_ref.py, which also computes the exact step responses.\n"
        "\n"
        "let K = %r          # wc^20\n"
        "let D = (%s)\n"
        "\n"
        "input u = step(1)\n"
        "\n"
        "block lowpass_tf  = tf(K / D, in = u)\n"
        "block lowpass_zpk = zpk(zeros = [],\n"
        "                        poles = [\n%s],\n"
        "                        gain = K, in = u)\n"
        "\n"
        "output y_tf  = lowpass_tf\n"
        "output y_zpk = lowpass_zpk\n"
        "\n"
        "# rk4 at h = 1e-3: |h p| = 6.3e-3, far inside the stability limit 2.78/6.28 = 0.44 s.\n"
        % (gain, fmt_sum(den), pole_txt)
    ) + simulate_line(BW_RUN)
    return text


def write_resonators(den, num):
    hz = ", ".join(mp.nstr(f, 4) for f in RES_HZ)
    text = (
        "# Eight lightly damped resonators in series, zeta = 0.02 at\n"
        "# %s Hz (a factor 1.5 apart),\n"
        "# each w^2 / (s^2 + 2 zeta w s + w^2), multiplied out into one 16th-order tf with\n"
        "# unit DC gain.  The coefficients span 18 orders of magnitude; the block is realised\n"
        "# as a cascade of second-order sections (src/model/realize_cascade.c).  The numbers\n"
        "# come from tests/data/realize_ref.py, which also computes the exact step response.\n"
        "\n"
        "let N = %r          # the product of the w^2\n"
        "let D = (%s)\n"
        "\n"
        "input u = step(1)\n"
        "\n"
        "block chain = tf(N / D, in = u)\n"
        "\n"
        "output y = chain\n"
        "\n"
        "# rk4 at h = 5e-4: |h p| = 0.027 for the fastest pole (53.7 rad/s).\n"
        % (hz, num, fmt_sum(den))
    ) + simulate_line(RES_RUN)
    return text


def write_ref(path, title, run, names, columns):
    ts = grid(run)
    with open(path, "w") as f:
        f.write("# %s\n# written by tests/data/realize_ref.py (mpmath, %d digits)\n"
                % (title, mp.mp.dps))
        f.write("# t_end %r dt_out %r h %r\n" % (run["t_end"], run["dt_out"], run["h"]))
        f.write("# columns: t %s\n" % " ".join(names))
        for k, t in enumerate(ts):
            f.write("%r %s\n" % (t, " ".join(mp.nstr(c[k], 20) for c in columns)))


def main():
    mp.mp.dps = 50
    poles, den, gain = butterworth()
    print("butterworth20: tf")
    ts = grid(BW_RUN)
    y_tf = step_tf([gain], den, ts)
    print("butterworth20: zpk")
    pole_vals = [mp.mpc(float(mp.re(p)), float(mp.im(p))) for p in poles]
    y_zpk = step_zpk(pole_vals, gain, ts)
    with open(os.path.join(ROOT, "examples", "butterworth20.deco"), "w") as f:
        f.write(write_butterworth(poles, den, gain))
    write_ref(os.path.join(HERE, "realize_butterworth20.ref"),
              "examples/butterworth20.deco: unit-step responses of y_tf and y_zpk",
              BW_RUN, ["y_tf", "y_zpk"], [y_tf, y_zpk])

    rden, rnum = resonators()
    print("resonators: tf")
    y_res = step_tf([rnum], rden, grid(RES_RUN))
    with open(os.path.join(ROOT, "examples", "resonators.deco"), "w") as f:
        f.write(write_resonators(rden, rnum))
    write_ref(os.path.join(HERE, "realize_resonators.ref"),
              "examples/resonators.deco: unit-step response of y", RES_RUN, ["y"], [y_res])
    return 0


if __name__ == "__main__":
    sys.exit(main())
