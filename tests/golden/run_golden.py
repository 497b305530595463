#!/usr/bin/python3
"""Golden runs of every example against its independent reference.

usage: run_golden.py --decosim PATH --source SRCDIR [--only NAME ...] [--keep DIR]

For each examples/NAME.deco with a tests/golden/NAME.ref (written by ref_NAME.py with
mpmath, never from decosim's output) this runs

    decosim run examples/NAME.deco --json - -o out.csv                (the file's method)
    decosim run examples/NAME.deco --json - -o out.csv --method exact

and checks the CSV at the reference times and the JSON summary (DESIGN section 4)
against the reference, with the tolerances of TOL below.  All errors are measured as
DESIGN's max_rel_error is: |y - y_ref| over the output's scale, the largest |y_exact|
on the output grid (the .ref's `scale` line), so outputs that start at or cross zero
are measured sensibly.  Exit status 0 when every check passes, 1 otherwise.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

# Tolerances, each a fraction of the output's scale (see the module comment).
#   exact:    the file's method against the exact solution, at the reference times and
#             at t_end.  It must cover the method's truncation error, which ref_NAME.py
#             measures with its own float64 step-by-step run over the whole output grid
#             (the `# ... max error over the output grid` line of the .ref), plus
#             round-off: about 3x that error, and never below 1e-12 (10^4 steps at
#             a few ulps each).
#   discrete: the file's method against ref_NAME.py's float64 run of the same method,
#             step size and breakpoint rule: the two differ by round-off alone (10^4
#             steps of a small system, a few 1e-14 of scale), so 1e-11 leaves a wide
#             margin while any difference in the scheme (a stage input taken at the
#             wrong side of a breakpoint, a wrong tableau entry, a misplaced step)
#             shows up at 1e-8 or more.
#   max_rel:  the largest max_rel_error decosim may report (its own comparison with its
#             exact reference over every sample): the same bound as `exact`.
#   exact_run: `--method exact` against the reference, and every run's exact_final:
#             decosim's exact solution is the matrix exponential of the augmented
#             system in double precision, good to a few hundred ulps of scale over a
#             run of 10^3 output steps; 1e-12 (the brief's requirement for the
#             aircraft) holds for every example.
#   final_rel: when set, the finals are also checked relative to |y(t_end)| itself.
TOL = {
    # rk4, h = 1e-3: measured 5.8e-11 of scale (the lightly damped 7.9 rad/s mode,
    # (h w)^5 / 120 per step over 25000 steps).  The project requires
    # max_rel_error <= 1e-10 and the values at t = 25 to 1e-12 relative, where the
    # oscillation has decayed (measured 2.3e-13 relative).
    "aircraft": dict(exact=1e-10, discrete=1e-11, max_rel=1e-10, exact_run=1e-12,
                     final_rel=1e-12),
    # rk4, h = 1e-3: measured 1.7e-10 of scale (a closed-loop pole near -24, the
    # derivative filter's: (h lambda)^5 / 120 a step over 20000 steps).
    "pid_error": dict(exact=5e-10, discrete=1e-11, max_rel=5e-10, exact_run=1e-12),
    # rk4, h = 1e-3: measured 1.1e-13 of scale (closed-loop poles of modulus 2).
    "feedback": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
    # rk4, h = 1e-3: measured 1.6e-13 of scale (eigenvalues of modulus 2.06).
    "mimo": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
    # rk4, h = 1e-3: measured 7.2e-10 of scale (the derivative filter's pole near -24
    # and the Pade factor's, of modulus up to 20 for T = 0.5 s).
    "loop_algebra": dict(exact=2.5e-9, discrete=1e-11, max_rel=2.5e-9, exact_run=1e-12),
    # rk4, h = 1e-3: measured 3.8e-14 of scale (poles of modulus up to 1.33; the three
    # hidden modes never reach the output).
    "cancel": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
    # rk4, h = 1e-3: measured 1.31e-11 of scale (the oscillator's poles of modulus 3,
    # the sensor's at -10); the impulse at 0.5 is a breakpoint on the step grid.
    "impulse": dict(exact=5e-11, discrete=1e-11, max_rel=5e-11, exact_run=1e-12),
    # rk4, h = 1e-3: measured 5.9e-14 of scale (poles of modulus up to 10; the
    # response ramps, so the scale is its end value).
    "bode_loop": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
    # rk4, h = 1e-3: measured 1.2e-12 of scale (the lightly damped -0.2 +- 3j
    # oscillator: (h w)^5 / 120 a step over 20000 steps, not damped away).
    "bode_mimo": dict(exact=3e-12, discrete=1e-11, max_rel=3e-12, exact_run=1e-12),
    # backward-euler, h = 1e-3: measured 1.03e-4 of scale.  Backward Euler is first
    # order: about h |lambda| / 2 of the lambda = -5 mode's amplitude.  It is meant to
    # be stable here, not accurate: 3e-4; the discrete check is what pins it down.
    "stiff": dict(exact=3e-4, discrete=1e-11, max_rel=3e-4, exact_run=1e-12),
    # rk4, h = 1e-3: measured 6.5e-14 of scale; the table's corners are breakpoints.
    "table_input": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
    # rk4, h = 1e-3: measured 1.65e-11 of scale (poles of modulus 6.28, 20 states per
    # output; the tf and zpk forms realised as cascades of second-order sections).
    "butterworth20": dict(exact=5e-11, discrete=1e-11, max_rel=5e-11, exact_run=1e-12),
    # rk4, h = 5e-4: measured 5.7e-12 of scale (lightly damped poles up to 53.7 rad/s).
    "resonators": dict(exact=2e-11, discrete=1e-11, max_rel=2e-11, exact_run=1e-12),
    # rk4, h = 1e-3: measured 2.4e-13 of scale (poles of modulus up to 3.6, a sine).
    "signals": dict(exact=1e-12, discrete=1e-11, max_rel=1e-12, exact_run=1e-12),
}
TIMEOUT_S = 300


def read_ref(path):
    """Parse a .ref file into a dict."""
    ref = {"exact": [], "schemes": []}
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w or w[0].startswith("#"):
                continue
            key, rest = w[0], w[1:]
            if key == "example":
                ref["name"] = rest[0]
            elif key in ("t_end", "dt_out"):
                ref[key] = float(rest[0])
            elif key == "outputs":
                ref["outputs"] = rest
            elif key == "scale":
                ref["scale"] = [float(v) for v in rest]
            elif key == "exact":
                ref["exact"].append((float(rest[0]), [float(v) for v in rest[1:]]))
            elif key == "scheme":
                ref["schemes"].append({"method": rest[0], "h": float(rest[1]),
                                       "err": float(rest[2]), "rows": []})
            elif key == "discrete":
                ref["schemes"][-1]["rows"].append((float(rest[0]), [float(v) for v in rest[1:]]))
            else:
                raise ValueError("%s: unknown line %r" % (path, line))
    return ref


class Checker:
    """Collects failed checks with the example's name."""

    def __init__(self, verbose):
        self.failures, self.checks, self.verbose = [], 0, verbose

    def ok(self, cond, what):
        self.checks += 1
        if not cond:
            self.failures.append(what)
            print("  FAIL " + what)
        elif self.verbose:
            print("  ok   " + what)
        return cond

    def close(self, got, want, tol, scale, what):
        """|got - want| <= tol * scale, with the numbers in the message."""
        if got is None or not isinstance(got, (int, float)) or not math.isfinite(got):
            return self.ok(False, "%s: got %r, expected %.17g" % (what, got, want))
        err = abs(got - want) / scale if scale > 0 else abs(got - want)
        return self.ok(err <= tol, "%s: got %.17g, expected %.17g (error %.3g of scale %.6g, "
                       "tolerance %.3g)" % (what, got, want, err, scale, tol))


