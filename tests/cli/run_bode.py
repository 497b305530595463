#!/usr/bin/env python3
"""decosim bode: the frequency response, the margins and the bandwidth.

Three models: examples/aircraft.deco (its four transfer functions, every
pair: the four pairs of no state have G = 0), examples/bode_loop.deco (an
open loop K (s + 2) / (s (s + 1) (s + 5) (s + 10)) with an integrator, at
K = 20 and with --set K=100) and examples/bode_mimo.deco (a 2x2 ss).

- Every w, dB and phase of the JSON against G(jw) evaluated here in mpmath
  at 50 digits from the models' numbers written independently below (the
  polynomials, the matrices): the G that (dB, phase) make within 1e-10 of
  |G|; the phase continuous along the grid (steps under 180 degrees) and
  its first value in (90 k - 180, 90 k + 180] for k integrators (-k) or
  zeros (+k) at 0.
- Every gain and phase margin, the DC gain and the bandwidth against mpmath
  root finding (findroot on Im G, |G| - 1 and |G| - |G(0)| 10^(-3/20)
  seeded at decosim's value) to 1e-10.
- Octave's values (tests/golden/octave/bode_ref.out, made by bode_ref.m
  with control 3.4.0; not run here): margin's first GM and PM, every
  crossover, dcgain, the bandwidth, and |G|, arg G at six fixed
  frequencies (decosim's grid ends are exactly --w-min and --w-max) to 1e-6
  relative.
- The text summary; the figure (--plot: a PNG of 1600x1200).
- Refused with exit 2 and their messages: an unknown --from and --to (the
  valid names listed), a bad --points, --w-min >= --w-max, a pair above the
  state limit (1001 states); --set K=100
  changes the margins (against Octave's loop at K = 100).

Usage: run_bode.py --decosim PATH --source SRCDIR
"""

import json
import math
import os
import struct
import tempfile

import mpmath as mp

from clitest import arguments, check, finish, run

mp.mp.dps = 50

# ---- The models' numbers, written independently of decosim ----

D_AIR = ["1", "1.1338", "62.7975", "28.6585", "4.09291"]  # descending


def poly(c, s):
    """c descending (strings or mpf) at s."""
    v = mp.mpc(0)
    for a in c:
        v = v * s + mp.mpf(a)
    return v


def air(name):
    def g(s):
        d = poly(D_AIR, s)
        if name == "A11":
            n = 5 * poly(["1", "1.12", "62.782", "25.32"], s)
        elif name == "A12":
            n = (mp.mpf("-0.11") * (mp.mpf("9.81") * s + mp.mpf("620.973"))
                 - mp.mpf("0.42") * (mp.mpf("-9.81") * s - mp.mpf("10.0062")))
        elif name == "A21":
            n = 5 * poly(["0.002", "-0.2518", "-0.1"], s)
        else:
            n = (mp.mpf("-0.11") * poly(["-1", "0.8862", "0.012422", "-2.4525"], s)
                 - mp.mpf("0.42") * poly(["-1", "-0.4138", "-0.02514"], s))
        return n / d
    return g


def loop(K):
    return lambda s: (mp.mpf(K) * (s + 2)) / (s * (s + 1) * (s + 5) * (s + 10))


MA = mp.matrix([["-0.2", "3", "0"], ["-3", "-0.2", "0"], ["0", "0", "-0.5"]])
MB = mp.matrix([["1", "0"], ["0", "2"], ["0.5", "1"]])
MC = mp.matrix([["2", "0", "1"], ["0", "1", "-1"]])
MD = mp.matrix([["0", "0"], ["0", "0.1"]])


def mimo(j, i):
    def g(s):
        x = mp.lu_solve(s * mp.eye(3) - MA, MB[:, j])
        return (MC[i, :] * x)[0] + MD[i, j]
    return g


ZERO = lambda s: mp.mpc(0)  # noqa: E731
# (model, --set, pair (from, to)) -> (G, k: zeros minus poles at 0, octave section)
AIR_PAIRS = {("fuel", "dV_fuel"): (air("A11"), 0, "aircraft fuel dV_fuel"),
             ("fuel", "dV_elevator"): (ZERO, 0, None),
             ("fuel", "dalpha_fuel"): (air("A21"), 0, None),
             ("fuel", "dalpha_elev"): (ZERO, 0, None),
             ("elevator", "dV_fuel"): (ZERO, 0, None),
             ("elevator", "dV_elevator"): (air("A12"), 0, None),
             ("elevator", "dalpha_fuel"): (ZERO, 0, None),
             ("elevator", "dalpha_elev"): (air("A22"), 0, "aircraft elevator dalpha_elev")}
MIMO_PAIRS = {("u%d" % (j + 1), "y%d" % (i + 1)): (mimo(j, i), 0,
                                                   "mimo u%d y%d" % (j + 1, i + 1))
              for j in range(2) for i in range(2)}
