#!/usr/bin/env python3
"""Every backend gives serial's bits: the same CSV, byte for byte, for every
method that backend takes, on models whose subsystems are independent (the
aircraft's four blocks), coupled both ways in one loop (eight blocks in a
ring, tests/data/loop8.deco) and split by METIS (a 4000-state chain cut into
8 subsystems).  Threads from 1 to 4, double and single precision.  The loops
are threaded however small the model (DECOSIM_OMP_MIN_STATES=0), so that the
comparison is of threaded runs, not of a fallback to one thread.

Also: the choices that cannot run are exit 2 with a message (more threads than
subsystems, a backend not built, an unknown one, a bad thread count).

The sanitizer build (DECO_SANITIZED=1 in the environment) runs the aircraft
and the ring; the METIS case runs in Release.

Usage: run_backends.py --decosim PATH --source SRCDIR
"""

import filecmp
import os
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


def refusals(exe, work, aircraft):
    cases = [
        (["--backend", "openmp", "--threads", "5"], "5 threads but only 4 subsystems"),
        (["--backend", "mpi"], "runs under mpirun"),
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
        short = ["--t-end", "5"]
        battery(exe, work, "aircraft", aircraft, short, METHODS, [1, 2, 3, 4],
                ["double", "single"])
        battery(exe, work, "ring", ring, short, METHODS, [2, 3, 4],
                ["double"] if sanitized else ["double", "single"])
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
    finish()


if __name__ == "__main__":
    main()