def run_decosim(chk, decosim, model, outdir, tag, extra):
    """Run decosim; return (json, header, rows) or None after recording the failure."""
    csv_path = os.path.join(outdir, tag + ".csv")
    cmd = [decosim, "run", model, "--json", "-", "-o", csv_path] + extra
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S,
                           cwd=outdir, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as e:
        chk.ok(False, "%s: %s" % (" ".join(cmd), e))
        return None
    if not chk.ok(p.returncode == 0, "%s: exit status %d (expected 0)\n%s"
                  % (" ".join(cmd), p.returncode, p.stderr.strip()[-2000:])):
        return None
    try:
        js = json.loads(p.stdout)
    except ValueError as e:
        chk.ok(False, "%s: stdout is not JSON (%s): %r" % (tag, e, p.stdout[:300]))
        return None
    try:
        with open(csv_path, newline="") as f:
            table = list(csv.reader(f))
        header, rows = table[0], [[float(v) for v in r] for r in table[1:] if r]
    except (OSError, ValueError, IndexError) as e:
        chk.ok(False, "%s: cannot read %s: %s" % (tag, csv_path, e))
        return None
    return js, header, rows


OUTPUT_STMT = re.compile(r"^\s*output\s+(\w+)\s*=\s*\w+(?:\.y\[\d+\])?\s*(?:\[([^\]\n]*)\])?\s*(#.*)?$")


def units_of(model):
    """{output name: unit} from the example's output statements (DESIGN section 3)."""
    units = {}
    with open(model) as f:
        for line in f:
            m = OUTPUT_STMT.match(line.rstrip("\n"))
            if m:
                units[m.group(1)] = (m.group(2) or "").strip()
    return units


