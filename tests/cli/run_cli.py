#!/usr/bin/env python3
"""Tests of the decosim command line: help and version, usage errors and
their exit status, strict number parsing, options of later issues refused by
name, and runs of a first-order lag 1/(s+1) driven by a unit step, whose
output 1 - exp(-t) is the closed form the CSV and the JSON are checked
against (never decosim's own output).  Also: RFC 4180 quoting of header
cells, --json - alone on stdout, --quiet, an uncreatable output path found
before the run, a write failing mid-run (exit 1), and SIGINT leaving
a temporary FILE.XXXXXX.partial, ended by SIGINT.

Usage: run_cli.py --decosim PATH --source SRCDIR
"""
import argparse
import csv
import json
import math
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time

from clitest import Runner, check, finish, partials


LAG = """# First-order lag driven by a unit step: y(t) = 1 - exp(-t).
input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
simulate t_end = 5, h = 1e-3, dt_out = 0.01, method = rk4
"""

# Two outputs: one with a plain unit, one whose unit needs RFC 4180 quoting.
QUOTED = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output speed = lag [m/s]
output odd = lag [m, "s"]
output bare = lag
simulate t_end = 1, dt_out = 0.5
"""

# Long enough that a SIGINT arrives while it runs (it would take minutes).
LONG = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
simulate t_end = 100000, h = 1e-4, dt_out = 1, reference = none
"""

BAD = """input u = step(1)
block lag = tf(1 / (s + 1), in = nosuch)
output y = lag
simulate t_end = 1
"""

RUN_FIELDS = ["model", "set", "method", "h", "t_end", "dt_out", "precision", "backend", "workers",
              "coupling", "coupling_step", "coupling_radius", "coupling_radius_method",
              "coupling_error_note", "reference", "delays", "outputs", "steps", "rejected",
              "wall_s", "comm_share", "realtime", "sink"]
OUTPUT_FIELDS = ["name", "unit", "final", "exact_final", "max_abs_error", "max_rel_error",
                 "roundoff_error", "roundoff_share", "coupling_error"]



def is_usage_error(rc, out, err):
    return rc == 2 and err.startswith("decosim: ") and "Try 'decosim --help'." in err


def test_help_version(r):
    rc, out, err = r.run("--help")
    check("--help exits 0", rc == 0, err)
    check("--help names the run command and its form", "run MODEL" in out, out)
    check("--help lists plot", re.search(r"^\s+plot RUN.csv -o FILE", out, re.M), out)
    rc, out, err = r.run("-h")
    check("-h exits 0", rc == 0 and "run MODEL" in out)
    rc, out, err = r.run("run", "--help")
    check("run --help exits 0 and lists options",
          rc == 0 and "--step" in out and "--t-end" in out and "--json" in out, out)
    check("run --help lists the methods", "rk4" in out and "backward-euler" in out, out)
    rc, out, err = r.run("--version")
    check("--version exits 0 with a version", rc == 0 and
          re.fullmatch(r"decosim \d+\.\d+\.\d+\n", out) is not None, repr(out))


def test_usage_errors(r, lag):
    cases = [
        ("no command", []),
        ("unknown command", ["frobnicate"]),
        ("unknown option", ["run", lag, "--frobnicate"]),
        ("unknown global option", ["--frobnicate"]),
        ("run without MODEL", ["run"]),
        ("two models", ["run", lag, lag]),
        ("--step 0", ["run", lag, "--step", "0"]),
        ("--step -1", ["run", lag, "--step", "-1"]),
        ("--step abc", ["run", lag, "--step", "abc"]),
        ("--step=abc", ["run", lag, "--step=abc"]),
        ("--step 1e-3x", ["run", lag, "--step", "1e-3x"]),
        ("--step ' 1'", ["run", lag, "--step", " 1"]),
        ("--step ''", ["run", lag, "--step", ""]),
        ("--step inf", ["run", lag, "--step", "inf"]),
        ("--step nan", ["run", lag, "--step", "nan"]),
        ("--step 1e999", ["run", lag, "--step", "1e999"]),
        ("--step without value", ["run", lag, "--step"]),
        ("--t-end 0", ["run", lag, "--t-end", "0"]),
        ("--dt-out -0.5", ["run", lag, "--dt-out", "-0.5"]),
        ("--rtol abc", ["run", lag, "--rtol", "abc"]),
        ("--quiet=1", ["run", lag, "--quiet=1"]),
        ("--reference bogus", ["run", lag, "--reference", "bogus"]),
        ("--method rk7", ["run", lag, "--method", "rk7"]),
    ]
    for name, args in cases:
        rc, out, err = r.run(*args)
        check("usage error: " + name, is_usage_error(rc, out, err) and out == "",
              "rc=%d stdout=%r stderr=%r" % (rc, out, err))
    rc, out, err = r.run("run", lag, "--step", "abc")
    check("--step abc names the option and the value", "--step" in err and "'abc'" in err, err)


