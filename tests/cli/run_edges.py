#!/usr/bin/env python3
"""check at the edges of the analysis: never a nonsense number, every null
with its reason.

- examples/pid_error.deco (a PID loop; e has a zero at s = 0 from the
  integrator): the DC gain from r to e is 0 exactly (it was 8.88e-16, and the
  overshoot 1.1e17 %), with a dc_gain_note naming the structural zero (the
  input of integrator C); e's step_info (keyed by input, as every
  step_info now) has steady_state 0, and rise, settling, overshoot and peak
  null, each with its *_note; y's figures are all there, with null notes.
  The text table prints "-" for them and a line of reasons below it.
- tf(1/(30 s + 1)) over 60 s: the rise (10 % to 90 %) and the settling (2 %)
  are past t_end; their notes give the times the longer analysis finds,
  which equal the closed forms 30 ln 9 = 65.92 s and 30 ln 50 = 117.36 s
  (to the 4 digits printed), and the --t-end that shows them.
- Multiple poles: tf(1/(s + 2)^2) has first-order pole bounds of about 12
  (a Jordan block), which straddle the axis; Byers' test decides it stable
  (stability_radius 1e-8 ||A||_F), while tf(1/(s - 1e-9)^2) stays unstable
  and the aircraft, whose bounds decide, has stability_radius null.

Usage: run_edges.py --decosim PATH --source SRCDIR
"""

import json
import math
import os
import re
import subprocess
import tempfile

from clitest import arguments, check, finish

NOTES = ["steady_state_note", "rise_time_note", "settling_time_note", "overshoot_pct_note",
         "peak_note"]


def run(exe, args, cwd):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_pid(exe, src, work):
    model = os.path.join(src, "examples", "pid_error.deco")
    rc, out, err = run(exe, ["check", model, "--json", "-", "--quiet"], work)
    check("check pid_error runs", rc == 0, err)
    if rc != 0:
        return
    outs = {o["name"]: o for o in json.loads(out)["outputs"]}
    e, y = outs["e"], outs["y"]
    check("DC gain r -> e is 0", e["dc_gain"]["r"] == 0.0, str(e["dc_gain"]))
    check("its note names the structural zero",
          e["dc_gain_note"] == "0 exactly: the input of integrator C at steady state",
          str(e["dc_gain_note"]))
    check("step_info is keyed by input", set(e["step_info"]) == {"r"}, str(e["step_info"]))
    check("step_info_note: null where step_info is given",
          e["step_info_note"] == {"r": None}, str(e.get("step_info_note")))
    si = e["step_info"]["r"]
    check("e's steady state is 0", si["steady_state"] == 0.0, str(si))
    for k in ("rise_time", "settling_time", "overshoot_pct", "peak", "peak_time"):
        check("e's %s is null" % k, si[k] is None, str(si[k]))
    for k in NOTES[1:]:
        check("e's %s gives a reason" % k, isinstance(si[k], str) and "steady state is 0" in si[k],
              str(si.get(k)))
    check("e's steady_state_note says why 0",
          "the input of integrator C" in (si["steady_state_note"] or ""),
          str(si["steady_state_note"]))
    ys = y["step_info"]["r"]
    check("y's figures are all there",
          all(isinstance(ys[k], float) for k in ("steady_state", "rise_time", "settling_time",
                                                 "overshoot_pct", "peak", "peak_time")), str(ys))
    check("y's notes are null", all(ys[k] is None for k in NOTES), str(ys))
    check("y's steady state is 1 (the integrator)", abs(ys["steady_state"] - 1) < 1e-12,
          str(ys["steady_state"]))
    rc, out, err = run(exe, ["check", model], work)
    check("the table prints '-' for e and the reasons below it",
          rc == 0 and re.search(r"^e +0 +- +- +- +- +-$", out, re.M) and
          "e rise time, settling time, overshoot: the steady state is 0" in out, out[-900:])
    check("the DC gain line shows 0 with its note",
          re.search(r"^e +0  \(0 exactly: the input of integrator C", out, re.M), out)


def test_slow(exe, work):
    model = os.path.join(work, "slow.deco")
    with open(model, "w") as f:
        f.write("input u = step(1)\nblock G = tf(1/(30 s + 1), in = u)\noutput y = G\n"
                "simulate t_end = 60, dt_out = 0.1\n")
    rc, out, err = run(exe, ["check", model, "--json", "-", "--quiet"], work)
    check("check slow lag runs", rc == 0, err)
    if rc != 0:
        return
    si = json.loads(out)["outputs"][0]["step_info"]["u"]
    check("rise and settling are null", si["rise_time"] is None and si["settling_time"] is None)
    for key, field, exact in (("settling_time_note", "settles at", 30 * math.log(50)),
                              ("rise_time_note", "rise time", 30 * math.log(9))):
        note = si.get(key) or ""
        m = re.search(field + r" ([0-9.]+) s \(--t-end ([0-9.]+)\)", note)
        check("%s names the time past t_end and a --t-end: %s" % (key, note), m)
        if m:
            got, t_end = float(m.group(1)), float(m.group(2))
            check("%s: %.4g s is the closed form %.4g s" % (key, got, exact),
                  abs(got - exact) <= 5e-4 * exact)
            check("%s: --t-end %g covers it" % (key, t_end), t_end > exact)
        check("%s says t_end = 60 s" % key, "t_end = 60 s" in note, note)


def test_multiple(exe, src, work):
    for name, tf, want in (("double", "1/(s + 2)^2", "stable"),
                           ("right", "1/(s - 1e-9)^2", "unstable")):
        path = os.path.join(work, name + ".deco")
        with open(path, "w") as f:
            f.write("input r = step(1)\nblock G = tf(%s, in = r)\nsimulate t_end = 5\n" % tf)
        rc, out, err = run(exe, ["check", path, "--json", "-"], work)
        check("check %s runs" % tf, rc == 0, err)
        if rc != 0:
            continue
        j = json.loads(out)
        check("%s is %s" % (tf, want), j["stability"] == want, j["stability"])
        if want == "stable":
            # ||A||_F of the companion form [[0, 1], [-4, -4]] is sqrt(33).
            r = j["stability_radius"]
            check("  by Byers' test, radius 1e-8 ||A||_F",
                  r is not None and abs(r - 1e-8 * math.sqrt(33)) < 1e-20, str(r))
            check("  and its bounds alone do not decide",
                  any(p["bound"] is None or p["bound"] > 2 for p in j["poles"]), str(j["poles"]))
            rc, txt, err = run(exe, ["check", path], work)
            check("  the text says so", "Byers' test" in txt and "stability  stable" in txt, txt)
    rc, out, err = run(exe, ["check", os.path.join(src, "examples", "aircraft.deco"), "--json",
                             "-"], work)
    check("the aircraft's bounds decide: no stability_radius",
          rc == 0 and json.loads(out)["stability_radius"] is None, err)


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as work:
        test_pid(exe, src, work)
        test_slow(exe, work)
        test_multiple(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