def check_shape(chk, ref, tag, js, header, rows):
    """The CSV's columns and grid, the JSON's outputs; returns the outputs list or None."""
    names, units = ref["outputs"], ref["units"]
    ok = chk.ok(len(header) == 1 + len(names),
                "%s: CSV header %r has %d columns, expected time + %d outputs"
                % (tag, header, len(header), len(names)))
    for j, n in enumerate(names):
        if ok:
            cell, u = header[1 + j], units.get(n, "")
            want = "%s [%s]" % (n, u) if u else n
            chk.ok(cell == want, "%s: CSV column %d is %r, expected %r" % (tag, j + 1, cell, want))
    nt = int(round(ref["t_end"] / ref["dt_out"])) + 1
    chk.ok(len(rows) == nt, "%s: CSV has %d samples, expected %d" % (tag, len(rows), nt))
    chk.ok(bool(rows) and abs(rows[-1][0] - ref["t_end"]) <= 1e-12 * ref["t_end"],
           "%s: the last sample is not at t_end = %g" % (tag, ref["t_end"]))
    outs = js.get("outputs")
    if not chk.ok(isinstance(outs, list) and [o.get("name") for o in outs] == names,
                  "%s: JSON outputs %r, expected names %r"
                  % (tag, [o.get("name") for o in outs or []], names)):
        return None
    for o in outs:
        chk.ok(o.get("unit") == units.get(o["name"], ""), "%s: JSON unit of %s is %r, expected %r"
               % (tag, o["name"], o.get("unit"), units.get(o["name"], "")))
    for key, want in (("t_end", ref["t_end"]), ("dt_out", ref["dt_out"])):
        v = js.get(key)
        chk.ok(isinstance(v, (int, float)) and abs(v - want) <= 1e-15 * want,
               "%s: JSON %s = %r, expected %g" % (tag, key, v, want))
    return outs if ok else None


def row_at(rows, t, dt_out):
    """The CSV row whose time is t (within a small fraction of dt_out)."""
    k = int(round(t / dt_out))
    if 0 <= k < len(rows) and abs(rows[k][0] - t) <= 1e-9 * dt_out:
        return rows[k]
    for r in rows:
        if abs(r[0] - t) <= 1e-9 * dt_out:
            return r
    return None


def check_values(chk, ref, tag, rows, series, tol):
    """CSV values at the reference times against series [(t, values)]."""
    for t, want in series:
        r = row_at(rows, t, ref["dt_out"])
        if not chk.ok(r is not None, "%s: no CSV sample at t = %.17g" % (tag, t)):
            continue
        for j, n in enumerate(ref["outputs"]):
            chk.close(r[1 + j], want[j], tol, ref["scale"][j], "%s: %s(%g)" % (tag, n, t))


def check_method_run(chk, ref, tol, js, header, rows):
    """The run with the file's own method."""
    sch = ref["schemes"][0]
    tag = "%s/%s" % (ref["name"], sch["method"])
    outs = check_shape(chk, ref, tag, js, header, rows)
    chk.ok(js.get("method") == sch["method"], "%s: JSON method %r" % (tag, js.get("method")))
    h = js.get("h")
    chk.ok(isinstance(h, (int, float)) and abs(h - sch["h"]) <= 1e-15 * sch["h"],
           "%s: JSON h = %r, expected %g" % (tag, h, sch["h"]))
    # Every breakpoint of these examples is a multiple of h, so no step is shortened.
    nsteps = int(round(ref["t_end"] / sch["h"]))
    chk.ok(js.get("steps") == nsteps, "%s: JSON steps = %r, expected %d"
           % (tag, js.get("steps"), nsteps))
    chk.ok(js.get("reference") == "exact", "%s: JSON reference = %r, expected \"exact\""
           % (tag, js.get("reference")))
    check_values(chk, ref, tag + " vs exact", rows, ref["exact"], tol["exact"])
    check_values(chk, ref, tag + " vs discrete", rows, sch["rows"], tol["discrete"])
    if outs is None:
        return
    t_end, y_end = ref["exact"][-1]
    for j, o in enumerate(outs):
        n, sc = o["name"], ref["scale"][j]
        chk.close(o.get("final"), y_end[j], tol["exact"], sc, "%s: final %s" % (tag, n))
        chk.close(o.get("exact_final"), y_end[j], tol["exact_run"], sc,
                  "%s: exact_final %s" % (tag, n))
        if "final_rel" in tol:
            chk.close(o.get("final"), y_end[j], tol["final_rel"], abs(y_end[j]),
                      "%s: final %s (relative to |y(t_end)|)" % (tag, n))
            chk.close(o.get("exact_final"), y_end[j], tol["final_rel"], abs(y_end[j]),
                      "%s: exact_final %s (relative to |y(t_end)|)" % (tag, n))
        if rows:
            chk.close(o.get("final"), rows[-1][1 + j], 1e-15, sc,
                      "%s: final %s against the CSV's last sample" % (tag, n))
        mre, mae = o.get("max_rel_error"), o.get("max_abs_error")
        if not chk.ok(isinstance(mre, (int, float)) and isinstance(mae, (int, float)),
                      "%s: %s max_rel_error %r, max_abs_error %r: expected numbers"
                      % (tag, n, mre, mae)):
            continue
        chk.ok(0 <= mre <= tol["max_rel"], "%s: %s max_rel_error %.3g, bound %.3g"
               % (tag, n, mre, tol["max_rel"]))
        # The reported maximum covers every sample, so it bounds the error seen here at
        # the reference times (up to the round-off of decosim's own exact solution).
        seen = 0.0
        for t, want in ref["exact"]:
            r = row_at(rows, t, ref["dt_out"])
            if r is not None:
                seen = max(seen, abs(r[1 + j] - want[j]) / sc)
        chk.ok(seen <= mre * (1 + 1e-6) + 1e-13,
               "%s: %s error at the reference times %.3g exceeds the reported max_rel_error "
               "%.3g" % (tag, n, seen, mre))
        # max_abs_error / max_rel_error is the largest |y_exact|: the output's scale.
        if mre > 0:
            chk.close(mae / mre, sc, 1e-9, sc,
                      "%s: %s max_abs_error / max_rel_error (the peak |y_exact|)" % (tag, n))


