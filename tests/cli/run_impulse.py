#!/usr/bin/env python3
"""The impulse(amp[, t0]) input: responses against closed forms, the sample at t0,
every backend's bits, and the errors.

References are the closed forms of the impulse responses, evaluated in mpmath at 30
digits (never decosim's output):
- 1/(s+1) hit by impulse(2, 0.37), a t0 between the output times (dt_out 0.1):
  y = 2 e^{-(t - 0.37)} from t0 on;
- w^2/(s^2 + 2 z w s + w^2), w = 3, z = 0.2, hit by impulse(1.5) at t = 0:
  y = 1.5 w / sqrt(1 - z^2) e^{-z w t} sin(w sqrt(1 - z^2) t);
- two impulses on two inputs, r = impulse(1, 0.5) and d = impulse(-2, 1.25), into
  u = sum(3 r + 0.5 d) -> 1/(s+2) -> 4/(s+1): y1 = 3 e^{-2 (t - 0.5)} - e^{-2 (t - 1.25)}
  and y2 = 3 g(t - 0.5) - g(t - 1.25), g(t) = 4 (e^{-t} - e^{-2t}) (each term from its
  t0 on); both t0 are output times, where the sample is from the right (y1(0.5) = 3);
- a 4-state ss block split into 2 subsystems (decompose), two impulses:
  y = C e^{A (t - t0)} B[:, j] amp summed over the impulses (mpmath's expm).
Each: the exact method's CSV to 1e-10 of the output's scale; rk4 at h = 1e-3 within
its truncation error, its reported max_rel_error equal to its error against the
closed form (the reference applies the same jump), and rk4's error falling as h^4
on the first model (the jump adds no error of its own).

Also: serial, openmp, mpi and hybrid (2 ranks) give the same CSV bytes for every
method each takes, stage and jacobi coupling, double and single, on the chain and on
the decomposed model; the word impulse stays usable as a name; errors (a negative or
non-constant t0, too many arguments, an impulse into a direct feed-through, for run,
study and compare) are exit 2 at file:line:col; check accepts an impulse model; an
impulse at t_end is in the last sample, one after t_end is warned about.

Usage: run_impulse.py --decosim PATH --source SRCDIR
"""
import csv
import filecmp
import json
import os
import shutil
import subprocess
import tempfile

from mpmath import mp, mpf, matrix, expm, exp, sin, sqrt

from clitest import arguments, check as record, finish

mp.dps = 30
ENV = dict(os.environ, DECOSIM_OMP_MIN_STATES="0", OPENBLAS_NUM_THREADS="1",
           OMP_WAIT_POLICY="passive")

LAG = """# 1/(s+1) hit at t0 = 0.37, between the output times
input r = impulse(2, 0.37)
block G = tf(1 / (s + 1), in = r)
output y = G
simulate t_end = 3, h = 1e-3, method = rk4, dt_out = 0.1
"""

OSC = """let w = 3
let z = 0.2
input hit = impulse(1.5)
block G = tf(w^2 / (s^2 + 2 z w s + w^2), in = hit)
output y = G
simulate t_end = 4, h = 1e-3, method = rk4, dt_out = 0.01
"""

CHAIN = """input r = impulse(1, 0.5)
input d = impulse(-2, 1.25)
block u = sum(3 r + 0.5 d)
block G1 = tf(1 / (s + 2), in = u)
block G2 = tf(4 / (s + 1), in = G1)
output y1 = G1
output y2 = G2
simulate t_end = 4, h = 1e-3, method = rk4, dt_out = 0.05
"""

SS_A = [["-1", "0.2", "0", "0"], ["0.1", "-2", "0.3", "0"], ["0", "0.2", "-1.5", "0.1"],
        ["0", "0", "0.4", "-3"]]
SS_B = [["1", "0"], ["0", "0"], ["0", "1"], ["0.5", "0"]]
SPLIT = """input r = impulse(1.5, 0.3)
input q = impulse(-0.5, 0.75)
block P = ss(A = [%s],
             B = [%s], C = [1 0 0 0; 0 0 0 1], in = [r, q])
decompose P into 2
output y1 = P.y[1]
output y2 = P.y[2]
simulate t_end = 3, h = 1e-3, method = rk4, dt_out = 0.05
""" % ("; ".join(" ".join(r) for r in SS_A), "; ".join(" ".join(r) for r in SS_B))


