#!/usr/bin/env python3
"""decosim under mpirun as a user starts it: what is refused, and what a
signal or a lost rank leaves.

  * exit 2 with a message: --backend mpi without mpirun, with one rank, a
    serial backend under mpirun, more workers than subsystems, an implicit
    method or exact on mpi, a model that does not parse (file:line:col, from
    rank 0 alone);
  * SIGINT or SIGTERM to mpirun: Open MPI 4.1 sends every rank SIGCONT,
    SIGTERM a second later and SIGKILL a second after that (seen with strace
    -e trace=kill on mpirun); rank 0 cuts its partial CSV to whole lines and
    names it within 0.5 s of its SIGTERM, no final file exists, the job's
    status is non-zero, and no rank is left after 10 s;
  * a computing rank killed (SIGKILL): the same, mpirun's own message names
    the dead rank.

Skipped when this decosim has no mpi backend or mpirun is missing.

Usage: run_mpi.py --decosim PATH --source SRCDIR
"""

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

from clitest import arguments, check, finish, partials
from run_backends import mpi_built, mpi_env, MPIRUN_X

# Long enough to be stopped in the middle: 2e7 steps, 2e6 samples.
LONG = ("input u = step(1)\nblock g = tf(1 / (s + 1), in = u)\n"
        "block k = tf(2 / (s^2 + s + 2), in = u)\n"
        "simulate t_end = 2000, h = 1e-4, dt_out = 1e-3\n")


# Open MPI 4.1's mpirun sends SIGTERM one second after SIGCONT.
MPIRUN_TERM_DELAY = 1.0


def mpirun(exe, np, args, cwd, env, timeout=120):
    cmd = ["mpirun", "--oversubscribe", "-np", str(np)] + MPIRUN_X + [exe] + args
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    return p.returncode, p.stdout, p.stderr


def refusals(exe, src, work, env):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    plain = dict(env)
    for k in list(plain):
        if k.startswith("OMPI_COMM") or k.startswith("PMIX") or k.startswith("PMI_"):
            del plain[k]
    p = subprocess.run([exe, "run", aircraft, "--backend", "mpi"], cwd=work,
                       capture_output=True, text=True, env=plain, timeout=60)
    check("--backend mpi without mpirun: exit 2 naming mpirun",
          p.returncode == 2 and "runs under mpirun" in p.stderr, p.stderr)
    cases = [
        (1, ["--backend", "mpi"], "needs at least 2 ranks"),
        (2, [], "under mpirun the backend is mpi or hybrid"),
        (2, ["--backend", "openmp"], "under mpirun the backend is mpi or hybrid"),
        (6, ["--backend", "mpi"], "5 workers (5 computing ranks x 1 threads) but only 4"),
        (3, ["--backend", "hybrid", "--threads", "3"], "6 workers (2 computing ranks x 3"),
        (3, ["--backend", "mpi", "--method", "backward-euler"], "needs coupling = jacobi"),
        (3, ["--backend", "mpi", "--method", "exact"], "needs coupling = jacobi"),
    ]
    for np, extra, text in cases:
        out = os.path.join(work, "refused.csv")
        rc, so, err = mpirun(exe, np, ["run", aircraft, "-o", out, "--quiet"] + extra, work, env)
        what = "mpirun -np %d %s" % (np, " ".join(extra) or "(serial)")
        check(what + ": exit 2 with the message", rc == 2 and text in err,
              "rc %d: %s" % (rc, err.strip()[-400:]))
        check(what + ": printed once", err.count(text) == 1, err)
        check(what + ": no file", not os.path.exists(out) and not partials(work, "refused.csv"))
    bad = os.path.join(work, "bad.deco")
    with open(bad, "w") as f:
        f.write("input u = step(1)\nblock g = tf(1 / (s + , in = u)\n")
    rc, so, err = mpirun(exe, 3, ["run", bad, "--backend", "mpi"], work, env)
    check("a bad model under mpirun: exit 2 at file:line:col, once",
          rc == 2 and err.count("bad.deco:2:") == 1, "rc %d: %s" % (rc, err))