def check_exact_run(chk, ref, tol, js, header, rows):
    """The run with --method exact: the reference itself, error fields null."""
    tag = "%s/exact" % ref["name"]
    outs = check_shape(chk, ref, tag, js, header, rows)
    chk.ok(js.get("method") == "exact", "%s: JSON method %r" % (tag, js.get("method")))
    check_values(chk, ref, tag, rows, ref["exact"], tol["exact_run"])
    if outs is None:
        return
    t_end, y_end = ref["exact"][-1]
    for j, o in enumerate(outs):
        n, sc = o["name"], ref["scale"][j]
        chk.close(o.get("final"), y_end[j], tol["exact_run"], sc, "%s: final %s" % (tag, n))
        if "final_rel" in tol:
            chk.close(o.get("final"), y_end[j], tol["final_rel"], abs(y_end[j]),
                      "%s: final %s (relative to |y(t_end)|)" % (tag, n))
        for key in ("max_abs_error", "max_rel_error"):
            chk.ok(o.get(key, "missing") is None, "%s: %s %s = %r, expected null"
                   % (tag, n, key, o.get(key, "missing")))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--only", action="append", help="run only this example (repeatable)")
    ap.add_argument("--keep", help="write the runs' CSV files here and keep them")
    ap.add_argument("-v", "--verbose", action="store_true")
    a = ap.parse_args()
    decosim = os.path.abspath(a.decosim)
    golden = os.path.join(a.source, "tests", "golden")
    examples = os.path.join(a.source, "examples")
    names = sorted(f[:-4] for f in os.listdir(golden) if f.endswith(".ref"))
    decos = sorted(f[:-5] for f in os.listdir(examples) if f.endswith(".deco"))
    chk = Checker(a.verbose)
    for d in decos:
        chk.ok(d in names, "examples/%s.deco has no tests/golden/%s.ref" % (d, d))
    if a.only:
        names = [n for n in names if n in a.only]
    outdir = a.keep or tempfile.mkdtemp(prefix="deco-golden-")
    os.makedirs(outdir, exist_ok=True)
    passed = failed = 0
    try:
        for name in names:
            before = len(chk.failures)
            print("golden %s" % name)
            ref = read_ref(os.path.join(golden, name + ".ref"))
            if not chk.ok(name in TOL, "%s: no tolerance stated in run_golden.py" % name):
                failed += 1
                continue
            model = os.path.join(examples, name + ".deco")
            ref["units"] = units_of(model)
            chk.ok(sorted(ref["units"]) == sorted(ref["outputs"]),
                   "%s: the example's outputs %r differ from the reference's %r"
                   % (name, sorted(ref["units"]), sorted(ref["outputs"])))
            got = run_decosim(chk, decosim, model, outdir, name, [])
            if got:
                check_method_run(chk, ref, TOL[name], *got)
            got = run_decosim(chk, decosim, model, outdir, name + "_exact", ["--method", "exact"])
            if got:
                check_exact_run(chk, ref, TOL[name], *got)
            if len(chk.failures) == before:
                passed += 1
            else:
                failed += 1
    finally:
        if not a.keep:
            shutil.rmtree(outdir, ignore_errors=True)
    print("%d checks, %d failed" % (chk.checks, len(chk.failures)))
    print("golden: %d passed, %d failed" % (passed, failed))
    return 1 if chk.failures else 0


if __name__ == "__main__":
    sys.exit(main())