def test_later_features(r, lag):
    rc, out, err = r.run("plot", "--help")
    check("plot is available", rc == 0 and "Usage: decosim plot RUN.csv" in out, err)
    # compare is there now (tests/cli/run_compare.py runs it).
    rc, out, err = r.run("compare", "--help")
    check("compare is available", rc == 0 and "Usage: decosim compare MODEL" in out, err)
    later = [["--workers", "4"]]
    for args in later:
        rc, out, err = r.run("run", lag, *args)
        check("later option refused: " + " ".join(args),
              is_usage_error(rc, out, err) and "not available yet" in err, err)
    rc, out, err = r.run("run", lag, "--backend", "bogus")
    check("--backend bogus is unknown", is_usage_error(rc, out, err) and "unknown" in err, err)
    rc, out, err = r.run("run", lag, "--quiet", "--precision", "double", "--backend=serial",
                         "--coupling", "stage")
    check("defaults of later options are accepted", rc == 0 and out == "", err)
    rc, out, err = r.run("run", lag, "--quiet", "--coupling", "jacobi", "--coupling-step", "0.1")
    check("--coupling jacobi and --coupling-step run", rc == 0 and out == "", err)


def test_missing_file(r):
    rc, out, err = r.run("run", "x.deco")
    check("missing model file", rc == 2 and
          err == "decosim: cannot open 'x.deco': No such file or directory\n", repr(err))


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows


def test_lag_csv(r, lag):
    rc, out, err = r.run("run", lag, "-o", "out.csv")
    check("lag run exits 0", rc == 0, err)
    check("no temporary left", partials(r.dir) == [], str(partials(r.dir)))
    if not os.path.exists(r.path("out.csv")):
        check("out.csv written", False)
        return
    with open(r.path("out.csv"), newline="") as f:
        text = f.read()
    check("header text exact", text.startswith("t [s],y\n"), repr(text[:40]))
    rows = read_csv(r.path("out.csv"))[1:]
    check("501 samples", len(rows) == 501, str(len(rows)))
    check("first line t = 0", float(rows[0][0]) == 0.0, rows[0][0])
    check("last line t = 5", float(rows[-1][0]) == 5.0, rows[-1][0])
    worst = max(abs(float(y) - (1.0 - math.exp(-float(t)))) for t, y in rows)
    check("values match 1 - exp(-t) to 1e-9", worst <= 1e-9, "max error %.3g" % worst)
    times = [float(t) for t, _ in rows]
    grid = max(abs(t - 0.01 * k) for k, t in enumerate(times))
    check("times on the grid k * dt_out", grid <= 1e-12, "%.3g" % grid)
    check("summary on stdout", "lag.deco" in out and "rk4" in out and re.search(r"^y\s", out, re.M)
          is not None, out)
    check("nothing on stderr", err == "", err)

    # --opt=VALUE and --opt VALUE, and flags override the model file.
    rc, out, err = r.run("run", lag, "--t-end=2", "--dt-out", "0.5", "--output=o2.csv", "--quiet")
    rows = read_csv(r.path("o2.csv"))[1:] if rc == 0 else []
    check("--t-end/--dt-out override the model", rc == 0 and
          [float(x[0]) for x in rows] == [0.0, 0.5, 1.0, 1.5, 2.0], err + str(rows))