def lag_y(t):
    t = mpf(t)
    return [2 * exp(-(t - mpf("0.37"))) if t >= mpf("0.37") else mpf(0)]


def osc_y(t):
    t, w, z = mpf(t), mpf(3), mpf("0.2")
    wd = w * sqrt(1 - z * z)
    return [mpf("1.5") * w * w / wd * exp(-z * w * t) * sin(wd * t)]


def chain_y(t):
    t = mpf(t)
    def h1(a):
        return exp(-2 * (t - a)) if t >= a else mpf(0)
    def g(a):
        return 4 * (exp(-(t - a)) - exp(-2 * (t - a))) if t >= a else mpf(0)
    return [3 * h1(mpf("0.5")) - h1(mpf("1.25")), 3 * g(mpf("0.5")) - g(mpf("1.25"))]


A_M = matrix([[mpf(v) for v in row] for row in SS_A])
B_M = matrix([[mpf(v) for v in row] for row in SS_B])
C_M = matrix([[1, 0, 0, 0], [0, 0, 0, 1]])


def split_y(t):
    t = mpf(t)
    y = matrix(2, 1)
    for j, amp, t0 in ((0, mpf("1.5"), mpf("0.3")), (1, mpf("-0.5"), mpf("0.75"))):
        if t >= t0:
            y += C_M * expm(A_M * (t - t0)) * B_M[:, j] * amp
    return [y[0], y[1]]


def check(name, cond, detail=""):
    """clitest's check, returning the condition."""
    record(name, cond, detail)
    return cond


def run(exe, args, cwd, env=ENV):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300,
                       env=env)
    return p.returncode, p.stdout, p.stderr


def read_csv(path):
    """Rows [t, y1, ...]: t as written (the closed forms read its decimal: the
    CSV's "0.3" is the output time 6 * 0.05, past t0 = 0.3, while the double
    0.3 is below the decimal), the outputs as floats."""
    with open(path) as f:
        rows = list(csv.reader(f))
    return [[r[0]] + [float(v) for v in r[1:]] for r in rows[1:]]


def errors(rows, closed):
    """(max |y - closed| / scale per output, scale per output)."""
    ref = [closed(r[0]) for r in rows]
    p = len(ref[0])
    scale = [max(abs(y[i]) for y in ref) for i in range(p)]
    err = [max(abs(mpf(r[1 + i]) - y[i]) for r, y in zip(rows, ref)) / scale[i]
           for i in range(p)]
    return [float(e) for e in err], [float(s) for s in scale]


def responses(exe, work):
    cases = [("lag", LAG, lag_y, 2e-12), ("osc", OSC, osc_y, 1e-10),
             ("chain", CHAIN, chain_y, 1e-11), ("split", SPLIT, split_y, 1e-10)]
    for name, text, closed, rk4_tol in cases:
        model = os.path.join(work, name + ".deco")
        with open(model, "w") as f:
            f.write(text)
        out = os.path.join(work, name + "_exact.csv")
        rc, js, err = run(exe, ["run", model, "--method", "exact", "-o", out, "--json", "-",
                                "--quiet"], work)
        check("%s exact runs" % name, rc == 0, err.strip()[-300:])
        if rc != 0:
            continue
        e, _ = errors(read_csv(out), closed)
        check("%s exact = closed form to 1e-10 of scale (%s)" % (name, e), max(e) <= 1e-10)
        out = os.path.join(work, name + "_rk4.csv")
        rc, js, err = run(exe, ["run", model, "--method", "rk4", "-o", out, "--json", "-",
                                "--quiet"], work)
        check("%s rk4 runs" % name, rc == 0, err.strip()[-300:])
        if rc != 0:
            continue
        rows = read_csv(out)
        e, scale = errors(rows, closed)
        check("%s rk4 within its truncation error (%s <= %g)" % (name, e, rk4_tol),
              max(e) <= rk4_tol)
        outs = json.loads(js)["outputs"]
        t_end = rows[-1][0]
        for i, o in enumerate(outs):
            ex = float(closed(t_end)[i])
            check("%s %s exact_final = closed form" % (name, o["name"]),
                  abs(o["exact_final"] - ex) <= 1e-12 * scale[i],
                  "%r vs %r" % (o["exact_final"], ex))
            # The reference jumps as the closed form does: the run's own error
            # measure is its error against the closed form.
            check("%s %s max_rel_error = error against the closed form (%g, %g)"
                  % (name, o["name"], o["max_rel_error"], e[i]),
                  abs(o["max_rel_error"] - e[i]) <= 1e-13 + 1e-3 * e[i])
    return True


