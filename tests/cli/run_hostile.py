#!/usr/bin/env python3
"""Hostile inputs that fail at run time, or through the output paths, rather
than in the model file (those are tests/errors): each once broke decosim.

  * Values that overflow at run time stop the run with exit 1 and a message
    naming what overflowed, never a CSV of blank cells and exit 0: a gain of
    1e308 on a step of 1e308 (a block without states, so no state ever
    overflows), and an unstable model run to t_end = 1e6, whose exact
    reference used to fail first as a usage error (exit 2).
  * -o naming a directory, or a name ending in '/', is refused before the run
    (exit 2), instead of failing at the final rename after the whole run (or
    writing DIR/.partial inside the directory).
  * -o naming a device or a symbolic link writes through it: -o /dev/stdout
    prints the CSV and leaves /dev/stdout a link, -o /dev/full fails with
    exit 1 and leaves /dev/full a device (run as root, both used to be
    replaced by regular files through the FILE.partial rename).

Usage: run_hostile.py --decosim PATH --source SRCDIR
"""

import argparse
import os
import stat
import subprocess
import sys
import tempfile

FAILURES = []
LAG = "input u = step(1)\nblock g = tf(1 / (s + 1), in = u)\nsimulate t_end = 1\n"


def check(name, cond, detail=""):
    print(("ok   " if cond else "FAIL ") + name + ("" if cond or not detail else ": " + detail))
    if not cond:
        FAILURES.append(name)


def run(exe, d, *args):
    p = subprocess.run([exe] + list(args), cwd=d, capture_output=True, text=True, timeout=60)
    return p.returncode, p.stdout, p.stderr


def write(d, name, text):
    with open(os.path.join(d, name), "w") as f:
        f.write(text)
    return name


def left(d):
    return sorted(f for f in os.listdir(d) if f.startswith("OUT"))


def test_gain_overflow(exe, d):
    m = write(d, "gain.deco", "input u = step(1e308)\nblock g = gain(1e308, in = u)\n"
              "simulate t_end = 1\n")
    rc, out, err = run(exe, d, "run", m, "-o", "OUT.csv", "--json", "OUT.json")
    check("gain overflow exits 1", rc == 1, "rc=%d %s" % (rc, err))
    check("gain overflow names the output and the time",
          err.startswith("decosim: error: output g is not finite at t = 0"), err)
    check("gain overflow leaves only the named partial CSV",
          left(d) == ["OUT.csv.partial"] and "OUT.csv.partial" in err, "%s %s" % (left(d), err))
    os.remove(os.path.join(d, "OUT.csv.partial"))


def test_unstable_long(exe, d):
    m = write(d, "unstable.deco", "input u = step(1)\nblock p = tf(1 / (s - 1), in = u)\n"
              "simulate t_end = 1e6\n")
    for method in ("rk4", "dopri5", "exact"):
        rc, out, err = run(exe, d, "run", m, "--method", method, "-o", "OUT.csv")
        check("unstable to 1e6 with %s exits 1" % method, rc == 1, "rc=%d %s" % (rc, err))
        check("unstable to 1e6 with %s names the block" % method,
              "state of block p is not finite at t = " in err, err)
        if method == "rk4":
            check("unstable with rk4 blames the model, not a step limit",
                  "the model itself is unstable" in err and "no step limit" not in err, err)
        for f in left(d):
            os.remove(os.path.join(d, f))


def test_directory_output(exe, d):
    m = write(d, "lag.deco", LAG)
    os.mkdir(os.path.join(d, "OUTDIR"))
    for flag in ("-o", "--json"):
        for target in ("OUTDIR", "OUTDIR/"):
            rc, out, err = run(exe, d, "run", m, flag, target)
            check("%s %s exits 2 before the run" % (flag, target),
                  rc == 2 and err == "decosim: cannot create '%s': Is a directory\n" % target,
                  "rc=%d %r" % (rc, err))
            check("%s %s leaves nothing" % (flag, target),
                  left(d) == ["OUTDIR"] and os.listdir(os.path.join(d, "OUTDIR")) == [],
                  str(left(d)))


def is_char_device(path):
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


def test_devices(exe, d):
    m = write(d, "lag.deco", LAG)
    if os.path.islink("/dev/stdout"):
        rc, out, err = run(exe, d, "run", m, "--quiet", "-o", "/dev/stdout")
        check("-o /dev/stdout exits 0 and prints the CSV",
              rc == 0 and out.startswith("t [s],g\n0,0\n"), "rc=%d %r" % (rc, err))
        check("-o /dev/stdout leaves the link", os.path.islink("/dev/stdout")
              and not os.path.exists("/dev/stdout.partial"))
    if is_char_device("/dev/full"):
        rc, out, err = run(exe, d, "run", m, "--quiet", "-o", "/dev/full")
        check("-o /dev/full exits 1 naming the failed write",
              rc == 1 and "cannot write '/dev/full': No space left on device" in err,
              "rc=%d %r" % (rc, err))
        check("-o /dev/full leaves the device", is_char_device("/dev/full")
              and not os.path.exists("/dev/full.partial"))
        rc, out, err = run(exe, d, "run", m, "--quiet", "--json", "/dev/full")
        check("--json /dev/full exits 1 naming the failed write",
              rc == 1 and "cannot write '/dev/full': No space left on device" in err,
              "rc=%d %r" % (rc, err))
        check("--json /dev/full leaves the device", is_char_device("/dev/full")
              and not os.path.exists("/dev/full.partial"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    exe = os.path.abspath(a.decosim)
    for test in (test_gain_overflow, test_unstable_long, test_directory_output, test_devices):
        with tempfile.TemporaryDirectory(prefix="deco_hostile_") as d:
            test(exe, d)
    print("%d failure(s)" % len(FAILURES))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