def test_quoting(r):
    model = r.write("quoted.deco", QUOTED)
    rc, out, err = r.run("run", model, "-o", "q.csv", "--quiet")
    check("quoted run exits 0", rc == 0, err)
    if rc != 0:
        return
    with open(r.path("q.csv"), newline="") as f:
        first = f.readline()
    check("header cell with a unit and one needing quotes",
          first == 't [s],speed [m/s],"odd [m, ""s""]",bare\n', repr(first))
    rows = read_csv(r.path("q.csv"))
    check("the quoted header parses as four cells",
          rows[0] == ["t [s]", "speed [m/s]", 'odd [m, "s"]', "bare"], str(rows[0]))


def test_json(r, lag):
    rc, out, err = r.run("run", lag, "--json", "-")
    check("--json - exits 0", rc == 0, err)
    try:
        doc = json.loads(out)
    except ValueError as e:
        check("--json - gives valid JSON on stdout alone", False, "%s: %r" % (e, out[:200]))
        return
    check("--json - gives valid JSON on stdout alone", isinstance(doc, dict))
    check("the summary goes to stderr", "rk4" in err and "lag.deco" in err, err)
    check("JSON run fields in order", list(doc.keys()) == RUN_FIELDS, str(list(doc.keys())))
    check("model, method, numbers", doc.get("model") == "lag.deco" and doc.get("method") == "rk4"
          and doc.get("h") == 1e-3 and doc.get("t_end") == 5 and doc.get("dt_out") == 0.01, str(doc))
    check("precision, backend, coupling, reference", doc.get("precision") == "double" and
          doc.get("backend") == "serial" and doc.get("workers") == 1 and
          doc.get("coupling") == "stage" and doc.get("reference") == "exact", str(doc))
    check("steps and rejected", doc.get("steps") == 5000 and doc.get("rejected") == 0, str(doc))
    check("wall_s is a number", isinstance(doc.get("wall_s"), (int, float)))
    outs = doc.get("outputs") or [{}]
    o = outs[0]
    check("one output with its fields", len(outs) == 1 and list(o.keys()) == OUTPUT_FIELDS, str(outs))
    exact = 1.0 - math.exp(-5.0)
    check("final matches 1 - exp(-5)", abs(o.get("final", 0) - exact) <= 1e-9, str(o))
    check("exact_final matches 1 - exp(-5)", abs(o.get("exact_final", 0) - exact) <= 1e-12, str(o))
    check("errors are small and non-negative", 0 <= o.get("max_abs_error", -1) <= 1e-9 and
          0 <= o.get("max_rel_error", -1) <= 1e-9, str(o))
    check("unit-less output has unit ''", o.get("unit") == "", str(o))

    rc, out, err = r.run("run", lag, "--reference", "none", "--json", "-", "--quiet")
    doc = json.loads(out) if rc == 0 else {}
    o = (doc.get("outputs") or [{}])[0]
    check("--reference none gives null errors", rc == 0 and doc.get("reference") == "none" and
          o.get("exact_final", 0) is None and o.get("max_abs_error", 0) is None and
          o.get("max_rel_error", 0) is None, str(doc))
    check("--quiet with --json -: JSON alone, nothing else", rc == 0 and err == "", err)

    rc, out, err = r.run("run", lag, "--json", "run.json", "--quiet")
    ok = rc == 0 and os.path.exists(r.path("run.json"))
    check("--json FILE written, no .partial", ok and partials(r.dir) == [])
    if ok:
        with open(r.path("run.json")) as f:
            text = f.read()
        check("--json FILE is the run object", list(json.loads(text).keys()) == RUN_FIELDS)
        check("17 significant digits", '"h": 0.001' in text and
              re.search(r'"final": 0\.99326205300091\d\d', text) is not None, text[:400])


def test_quiet_and_adjusted(r, lag):
    rc, out, err = r.run("run", lag, "--quiet")
    check("--quiet prints nothing on stdout", rc == 0 and out == "" and err == "", out + err)
    rc, out, err = r.run("run", lag, "--step", "0.003")
    check("adjusted step is reported", rc == 0 and
          "h adjusted from 0.003 so that dt_out is a multiple" in out, out)