def order(exe, work):
    """rk4's error on the lag falls as h^4: the jump is exact, not an O(h) error."""
    model = os.path.join(work, "lag.deco")
    errs = []
    for h in ("0.02", "0.01"):
        out = os.path.join(work, "lag_h.csv")
        rc, _, err = run(exe, ["run", model, "--step", h, "-o", out, "--quiet"], work)
        check("lag rk4 h = %s runs" % h, rc == 0, err.strip()[-300:])
        if rc != 0:
            return
        errs.append(errors(read_csv(out), lag_y)[0][0])
    ratio = errs[0] / errs[1]
    check("lag rk4 error ratio under halving h is ~16 (%g / %g = %.2f)" % (errs[0], errs[1],
                                                                          ratio),
          12 <= ratio <= 20)


def right_side(exe, work):
    """A sample at t0 is the state just after the jump, for every walk."""
    model = os.path.join(work, "chain.deco")
    for m in ("rk4", "dopri5", "taylor", "chebyshev", "ab3", "exact", "backward-euler"):
        for extra in ([], ["--precision", "single"]):
            out = os.path.join(work, "side.csv")
            rc, _, err = run(exe, ["run", model, "--method", m, "-o", out, "--quiet",
                                   "--reference", "none"] + extra, work)
            if not check("chain %s %s runs" % (m, extra), rc == 0, err.strip()[-300:]):
                continue
            at = {round(float(r[0]), 9): r for r in read_csv(out)}
            # y1(1.25) within the method's error (backward-euler's is first
            # order; single precision's round-off in chebyshev ~1e-5).
            tol = 2e-3 if m == "backward-euler" else 1e-4 if extra else 1e-5
            ok = at[0.45][1] == 0.0 and at[0.5][1] == 3.0 and abs(at[1.25][1] - (
                3 * float(exp(-mpf("1.5"))) - 1)) <= tol
            check("chain %s %s: y1(0.45) = 0, y1(0.5) = 3 (from the right), y1(1.25) jumps"
                  % (m, extra), ok, "%r %r %r" % (at[0.45], at[0.5], at[1.25]))
    # Free steps (--target picks a step above dt_out): samples from the Hermite
    # interpolant, the step ends on the breakpoints.
    out = os.path.join(work, "side.csv")
    rc, _, err = run(exe, ["run", model, "--method", "rk4", "--target", "1e-6", "-o", out,
                           "--quiet"], work)
    if check("chain rk4 --target runs", rc == 0, err.strip()[-300:]):
        e, _ = errors(read_csv(out), chain_y)
        check("chain rk4 --target within 1e-5 of the closed form (%s)" % e, max(e) <= 1e-5)


def mpi_env(src):
    env = dict(ENV, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMP_WAIT_POLICY="passive")
    supp = os.path.join(src, "tests", "lsan.supp")
    env["LSAN_OPTIONS"] = "suppressions=%s:fast_unwind_on_malloc=0" % supp
    env["ASAN_OPTIONS"] = (os.environ.get("ASAN_OPTIONS", "detect_leaks=1") +
                           ":fast_unwind_on_malloc=0")
    return env


MPIRUN_X = ["-x", "OMP_WAIT_POLICY", "-x", "DECOSIM_OMP_MIN_STATES", "-x", "LSAN_OPTIONS",
            "-x", "ASAN_OPTIONS", "-x", "OPENBLAS_NUM_THREADS"]


def mpi_built(exe):
    if not shutil.which("mpirun"):
        return False
    p = subprocess.run([exe, "run", "--help"], capture_output=True, text=True)
    return "mpi" in p.stdout.split("--backend", 1)[-1].split("\n", 1)[0]


