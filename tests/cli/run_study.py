#!/usr/bin/env python3
"""Tests of `decosim study` and `decosim run --target` (DESIGN section 4).

References independent of the study's own search: every step_for_target is
run again with `decosim run --method M --step H --fixed-step` (the run's own
error against its own exact reference) and must meet the target, and the
step twice as large must miss it; the fitted orders are compared with the
classical orders of the methods; --target runs of every example must meet
their target in the run's own error.

Usage: run_study.py --decosim PATH --source SRCDIR
"""
import argparse
import glob
import json
import os
import re
import subprocess
import sys

from clitest import check, finish, run

THEORY = {"euler": 1, "backward-euler": 1, "trapezoid": 2, "heun": 2, "rk4": 4, "ab2": 2,
          "ab3": 3, "dopri5": 5}


def worst(run_json):
    errs = [o["max_rel_error"] for o in run_json["outputs"] if o["max_rel_error"] is not None]
    return max(errs) if errs else None


def run_error(decosim, model, method, h):
    rc, out, err = run(decosim, "run", model, "--method", method, "--step", repr(h),
                       "--fixed-step", "--quiet", "--json", "-")
    if rc != 0:
        return float("inf")
    return worst(json.loads(out))


def test_study_aircraft(decosim, src):
    model = os.path.join(src, "examples", "aircraft.deco")
    rc, out, err = run(decosim, "study", model, "--json", "-", "--quiet", "--precision",
                       "double")
    check("study aircraft exits 0", rc == 0, err)
    d = json.loads(out)
    check("study JSON has target 0.002", d["target"] == 0.002, str(d.get("target")))
    names = [m["method"] for m in d["methods"]]
    check("every fixed-step method studied", names == list(THEORY), str(names))
    for m in d["methods"]:
        for key in ["method", "precision", "order", "step_for_target", "points",
                    "limited_by_dt_out"]:
            check("%s has %s" % (m["method"], key), key in m)
        check("%s precision double" % m["method"], m["precision"] == "double")
        check("%s order within 0.15 of %d" % (m["method"], THEORY[m["method"]]),
              m["order"] is not None and abs(m["order"] - THEORY[m["method"]]) <= 0.15,
              str(m["order"]))
        hs = [p["h"] for p in m["points"]]
        check("%s: 2 to 10 points, halving, <= dt_out" % m["method"],
              2 <= len(hs) <= 10 and hs[0] <= d["dt_out"] * (1 + 1e-12) and
              all(abs(a / b - 2) < 1e-9 for a, b in zip(hs, hs[1:])), str(hs))
        h = m["step_for_target"]
        if h is None:
            continue
        e = run_error(decosim, model, m["method"], h)
        check("%s: step_for_target %g meets 0.002 when run (%g)" % (m["method"], h, e),
              e <= 0.002)
        if m["limited_by_dt_out"]:
            check("%s: limited_by_dt_out means h = dt_out" % m["method"], h == d["dt_out"])
        else:
            e2 = run_error(decosim, model, m["method"], 2 * h)
            check("%s: twice the step (%g) misses 0.002 (%g)" % (m["method"], 2 * h, e2),
                  e2 > 0.002)


def test_study_options(decosim, src):
    model = os.path.join(src, "examples", "aircraft.deco")
    rc, out, err = run(decosim, "study", model, "--methods", "rk4,euler", "--target", "1e-6",
                       "--precision", "double",
                       "--json", "-", "--quiet")
    d = json.loads(out) if rc == 0 else {}
    check("--methods picks the methods in order",
          rc == 0 and [m["method"] for m in d["methods"]] == ["rk4", "euler"], err)
    check("--target is the JSON target", rc == 0 and d["target"] == 1e-6)
    rc, out, err = run(decosim, "study", model, "--methods", "exact")
    check("--methods exact refused", rc == 2 and "reference" in err, err)
    rc, out, err = run(decosim, "study", model, "--step", "0.1")
    check("--step is an option of run", rc == 2 and "not of study" in err, err)
    rc, out, err = run(decosim, "study", model)
    check("human table names every method", rc == 0 and
          all(re.search(r"^%s\s" % re.escape(m), out, re.M) for m in THEORY), out)
    rc, out, err = run(decosim, "help", "study")
    check("help study", rc == 0 and "Usage: decosim study" in out, err)


def test_target_examples(decosim, src):
    for model in sorted(glob.glob(os.path.join(src, "examples", "*.deco"))):
        with open(model) as f:
            text = f.read()
        if re.search(r"method\s*=\s*exact", text):
            continue
        name = os.path.basename(model)
        for target in ["2e-3", "1e-5"]:
            rc, out, err = run(decosim, "run", model, "--target", target, "--quiet",
                               "--json", "-")
            ok = rc == 0
            d = json.loads(out) if ok else {}
            e = worst(d) if ok else None
            check("%s --target %s met (%s, h %s, error %s)" % (
                name, target, d.get("method"), d.get("h"), e),
                ok and d.get("target_met") is True and d.get("target") == float(target) and
                e is not None and e <= float(target), err)


def test_target_cases(decosim, src):
    model = os.path.join(src, "examples", "aircraft.deco")
    rc, out, err = run(decosim, "run", model, "--target", "1e-17", "--quiet", "--json", "-")
    d = json.loads(out) if out.strip() else {}
    check("--target 1e-17 exits 1", rc == 1, err)
    check("--target 1e-17: target_met false", d.get("target_met") is False, out[:200])
    check("--target 1e-17 says it missed", "missed its target" in err, err)
    rc, out, err = run(decosim, "run", model, "--target", "1e-4", "--method", "auto")
    check("--method auto --target 1e-4 exits 0", rc == 0, err)
    check("auto reports what it chose", "method auto" in out and "target     0.0001: met" in out,
          out)
    rc, out, err = run(decosim, "run", model, "--target", "1e-4", "--method", "heun", "--json",
                       "-", "--quiet")
    d = json.loads(out) if rc == 0 else {}
    check("heun --target 1e-4 keeps heun", rc == 0 and d["method"] == "heun", err)
    if rc == 0:
        m = round(d["dt_out"] / d["h"])
        check("the chosen step is dt_out/m", abs(d["dt_out"] / m - d["h"]) <= 1e-15 * d["h"])
        e2 = run_error(decosim, model, "heun", d["dt_out"] / (m - 1)) if m > 1 else 1
        check("the next larger step dt_out/(m-1) misses 1e-4", e2 > 1e-4, str(e2))
    rc, out, err = run(decosim, "run", model, "--method", "auto")
    check("--method auto without a target refused", rc == 2 and "target" in err, err)
    rc, out, err = run(decosim, "run", model, "--target", "1e-4", "--reference", "none")
    check("--target with --reference none refused", rc == 2 and "exact reference" in err, err)
    rc, out, err = run(decosim, "run", model, "--target", "1e-4", "--method", "exact")
    check("--target with method exact refused", rc == 2 and "exact" in err, err)
    rc, out, err = run(decosim, "run", model, "--target", "-1")
    check("--target -1 refused", rc == 2, err)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    test_study_aircraft(a.decosim, a.source)
    test_study_options(a.decosim, a.source)
    test_target_examples(a.decosim, a.source)
    test_target_cases(a.decosim, a.source)
    finish()


if __name__ == "__main__":
    main()
