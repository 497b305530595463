#!/usr/bin/env python3
"""check at the edges of the block diagram: structural zeros of the DC gain,
hidden modes and input-output stability, transmission zeros, step
information per input-output pair, and tables aligned by display width.

References are closed forms or independent computations (mpmath's polyroots,
the Rosenbrock pencil's generalised eigenvalues by scipy), never decosim's
output:

- structural zeros: in a PI loop around 1.5/(4 s + 1), the error e, a gain 3 e
  and a lag 2/(s + 5) fed by e are 0 exactly at steady state ("0 exactly: ...
  integrator C"); with the integrator outside the loop (fed by e, not
  feeding back) e's gain is the loop's 1/(1 + 2 * 1.5) = 0.25, with no such
  note, and the integrator's own output has no finite steady state.
- examples/cancel.deco: T = L / (1 + L) as written keeps the poles 0 (x2) and
  -1; they are not observable, the minimal realisation has 3 states with the
  roots of s^3 + s^2 + 2 s + 1 as poles (mpmath, to 1e-10), so the loop is
  marginal internally and input-output stable; the block's note suggests
  tf(minreal(L / (1 + L)), in = r).  Its step response is the minimal T's:
  steady state 1, peak 1 + overshoot from the closed form's residues.
- transmission zeros: an ss block realising (s + 3)/((s + 1)(s + 2)) in a
  non-canonical basis gives -3; a 2x2 ss block realising
  [[1/(s+1), 1/(s+2)], [1/(s+1), 2/(s+1)]] (det (s + 3)/((s+1)^2 (s+2)),
  McMillan degree 3) gives -3; examples/mimo.deco's zeros equal the finite
  generalised eigenvalues of its Rosenbrock pencil; ss blocks are listed with
  "kind": "ss".
- step information per pair: for that 2x2 block, a unit step on each input
  alone: steady states G_ij(0) = 1, 1/2, 1, 2 and rise times ln 9, ln 9 / 2,
  ln 9, ln 9 (first-order responses), in JSON keyed by input and in the text
  table's input column.
- units in UTF-8 ("°C", "µm", a wide "度"): the columns of the DC gain and step
  tables line up in display columns.

Usage: run_hidden.py --decosim PATH --source SRCDIR
"""
import json
import math
import os
import re
import tempfile
import unicodedata

import mpmath
import numpy as np
import scipy.linalg

from clitest import Runner, arguments, check, finish

LOOPS = """let Kp = 2
let Ki = 1
input r = step(1)
block e     = sum(r - plant)
block C     = tf(Kp + Ki/s, in = e)
block plant = tf(1.5/(4 s + 1), in = C)
block g3    = gain(3, in = e)
block F     = tf(2/(s + 5), in = e)
output y = plant [°C]
output e = e [µm]
output z = g3 [度]
output f = F
simulate t_end = 20
"""

OUTSIDE = """input r = step(1)
block e     = sum(r - plant)
block K     = gain(2, in = e)
block plant = tf(1.5/(4 s + 1), in = K)
block I     = tf(1/s, in = e)
output y = plant
output e = e
output i = I
simulate t_end = 20
"""


def mat(M):
    """A matrix in the language: rows joined by '; ', entries as repr."""
    return "[" + "; ".join(" ".join(repr(float(v)) for v in row) for row in M) + "]"


