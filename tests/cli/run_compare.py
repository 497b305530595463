#!/usr/bin/env python3
"""Tests of `decosim compare`: the aircraft over t in [0, 2] on every backend
this decosim has, in both precisions, must be bitwise identical to serial, its
table must list the four outputs and every backend, its exact column must
agree with the independent mpmath reference tests/data/num_aircraft_ref.csv
(at t = 2, to 1e-12 relative), and its JSON must carry every field of
docs/json.md.  Also: a backend whose mpirun is missing is skipped with the
reason; bad input (a model error with its file:line:col, --ranks 1, an unknown
option) is exit 2; as root, mpirun's refusal is exit 2 with the way to allow
it; a SIGINT while a run goes on ends compare by SIGINT, its runs and its
temporary directory with it.

Which backends are built is asked of `decosim run --backend B` (an unbuilt one
says so) rather than listed here.  The environment allows mpirun as root and
threads small models (DECOSIM_OMP_MIN_STATES=0), as a harness must; compare
itself sets neither.

Usage: run_compare.py --decosim PATH --source SRCDIR
"""
import csv
import json
import math
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time

from clitest import arguments, check, finish

OUTPUTS = ["dV_fuel", "dV_elevator", "dalpha_fuel", "dalpha_elev"]
# tests/data/num_aircraft_ref.csv names the outputs by their blocks.
REF_COLUMNS = ["A11", "A12", "A21", "A22"]
DESIGN_BACKENDS = ["serial", "openmp", "mpi", "hybrid"]
TOP_FIELDS = ["model", "set", "method", "h", "t_end", "coupling", "coupling_step", "runs", "exact",
              "bitwise_identical", "skipped"]
RUN_FIELDS = ["backend", "workers", "precision", "outputs", "identical_to_serial", "wall_s"]
BAD = """input u = step(1)
block g = tf(1 / (s + 1), in = nosuch)
output y = g
simulate t_end = 1
"""
ROOT_HOWTO = "export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1"


class Env:
    """The command, a scratch directory, and $TMPDIR inside it (so that what
    compare leaves there can be seen)."""

    def __init__(self, exe, src, work):
        self.exe = exe
        self.work = work
        self.tmp = os.path.join(work, "tmp")
        os.mkdir(self.tmp)
        self.src = src
        self.aircraft = os.path.join(src, "examples", "aircraft.deco")
        # In the sanitizer build LeakSanitizer skips only what Open MPI keeps in
        # the mpi and hybrid runs (tests/lsan.supp, as run_backends.py does:
        # every record is under MPI_Init_thread, MPI_Finalize or libevent, and
        # the suppressions match only with full stacks); decosim's own
        # allocations, compare's included, are still checked.
        supp = os.path.join(src, "tests", "lsan.supp")
        self.env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1",
                        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_WAIT_POLICY="passive",
                        DECOSIM_OMP_MIN_STATES="0", OPENBLAS_NUM_THREADS="1",
                        TMPDIR=self.tmp,
                        LSAN_OPTIONS="suppressions=%s:fast_unwind_on_malloc=0" % supp,
                        ASAN_OPTIONS=os.environ.get("ASAN_OPTIONS", "detect_leaks=1") +
                        ":fast_unwind_on_malloc=0")

    def run(self, *args, env=None, timeout=120):
        p = subprocess.run([self.exe] + list(args), cwd=self.work, capture_output=True,
                           text=True, timeout=timeout, env=env or self.env)
        return p.returncode, p.stdout, p.stderr

    def leftovers(self):
        return [f for f in os.listdir(self.tmp) if f.startswith("decosim-compare-")]


def built_backends(e):
    """The design's backends this build has: an unbuilt one is refused as such."""
    out = []
    for b in DESIGN_BACKENDS:
        rc, _, err = e.run("run", e.aircraft, "--t-end", "0.1", "--quiet", "--backend", b)
        if "not built" not in err and "unknown --backend" not in err:
            out.append(b)
    return out


