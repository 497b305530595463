#!/usr/bin/env python3
"""Block algebra in the language: feedback, series, parallel, minreal, delay
and y0, each against an independent reference.

The reference of every output is its step response from the transfer
function written out by hand in this script (polynomials derived on paper,
not by decosim), inverted by residues in mpmath at 40 digits: for
D(s) y = N(s) u with y, y', ... given at t = 0- and u = 0 before 0,
Y(s) = N(s) / (s D(s)) + P0(s) / D(s), P0(s) = sum_k d_k sum_{j<k} s^(k-1-j) y_j.
Runs use the exact method, so what is compared is the model decosim built:
every CSV sample agrees to 1e-10 of the output's largest magnitude.

Also: the Pade coefficients of delay(T, order = N) against the factorial
formula; a stable loop is reported stable; the ss forms against the same
references; state-space feedback with feed-through; y0 of a fifth-order tf
(realised as a cascade) and of a zpk; and every error exits 2 at its
file:line:col.

Usage: run_algebra.py --decosim PATH --source SRCDIR
"""

import csv
import json
import os
import subprocess
import tempfile

import mpmath as mp

from clitest import arguments, check, finish

mp.mp.dps = 40


def polymul(a, b):
    """Ascending coefficient lists."""
    r = [mp.mpf(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            r[i + j] += mp.mpf(x) * mp.mpf(y)
    return r


def peval(c, s):
    return sum(mp.mpf(x) * s ** k for k, x in enumerate(c)) if c else mp.mpf(0)


def roots(c):
    """Roots of an ascending coefficient list (mpmath wants descending)."""
    c = [mp.mpf(x) for x in c]
    while c and c[-1] == 0:
        c.pop()
    if len(c) <= 1:
        return []
    return mp.polyroots(list(reversed(c)), maxsteps=400, extraprec=400)


def response(num, den, y0=(), step=1.0):
    """y(t) for a step of size `step` at t = 0 and initial derivatives y0,
    as a function of t (simple poles; a pole at 0 of den is not supported)."""
    n = len(den) - 1
    y0 = list(y0) + [0] * (n - len(y0))
    p0 = [mp.mpf(0)] * max(n, 1)
    for k in range(1, n + 1):
        for j in range(k):
            p0[k - 1 - j] += mp.mpf(den[k]) * mp.mpf(y0[j])
    poles = roots(den)
    dden = [k * mp.mpf(den[k]) for k in range(1, n + 1)]
    terms = []
    for p in poles:
        # residue of N/(s D) * step + P0/D at a simple pole p
        r = step * peval(num, p) / (p * peval(dden, p)) + peval(p0, p) / peval(dden, p)
        terms.append((p, r))
    g0 = step * peval(num, 0) / peval(den, 0)

    def y(t):
        v = g0 + sum(r * mp.exp(p * t) for p, r in terms)
        return float(mp.re(v))

    return y


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    cols = {h: [] for h in head}
    for r in rows[1:]:
        for h, v in zip(head, r):
            cols[h].append(float(v))
    return cols


def run(exe, args, cwd):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def agree(name, cols, out, ref, tol=1e-10):
    t = cols["t [s]"]
    y = cols[out]
    want = [ref(mp.mpf(x)) for x in t]
    scale = max(abs(w) for w in want) or 1.0
    worst = max(abs(a - b) for a, b in zip(y, want)) / scale
    check(name, worst <= tol, "largest error %.3g of max |y| (tolerance %g)" % (worst, tol))


# C = 2 + 1/s, P = 1/(s (s + 1)); by hand:
#   feedback(C P, 1) = (2s + 1) / (s^3 + s^2 + 2s + 1);
#   positive feedback of G = 1/(s+2) with H = 1/(s+3): (s + 3) / (s^2 + 5s + 5);
#   series(1/(s+1), 2/(s+3)) = 2 / (s^2 + 4s + 3);
#   parallel(1/(s+1), 2/(s+3)) = (3s + 5) / (s^2 + 4s + 3);
#   ss feedback of (s+2)/(s+1) (D = 1) with H = 2: (s + 2) / (3s + 5);
#   minreal(L / (1 + L)), L = C P: the same as feedback(C P, 1).
ALGEBRA = """let C = 2 + 1/s
let P = 1/(s (s + 1))
let L = C P
input r = step(1)
block T   = tf(feedback(C P, 1), in = r)
block Tp  = tf(feedback(1/(s + 2), 1/(s + 3), sign = +1), in = r)
block G1  = tf(1/(s + 1), in = r)
block G2  = zpk(zeros = [], poles = -3, gain = 2, in = r)
block S   = tf(series(G1, G2), in = r)
block Pa  = tf(parallel(G1, G2), in = r)
block M   = tf(minreal(L / (1 + L)), in = r)
block A1  = ss(A = [-1 0; 0 -3], B = [1; 2], C = [1 0], in = r)
block Sss = ss(series(A1, G2), in = r)
block Gd  = ss(A = -1, B = 1, C = 1, D = 1, in = r)
block Fss = ss(feedback(Gd, 2), in = r)
block Pss = ss(parallel(G1, G2), in = r)
block Mss = ss(minreal(ss_big), in = r)
block ss_big = ss(A = [-1 0 0; 0 -2 0; 0 0 -3], B = [1; 0; 1], C = [1 1 0], in = r)
simulate t_end = 10, dt_out = 0.05, method = exact
"""

REFS = {
    "T": ([1, 2], [1, 2, 1, 1]),
    "Tp": ([3, 1], [5, 5, 1]),
    "G1": ([1], [1, 1]),
    "S": ([2], [3, 4, 1]),
    "Pa": ([5, 3], [3, 4, 1]),
    "M": ([1, 2], [1, 2, 1, 1]),
    "Sss": ([2], [3, 4, 1]),
    "Fss": ([2, 1], [5, 3]),
    "Pss": ([5, 3], [3, 4, 1]),
    "Mss": ([1], [1, 1]),
}


def pade(T, N):
    """[N/N] Pade of exp(-sT) from the factorial formula (ascending)."""
    f = mp.factorial
    den = [f(2 * N - k) * f(N) / (f(2 * N) * f(k) * f(N - k)) * mp.mpf(T) ** k
           for k in range(N + 1)]
    num = [(-1) ** k * c for k, c in enumerate(den)]
    return num, den


DELAY = """input r = step(1)
block D = tf(delay(0.5, order = 3) / (s + 1), in = r)
block E = tf(3 delay(0.2) / (s + 2), in = r)
simulate t_end = 6, dt_out = 0.02, method = exact
"""

Y0 = """input r = step(1)
block Y  = tf(1/(s^2 + 3 s + 2), in = r, y0 = [1, 0])
block Y5 = tf(120/((s + 1)(s + 2)(s + 3)(s + 4)(s + 5)), in = r, y0 = [1, -1, 0.5, 2, 0])
block Z  = zpk(zeros = -4, poles = [-1, -2], gain = 2, in = r, y0 = [0.5, 1])
block Yp = tf(1/(s + 1), in = r, y0 = 3)
simulate t_end = 8, dt_out = 0.04, method = exact
"""

ERRORS = [
    ("tf(feedback(P1), in = r)", "4:14", "feedback needs 2 arguments"),
    ("tf(feedback(P1, 1, sign = 2), in = r)", "4:37", "feedback's sign is -1"),
    ("tf(series(P1), in = r)", "4:14", "series needs 2 arguments"),
    ("tf(delay(-1), in = r)", "4:20", "a delay cannot be negative"),
    ("tf(delay(1, order = 0), in = r)", "4:31", "the Pade order is an integer 1..20"),
    ("tf(delay(1, ord = 2), in = r)", "4:23", "delay has no argument 'ord'"),
    ("tf(minreal(P1, tol = 0), in = r)", "4:32", "minreal's tol must be positive"),
    ("tf(feedback(G, 1), in = r)", "4:23", "'G' is a state-space block"),
    ("tf(feedback(Q, 1), in = r)", "4:23", "unknown name 'Q'"),
    ("gain(delay(1), in = r)", "4:16", "delay(...) is a transfer function"),
    ("tf(P1, in = r)", "4:14", "'P1' is a block (a signal)"),
    ("tf(1/(s+1), in = r, y0 = [1, 2])", "4:36", "y0 has 2 entries but block X has order 1"),
    ("tf(2, in = r, y0 = 1)", "4:30", "has no states"),
    ("tf((s+1)/((s+1)(s+2)), in = r, y0 = [1, 0])", "4:47", "not observable"),
    ("ss(delay(2), in = r)", "4:14", "delay(...) is a transfer function factor"),
    ("tf(feedback(P1.y[1], 1), in = r)", "4:23", "is a signal; in a block-algebra call"),
    ("sum(feedback(P1, 1))", "4:15", "sum() adds signals"),
    ("tf(series(X, P1), in = r)", "4:21", "block 'X' is defined through itself"),
    ("ss(series(G, P1, G, G, G, G, G, G, G), in = r)", "4:46", "too many arguments: at most 8"),
    ("ss(series(G, [1 2]), in = r)", "4:24", "expected a number, a name or '('"),
    ("ss(feedback(G, G2x), in = r)", "4:14", "feedback(G, H): H has inputs 2, but 1 is needed"),
    ("tf(feedback(1, 1, sign = +1), in = r)", "4:14", "the feedback is singular"),
    ("tf(feedback (P1, 1), in = r)", "4:26",
     "a call is written feedback(...), with no space before '('"),
]
ERR_MODEL = """input r = step(1)
block P1 = tf(1/(s+1), in = r)
block G = ss(A = -1, B = 1, C = 1, in = r)
block X = {}
block G2x = ss(A = -1, B = [1 1], C = 1, in = [r, r])
simulate t_end = 1, h = 0.01
"""

# A MIMO state-space loop with feed-through in both paths: T = (I - sign G H)^-1 G,
# evaluated in the frequency domain (mpmath matrices) and inverted by Talbot's
# method at a few times: a computation that shares nothing with the state-space
# interconnection decosim forms.
MIMO = """input r1 = step(1)
input r2 = step(0.5)
block G = ss(A = [-1 2; -2 -3], B = [1 0; 0 1], C = [1 0; 1 1], D = [0.5 0; 0 0.25],
             in = [r1, r2])
block H = ss(A = -5, B = [1 0], C = [1; 0.5], D = [0 0.1; 0.2 0], in = [r1, r2])
block T = ss(feedback(G, H), in = [r1, r2])
block Tp = ss(feedback(G, H, sign = +1), in = [r1, r2])
output t1 = T.y[1]
output t2 = T.y[2]
output p1 = Tp.y[1]
output p2 = Tp.y[2]
simulate t_end = 4, dt_out = 0.5, method = exact
"""


def mimo_ref(sign):
    A = mp.matrix([[-1, 2], [-2, -3]]); B = mp.eye(2); C = mp.matrix([[1, 0], [1, 1]])
    D = mp.matrix([[0.5, 0], [0, 0.25]])
    Ah = mp.matrix([[-5]]); Bh = mp.matrix([[1, 0]]); Ch = mp.matrix([[1], [0.5]])
    Dh = mp.matrix([[0, mp.mpf("0.1")], [mp.mpf("0.2"), 0]])

    def Y(s, i):
        G = C * mp.inverse(s * mp.eye(2) - A) * B + D
        Hs = Ch * mp.inverse(s * mp.eye(1) - Ah) * Bh + Dh
        T = mp.inverse(mp.eye(2) - sign * G * Hs) * G
        u = mp.matrix([[1 / s], [mp.mpf("0.5") / s]])
        return (T * u)[i]

    return lambda t, i: float(mp.re(mp.invertlaplace(lambda s: Y(s, i), t, method="talbot")))


KEEP = """let delay = 2
let feedback = 3
input impulse = step(1)
block series = tf(delay / (feedback s + 1), in = impulse)
simulate t_end = 1, dt_out = 0.1, method = exact
"""


def main():
    exe, _src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as d:
        def model(name, text):
            p = os.path.join(d, name)
            with open(p, "w") as f:
                f.write(text)
            return p

        # The algebra, tf and ss forms.
        m = model("algebra.deco", ALGEBRA)
        rc, out, err = run(exe, ["run", m, "-o", "alg.csv", "--quiet"], d)
        check("algebra model runs", rc == 0, err)
        if rc == 0:
            cols = read_csv(os.path.join(d, "alg.csv"))
            for name, (num, den) in REFS.items():
                agree("%s matches its hand-derived transfer function" % name, cols, name,
                      response(num, den))
        rc, out, err = run(exe, ["check", m, "--json", "-"], d)
        check("check of the algebra model", rc == 0, err)
        if rc == 0:
            j = json.loads(out)
            check("the loop feedback(C P, 1) is stable", j["stability"] == "stable",
                  j["stability"])
            blocks = {b["name"]: b for b in j.get("blocks", [])}
            if "M" in blocks:
                check("minreal leaves 3 poles of L/(1+L)'s 6", len(blocks["M"]["poles"]) == 3,
                      str(blocks["M"]["poles"]))

        # MIMO ss feedback with feed-through, negative and positive.
        m = model("mimo.deco", MIMO)
        rc, out, err = run(exe, ["run", m, "-o", "mimo.csv", "--quiet"], d)
        check("MIMO feedback model runs", rc == 0, err)
        if rc == 0:
            cols = read_csv(os.path.join(d, "mimo.csv"))
            for sign, names in ((-1, ("t1", "t2")), (1, ("p1", "p2"))):
                ref = mimo_ref(sign)
                worst = 0.0
                for k, t in enumerate(cols["t [s]"]):
                    if t == 0:
                        continue
                    for i, nm in enumerate(names):
                        want = ref(mp.mpf(t), i)
                        worst = max(worst, abs(cols[nm][k] - want) / max(1.0, abs(want)))
                check("MIMO ss feedback, sign %+d, against (I - sign G H)^-1 G by Talbot" % sign,
                      worst <= 1e-10, "largest error %.3g" % worst)

        # delay: the Pade model is what runs.
        m = model("delay.deco", DELAY)
        rc, out, err = run(exe, ["run", m, "-o", "dly.csv", "--quiet"], d)
        check("delay model runs", rc == 0, err)
        if rc == 0:
            cols = read_csv(os.path.join(d, "dly.csv"))
            pn, pd = pade(0.5, 3)
            agree("delay(0.5, order = 3)/(s+1) is the Pade model", cols, "D",
                  response(pn, polymul(pd, [1, 1])))
            pn, pd = pade(0.2, 6)
            agree("3 delay(0.2)/(s+2) has order 6 by default", cols, "E",
                  response([3 * c for c in pn], polymul(pd, [2, 1])))

        # check's step error against the true delay, on check's grid of 2000 intervals.
        rc, out, err = run(exe, ["check", m, "--json", "-"], d)
        check("check of the delay model", rc == 0, err)
        if rc == 0:
            dl = {x["block"]: x for x in json.loads(out)["delays"]}
            pn, pd = pade(0.5, 3)
            ypade = response(pn, polymul(pd, [1, 1]))
            ytrue = lambda t: float(1 - mp.exp(-(t - mp.mpf("0.5")))) if t >= 0.5 else 0.0
            ts = [mp.mpf(6) * k / 2000 for k in range(2001)]
            want = max(abs(ypade(t) - ytrue(t)) for t in ts)
            got = dl.get("D", {}).get("step_error")
            check("delay step error of D: %s against mpmath %.6g" % (got, want),
                  got is not None and abs(got - want) <= 1e-9 * want)
            check("delay records: block, dead time, order",
                  dl.get("D", {}).get("dead_time_s") == 0.5 and dl["D"]["pade_order"] == 3 and
                  dl["E"]["pade_order"] == 6)

        # y0.
        m = model("y0.deco", Y0)
        rc, out, err = run(exe, ["run", m, "-o", "y0.csv", "--quiet"], d)
        check("y0 model runs", rc == 0, err)
        if rc == 0:
            cols = read_csv(os.path.join(d, "y0.csv"))
            agree("y0 = [1, 0] of 1/(s^2+3s+2): 1/2 + e^-t - e^-2t/2", cols, "Y",
                  lambda t: float(mp.mpf(1) / 2 + mp.exp(-t) - mp.exp(-2 * t) / 2))
            den5 = [1]
            for k in range(1, 6):
                den5 = polymul(den5, [k, 1])
            agree("y0 of a fifth-order tf (cascade realisation)", cols, "Y5",
                  response([120], den5, y0=[1, -1, 0.5, 2, 0]))
            agree("y0 of a zpk block", cols, "Z", response([8, 2], [2, 3, 1], y0=[0.5, 1]))
            agree("y0 shorter than the order: the rest are 0", cols, "Yp",
                  response([1], [1, 1], y0=[3]))

        # Function words are contextual.
        m = model("keep.deco", KEEP)
        rc, out, err = run(exe, ["run", m, "-o", "keep.csv", "--quiet"], d)
        check("lets and inputs named delay, feedback, impulse, series still work", rc == 0, err)
        if rc == 0:
            cols = read_csv(os.path.join(d, "keep.csv"))
            agree("  and mean what they say", cols, "series", response([2], [1, 3]))

        # Errors.
        for i, (blk, at, msg) in enumerate(ERRORS):
            m = model("err%d.deco" % i, ERR_MODEL.format(blk))
            rc, out, err = run(exe, ["check", m], d)
            where = "%s:%s:" % (m, at)
            check("error: %s" % blk, rc == 2 and where in err and msg in err,
                  "rc %d, stderr %r" % (rc, err[:300]))
    return finish()


if __name__ == "__main__":
    raise SystemExit(main())