CASES = [("examples/aircraft.deco", [], AIR_PAIRS),
         ("examples/bode_loop.deco", [], {("u", "y"): (loop(20), -1, "loop_K20 u y")}),
         ("examples/bode_loop.deco", ["--set", "K=100"],
          {("u", "y"): (loop(100), -1, "loop_K100 u y")}),
         ("examples/bode_mimo.deco", [], MIMO_PAIRS)]


def read_octave(path):
    """{section: {"margin": [...], "gm": [[w, f]...], "pm": [...], "dcgain": v,
    "bandwidth": v, "at": [[w, mag, deg]...]}} and the header line."""
    out, cur, head = {}, None, ""
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                head = head or line.strip()
                continue
            p = line.split()
            if not p:
                continue
            if p[0] == "pair":
                cur = out.setdefault(" ".join(p[1:]), {"gm": [], "pm": [], "at": []})
            elif p[0] in ("gm", "pm", "at"):
                cur[p[0]].append([float(x) for x in p[1:]])
            elif p[0] == "margin":
                cur["margin"] = [float(x) for x in p[1:]]
            else:
                cur[p[0]] = float(p[1])
    return out, head


def close(a, b, rtol):
    return abs(a - b) <= rtol * abs(b)


def check_response(tag, pair, g, k):
    """The grid's values against mpmath."""
    w, db, ph = pair["w_rad_s"], pair["mag_db"], pair["phase_deg"]
    check(tag + ": the grid is increasing and positive",
          len(w) >= 2 and all(0 < a < b for a, b in zip(w, w[1:])))
    worst, bad, jump = 0.0, None, 0.0
    first = None
    for x, d, p in zip(w, db, ph):
        ref = g(mp.mpc(0, x))
        if ref == 0:
            if d is not None or p is not None:
                bad = "G = 0 at %g but dB %r phase %r" % (x, d, p)
            continue
        if d is None or p is None:
            bad = "null at %g" % x
            continue
        got = 10 ** (mp.mpf(d) / 20) * mp.expjpi(mp.mpf(p) / 180)
        e = float(abs(got - ref) / abs(ref))
        if e > worst:
            worst, bad_w = e, x
        if first is None:
            first = p
    if bad is None and worst > 1e-10:
        bad = "relative error %.3g at w = %g" % (worst, bad_w)
    check(tag + ": G(jw) from (dB, phase) within 1e-10 of mpmath at every w (worst %.2g)"
          % worst, bad is None, bad or "")
    fin = [p for p in ph if p is not None]
    jump = max([abs(b - a) for a, b in zip(fin, fin[1:])] or [0.0])
    check(tag + ": the phase is continuous (largest step %.3g deg)" % jump, jump < 180.0)
    if first is not None:
        check(tag + ": the first phase %.6g in (%d, %d]" % (first, 90 * k - 180, 90 * k + 180),
              90 * k - 180 < first <= 90 * k + 180)


def refined(f, w0):
    return mp.findroot(f, mp.mpf(w0), tol=mp.mpf(10) ** -40)


def check_margins(tag, pair, g, k):
    G = lambda w: g(mp.mpc(0, w))  # noqa: E731
    for m in pair["gain_margins"]:
        wr = refined(lambda w: mp.im(G(w)), m["w_rad_s"])
        ref = 1 / abs(G(wr))
        check(tag + ": gain margin at %.6g rad/s: w and factor against mpmath"
              % m["w_rad_s"],
              close(m["w_rad_s"], wr, 1e-10) and close(m["factor"], ref, 1e-10)
              and close(m["db"], 20 * mp.log10(ref), 1e-10) and mp.re(G(wr)) < 0,
              "%r vs w %s factor %s" % (m, mp.nstr(wr, 17), mp.nstr(ref, 17)))
    for m in pair["phase_margins"]:
        wr = refined(lambda w: abs(G(w)) - 1, m["w_rad_s"])
        ref = 180 + mp.arg(G(wr)) * 180 / mp.pi
        check(tag + ": phase margin at %.6g rad/s against mpmath" % m["w_rad_s"],
              close(m["w_rad_s"], wr, 1e-10) and close(m["deg"], ref, 1e-10),
              "%r vs w %s deg %s" % (m, mp.nstr(wr, 17), mp.nstr(ref, 17)))
    if k < 0:
        check(tag + ": no DC gain nor bandwidth (a pole at 0), with notes",
              pair["dc_gain"] is None and pair["bandwidth_rad_s"] is None
              and "pole at s = 0" in (pair["dc_gain_note"] or "")
              and "pole at s = 0" in (pair["bandwidth_note"] or ""))
        return
    g0 = mp.re(g(mp.mpc(0)))
    if g0 == 0:
        check(tag + ": G = 0: DC gain 0, no bandwidth", pair["dc_gain"] == 0.0
              and pair["bandwidth_rad_s"] is None and pair["bandwidth_note"])
        return
    check(tag + ": DC gain %.6g against mpmath" % pair["dc_gain"],
          close(pair["dc_gain"], g0, 1e-10))
    level = abs(g0) * mp.mpf(10) ** (mp.mpf(-3) / 20)
    bw = pair["bandwidth_rad_s"]
    wr = refined(lambda w: abs(G(w)) - level, bw)
    below = [w for w in pair["w_rad_s"] if w < bw]
    check(tag + ": bandwidth %.6g against mpmath, and the first drop" % bw,
          close(bw, wr, 1e-10) and all(abs(G(w)) > level for w in below))


