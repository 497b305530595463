#!/usr/bin/env python3
"""Tests of `decosim check` and of the stability warnings and divergence stop
of `decosim run` (DESIGN sections 4 and 5).

Reference values are independent of decosim: the aircraft's poles and largest
stable steps from tests/data/num_stable_steps.txt (50-digit mpmath, written
by num_stable_steps.py), its DC gains as closed forms G(0) = b0 / a0 of each
block, and the small models' values by hand (1/(s+1): G(0) = 1, rise ln 9,
settling ln 50).  The JSON is checked field by field against DESIGN
section 4; the warning and the divergence message against hand-written text.

Usage: run_check.py --decosim PATH --source SRCDIR
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile

from clitest import Runner, check, finish, partials


LAG = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
simulate t_end = 10
"""

NO_T_END = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
"""

# An integrator beside a stable lag: the lag's gain stays finite.
MARGINAL = """input u = step(1)
input v = step(2)
block lag = tf(1 / (s + 1), in = u)
block int = tf(1 / s, in = v)
block osc = tf(1 / (s^2 + 4), in = v)
output y = lag
output i = int
output o = osc
simulate t_end = 10
"""

UNSTABLE = """input u = step(1)
block g = tf(1 / (s - 1), in = u)
output y = g
simulate t_end = 5
"""

SINE = """input u = sine(1, 0.5)
block g = tf(1 / (s + 1), in = u)
output y = g
simulate t_end = 5
"""

# Undamped: no step of euler is stable, and the run overflows near t = 2048.
UNDAMPED = """input u = step(1)
block osc = tf(1 / (s^2 + 1), in = u)
output y = osc
simulate t_end = 5000, h = 1, dt_out = 1, method = euler, reference = none
"""

CHECK_FIELDS = ["model", "set", "states", "poles", "poles_complete", "poles_method", "poles_accurate",
                "poles_accurate_note", "stability", "stable", "stability_radius", "stability_io",
                "minimal_states", "minimal_poles", "transmission_zeros", "hidden_modes",
                "hidden_modes_note",
                "blocks", "delays", "subsystems", "stable_step", "outputs", "method", "h",
                "h_source", "step_check"]
OUTPUT_FIELDS = ["name", "dc_gain", "dc_gain_note", "step_info", "step_info_note"]
STEP_FIELDS = ["steady_state", "rise_time", "settling_time", "overshoot_pct", "peak",
               "peak_time", "steady_state_note", "rise_time_note", "settling_time_note",
               "overshoot_pct_note", "peak_note"]
METHODS = ["euler", "backward-euler", "trapezoid", "heun", "rk4", "ab2", "ab3", "dopri5",
           "exact", "taylor", "chebyshev"]


def close(a, b, rtol, atol=0.0):
    return a is not None and b is not None and abs(a - b) <= atol + rtol * abs(b)



def read_reference(source):
    ref = {"pole": []}
    with open(os.path.join(source, "tests", "data", "num_stable_steps.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            if parts[0] == "pole":
                ref["pole"].append(complex(float(parts[1]), float(parts[2])))
            else:
                ref[parts[0]] = float(parts[1])
    return ref


def check_json(r, aircraft, ref):
    rc, out, err = r.run("check", aircraft, "--json", "-")
    check("check --json - exits 0", rc == 0, err)
    try:
        doc = json.loads(out)
    except ValueError as e:
        check("check --json - gives JSON alone on stdout", False, "%s: %r" % (e, out[:200]))
        return None
    check("the human tables go to stderr", "largest stable step" in err, err)
    check("check JSON has exactly DESIGN's fields", list(doc) == CHECK_FIELDS, str(list(doc)))
    check("aircraft poles are the dense ones, complete",
          doc.get("poles_method") == "dense" and doc.get("poles_complete") is True)
    poles = [complex(p["re"], p["im"]) for p in doc["poles"]]
    check("16 poles", len(poles) == 16, str(len(poles)))
    for p in ref["pole"]:
        n = sum(1 for q in poles if abs(q - p) <= 1e-9 * abs(p))
        check("pole %.6g%+.6gj has multiplicity 4" % (p.real, p.imag), n == 4, str(n))
    check("stability stable", doc["stability"] == "stable" and doc["stable"] is True)
    names = [b["name"] for b in doc["blocks"]]
    check("blocks A11..A22", names == ["A11", "A12", "A21", "A22"], str(names))
    nz = [len(b["zeros"]) for b in doc["blocks"]]
    check("block zero counts 3, 1, 2, 3", nz == [3, 1, 2, 3], str(nz))
    check("every block has D's four poles", all(len(b["poles"]) == 4 for b in doc["blocks"]))
    subs = doc["subsystems"]
    check("four subsystems, one per block, 1-based",
          [(x["index"], x["name"], x["states"]) for x in subs] ==
          [(1, "A11", 4), (2, "A12", 4), (3, "A21", 4), (4, "A22", 4)], str(subs))
    for x in subs:
        own = [complex(p["re"], p["im"]) for p in x["poles"]]
        check("subsystem %s's poles are D's four" % x["name"], len(own) == 4 and
              all(any(abs(q - p) <= 1e-9 * abs(p) for q in own) for p in ref["pole"]), str(own))
    steps = doc["stable_step"]
    check("stable_step lists every method in order", list(steps) == METHODS, str(list(steps)))
    for m in ["euler", "heun", "rk4", "ab2", "ab3", "dopri5"]:
        check("stable_step %s" % m, close(steps.get(m), ref[m + "_aircraft"], 1e-9),
              "%r vs %r" % (steps.get(m), ref[m + "_aircraft"]))
    check("the brief's values: euler 0.0108199, heun 0.09539, rk4 0.36715",
          close(steps["euler"], 0.0108199, 0, 5e-8) and close(steps["heun"], 0.09539, 0, 5e-6)
          and close(steps["rk4"], 0.36715, 0, 5e-6), str(steps))
    for m in ["backward-euler", "trapezoid", "exact", "taylor", "chebyshev"]:
        check("stable_step %s is null (no limit)" % m, m in steps and steps[m] is None)
    a0 = 4.09291
    gains = {"dV_fuel": ("fuel", 5 * 25.32 / a0),
             "dV_elevator": ("elevator", (-0.11 * 620.973 - 0.42 * -10.0062) / a0),
             "dalpha_fuel": ("fuel", 5 * -0.1 / a0),
             "dalpha_elev": ("elevator", (-0.11 * -2.4525 - 0.42 * -0.02514) / a0)}
    for o in doc["outputs"]:
        check("output %s has DESIGN's fields" % o["name"], list(o) == OUTPUT_FIELDS, str(list(o)))
        inp, g = gains[o["name"]]
        other = "elevator" if inp == "fuel" else "fuel"
        check("dc_gain %s from %s = G(0)" % (o["name"], inp), close(o["dc_gain"][inp], g, 1e-12),
              str(o["dc_gain"]))
        check("dc_gain %s from %s = 0" % (o["name"], other), o["dc_gain"][other] == 0.0)
        check("dc_gain_note %s null" % o["name"], o["dc_gain_note"] is None)
        check("step_info %s keyed by input" % o["name"],
              list(o["step_info"]) == ["fuel", "elevator"], str(o["step_info"]))
        check("step_info %s from %s null: it does not drive it" % (o["name"], other),
              o["step_info"][other] is None and
              o["step_info_note"][other] == "this input does not drive the output",
              str(o["step_info_note"]))
        si = o["step_info"][inp]
        check("step_info %s has DESIGN's fields" % o["name"],
              isinstance(si, dict) and list(si) == STEP_FIELDS, str(si))
        check("steady_state %s = G(0)" % o["name"], close(si["steady_state"], g, 1e-12))
        check("step times of %s inside [0, 25]" % o["name"],
              all(0 <= si[k] <= 25 for k in ["rise_time", "settling_time", "peak_time"]), str(si))
        check("peak of %s on the side of the steady state" % o["name"],
              si["peak"] * g > 0 and abs(si["peak"]) >= abs(g) * (1 - 1e-12) - 1e-15 or
              si["overshoot_pct"] == 0.0, str(si))
    return doc


def check_human(r, aircraft):
    rc, out, err = r.run("check", aircraft)
    check("check exits 0 with tables on stdout", rc == 0 and err == "", err)
    for text in ["stability  stable", "largest stable step", "euler           0.0108199 s",
                 "backward-euler  no limit", "rk4             0.367149 s", "DC gain",
                 "step response over [0, 25] s", "-0.337701 +- 7.89356j (x4)"]:
        check("human output has %r" % text, text in out, out)
    rc, out2, err = r.run("check", aircraft, "--t-end", "10", "--quiet")
    check("check --quiet prints nothing", rc == 0 and out2 == "" and err == "", out2 + err)
    rc, out, err = r.run("check", aircraft, "--json", "out.json")
    ok = rc == 0 and os.path.exists(r.path("out.json")) and \
        partials(r.dir) == []
    check("check --json FILE writes FILE (no .partial left)", ok, err)
    if ok:
        with open(r.path("out.json")) as f:
            check("the file is the JSON", list(json.load(f)) == CHECK_FIELDS)


def check_small(r):
    lag = r.write("lag.deco", LAG)
    rc, out, err = r.run("check", lag, "--json", "-")
    doc = json.loads(out) if rc == 0 else None
    if doc is None:
        check("check lag", False, err)
        return
    si = doc["outputs"][0]["step_info"]["u"]
    check("lag: rise time ln 9", close(si["rise_time"], math.log(9), 1e-9), str(si))
    check("lag: settling time ln 50", close(si["settling_time"], math.log(50), 1e-9), str(si))
    check("lag: overshoot 0, peak at t_end", si["overshoot_pct"] == 0 and si["peak_time"] == 10)
    check("lag: euler limit 2, rk4 2.785", close(doc["stable_step"]["euler"], 2, 1e-12) and
          close(doc["stable_step"]["rk4"], 2.7852935634052816, 1e-12), str(doc["stable_step"]))
    rc, out, err = r.run("check", lag, "--t-end", "2", "--json", "-")
    si = json.loads(out)["outputs"][0]["step_info"]["u"]
    check("--t-end 2: 90 % not reached: rise and settling null",
          si["rise_time"] is None and si["settling_time"] is None, str(si))
    nt = r.write("nt.deco", NO_T_END)
    rc, out, err = r.run("check", nt, "--json", "-")
    o0 = json.loads(out)["outputs"][0] if rc == 0 else {}
    check("no t_end: step_info's pairs null with the reason, the rest there",
          rc == 0 and o0["step_info"] == {"u": None} and
          "no t_end" in o0["step_info_note"]["u"] and "no t_end" in err, err)

    mg = r.write("marginal.deco", MARGINAL)
    rc, out, err = r.run("check", mg, "--json", "-")
    doc = json.loads(out)
    out_by = {o["name"]: o for o in doc["outputs"]}
    check("marginal model", doc["stability"] == "marginal" and doc["stable"] is False)
    check("euler and heun: 0 with an undamped pole",
          doc["stable_step"]["euler"] == 0 and doc["stable_step"]["heun"] == 0,
          str(doc["stable_step"]))
    check("rk4 on +-2j: 2 sqrt(2) / 2", close(doc["stable_step"]["rk4"], math.sqrt(2), 1e-9))
    check("lag beside an integrator: gain 1, no note",
          out_by["y"]["dc_gain"]["u"] == 1.0 and out_by["y"]["dc_gain_note"] is None and
          out_by["y"]["dc_gain"]["v"] == 0.0, str(out_by["y"]))
    check("integrator: null gain, 'no finite steady state: pole at 0'",
          out_by["i"]["dc_gain"]["v"] is None and
          out_by["i"]["dc_gain_note"] == "no finite steady state: pole at 0", str(out_by["i"]))
    check("integrator: steady state null",
          out_by["i"]["step_info"]["v"]["steady_state"] is None, str(out_by["i"]["step_info"]))
    check("integrator from u: null, u does not drive it",
          out_by["i"]["step_info"]["u"] is None and
          out_by["i"]["step_info_note"]["u"] == "this input does not drive the output",
          str(out_by["i"]))
    check("undamped: G(0) = 1/4 with a note", close(out_by["o"]["dc_gain"]["v"], 0.25, 1e-15) and
          "undamped" in (out_by["o"]["dc_gain_note"] or ""), str(out_by["o"]))

    un = r.write("unstable.deco", UNSTABLE)
    rc, out, err = r.run("check", un, "--json", "-")
    doc = json.loads(out)
    check("unstable model", doc["stability"] == "unstable" and doc["stable"] is False)
    check("unstable: gain null with note 'unstable'",
          doc["outputs"][0]["dc_gain"]["u"] is None and
          doc["outputs"][0]["dc_gain_note"] == "unstable", str(doc["outputs"][0]))
    sn = r.write("sine.deco", SINE)
    rc, out, err = r.run("check", sn, "--json", "-")
    # As Octave's step: a unit step on the input, whatever the model's signal.
    si = json.loads(out)["outputs"][0]["step_info"]["u"]
    check("sine input: the unit step's metrics (1/(s+1): rise ln 9)",
          si is not None and close(si["steady_state"], 1.0, 1e-12) and
          close(si["rise_time"], math.log(9), 1e-9), str(si))


def check_usage(r, aircraft):
    cases = [("check without MODEL", ["check"]),
             ("check two models", ["check", aircraft, aircraft]),
             ("check --dt-out (an option of run)", ["check", aircraft, "--dt-out", "0.1"]),
             ("check --t-end 0", ["check", aircraft, "--t-end", "0"]),
             ("check --frobnicate", ["check", aircraft, "--frobnicate"])]
    for name, args in cases:
        rc, out, err = r.run(*args)
        check("usage error: " + name, rc == 2 and out == "" and err.startswith("decosim: ") and
              "Try 'decosim --help'." in err, "rc=%d %r" % (rc, err))
    rc, out, err = r.run("check", aircraft, "--dt-out", "0.1")
    check("--dt-out named as an option of run", "--dt-out is an option of run" in err, err)
    rc, out, err = r.run("check", "nosuch.deco")
    check("missing model: exit 2", rc == 2 and "cannot open 'nosuch.deco'" in err, err)
    bad = r.write("bad.deco", "input u = step(1)\nblock g = tf(1 / (s + 1), in = nosuch)\n")
    rc, out, err = r.run("check", bad)
    check("model error: exit 2 at file:line:col", rc == 2 and
          re.match(r"bad\.deco:2:\d+: error: ", err) is not None, err)
    for args in (["check", "--help"], ["help", "check"]):
        rc, out, err = r.run(*args)
        check(" ".join(args) + " exits 0", rc == 0 and "Usage: decosim check MODEL" in out, out)
    rc, out, err = r.run("--help")
    check("--help lists check", re.search(r"^\s+check MODEL", out, re.M) is not None, out)


WARNING = ("decosim: warning: h = 0.02 is outside euler's stability region for this model "
           "(largest stable step 0.0108199 s): the modes outside it grow every step, so the "
           "run may diverge\n")


def check_warnings(r, aircraft):
    rc, out, err = r.run("run", aircraft, "--method", "euler", "--step", "0.02", "--dt-out",
                         "0.02", "--quiet")
    check("euler h = 0.02 (t_end 25): runs, warns even with --quiet",
          rc == 0 and out == "" and WARNING in err, "rc=%d %r" % (rc, err))
    rc, out, err = r.run("run", aircraft, "--method", "euler", "--step", "0.01", "--dt-out",
                         "0.02", "--quiet")
    check("euler h = 0.01: no warning", rc == 0 and "stability region" not in err, err)
    rc, out, err = r.run("run", aircraft, "--method", "rk4", "--step", "0.5", "--dt-out", "0.5",
                         "--quiet")
    check("rk4 h = 0.5: warns naming 0.367149",
          "h = 0.5 is outside rk4's stability region for this model (largest stable step "
          "0.367149 s)" in err, err)
    # dt_out shortens the step: h = 0.02 with dt_out = 0.01 runs at 0.01, inside.
    rc, out, err = r.run("run", aircraft, "--method", "euler", "--step", "0.02", "--quiet")
    check("euler h = 0.02 shortened to dt_out 0.01: no warning",
          rc == 0 and "stability region" not in err, err)
    rc, out, err = r.run("run", aircraft, "--method", "backward-euler", "--step", "0.5",
                         "--dt-out", "0.5", "--quiet")
    check("backward-euler h = 0.5: no warning", rc == 0 and "stability region" not in err, err)


def check_divergence(r, aircraft):
    rc, out, err = r.run("run", aircraft, "--method", "euler", "--step", "0.02", "--dt-out",
                         "0.02", "--t-end", "100", "-o", "div.csv")
    m = re.search(r"decosim: error: state of block (A\d\d) grew beyond 1e6 times its exact peak "
                  r"at t = ([0-9.e+-]+) s; the largest stable step for euler is 0\.0108199 s\n",
                  err)
    check("euler h = 0.02 to t = 100: exit 1 naming block, time and stable step",
          rc == 1 and m is not None, "rc=%d %r" % (rc, err))
    if m:
        t = float(m.group(2))
        # |1 + h l| for the fast pair is 1.00572 per step: 1e6 takes ~2400 steps.
        check("divergence time after t_end 25 and before 100", 25 < t < 100, str(t))
    check("the warning came first", WARNING in err and err.index(WARNING) < err.index("error"),
          err)
    left = partials(r.dir, "div.csv")
    check("the partial CSV is named", len(left) == 1 and "partial output left in %s" % left[0] in err,
          err)
    check("no CSV for a failed run", not os.path.exists(r.path("div.csv")))
    und = r.write("undamped.deco", UNDAMPED)
    rc, out, err = r.run("run", und, "--quiet")
    check("undamped euler: warning 'no positive step is stable'",
          "outside euler's stability region for this model (no positive step is stable)" in err,
          err)
    check("undamped euler (no exact reference): stops at the first non-finite state",
          rc == 1 and re.search(r"state of block osc is not finite at t = \d+; no positive step "
                                r"is stable for euler on this model\n", err) is not None, err)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    exe = os.path.abspath(a.decosim)
    aircraft = os.path.join(os.path.abspath(a.source), "examples", "aircraft.deco")
    ref = read_reference(os.path.abspath(a.source))
    with tempfile.TemporaryDirectory(prefix="deco_check_") as d:
        r = Runner(exe, d, timeout=120)
        check_json(r, aircraft, ref)
        check_human(r, aircraft)
        check_small(r)
        check_usage(r, aircraft)
        check_warnings(r, aircraft)
        check_divergence(r, aircraft)
    finish()


if __name__ == "__main__":
    main()
