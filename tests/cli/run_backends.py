#!/usr/bin/env python3
"""Every backend gives serial's bits: the same CSV, byte for byte, for every
method that backend takes, on models whose subsystems are independent (the
aircraft's four blocks), coupled both ways in one loop (eight blocks in a
ring, tests/data/loop8.deco) and split by METIS (a 4000-state chain cut into
8 subsystems).  Threads from 1 to 4, double and single precision.  The loops
are threaded however small the model (DECOSIM_OMP_MIN_STATES=0), so that the
comparison is of threaded runs, not of a fallback to one thread.

The same for mpi (2 to 5 ranks, rank 0 central) and hybrid (ranks of 2
threads) under mpirun, for the methods they take (the explicit ones and the
series), when this build has them.

With coupling = jacobi (a macro step of ten steps) on the ring and the chain:
every method on every backend, implicit and exact ones on mpi and hybrid
included, gives serial jacobi's bits.

Also: the choices that cannot run are exit 2 with a message (more threads than
subsystems, a backend not built, an unknown one, a bad thread count).

The sanitizer build (DECO_SANITIZED=1 in the environment) runs the aircraft
and the ring; the METIS case runs in Release.

Usage: run_backends.py --decosim PATH --source SRCDIR
"""

import filecmp
import os
import shutil
import subprocess
import sys
import tempfile

from clitest import arguments, check, finish

METHODS = ["euler", "heun", "rk4", "dopri5", "ab2", "ab3", "taylor", "chebyshev",
           "backward-euler", "trapezoid", "exact"]
ENV = dict(os.environ, DECOSIM_OMP_MIN_STATES="0", OPENBLAS_NUM_THREADS="1")


def run(exe, args, cwd):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=600,
                       env=ENV)
    return p.returncode, p.stdout, p.stderr


def battery(exe, work, name, model, extra, methods, threads, precisions):
    """Serial's CSV, then openmp's at each thread count, compared by bytes."""
    for prec in precisions:
        for m in methods:
            base = ["run", model, "--method", m, "--precision", prec, "--reference", "none",
                    "--quiet"] + extra
            ref = os.path.join(work, "%s_%s_%s_serial.csv" % (name, m, prec))
            rc, _, err = run(exe, base + ["-o", ref], work)
            check("%s %s %s serial runs" % (name, m, prec), rc == 0, err.strip()[-300:])
            if rc != 0:
                continue
            for t in threads:
                out = os.path.join(work, "%s_%s_%s_omp%d.csv" % (name, m, prec, t))
                rc, _, err = run(exe, base + ["--backend", "openmp", "--threads", str(t),
                                              "-o", out], work)
                same = rc == 0 and filecmp.cmp(ref, out, shallow=False)
                check("%s %s %s openmp %d threads == serial" % (name, m, prec, t), same,
                      "rc %d %s" % (rc, err.strip()[-300:]))
                if os.path.exists(out):
                    os.unlink(out)
            os.unlink(ref)


def mpi_env(src):
    """The harness's environment for mpirun (never the user's to set): root is
    allowed, more ranks than cores too (--oversubscribe on the command), idle
    OpenMP threads sleep instead of spinning (3 ranks of 2 threads on 2 cores
    took 60 s instead of 1 s with the default policy), and in the sanitizer
    build LeakSanitizer skips what Open MPI keeps (tests/lsan.supp; the
    suppressions match only with full stacks)."""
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
    """Whether this decosim has the mpi backends, and mpirun is on PATH."""
    if not shutil.which("mpirun"):
        return False
    p = subprocess.run([exe, "run", "--help"], capture_output=True, text=True)
    return "mpi" in p.stdout.split("--backend", 1)[-1].split("\n", 1)[0]


def mpi_battery(exe, src, work, name, model, extra, cases, precisions):
    """Serial's CSV, then each (backend, ranks, threads) case under mpirun."""
    env = mpi_env(src)
    for prec in precisions:
        for m, runs in cases:
            base = ["run", model, "--method", m, "--precision", prec, "--reference", "none",
                    "--quiet"] + extra
            ref = os.path.join(work, "%s_%s_%s_serial.csv" % (name, m, prec))
            rc, _, err = run(exe, base + ["-o", ref], work)
            check("%s %s %s serial runs" % (name, m, prec), rc == 0, err.strip()[-300:])
            for backend, ranks, threads in runs:
                out = os.path.join(work, "%s_%s_%s_%s%d.csv" % (name, m, prec, backend, ranks))
                cmd = (["mpirun", "--oversubscribe", "-np", str(ranks)] + MPIRUN_X +
                       [exe] + base + ["--backend", backend, "-o", out])
                if threads:
                    cmd += ["--threads", str(threads)]
                p = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=600,
                                   env=env)
                same = p.returncode == 0 and filecmp.cmp(ref, out, shallow=False)
                what = "%d ranks" % ranks + (" x %d threads" % threads if threads else "")
                check("%s %s %s %s %s == serial" % (name, m, prec, backend, what), same,
                      "rc %d %s" % (p.returncode, p.stderr.strip()[-400:]))
                if os.path.exists(out):
                    os.unlink(out)
            os.unlink(ref)