def reference_at(src, t):
    """The mpmath values of the four outputs at time t."""
    with open(os.path.join(src, "tests", "data", "num_aircraft_ref.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        if abs(float(r["t"]) - t) < 1e-12:
            return [float(r[c]) for c in REF_COLUMNS]
    return None


def table_rows(text):
    """{output: [cells]} of every table row, per precision: {"double": {...}}."""
    tables, prec = {}, None
    for line in text.splitlines():
        m = re.match(r"^precision (double|single)$", line)
        if m:
            prec = m.group(1)
            tables[prec] = {"header": None, "rows": {}}
            continue
        w = line.split()
        if prec and w and w[0] == "output":
            tables[prec]["header"] = w
        elif prec and w and w[0] in OUTPUTS:
            tables[prec]["rows"][w[0]] = w[1:]
    return tables


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def test_aircraft(e, src, backends, have_mpirun):
    t0 = time.time()
    rc, out, err = e.run("compare", e.aircraft, "--t-end", "2", "--json", "-")
    check("aircraft compare exits 0", rc == 0, err[-2000:])
    print("     (%.1f s)" % (time.time() - t0))
    check("no temporary directory is left", e.leftovers() == [], str(e.leftovers()))
    try:
        doc = json.loads(out)
    except ValueError as x:
        check("--json - puts the JSON alone on stdout", False, "%s: %r" % (x, out[:300]))
        return
    check("--json -: the table goes to stderr", "bitwise identical to serial" in err, err)
    ran = [b for b in backends if have_mpirun or b not in ("mpi", "hybrid")]
    # The table: the header names every backend, each row every backend's value.
    for b in backends:
        check("header line for " + b,
              re.search(r"^%s\s+(\d+ workers?|skipped:)" % b, err, re.M) is not None,
              err[:1500])
    tables = table_rows(err)
    check("a table per precision", sorted(tables) == ["double", "single"], str(tables.keys()))
    ref = reference_at(src, 2.0)
    check("the reference has a row at t = 2", ref is not None)
    for prec, t in sorted(tables.items()):
        head = t["header"] or []
        check("%s table columns: output, exact, each backend, the differences" % prec,
              head == ["output", "exact"] + ran + ["vs", "serial", "vs", "exact"], str(head))
        check("%s table has the four outputs" % prec, sorted(t["rows"]) == sorted(OUTPUTS),
              str(t["rows"].keys()))
        for i, name in enumerate(OUTPUTS):
            cells = t["rows"].get(name, [])
            if len(cells) < 2 + len(ran) or ref is None:
                check("%s row %s complete" % (prec, name), False, str(cells))
                continue
            exact = float(cells[0])
            check("%s table: exact %s = mpmath's to 1e-12" % (prec, name),
                  rel(exact, ref[i]) < 1e-12, "%r vs %r" % (exact, ref[i]))
            finals = cells[1:1 + len(ran)]
            check("%s table: every backend prints serial's %s" % (prec, name),
                  len(set(finals)) == 1, str(finals))
            check("%s table: largest difference from serial is 0" % prec,
                  float(cells[1 + len(ran)]) == 0.0, str(cells))
    for prec in ["double", "single"]:
        check("the %s line says bitwise identical" % prec,
              re.search(r"^precision %s\n(?:.*\n)*?bitwise identical to serial: yes" % prec,
                        err, re.M) is not None, err[-1500:])
    check_json(doc, backends, ran, ref)


def test_jacobi(e, backends, have_mpirun):
    """With --coupling jacobi backward-euler runs on every backend (on mpi and
    hybrid it needs jacobi), each identical to serial jacobi."""
    ring = os.path.join(e.src, "tests", "data", "loop8.deco")
    rc, out, err = e.run("compare", ring, "--method", "backward-euler", "--coupling", "jacobi",
                         "--coupling-step", "0.05", "--t-end", "2", "--precision", "double",
                         "--json", "-")
    check("jacobi compare exits 0", rc == 0, err[-2000:])
    if rc != 0:
        return
    doc = json.loads(out)
    ran = [b for b in backends if have_mpirun or b not in ("mpi", "hybrid")]
    check("jacobi compare: every backend ran", [r["backend"] for r in doc["runs"]] == ran,
          str(doc["runs"]))
    check("jacobi compare: coupling in the JSON",
          doc["coupling"] == "jacobi" and doc["coupling_step"] == 0.05, str(doc))
    check("jacobi compare: bitwise identical", doc["bitwise_identical"]["double"] is True,
          str(doc["bitwise_identical"]))
    check("jacobi compare: the header says jacobi", "coupling   jacobi, macro step 0.05 s" in err,
          err[:800])


def check_json(doc, backends, ran, ref):
    check("JSON fields in order", list(doc) == TOP_FIELDS, str(list(doc)))
    check("JSON model, method, h, t_end",
          doc.get("model", "").endswith("aircraft.deco") and doc.get("method") == "rk4" and
          doc.get("h") == 0.001 and doc.get("t_end") == 2.0, str(doc)[:300])
    runs = doc.get("runs", [])
    want = [(b, p) for p in ["double", "single"] for b in ran]
    check("JSON runs: every built backend per precision, serial first",
          [(r.get("backend"), r.get("precision")) for r in runs] == want,
          str([(r.get("backend"), r.get("precision")) for r in runs]))
    for r in runs:
        name = "%s %s" % (r.get("backend"), r.get("precision"))
        check("JSON run %s fields" % name, list(r) == RUN_FIELDS, str(list(r)))
        check("JSON run %s: workers, wall_s, identical" % name,
              isinstance(r.get("workers"), int) and r["workers"] >= 1 and
              isinstance(r.get("wall_s"), float) and r.get("identical_to_serial") is True,
              str(r)[:300])
        check("JSON run %s outputs" % name,
              [o.get("name") for o in r.get("outputs", [])] == OUTPUTS and
              all(isinstance(o.get("final"), float) for o in r["outputs"]), str(r)[:300])
    for p in ["double", "single"]:
        finals = {json.dumps(r["outputs"]) for r in runs if r.get("precision") == p}
        check("JSON %s: every backend's finals are serial's" % p, len(finals) == 1)
    workers = {r["backend"]: r["workers"] for r in runs if r.get("precision") == "double"}
    # DECOSIM_OMP_MIN_STATES=0: the defaults run threaded, as asked.
    check("JSON workers: openmp 2, mpi 2, hybrid 4 (the defaults)",
          workers.get("serial") == 1 and workers.get("openmp") == 2 and
          workers.get("mpi", 2) == 2 and workers.get("hybrid", 4) == 4, str(workers))
    exact = doc.get("exact", [])
    check("JSON exact names", [x.get("name") for x in exact] == OUTPUTS, str(exact))
    if ref is not None and len(exact) == 4:
        worst = max(rel(x["final"], v) for x, v in zip(exact, ref))
        check("JSON exact = mpmath's at t = 2 to 1e-12", worst < 1e-12, "worst %.3g" % worst)
        serial = runs[0]["outputs"] if runs else []
        check("JSON serial double (rk4, h = 1e-3) within 1e-9 of exact",
              all(rel(o["final"], v) < 1e-9 for o, v in zip(serial, ref)), str(serial))
    check("JSON bitwise_identical",
          doc.get("bitwise_identical") == {"double": True, "single": True},
          str(doc.get("bitwise_identical")))
    skipped = [s.get("backend") for s in doc.get("skipped", [])]
    check("JSON skipped: exactly the backends not run", skipped == [
        b for b in DESIGN_BACKENDS if b in backends and b not in ran], str(doc.get("skipped")))


def test_no_mpirun(e, backends):
    """PATH without mpirun: mpi and hybrid are skipped, saying why; the rest run."""
    out = os.path.join(e.work, "nompi.json")
    env = dict(e.env, PATH="/nonexistent")
    rc, _, err = e.run("compare", e.aircraft, "--t-end", "0.5", "--precision", "single",
                       "--json", out, "--quiet", env=env)
    check("without mpirun: exit 0", rc == 0, err[-1500:])
    if rc != 0:
        return
    with open(out) as f:
        doc = json.load(f)
    mpi = [b for b in backends if b in ("mpi", "hybrid")]
    check("without mpirun: the MPI backends skipped with the reason",
          doc["skipped"] == [{"backend": b, "reason": "mpirun is not on PATH"} for b in mpi],
          str(doc["skipped"]))
    check("without mpirun: serial and openmp ran, in single only",
          [(r["backend"], r["precision"]) for r in doc["runs"]] ==
          [("serial", "single"), ("openmp", "single")], str(doc["runs"])[:300])
    check("without mpirun: bitwise_identical single only",
          doc["bitwise_identical"] == {"double": None, "single": True},
          str(doc["bitwise_identical"]))
    check("without mpirun: no temporary directory left", e.leftovers() == [])


def test_bad_input(e):
    bad = os.path.join(e.work, "bad.deco")
    with open(bad, "w") as f:
        f.write(BAD)
    rc, out, err = e.run("compare", "bad.deco")
    check("bad model: exit 2 with file:line:col",
          rc == 2 and re.search(r"^bad\.deco:2:\d+: error: ", err, re.M) is not None and
          out == "", "rc %d: %s" % (rc, err))
    cases = [
        (["--ranks", "1"], "--ranks needs at least 2"),
        (["--hybrid-ranks", "1"], "--hybrid-ranks needs at least 2"),
        (["--frobnicate"], "unknown option '--frobnicate'"),
        (["--threads", "0"], "--threads needs a whole number"),
        (["--threads", "5"], "only 4 subsystems"),
        (["--step", "abc"], "--step needs a number, not 'abc'"),
        (["--t-end", "1", "--t-end", "2"], "--t-end is given twice"),
        (["--backend", "mpi"], "compare runs every backend"),
        (["--precision", "quad"], "unknown --precision 'quad'"),
        (["--method", "rk7"], "unknown method 'rk7'"),
    ]
    for extra, text in cases:
        rc, out, err = e.run("compare", e.aircraft, *extra)
        check("exit 2: %s" % " ".join(extra), rc == 2 and text in err and out == "",
              "rc %d: %s" % (rc, err.strip()))
    check("refusals leave no temporary directory", e.leftovers() == [])


def test_root(e):
    """As root, mpirun without OMPI_ALLOW_RUN_AS_ROOT refuses: exit 2, saying how."""
    env = {k: v for k, v in e.env.items()
           if k not in ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM")}
    out = os.path.join(e.work, "root.json")
    rc, so, err = e.run("compare", e.aircraft, "--t-end", "0.2", "--precision", "double",
                        "--json", out, env=env)
    check("as root without the variables: exit 2 with the how-to",
          rc == 2 and ROOT_HOWTO in err, "rc %d: %s" % (rc, err[-1500:]))
    check("as root: no JSON, no table", not os.path.exists(out) and so == "", so[:300])
    check("as root: no temporary directory left", e.leftovers() == [])


def children(pid):
    """The command lines of pid's children (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open("/proc/%s/stat" % d) as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                with open("/proc/%s/cmdline" % d, "rb") as f:
                    out.append(f.read().replace(b"\0", b" ").decode(errors="replace"))
        except (OSError, ValueError, IndexError):
            pass
    return out


def processes_naming(text):
    """Processes whose command line contains text."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open("/proc/%s/cmdline" % d, "rb") as f:
                    if text.encode() in f.read():
                        out.append(d)
            except OSError:
                pass
    return out


def test_sigint(e, want):
    """SIGINT while the first run of `want` (a backend) goes on."""
    p = subprocess.Popen([e.exe, "compare", e.aircraft, "--t-end", "25"], cwd=e.work,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=e.env)
    deadline, seen = time.time() + 60, False
    while time.time() < deadline and p.poll() is None and not seen:
        seen = any(("--backend %s " % want) in c for c in children(p.pid))
        time.sleep(0.01)
    check("SIGINT: the %s run was seen" % want, seen)
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    check("SIGINT during %s: ended by SIGINT" % want, p.returncode == -signal.SIGINT,
          "rc %s: %s" % (p.returncode, err[-800:]))
    time.sleep(0.5)
    check("SIGINT during %s: no run left" % want, processes_naming(e.tmp + "/decosim-") == [],
          str(processes_naming(e.tmp)))
    check("SIGINT during %s: no temporary directory left" % want, e.leftovers() == [],
          str(e.leftovers()))


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory(prefix="deco_compare_") as work:
        e = Env(exe, src, work)
        backends = built_backends(e)
        check("serial and openmp are built", backends[:2] == ["serial", "openmp"], str(backends))
        have_mpirun = shutil.which("mpirun", path=e.env.get("PATH")) is not None
        mpi_built = "mpi" in backends
        if mpi_built and not have_mpirun:
            print("note: mpirun is not on PATH: mpi and hybrid are skipped")
        test_bad_input(e)
        test_aircraft(e, src, backends, have_mpirun)
        test_no_mpirun(e, backends)
        test_jacobi(e, backends, have_mpirun)
        if mpi_built and have_mpirun and os.geteuid() == 0:
            test_root(e)
        else:
            print("skip the root test (not root, or no mpirun)")
        test_sigint(e, "mpi" if mpi_built and have_mpirun else "openmp")
    finish()


if __name__ == "__main__":
    main()