def similarity(n, seed):
    """T = H S (H a Householder reflection, S diagonal) and T^-1 = S^-1 H."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    H = np.eye(n) - 2.0 * np.outer(v, v) / (v @ v)
    s = rng.uniform(0.5, 2.0, n)
    return H @ np.diag(s), np.diag(1.0 / s) @ H


def ss_model(A, B, C, D, inputs, outputs):
    text = "".join("input %s = step(1)\n" % u for u in inputs)
    text += "block G = ss(A = %s, B = %s, C = %s, D = %s, in = [%s])\n" % (
        mat(A), mat(B), mat(C), mat(D), ", ".join(inputs))
    for k, y in enumerate(outputs):
        text += "output %s = G.y[%d]\n" % (y, k + 1)
    return text + "simulate t_end = 12\n"


def width(s):
    return sum(2 if unicodedata.east_asian_width(ch) in "WF" else 1 for ch in s)


def csort(zs):
    return sorted(zs, key=lambda z: (round(z.real, 6), z.imag))


def roots_of(doc_roots):
    return csort(complex(r["re"], r["im"]) for r in doc_roots)


def test_structural(r):
    path = r.write("loops.deco", LOOPS)
    rc, out, err = r.run("check", path, "--json", "-", "--quiet")
    check("check loops runs", rc == 0, err)
    if rc != 0:
        return
    outs = {o["name"]: o for o in json.loads(out)["outputs"]}
    check("y: DC gain 1 (the integrator), no note",
          abs(outs["y"]["dc_gain"]["r"] - 1) < 1e-12 and outs["y"]["dc_gain_note"] is None,
          str(outs["y"]["dc_gain"]))
    for name, words in (("e", "0 exactly: the input of integrator C at steady state"),
                        ("z", "0 exactly: a multiple of the input of integrator C"),
                        ("f", "0 exactly:")):
        o = outs[name]
        check("%s: DC gain exactly 0" % name, o["dc_gain"]["r"] == 0.0, str(o["dc_gain"]))
        check("%s: structural note %r" % (name, words), (o["dc_gain_note"] or "").startswith(words),
              str(o["dc_gain_note"]))
        si = o["step_info"]["r"]
        check("%s: steady state 0 with the same reason" % name,
              si["steady_state"] == 0.0 and si["steady_state_note"] == o["dc_gain_note"], str(si))
        check("%s: the percentages null" % name,
              all(si[k] is None for k in ("rise_time", "settling_time", "overshoot_pct", "peak")))
    path = r.write("outside.deco", OUTSIDE)
    rc, out, err = r.run("check", path, "--json", "-", "--quiet")
    check("check outside runs", rc == 0, err)
    if rc != 0:
        return
    outs = {o["name"]: o for o in json.loads(out)["outputs"]}
    e = outs["e"]
    check("integrator outside the loop: e's gain is 1/(1 + 3) = 0.25, not structural",
          abs(e["dc_gain"]["r"] - 0.25) < 1e-12 and e["dc_gain_note"] is None, str(e))
    check("the integrator itself: no finite steady state",
          outs["i"]["dc_gain"]["r"] is None and
          outs["i"]["dc_gain_note"] == "no finite steady state: pole at 0", str(outs["i"]))


def test_cancel(r, src):
    model = os.path.join(src, "examples", "cancel.deco")
    rc, out, err = r.run("check", model, "--json", "-", "--quiet")
    check("check cancel runs", rc == 0, err)
    if rc != 0:
        return
    doc = json.loads(out)
    check("internal stability marginal (poles at 0 kept)", doc["stability"] == "marginal")
    check("input-output stable", doc["stability_io"] == "stable", str(doc["stability_io"]))
    check("minimal realisation: 3 of 6 states",
          doc["states"] == 6 and doc["minimal_states"] == 3, str(doc["minimal_states"]))
    mpmath.mp.dps = 40
    exact = mpmath.polyroots([1, 1, 2, 1], maxsteps=200, extraprec=200)
    ref = csort(complex(z) for z in exact)
    got = roots_of(doc["minimal_poles"])
    check("minimal poles are the roots of s^3 + s^2 + 2 s + 1 to 1e-10",
          len(got) == 3 and all(abs(a - b) <= 1e-10 for a, b in zip(got, ref)),
          "%s vs %s" % (got, ref))
    hid = doc["hidden_modes"]
    unobs = roots_of(hid["unobservable"])
    check("unobservable modes 0 (x2) and -1", len(unobs) == 3 and
          all(abs(a - b) <= 1e-6 for a, b in zip(unobs, [-1, 0, 0])), str(unobs))
    check("hidden_modes_note null (computed)", doc["hidden_modes_note"] is None)
    blk = doc["blocks"][0]
    check("block T: kind tf, its own hidden modes 0 (x2), -1 unobservable",
          blk["kind"] == "tf" and blk["hidden_modes"]["uncontrollable"] == [] and
          all(abs(a - b) <= 1e-6 for a, b in
              zip(roots_of(blk["hidden_modes"]["unobservable"]), [-1, 0, 0])), str(blk))
    check("block T: the minreal suggestion",
          blk["minreal"] == "tf(minreal(L / (1 + L)), in = r)", str(blk["minreal"]))
    # The step response is the minimal T's: y = 1 + sum res_k e^{p_k t} / p_k ...
    # by residues of T(s)/s at the poles of T.
    si = doc["outputs"][0]["step_info"]["r"]
    num = lambda s: 2 * s + 1
    dden = lambda s: 3 * s * s + 2 * s + 2
    y = lambda t: 1 + sum(num(p) / (dden(p) * p) * mpmath.exp(p * t) for p in exact).real
    check("steady state 1", abs(si["steady_state"] - 1) < 1e-12, str(si))
    check("peak equals the closed form at peak_time (1e-9)",
          abs(si["peak"] - float(y(si["peak_time"]))) < 1e-9, str(si))
    dy = mpmath.diff(y, si["peak_time"])
    check("y' = 0 at peak_time (the closed form's derivative, 1e-7)", abs(dy) < 1e-7, str(dy))
    rc, out, err = r.run("check", model)
    check("text: stability marginal (internal); input-output stable",
          "stability  marginal (internal); input-output stable" in out, out[:600])
    check("text: the unobservable modes and the minimal order",
          "not observable: 0 (x2), -1" in out and "minimal    3 of 6 states" in out, out[:900])
    check("text: the minreal note",
          "block T: modes 0 (x2), -1 are not observable; write tf(minreal(L / (1 + L)), in = r)"
          in out, out)


def test_zeros(r, src):
    # (s + 3)/((s + 1)(s + 2)) in a non-canonical basis.
    A0 = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B0 = np.array([[0.0], [1.0]])
    C0 = np.array([[3.0, 1.0]])
    T, Ti = similarity(2, 7)
    text = ss_model(T @ A0 @ Ti, T @ B0, C0 @ Ti, np.zeros((1, 1)), ["u"], ["y"])
    rc, out, err = r.run("check", r.write("siso.deco", text), "--json", "-", "--quiet")
    check("check siso ss runs", rc == 0, err)
    if rc == 0:
        doc = json.loads(out)
        z = roots_of(doc["transmission_zeros"])
        check("siso: transmission zero -3", len(z) == 1 and abs(z[0] + 3) < 1e-10, str(z))
        check("siso: the ss block is listed with kind ss",
              [(b["name"], b["kind"]) for b in doc["blocks"]] == [("G", "ss")], str(doc["blocks"]))
    # The 2x2: states [1/(s+1) from u1, 1/(s+2) from u2, 2/(s+1) from u2].
    A0 = np.diag([-1.0, -2.0, -1.0])
    B0 = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    C0 = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 2.0]])
    T, Ti = similarity(3, 11)
    text = ss_model(T @ A0 @ Ti, T @ B0, C0 @ Ti, np.zeros((2, 2)), ["u1", "u2"], ["y1", "y2"])
    mimo = r.write("mimo2.deco", text)
    rc, out, err = r.run("check", mimo, "--json", "-", "--quiet")
    check("check 2x2 ss runs", rc == 0, err)
    if rc == 0:
        doc = json.loads(out)
        z = roots_of(doc["transmission_zeros"])
        check("2x2: transmission zero -3", len(z) == 1 and abs(z[0] + 3) < 1e-10, str(z))
        test_pairs(doc)
    rc, out, err = r.run("check", mimo)
    check("text: the step table has an input column and a row per pair",
          re.search(r"^output +input +steady state", out, re.M) and
          re.search(r"^y1 +u2 +0\.5 +1\.09861", out, re.M) and
          re.search(r"^y2 +u2 +2 +2\.19722", out, re.M), out[-1500:])
    # examples/mimo.deco against its Rosenbrock pencil (scipy).
    A = np.array([[-0.5, 2], [-2, -0.5]])
    B = np.array([[1, 0], [0.5, 1]])
    C = np.eye(2)
    D = np.array([[0, 0], [0, 0.2]])
    M = np.block([[A, B], [C, D]])
    N = np.block([[np.eye(2), np.zeros((2, 2))], [np.zeros((2, 4))]])
    w = scipy.linalg.eigvals(M, N)
    ref = csort(complex(x) for x in w if np.isfinite(x))
    rc, out, err = r.run("check", os.path.join(src, "examples", "mimo.deco"), "--json", "-",
                         "--quiet")
    got = roots_of(json.loads(out)["transmission_zeros"]) if rc == 0 else []
    check("mimo.deco: zeros are the pencil's %s" % ref,
          len(got) == len(ref) and all(abs(a - b) < 1e-10 for a, b in zip(got, ref)), str(got))


def test_pairs(doc):
    want = {("y1", "u1"): (1.0, math.log(9)), ("y1", "u2"): (0.5, math.log(9) / 2),
            ("y2", "u1"): (1.0, math.log(9)), ("y2", "u2"): (2.0, math.log(9))}
    for o in doc["outputs"]:
        check("%s: step_info keyed by u1, u2" % o["name"], list(o["step_info"]) == ["u1", "u2"])
        for j in ("u1", "u2"):
            si = o["step_info"][j]
            ss, rise = want[(o["name"], j)]
            check("%s from %s: steady state %g, rise %.6g (first order)" % (o["name"], j, ss, rise),
                  si is not None and abs(si["steady_state"] - ss) < 1e-9 and
                  abs(si["rise_time"] - rise) < 1e-8 and si["overshoot_pct"] < 1e-9 and
                  o["step_info_note"][j] is None, str(si))
            check("%s from %s: DC gain %g" % (o["name"], j, ss),
                  abs(o["dc_gain"][j] - ss) < 1e-9, str(o["dc_gain"]))


def test_alignment(r):
    path = r.write("loops.deco", LOOPS)
    rc, out, err = r.run("check", path)
    check("check loops (text) runs", rc == 0, err)
    lines = out.splitlines()
    for head in ("DC gain", "output"):
        k = next((i for i, l in enumerate(lines) if l.startswith(head + " ")), None)
        check("table %r found" % head, k is not None)
        if k is None:
            continue
        rows = [lines[k]]
        for l in lines[k + 1:]:
            if not l or l.startswith(" "):
                break
            rows.append(l)
        check("table %r: 4 rows, units in UTF-8 among them" % head,
              len(rows) == 5 and any("度" in l for l in rows), "\n".join(rows))
        # Right-aligned numbers: the first number ends at one display column.
        num_end = set()
        for l in rows[1:]:
            m = re.match(r"^(\S+(?: \[[^\]]*\])?\s+\S+)", l)
            num_end.add(width(m.group(1)))
        check("table %r: the first value column ends at one display column %s" % (head, num_end),
              len(num_end) == 1, "\n".join(rows))


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as work:
        r = Runner(exe, work)
        test_structural(r)
        test_cancel(r, src)
        test_zeros(r, src)
        test_alignment(r)
    finish()


if __name__ == "__main__":
    main()
