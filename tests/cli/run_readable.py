#!/usr/bin/env python3
"""Output a person reads.

- The aircraft's CSV (dt_out 0.01): every time stamp is the decimal k x 0.01
  (Python's Decimal, an independent computation), so at most 2 decimals where
  the double k * 0.01 prints 0.030000000000000002; the last is t_end = 25.
- Every value is the shortest decimal that reads back as the same double:
  it reads back, and has as many significant digits as Python's repr of
  that double (repr is the shortest round trip, David Gay's algorithm, an
  independent implementation), never more.
- A dt_out with more digits (0.0125) and one a ratio within 1e-9 of an
  integer (t_end 1, dt_out 1/3 written as 0.3333333333333333) give the
  decimal grid too.
- Every real in the JSON documents (run, check, study, compare) is written
  the same way (jansson's %.17g text rewritten), and an integral real keeps
  its ".0" so that it stays a real.
- The live view's events carry the CSV's time stamps (tested in
  run_live.py); the values read back the same.
- The summary table is aligned by display width: units "°C/s" (5 bytes, 4
  columns) and a wide "温度" (6 bytes, 4 columns) leave every row as wide as
  the header.
- The summary ends with the files written (the CSV with its samples, the
  figure, the JSON; "standard output" for -); --quiet omits it.
- `study --help` names every method the study skips by default (exact,
  taylor, chebyshev) and why.
- check's JSON names the model and its number of states (16 for the
  aircraft).

Usage: run_readable.py --decosim PATH --source SRCDIR
"""

import json
import os
import re
import subprocess
import tempfile
import unicodedata
from decimal import Decimal

from clitest import arguments, check, finish
from run_backends import mpi_env


SRC = None  # the source directory, for mpi_env (compare starts mpirun)


def run(exe, args, cwd):
    env = mpi_env(SRC) if args and args[0] == "compare" else None
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300,
                       env=env)
    return p.returncode, p.stdout, p.stderr


def sig_digits(s):
    """Significant digits of a decimal string (sign, point, exponent aside)."""
    mant = s.lower().split("e")[0].lstrip("-").replace(".", "")
    mant = mant.lstrip("0")
    if "." not in s and "e" not in s.lower():
        mant = mant.rstrip("0")
    return len(mant) or 1


def decimal_text(d):
    t = format(d.normalize(), "f")
    return t


def width(s):
    w = 0
    for ch in s:
        if unicodedata.combining(ch):
            continue
        w += 2 if unicodedata.east_asian_width(ch) in ("W", "F") else 1
    return w


def read_csv(path):
    with open(path) as f:
        lines = f.read().splitlines()
    return lines[0], [ln.split(",") for ln in lines[1:]]


