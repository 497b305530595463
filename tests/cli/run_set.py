#!/usr/bin/env python3
"""--set NAME=VALUE: a `let` constant replaced, for parameter sweeps.

- A sweep of tau over 0.25 .. 4 in `tf(1/(tau s + 1))`, method exact: each
  run's final value equals the closed form 1 - exp(-t_end / tau) to 1e-12
  relative, and the JSON's `set` is {"tau": value}.
- The PID loop with --set Kp=3 --set Ki=0.5 writes the same CSV, byte for
  byte, as the model with those lets edited in its text (an independent
  path: the parser reads the literals); a let that depends on a set one
  (C = Kp + Ki/s + ...) follows it.
- run, check and study take it; each names the overrides in its summary
  (`set        Kp = 3, Ki = 0.5`) and its JSON; compare passes them to every
  backend's run and its JSON lists them.
- Refused with exit 2: a name that is no let of the model, a let in s, a
  value that is not a strict number (hex, inf, text), NAME without =VALUE,
  the same name twice.

Usage: run_set.py --decosim PATH --source SRCDIR
"""

import json
import math
import os
import subprocess
import tempfile

from clitest import arguments, check, finish
from run_backends import mpi_env

LAG = """let tau = 2
input u = step(1)
block G = tf(1/(tau s + 1), in = u)
output y = G
simulate t_end = 3, dt_out = 0.01, method = exact
"""

PID = """let Kp = {kp}
let Ki = {ki}
let Kd = 0.5
let Tf = 0.05
let C = Kp + Ki/s + Kd s/(Tf s + 1)
input r = step(1)
block e     = sum(r - plant)
block Ctl   = tf(C, in = e)
block plant = tf(1.5/(4 s + 1), in = Ctl)
output y = plant
output e = e
simulate t_end = 20, h = 1e-3, dt_out = 0.01
"""


SRC = None  # the source directory, for mpi_env (compare starts mpirun)


def run(exe, args, cwd):
    env = mpi_env(SRC) if args and args[0] == "compare" else None
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300,
                       env=env)
    return p.returncode, p.stdout, p.stderr


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path


def test_sweep(exe, work):
    lag = write(os.path.join(work, "lag.deco"), LAG)
    for tau in (0.25, 0.5, 1.0, 2.0, 4.0):
        rc, out, err = run(exe, ["run", lag, "--set", "tau=%r" % tau, "--json", "-", "--quiet"],
                           work)
        check("tau = %g runs" % tau, rc == 0, err)
        if rc != 0:
            continue
        d = json.loads(out)
        want = 1 - math.exp(-3 / tau)
        got = d["outputs"][0]["final"]
        check("tau = %g: final %.17g against 1 - exp(-3/tau) = %.17g" % (tau, got, want),
              abs(got - want) <= 1e-12 * abs(want))
        check("tau = %g: JSON set" % tau, d.get("set") == {"tau": tau}, str(d.get("set")))


def test_pid(exe, work):
    base = write(os.path.join(work, "pid.deco"), PID.format(kp="2", ki="1"))
    edited = write(os.path.join(work, "pid_edited.deco"), PID.format(kp="3", ki="0.5"))
    a, b = os.path.join(work, "a.csv"), os.path.join(work, "b.csv")
    rc, out, err = run(exe, ["run", base, "--set", "Kp=3", "--set=Ki=0.5", "-o", a], work)
    check("run --set runs", rc == 0, err)
    check("the summary names the overrides", "set        Kp = 3, Ki = 0.5" in out, out[:300])
    rc2, _, err2 = run(exe, ["run", edited, "-o", b, "--quiet"], work)
    check("the edited model runs", rc2 == 0, err2)
    if rc == 0 and rc2 == 0:
        check("--set writes the edited model's CSV byte for byte",
              open(a, "rb").read() == open(b, "rb").read())
    rc, out, err = run(exe, ["check", base, "--set", "Kp=3", "--json", "-", "--quiet"], work)
    d = json.loads(out) if rc == 0 else {}
    check("check --set: JSON set", rc == 0 and d.get("set") == {"Kp": 3.0}, err + str(d)[:200])
    rc, out, err = run(exe, ["check", base, "--set", "Kp=3"], work)
    check("check --set: the summary names it", rc == 0 and "set        Kp = 3" in out, out[:300])
    rc, out, err = run(exe, ["study", base, "--set", "Kp=3", "--methods", "rk4", "--precision",
                             "double", "--json", "-", "--quiet"], work)
    d = json.loads(out) if rc == 0 else {}
    check("study --set: JSON set", rc == 0 and d.get("set") == {"Kp": 3.0}, err[-300:])
    rc, out, err = run(exe, ["compare", base, "--set", "Kp=3", "--set", "Ki=0.5", "--t-end", "2",
                             "--precision", "double", "--json", "-", "--quiet"], work)
    d = json.loads(out) if rc == 0 else {}
    check("compare --set: JSON set", rc == 0 and d.get("set") == {"Kp": 3.0, "Ki": 0.5},
          err[-300:] + str(d)[:200])
    rc, out, err = run(exe, ["compare", edited, "--t-end", "2", "--precision", "double",
                             "--json", "-", "--quiet"], work)
    e = json.loads(out) if rc == 0 else {}
    finals = lambda doc: [r["outputs"] for r in doc.get("runs", [])][:1]
    check("compare --set runs what the edited model runs", d and e and finals(d) == finals(e),
          "%s\n%s" % (str(finals(d))[:300], str(finals(e))[:300]))


def test_refused(exe, work):
    base = write(os.path.join(work, "pid2.deco"), PID.format(kp="2", ki="1"))
    cases = [(["--set", "Kq=1"], "the model has no let 'Kq'"),
             (["--set", "C=1"], "is a let in s"),
             (["--set", "Kp=0x10"], "--set"),
             (["--set", "Kp=inf"], "--set"),
             (["--set", "Kp=abc"], "--set needs a number"),
             (["--set", "Kp"], "NAME=VALUE"),
             (["--set", "=3"], "NAME=VALUE"),
             (["--set", "Kp=1", "--set", "Kp=2"], "given twice")]
    for args, text in cases:
        for cmd in ("run", "check"):
            rc, out, err = run(exe, [cmd, base] + args, work)
            check("%s %s: exit 2, '%s'" % (cmd, " ".join(args), text),
                  rc == 2 and text in err, "%d %s" % (rc, err))


def main():
    global SRC
    exe, src = arguments(__doc__)
    SRC = src
    with tempfile.TemporaryDirectory() as work:
        test_sweep(exe, work)
        test_pid(exe, work)
        test_refused(exe, work)
    finish()


if __name__ == "__main__":
    main()