def check_octave(tag, pair, ref):
    gm, pm = pair["gain_margins"], pair["phase_margins"]
    mg = ref["margin"]
    if math.isinf(mg[0]):
        check(tag + ": no gain margin, as Octave's margin (Inf)",
              pair["gain_margin_db"] is None and not gm and pair["gain_margin_note"])
    else:
        check(tag + ": the first gain margin is margin's (%.9g at %.9g rad/s)" % (mg[0], mg[2]),
              close(gm[0]["factor"], mg[0], 1e-6) and close(gm[0]["w_rad_s"], mg[2], 1e-6)
              and close(pair["gain_margin_db"], 20 * math.log10(mg[0]), 1e-6))
    if math.isnan(mg[3]):
        check(tag + ": no phase margin, as Octave's margin (NaN)",
              pair["phase_margin_deg"] is None and not pm and pair["phase_margin_note"])
    else:
        check(tag + ": the first phase margin is margin's (%.9g at %.9g rad/s)" % (mg[1], mg[3]),
              close(pm[0]["deg"], mg[1], 1e-6) and close(pm[0]["w_rad_s"], mg[3], 1e-6)
              and close(pair["phase_margin_deg"], mg[1], 1e-6))
    mine = sorted((m["w_rad_s"], m["factor"]) for m in gm)
    check(tag + ": every gain margin as Octave (%d)" % len(ref["gm"]),
          len(mine) == len(ref["gm"])
          and all(close(a[0], b[0], 1e-6) and close(a[1], b[1], 1e-6)
                  for a, b in zip(mine, ref["gm"])), "%r vs %r" % (mine, ref["gm"]))
    mine = sorted((m["w_rad_s"], m["deg"]) for m in pm)
    check(tag + ": every phase margin as Octave (%d)" % len(ref["pm"]),
          len(mine) == len(ref["pm"])
          and all(close(a[0], b[0], 1e-6) and close(a[1], b[1], 1e-6)
                  for a, b in zip(mine, ref["pm"])), "%r vs %r" % (mine, ref["pm"]))
    if math.isinf(ref["dcgain"]):
        check(tag + ": DC gain null where Octave's is Inf", pair["dc_gain"] is None)
    else:
        check(tag + ": DC gain as Octave", close(pair["dc_gain"], ref["dcgain"], 1e-6))
    if math.isnan(ref["bandwidth"]):
        check(tag + ": bandwidth null where Octave's is NaN", pair["bandwidth_rad_s"] is None)
    else:
        check(tag + ": bandwidth as Octave (%.9g)" % ref["bandwidth"],
              close(pair["bandwidth_rad_s"], ref["bandwidth"], 1e-6))


def bode_json(decosim, model, *args):
    rc, out, err = run(decosim, "bode", model, "--json", "-", *args)
    if rc != 0:
        print(err)
        return None
    return json.loads(out)


def check_fixed(decosim, src, model, extra, pairs, octave):
    """|G| and arg G at Octave's fixed frequencies: the ends of a grid."""
    for lo, hi in ((0.1, 0.7), (1.0, 3.0), (10.0, 30.0)):
        doc = bode_json(decosim, os.path.join(src, model), "--w-min", repr(lo), "--w-max",
                        repr(hi), "--points", "2", *extra)
        if doc is None:
            check("%s: the run at %g..%g" % (model, lo, hi), False)
            continue
        for p in doc["pairs"]:
            sec = pairs[(p["from"], p["to"])][2]
            if not sec:
                continue
            for w, db, ph in ((p["w_rad_s"][0], p["mag_db"][0], p["phase_deg"][0]),
                              (p["w_rad_s"][-1], p["mag_db"][-1], p["phase_deg"][-1])):
                ref = [a for a in octave[sec]["at"] if a[0] == w]
                d = (ph - ref[0][2]) % 360.0 if ref else 0.0
                check("%s at w = %g: |G| and arg G as Octave" % (sec, w),
                      ref and close(10 ** (db / 20), ref[0][1], 1e-6)
                      and min(d, 360.0 - d) <= 1e-6 * max(1.0, abs(ref[0][2])),
                      "%r %r vs %r" % (db, ph, ref))