def test_uncreatable(r, lag):
    t0 = time.time()
    rc, out, err = r.run("run", lag, "-o", "/nonexistent/x.csv", "--json", "j.json")
    check("uncreatable -o exits 2", rc == 2, err)
    check("uncreatable -o names the path",
          "cannot create '/nonexistent/x.csv': No such file or directory" in err, err)
    check("uncreatable -o fails before running: no summary, no JSON", out == "" and
          not os.path.exists(r.path("j.json")) and partials(r.dir) == [])
    check("uncreatable -o fails fast", time.time() - t0 < 10)
    rc, out, err = r.run("run", lag, "--json", "/nonexistent/x.json", "-o", "c.csv")
    check("uncreatable --json exits 2 and leaves no CSV", rc == 2 and
          not os.path.exists(r.path("c.csv")) and partials(r.dir) == [], err)


def test_model_error(r):
    model = r.write("bad.deco", BAD)
    rc, out, err = r.run("run", model, "-o", "bad.csv")
    lines = err.splitlines()
    check("model error exits 2", rc == 2, err)
    check("model error: file:line:col: error:, the line, a caret",
          len(lines) >= 3 and re.match(r"bad\.deco:2:\d+: error: ", lines[0]) is not None and
          lines[1] == "block lag = tf(1 / (s + 1), in = nosuch)" and
          lines[2].strip() == "^", err)
    check("model error leaves no CSV", not os.path.exists(r.path("bad.csv")) and
          partials(r.dir) == [])


def test_write_failure(r, lag):
    """A file size limit makes the CSV write fail part way, as a full disk would."""
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, resource.RLIM_INFINITY))
    p = subprocess.run([r.exe, "run", lag, "--dt-out", "0.001", "-o", "w.csv"], cwd=r.dir,
                       capture_output=True, text=True, timeout=60, preexec_fn=limit)
    check("a write failing mid-run exits 1", p.returncode == 1, "rc=%d %s" % (p.returncode, p.stderr))
    left = partials(r.dir, "w.csv")
    check("a failed write leaves one temporary, not FILE",
          len(left) == 1 and not os.path.exists(r.path("w.csv")), str(left))
    check("the write error names the temporary",
          left and "cannot write '%s': File too large" % left[0] in p.stderr and
          "partial output left in %s" % left[0] in p.stderr, p.stderr)
    if left:
        with open(r.path(left[0]), "rb") as f:
            data = f.read()
        check("the temporary holds whole lines only", data.endswith(b"\n") and
              all(line.count(b",") == 1 for line in data.splitlines()), data[-80:])
        os.remove(r.path(left[0]))
    check("a failed run prints no summary", p.stdout == "", p.stdout)


def test_sigint(r):
    model = r.write("long.deco", LONG)
    p = subprocess.Popen([r.exe, "run", model, "-o", "long.csv"], cwd=r.dir,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
    check("SIGINT ends decosim by SIGINT (130 in a shell)", p.returncode == -signal.SIGINT,
          "rc=%s %s" % (p.returncode, err))
    left = partials(r.dir, "long.csv")
    check("SIGINT names the partial file",
          left and "decosim: partial output left in %s" % left[0] in err and
          "decosim: stopped by SIGINT during " in err, err)
    check("SIGINT leaves one temporary, not FILE", len(left) == 1 and
          not os.path.exists(r.path("long.csv")), str(left))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    exe = os.path.abspath(a.decosim)
    with tempfile.TemporaryDirectory(prefix="deco_cli_") as d:
        r = Runner(exe, d, timeout=60)
        lag = r.write("lag.deco", LAG)
        test_help_version(r)
        test_usage_errors(r, lag)
        test_later_features(r, lag)
        test_missing_file(r)
        test_lag_csv(r, lag)
        test_quoting(r)
        test_json(r, lag)
        test_quiet_and_adjusted(r, lag)
        test_uncreatable(r, lag)
        test_model_error(r)
        test_write_failure(r, lag)
        test_sigint(r)
    finish()


if __name__ == "__main__":
    main()