def rank_pids(mpirun_pid):
    """{rank: pid} of the decosim processes mpirun started."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open("/proc/%s/environ" % pid, "rb") as f:
                env = f.read().split(b"\0")
            with open("/proc/%s/stat" % pid) as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except OSError:
            continue
        if ppid != mpirun_pid:
            continue
        for e in env:
            if e.startswith(b"OMPI_COMM_WORLD_RANK="):
                out[int(e.split(b"=", 1)[1])] = int(pid)
    return out


def stopped(exe, work, env, how):
    """Start a long run on 3 ranks, stop it by `how`, and check what is left."""
    model = os.path.join(work, "long.deco")
    with open(model, "w") as f:
        f.write(LONG)
    out = os.path.join(work, "long_%s.csv" % how)
    cmd = (["mpirun", "--oversubscribe", "-np", "3"] + MPIRUN_X +
           [exe, "run", model, "--backend", "mpi", "-o", out, "--quiet", "--reference", "none"])
    p = subprocess.Popen(cmd, cwd=work, stderr=subprocess.PIPE, text=True, env=env)
    lines = []

    def reader():
        for line in p.stderr:
            lines.append((time.monotonic(), line))
    th = threading.Thread(target=reader)
    th.start()
    # Running once the partial file holds samples.
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        got = partials(work, os.path.basename(out))
        if got and os.path.getsize(os.path.join(work, got[0])) > 100000:
            break
        time.sleep(0.05)
    ranks = rank_pids(p.pid)
    t0 = time.monotonic()
    wall0 = time.time()
    if how == "sigint":
        p.send_signal(signal.SIGINT)
    elif how == "sigterm":
        p.send_signal(signal.SIGTERM)
    else:
        os.kill(ranks.get(1, p.pid), signal.SIGKILL)
    try:
        rc = p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        rc = p.wait()
    th.join()
    text = "".join(l for _, l in lines)
    check("%s: the job's status is non-zero" % how, rc != 0, str(rc))
    check("%s: rank 0 names its partial file" % how, "partial output left in" in text, text)
    check("%s: no final file" % how, not os.path.exists(out))
    left = partials(work, os.path.basename(out))
    # mpirun forwards rank 0's messages when the job ends; the cut's time
    # is the file's: its last change, cut to whole lines.
    cut = os.stat(os.path.join(work, left[0])).st_mtime - wall0 if left else None
    check("%s: rank 0 has cut its partial file within 0.5 s of mpirun's SIGTERM" % how,
          cut is not None and cut - MPIRUN_TERM_DELAY <= 0.5,
          "%s s after the event, %g s of it mpirun's delay" % (cut, MPIRUN_TERM_DELAY))
    whole = False
    if left:
        with open(os.path.join(work, left[0]), "rb") as f:
            data = f.read()
        whole = data.endswith(b"\n") and data.count(b"\n") > 1
    check("%s: the partial file holds whole lines" % how, whole, str(left))
    if how == "sigkill":
        check("sigkill: mpirun names the dead rank", "rank 1" in text and "signal 9" in text,
              text[-500:])
    def living():
        out = []
        for pid in ranks.values():
            try:
                with open("/proc/%d/stat" % pid) as f:
                    if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                        out.append(pid)
            except OSError:
                pass
        return out
    alive = living()
    while alive and time.monotonic() - t0 < 10.0:
        time.sleep(0.1)
        alive = living()
    check("%s: no rank is left after 10 s" % how, not alive, str(alive))
    for name in left:
        os.unlink(os.path.join(work, name))


def main():
    exe, src = arguments(__doc__)
    if not mpi_built(exe):
        print("skip: this decosim has no mpi backend, or mpirun is missing")
        finish()
        return
    env = mpi_env(src)
    with tempfile.TemporaryDirectory() as work:
        refusals(exe, src, work, env)
        for how in ("sigint", "sigterm", "sigkill"):
            stopped(exe, work, env, how)
    finish()


if __name__ == "__main__":
    main()