def backends(exe, src, work):
    """Every backend's CSV is serial's, byte for byte."""
    mpi = mpi_built(exe)
    if not mpi:
        print("skip mpi and hybrid: not built, or no mpirun")
    menv = mpi_env(src)
    jac = ["--coupling", "jacobi", "--coupling-step", "0.01"]
    # (model, method, precision, extra, the mpirun backends): every case on
    # openmp, a spread of them on mpi and hybrid (an mpirun costs ~1 s); the
    # implicit and exact methods run on mpi under jacobi only.
    M, H, MH = ("mpi",), ("hybrid",), ("mpi", "hybrid")  # noqa: E221
    cases = [("chain", "rk4", "double", [], MH), ("chain", "dopri5", "double", [], ()),
             ("chain", "taylor", "double", [], ()), ("chain", "chebyshev", "double", [], ()),
             ("chain", "ab3", "double", [], ()), ("chain", "rk4", "single", [], M),
             ("chain", "taylor", "single", [], ()), ("chain", "exact", "double", jac, H),
             ("chain", "backward-euler", "double", jac, ()), ("chain", "rk4", "double", jac, ()),
             ("split", "rk4", "double", [], M), ("split", "dopri5", "double", [], ()),
             ("split", "exact", "double", jac, ()), ("split", "trapezoid", "double", jac, ())]
    for name, m, prec, extra, ranked in cases:
        model = os.path.join(work, name + ".deco")
        base = ["run", model, "--method", m, "--precision", prec, "--reference", "none",
                "--quiet"] + extra
        tag = "%s %s %s%s" % (name, m, prec, " jacobi" if extra else "")
        ref = os.path.join(work, "serial.csv")
        rc, _, err = run(exe, base + ["-o", ref], work)
        if not check("%s serial runs" % tag, rc == 0, err.strip()[-300:]):
            continue
        out = os.path.join(work, "other.csv")
        rc, _, err = run(exe, base + ["--backend", "openmp", "--threads", "2", "-o", out], work)
        check("%s openmp 2 threads == serial" % tag,
              rc == 0 and filecmp.cmp(ref, out, shallow=False), err.strip()[-300:])
        for backend in ranked if mpi else ():
            if os.path.exists(out):
                os.unlink(out)
            cmd = (["mpirun", "--oversubscribe", "-np", "2"] + MPIRUN_X + [exe] + base +
                   ["--backend", backend, "-o", out] +
                   (["--threads", "2"] if backend == "hybrid" else []))
            p = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=300,
                               env=menv)
            check("%s %s 2 ranks == serial" % (tag, backend),
                  p.returncode == 0 and filecmp.cmp(ref, out, shallow=False),
                  "rc %d %s" % (p.returncode, p.stderr.strip()[-300:]))


def expect_error(exe, work, name, text, args, where, message):
    path = os.path.join(work, name + ".deco")
    with open(path, "w") as f:
        f.write(text)
    rc, out, err = run(exe, args + [name + ".deco"], work)
    first = err.splitlines()[0] if err else ""
    want = "%s.deco:%s: error: %s" % (name, where, message)
    check("%s: %s exit 2 with %r" % (name, " ".join(args), want),
          rc == 2 and first == want, "rc %d, %r" % (rc, first))