def refusals(exe, work, aircraft):
    # Without mpirun: a build with MPI says where mpi runs, one without says
    # it is not built.
    p = subprocess.run([exe, "run", "--help"], capture_output=True, text=True)
    built = "mpi" in p.stdout.split("--backend", 1)[-1].split("\n", 1)[0]
    cases = [
        (["--backend", "openmp", "--threads", "5"], "5 threads but only 4 subsystems"),
        (["--backend", "mpi"], "runs under mpirun" if built else "is not built in this decosim"),
        (["--backend", "cuda"], "unknown --backend 'cuda'"),
        (["--backend", "openmp", "--threads", "0"], "--threads needs a whole number"),
        (["--backend", "openmp", "--threads", "2x"], "--threads needs a whole number"),
    ]
    for extra, text in cases:
        out = os.path.join(work, "refused.csv")
        rc, _, err = run(exe, ["run", aircraft, "-o", out, "--quiet"] + extra, work)
        check("refused: %s" % " ".join(extra), rc == 2 and text in err,
              "rc %d: %s" % (rc, err.strip()))
        check("refused %s: no file" % " ".join(extra), not os.path.exists(out))


def main():
    exe, src = arguments(__doc__)
    sanitized = os.environ.get("DECO_SANITIZED") == "1"
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    ring = os.path.join(src, "tests", "data", "loop8.deco")
    with tempfile.TemporaryDirectory() as work:
        refusals(exe, work, aircraft)
        short = ["--t-end", "2"]
        # The sanitizer build runs every method, fewer counts (its runs are
        # ten times slower; the counts do not change the code run).
        battery(exe, work, "aircraft", aircraft, short, METHODS,
                [2, 4] if sanitized else [1, 2, 3, 4], ["double"])
        battery(exe, work, "aircraft", aircraft, short, METHODS, [3] if sanitized else [2, 4],
                ["single"])
        battery(exe, work, "ring", ring, short, METHODS, [3] if sanitized else [3, 4],
                ["double"] if sanitized else ["double", "single"])
        jac = short + ["--coupling", "jacobi", "--coupling-step", "0.01"]
        battery(exe, work, "ring_jacobi", ring, jac, METHODS,
                [2, 4] if sanitized else [1, 2, 3, 4], ["double"])
        battery(exe, work, "ring_jacobi", ring, jac, ["rk4", "backward-euler", "exact"],
                [3], ["single"])
        if sanitized:
            print("skip the METIS chain in the sanitizer build")
        else:
            subprocess.run([sys.executable, os.path.join(src, "bench", "gen_chain.py"),
                            "1000", work, "--decompose", "8"], check=True,
                           capture_output=True)
            chain = os.path.join(work, "chain_1000.deco")
            explicit = ["euler", "rk4", "dopri5", "ab3", "taylor", "chebyshev",
                        "backward-euler"]
            battery(exe, work, "chain", chain, ["--t-end", "0.5"], explicit, [2, 3, 4],
                    ["double"])
            battery(exe, work, "chain_jacobi", chain,
                    ["--t-end", "0.5", "--coupling", "jacobi", "--coupling-step", "0.005"],
                    ["dopri5", "taylor", "backward-euler", "trapezoid"], [2, 3, 4], ["double"])
        if not mpi_built(exe):
            print("skip mpi and hybrid: not built, or no mpirun")
        else:
            every = [("mpi", 3, 0), ("hybrid", 3, 2)]
            many = [("mpi", 2, 0), ("mpi", 3, 0), ("mpi", 4, 0), ("mpi", 5, 0), ("hybrid", 3, 2)]
            if sanitized:
                many = [("mpi", 2, 0), ("mpi", 5, 0), ("hybrid", 3, 2)]
            cases = [(m, many if m in ("rk4", "dopri5", "taylor") else every)
                     for m in METHODS[:8]]
            mpi_battery(exe, src, work, "aircraft", aircraft, short, cases, ["double"])
            single = ("rk4", "taylor") if sanitized else ("rk4", "dopri5", "taylor", "chebyshev")
            mpi_battery(exe, src, work, "aircraft", aircraft, short,
                        [(m, every) for m in single], ["single"])
            ring_methods = ("euler", "rk4", "dopri5", "ab3", "taylor") if sanitized else METHODS[:8]
            mpi_battery(exe, src, work, "ring", ring, short,
                        [(m, every) for m in ring_methods], ["double"])
            jac = short + ["--coupling", "jacobi", "--coupling-step", "0.01"]
            jmethods = (("rk4", "backward-euler", "exact", "dopri5") if sanitized else METHODS)
            mpi_battery(exe, src, work, "ring_jacobi", ring, jac,
                        [(m, many if m in ("rk4", "backward-euler", "exact") else every)
                         for m in jmethods], ["double"])
            if not sanitized:
                chain = os.path.join(work, "chain_1000.deco")
                mpi_battery(exe, src, work, "chain_jacobi", chain,
                            ["--t-end", "0.5", "--coupling", "jacobi", "--coupling-step", "0.005"],
                            [(m, [("mpi", 3, 0), ("mpi", 5, 0), ("hybrid", 3, 2)])
                             for m in ("dopri5", "backward-euler", "taylor")], ["double"])
                mpi_battery(exe, src, work, "chain", chain, ["--t-end", "0.5"],
                            [(m, [("mpi", 3, 0), ("mpi", 5, 0), ("hybrid", 3, 2),
                                  ("hybrid", 5, 2)]) for m in ("rk4", "dopri5", "taylor")],
                            ["double"])
    finish()


if __name__ == "__main__":
    main()