def test_csv(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    out = os.path.join(work, "a.csv")
    rc, _, err = run(exe, ["run", aircraft, "-o", out, "--quiet"], work)
    check("the aircraft runs", rc == 0, err)
    if rc != 0:
        return
    _, rows = read_csv(out)
    check("2501 rows", len(rows) == 2501, str(len(rows)))
    bad = [(k, r[0]) for k, r in enumerate(rows[:-1])
           if r[0] != decimal_text(Decimal(k) * Decimal("0.01"))]
    check("every time stamp is the decimal k x 0.01 (%d differ: %s)" % (len(bad), bad[:3]),
          not bad)
    check("the last time stamp is t_end", rows[-1][0] == "25", rows[-1][0])
    over = [r[0] for r in rows if "." in r[0] and len(r[0].split(".")[1]) > 4]
    check("no time stamp has more than 4 decimals (%s)" % over[:3], not over)
    check("0.03 is written 0.03", rows[3][0] == "0.03", rows[3][0])
    longer = []
    for r in rows:
        for cell in r[1:]:
            v = float(cell)
            if sig_digits(cell) != sig_digits(repr(v)) or float(repr(v)) != v:
                longer.append((cell, repr(v)))
    check("every value has the shortest round trip's digits (%d do not: %s)"
          % (len(longer), longer[:3]), not longer)
    for dt, t_end, want in (("0.0125", "1", Decimal("0.0125")),
                            ("0.3333333333333333", "1", Decimal("0.3333333333333333"))):
        path = os.path.join(work, "g.csv")
        rc, _, err = run(exe, ["run", aircraft, "--t-end", t_end, "--dt-out", dt, "-o", path,
                               "--quiet"], work)
        check("dt_out %s runs" % dt, rc == 0, err)
        if rc != 0:
            continue
        _, rows = read_csv(path)
        got = [r[0] for r in rows]
        exp = [decimal_text(Decimal(k) * want) for k in range(len(rows) - 1)] + [t_end]
        check("dt_out %s: the time stamps are the decimal grid (%s)" % (dt, got[:4]), got == exp,
              "%s\n%s" % (got, exp))


MODEL = """input u = step(1)
block T = tf(1/(30 s + 1), in = u)
block K = tf(2/(s + 1), in = u)
block W = tf(3/(s + 2), in = u)
output temp = T [°C]
output rate = K [°C/s]
output wide = W [温度]
simulate t_end = 10, dt_out = 0.1
"""


def test_summary(exe, src, work):
    model = os.path.join(work, "units.deco")
    with open(model, "w", encoding="utf-8") as f:
        f.write(MODEL)
    csv, js, fig = (os.path.join(work, n) for n in ("u.csv", "u.json", "u.png"))
    rc, out, err = run(exe, ["run", model, "-o", csv, "--json", js, "--plot", fig], work)
    check("the model with UTF-8 units runs", rc == 0, err)
    if rc != 0:
        return
    lines = out.splitlines()
    head = [i for i, ln in enumerate(lines) if ln.startswith("output ")]
    check("the table is there", len(head) == 1, out)
    if len(head) != 1:
        return
    table = lines[head[0]:head[0] + 4]
    widths = [width(ln) for ln in table]
    check("every row is as wide as the header, by display width (%s)" % widths,
          len(set(widths)) == 1, "\n".join(table))
    check("the units are there", "°C/s" in out and "温度" in out, out)
    want = "written    %s (CSV, 101 samples), %s (figure), %s (JSON)" % (csv, fig, js)
    check("the summary names the files written", want in out, out[-400:])
    rc, out, err = run(exe, ["run", model, "-o", csv, "--quiet"], work)
    check("--quiet: no written line", rc == 0 and "written" not in out + err, out + err)
    rc, out, err = run(exe, ["run", model, "--json", "-"], work)
    check("JSON on stdout: the summary (on stderr) says standard output",
          rc == 0 and "written    standard output (JSON)" in err, err[-300:])


def json_reals(text):
    """The reals of a JSON text as written (Python's parser hands them over)."""
    seen = []

    def grab(s):
        seen.append(s)
        return float(s)

    json.loads(text, parse_float=grab)
    return seen


def test_json(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    docs = {}
    for cmd, extra in (("run", []), ("check", []),
                       ("study", ["--methods", "rk4", "--precision", "double"]),
                       ("compare", ["--t-end", "2", "--precision", "double"])):
        rc, out, err = run(exe, [cmd, aircraft, "--json", "-", "--quiet"] + extra, work)
        check("%s --json - runs" % cmd, rc == 0, err[-300:])
        if rc == 0:
            docs[cmd] = out
    for cmd, text in docs.items():
        reals = json_reals(text)
        longer = [r for r in reals if sig_digits(r) != sig_digits(repr(float(r)))]
        check("%s: %d reals, each the shortest round trip (%d are not: %s)"
              % (cmd, len(reals), len(longer), longer[:3]), reals and not longer)
        check("%s: integral reals keep their point" % cmd,
              all(("." in r or "e" in r.lower()) for r in reals))
    if "run" in docs:
        d = json.loads(docs["run"])
        check("run: t_end is the real 25.0", isinstance(d["t_end"], float) and d["t_end"] == 25.0)


def test_help_and_check(exe, src, work):
    rc, out, _ = run(exe, ["study", "--help"], work)
    m = re.search(r"skipped:\n((?: {25}\S+ +.*\n)+)", out)
    names = re.findall(r"^ {25}(\S+) ", m.group(1), re.M) if m else []
    check("study --help names every skipped method (%s)" % names,
          rc == 0 and names == ["exact", "taylor", "chebyshev"], out)
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    rc, out, err = run(exe, ["check", aircraft, "--json", "-", "--quiet"], work)
    doc = json.loads(out) if rc == 0 else {}
    check("check's JSON names the model and its 16 states",
          doc.get("model") == aircraft and doc.get("states") == 16, str(list(doc)[:4]))


def main():
    global SRC
    exe, src = arguments(__doc__)
    SRC = src
    with tempfile.TemporaryDirectory() as work:
        test_csv(exe, src, work)
        test_summary(exe, src, work)
        test_help_and_check(exe, src, work)
        test_json(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