def refusals(exe, work):
    lag = "block G = tf(1 / (s + 1), in = r)\noutput y = G\nsimulate t_end = 2\n"
    expect_error(exe, work, "negative", "input r = impulse(1, -0.5)\n" + lag, ["run"], "1:22",
                 "impulse: time t0 = -0.5 is negative: the run starts at t = 0, so an "
                 "impulse must act at t0 >= 0")
    expect_error(exe, work, "signal_t0", "input q = step(1)\ninput r = impulse(1, q)\n" + lag,
                 ["run"], "2:22", "'q' is an input (a signal); a constant is needed here")
    expect_error(exe, work, "signal_amp", "input q = step(1)\ninput r = impulse(q)\n" + lag,
                 ["run"], "2:19", "'q' is an input (a signal); a constant is needed here")
    expect_error(exe, work, "arity", "input r = impulse(1, 0.5, 2)\n" + lag, ["run"], "1:27",
                 "impulse takes 1 or 2 arguments (amp[, t0])")
    expect_error(exe, work, "arity0", "input r = impulse()\n" + lag, ["run"], "1:19",
                 "expected a number, a name or '(', found ')'")
    feed = ("input r = impulse(1, 0.5)\nblock u = sum(3 r)\nblock G = tf(1 / (s + 1), in = u)\n"
            "output y = G\noutput u = u\nsimulate t_end = 2\n")
    msg = ("impulse r reaches output u through a direct feed-through (D = 3): its response "
           "would contain a Dirac delta")
    for cmd in (["run"], ["study"], ["check"]):
        expect_error(exe, work, "feed", feed, cmd, "1:11", msg)
    biproper = ("input r = impulse(1)\nblock G = tf((s + 2) / (s + 1), in = r)\noutput y = G\n"
                "simulate t_end = 2\n")
    expect_error(exe, work, "biproper", biproper, ["run"], "1:11",
                 "impulse r reaches output y through a direct feed-through (D = 1): its "
                 "response would contain a Dirac delta")
    # compare runs its lanes as children: the first refuses, and compare says so.
    rc, _, err = run(exe, ["compare", "feed.deco"], work)
    check("feed: compare exit 2 naming the refusal", rc == 2 and msg in err,
          "rc %d %s" % (rc, err.strip()[-300:]))
    # check accepts an impulse model (its step table uses its own unit steps).
    rc, out, err = run(exe, ["check", "lag.deco"], work)
    check("check accepts an impulse model", rc == 0, err.strip()[-300:])


def names(exe, work):
    """impulse is a signal word only where a signal is expected."""
    tail = ("block G = tf(1 / (s + 1), in = %s)\noutput y = G\n"
            "simulate t_end = 2, h = 1e-3, dt_out = 0.5, method = exact\n")
    for name, text in (("input", "input impulse = step(2)\n" + tail % "impulse"),
                       ("let", "let impulse = 2\ninput u = step(impulse)\n" + tail % "u")):
        with open(os.path.join(work, "names.deco"), "w") as f:
            f.write(text)
        rc, js, err = run(exe, ["run", "names.deco", "--json", "-", "--quiet"], work)
        ok = rc == 0 and abs(json.loads(js)["outputs"][0]["final"] -
                             float(2 * (1 - exp(-2)))) <= 1e-14
        check("%s impulse = ... is a name: runs, y(2) = 2 (1 - e^-2)" % name, ok,
              "rc %d %s" % (rc, err.strip()[-300:]))


def late(exe, work):
    """An impulse at t_end is in the last sample (from the right); one after it
    is warned about and has no effect."""
    tail = ("block G = tf(1 / (s + 1), in = r)\noutput y = G\n"
            "simulate t_end = 2, dt_out = 0.5\n")
    with open(os.path.join(work, "late.deco"), "w") as f:
        f.write("input r = impulse(3, 2)\n" + tail)
    for m in ("rk4", "dopri5", "taylor", "exact"):
        rc, js, err = run(exe, ["run", "late.deco", "--method", m, "--json", "-", "--quiet"],
                          work)
        ok = rc == 0 and not err
        if ok:
            o = json.loads(js)["outputs"][0]
            ok = o["final"] == 3.0 and o["exact_final"] == 3.0
        check("impulse at t_end, %s: y(t_end) = 3 from the right, no warning" % m, ok,
              "rc %d %r %s" % (rc, err, js[-400:]))
    with open(os.path.join(work, "late.deco"), "w") as f:
        f.write("input r = impulse(1, 5)\n" + tail)
    rc, js, err = run(exe, ["run", "late.deco", "--json", "-", "--quiet"], work)
    want = ("late.deco:1:11: warning: impulse r at t0 = 5 comes after t_end = 2: it has no "
            "effect on this run")
    check("an impulse after t_end runs, warned about", rc == 0 and want in err,
          "rc %d %r" % (rc, err))
    if rc == 0:
        check("... and has no effect", json.loads(js)["outputs"][0]["final"] == 0.0)


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as work:
        responses(exe, work)
        order(exe, work)
        right_side(exe, work)
        backends(exe, src, work)
        refusals(exe, work)
        names(exe, work)
        late(exe, work)
    finish()


if __name__ == "__main__":
    main()