def check_errors(decosim, src):
    air = os.path.join(src, "examples/aircraft.deco")
    cases = [(["--from", "rudder"], "has no input 'rudder' (its inputs: fuel, elevator)"),
             (["--to", "pitch"], "has no output 'pitch' (its outputs: dV_fuel, dV_elevator, "
                                 "dalpha_fuel, dalpha_elev)"),
             (["--points", "1"], "--points needs a whole number from 2 to 1000000, not '1'"),
             (["--points", "2.5"], "--points needs a whole number"),
             (["--points", "abc"], "--points needs a whole number"),
             (["--w-min", "10", "--w-max", "1"], "--w-min 10 must be below --w-max 1"),
             (["--w-min", "3", "--w-max", "3"], "--w-min 3 must be below --w-max 3"),
             (["--w-min", "-1"], "--w-min must be a positive frequency in rad/s"),
             (["--w-min", "1e9"], "must be below the highest frequency"),
             (["--from"], "--from needs a value"),
             (["--plot", "x.txt"], "must end in .png, .svg or .pdf"),
             (["--colour"], "unknown option '--colour'")]
    for args, msg in cases:
        rc, out, err = run(decosim, "bode", air, *args)
        check("bode %s: exit 2 with its message" % " ".join(args),
              rc == 2 and msg in err, "rc %d, stderr %r" % (rc, err))
    with tempfile.TemporaryDirectory() as tmp:
        n = 1001  # one state above the limit: a chain of lags
        with open(os.path.join(tmp, "A.mtx"), "w") as f:
            f.write("%%%%MatrixMarket matrix coordinate real general\n%d %d %d\n"
                    % (n, n, 2 * n - 1))
            for i in range(n):
                f.write("%d %d -1\n" % (i + 1, i + 1) + ("%d %d 1\n" % (i + 2, i + 1)
                                                        if i + 1 < n else ""))
        with open(os.path.join(tmp, "big.deco"), "w") as f:
            f.write("input u = step(1)\nblock P = ss(A = mtx(\"A.mtx\"), B = [1%s], "
                    "C = [%s1], in = u)\noutput y = P\n" % ("; 0" * (n - 1), "0 " * (n - 1)))
        rc, out, err = run(decosim, "bode", os.path.join(tmp, "big.deco"))
        check("a pair of 1001 states: exit 2, the limit named",
              rc == 2 and "big.deco: error: the pair u -> y keeps 1001 states: the frequency "
              "response is limited to 1000" in err, "rc %d, stderr %r" % (rc, err))


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    return struct.unpack(">II", head[16:24])


def main():
    decosim, src = arguments(__doc__)
    octave, head = read_octave(os.path.join(src, "tests/golden/octave/bode_ref.out"))
    check("the Octave reference names its versions", "control 3.4.0" in head, head)
    for model, extra, pairs in CASES:
        doc = bode_json(decosim, os.path.join(src, model), *extra)
        check("%s %s: bode --json runs" % (model, " ".join(extra)), doc is not None)
        if doc is None:
            continue
        got = {(p["from"], p["to"]): p for p in doc["pairs"]}
        check("%s: every pair, once" % model, set(got) == set(pairs)
              and len(doc["pairs"]) == len(pairs))
        check("%s: the set field" % model, doc["set"] == ({"K": 100} if extra else None))
        for key, (g, k, sec) in pairs.items():
            if key not in got:
                continue
            tag = "%s %s %s->%s" % (os.path.basename(model), " ".join(extra), *key)
            check_response(tag, got[key], g, k)
            check_margins(tag, got[key], g, k)
            if sec:
                check_octave(tag, got[key], octave[sec])
        check_fixed(decosim, src, model, extra, pairs, octave)
    check_errors(decosim, src)
    with tempfile.TemporaryDirectory() as tmp:
        png = os.path.join(tmp, "loop.png")
        rc, out, err = run(decosim, "bode", os.path.join(src, "examples/bode_loop.deco"),
                           "--plot", png)
        check("bode --plot: a PNG of 1600x1200", rc == 0 and png_size(png) == (1600, 1200),
              err)
        check("the text: the pair, the margins, the notes",
              "pair       u -> y" in out and "(first)" in out and "GM [dB]" in out
              and "DC gain    - (G(0) is infinite: a pole at s = 0)" in out, out)
        check("no temporary left", sorted(os.listdir(tmp)) == ["loop.png"])
    rc, out, err = run(decosim, "help", "bode")
    check("decosim help bode", rc == 0 and "--w-min W" in out)
    finish()


if __name__ == "__main__":
    main()
