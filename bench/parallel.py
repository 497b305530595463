#!/usr/bin/python3
"""The parallel backends on the benchmark chain, in one sitting: speed-up over
serial, the whole process beside the solve, memory per process, and the check
that every backend wrote serial's bytes.

usage: parallel.py --decosim BIN [--n 100000] [--t-end 2] [--reps 3] [--work DIR]
                   [--peers DIR] [--out FILE.md]

The chain (bench/gen_chain.py N --decompose 4: 4N states in 4 METIS subsystems),
rk4 at h = 1e-3 with --reference none, run on serial, openmp (2 threads), mpi
(3 ranks: rank 0 central, 2 computing) and hybrid (3 ranks x 2 threads), the
repetitions interleaved (serial, openmp, mpi, hybrid, then again) so that each
ratio comes from one stretch of machine time; medians reported.  taylor
(rtol 1e-6) runs once per backend for the byte comparison.  With --peers (the
peers' directory, built with its build.sh), the peers' hand loop (hand_O2) and
ARKODE's rk4pad on 2 OpenMP threads run at the same N in the same sitting.

backward-euler (SuiteSparse KLU) at h = 1e-3, --reference none, interleaved
the same way: stage coupling on serial and openmp (2 threads; the solve of the
whole system on one thread), and coupling = jacobi (macro step = h) on serial,
openmp 2, mpi 3 and hybrid 3x2 (each subsystem's factorisation and solve on the
worker that holds it); every jacobi CSV compared with serial jacobi's.  Then one
jacobi run on mpi 3 with the reference (the estimate: stage at h/2) for its
coupling_error and error against the estimate.

Times: `solve` is the run's wall_s (its JSON), `process` the whole command
(mpirun's start-up included).  ns/state/step = 1e9 solve / (states * steps).
RSS: the largest resident set of each process (/usr/bin/time -f %M around each
rank).
"""
import argparse
import filecmp
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMP_WAIT_POLICY": "passive"}


def backends(n_cores):
    """(name, command prefix, extra decosim args, processes) per backend."""
    time_ = ["/usr/bin/time", "-f", "RSS %M"]
    mpirun = ["mpirun", "-x", "OMP_WAIT_POLICY"]
    over = ["--oversubscribe"]
    return [
        ("serial", time_, [], 1),
        ("openmp 2", time_, ["--backend", "openmp", "--threads", "2"], 1),
        ("mpi 3", mpirun + over + ["-np", "3"] + time_, ["--backend", "mpi"], 3),
        ("hybrid 3x2", mpirun + over + ["-np", "3"] + time_,
         ["--backend", "hybrid", "--threads", "2"], 3),
    ]


def be_rows():
    """(name, backend row, extra args) of the backward-euler section."""
    jac = ["--coupling", "jacobi"]
    return [("stage serial", "serial", []), ("stage openmp 2", "openmp 2", []),
            ("jacobi serial", "serial", jac), ("jacobi openmp 2", "openmp 2", jac),
            ("jacobi mpi 3", "mpi 3", jac), ("jacobi hybrid 3x2", "hybrid 3x2", jac)]


def run_one(decosim, prefix, extra, model, method, out, js, t_end, env, ref="none"):
    cmd = prefix + [decosim, "run", model, "--method", method, "--reference", ref,
                    "--quiet", "--t-end", str(t_end), "-o", out, "--json", js] + extra
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit("failed: %s\n%s" % (" ".join(cmd), p.stderr[-2000:]))
    with open(js) as f:
        doc = json.load(f)
    rss = [int(v) for v in re.findall(r"RSS (\d+)", p.stderr)]
    return doc, wall, rss


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--n", type=int, default=100000)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--work")
    ap.add_argument("--peers")
    ap.add_argument("--out")
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    work = a.work or tempfile.mkdtemp(prefix="decosim-par-")
    os.makedirs(work, exist_ok=True)
    subprocess.run([sys.executable, os.path.join(here, "gen_chain.py"), str(a.n), work,
                    "--decompose", "4"], check=True, capture_output=True)
    model = os.path.join(work, "chain_%d.deco" % a.n)
    env = dict(os.environ, **MPI_ENV)
    cores = os.cpu_count() or 1
    bks = backends(cores)
    states, steps = 4 * a.n, int(round(a.t_end / 1e-3))
    res = {b[0]: {"solve": [], "process": [], "rss": []} for b in bks}
    peers = {}
    for rep in range(a.reps):
        for name, prefix, extra, nproc in bks:
            out = os.path.join(work, "rk4_%s.csv" % name.replace(" ", "_"))
            js = out[:-4] + ".json"
            doc, wall, rss = run_one(a.decosim, prefix, extra, model, "rk4", out, js, a.t_end,
                                     env)
            res[name]["solve"].append(doc["wall_s"])
            res[name]["process"].append(wall)
            res[name]["rss"] = rss
            res[name]["workers"] = doc["workers"]
            c = doc.get("comm_share")
            res[name].setdefault("comm", []).append(c)
            print("rep %d %-11s solve %.3f s process %.3f s rss %s" %
                  (rep, name, doc["wall_s"], wall, rss), flush=True)
        if a.peers:
            for tool, args in (("hand_O2", ["hand_O2", "chain", str(a.n), "rk4", "1e-3"]),
                               ("ark_rk4pad omp2", ["sundials", "chain", str(a.n), "ark_rk4pad",
                                                    "1e-3", "2"])):
                p = subprocess.run(["/usr/bin/python3", os.path.join(a.peers, "bench.py"), "one"] +
                                   args, capture_output=True, text=True, cwd=a.peers,
                                   timeout=3600)
                peers.setdefault(tool, []).append(p.stdout.strip().splitlines()[-1:] or
                                                  [p.stderr[-300:]])
                print("rep %d %s: %s" % (rep, tool, peers[tool][-1]), flush=True)
    # The bytes: rk4 from the last repetition, taylor once per backend.
    same = {}
    ref = os.path.join(work, "rk4_serial.csv")
    for name, *_ in bks[1:]:
        same[("rk4", name)] = filecmp.cmp(ref, os.path.join(work, "rk4_%s.csv" %
                                                            name.replace(" ", "_")), False)
    for name, prefix, extra, nproc in bks:
        out = os.path.join(work, "taylor_%s.csv" % name.replace(" ", "_"))
        run_one(a.decosim, prefix, extra, model, "taylor", out, out[:-4] + ".json", a.t_end, env)
    tref = os.path.join(work, "taylor_serial.csv")
    for name, *_ in bks[1:]:
        same[("taylor", name)] = filecmp.cmp(tref, os.path.join(
            work, "taylor_%s.csv" % name.replace(" ", "_")), False)
    base = statistics.median(res["serial"]["solve"])
    lines = ["| backend | workers | solve s (median) | reps | process s | ns/state/step | "
             "speed-up (solve) | RSS MB per process | MPI calls (share of a computing rank's run) | "
             "rk4 CSV == serial | taylor CSV == serial |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, *_ in bks:
        r = res[name]
        med = statistics.median(r["solve"])
        cm = [c for c in r.get("comm", []) if c]
        comm = ("%.1f-%.1f %%" % (100 * statistics.median(c["min"] for c in cm),
                                  100 * statistics.median(c["max"] for c in cm))) if cm else ""
        lines.append("| %s | %s | %.3f | %s | %.3f | %.2f | %.2f | %s | %s | %s | %s |" % (
            name, r.get("workers"), med, ", ".join("%.3f" % v for v in r["solve"]),
            statistics.median(r["process"]), 1e9 * med / (states * steps), base / med,
            ", ".join("%.0f" % (k / 1024) for k in r["rss"]), comm,
            "" if name == "serial" else ("yes" if same[("rk4", name)] else "NO"),
            "" if name == "serial" else ("yes" if same[("taylor", name)] else "NO")))
    # backward-euler: stage and jacobi.
    bk = {b[0]: b for b in bks}
    ber = {r[0]: {"solve": [], "process": []} for r in be_rows()}
    for rep in range(a.reps):
        for name, row, jx in be_rows():
            _, prefix, extra, _ = bk[row]
            out = os.path.join(work, "be_%s.csv" % name.replace(" ", "_"))
            doc, wall, rss = run_one(a.decosim, prefix, extra + jx, model, "backward-euler", out,
                                     out[:-4] + ".json", a.t_end, env)
            ber[name]["solve"].append(doc["wall_s"])
            ber[name]["process"].append(wall)
            ber[name]["rss"] = rss
            ber[name]["comm"] = doc.get("comm_share")
            print("rep %d be %-18s solve %.3f s process %.3f s rss %s" %
                  (rep, name, doc["wall_s"], wall, rss), flush=True)
    jref = os.path.join(work, "be_jacobi_serial.csv")
    sref = os.path.join(work, "be_stage_serial.csv")
    be_base = statistics.median(ber["stage serial"]["solve"])
    lines += ["", "backward-euler (KLU), h = 1e-3:", "",
              "| run | solve s (median) | reps | process s | speed-up over stage serial | "
              "RSS MB per process | MPI calls | CSV == serial of its coupling |",
              "|---|---|---|---|---|---|---|---|"]
    for name, row, jx in be_rows():
        r = ber[name]
        med = statistics.median(r["solve"])
        ref_csv = jref if jx else sref
        out = os.path.join(work, "be_%s.csv" % name.replace(" ", "_"))
        same_be = "" if out == ref_csv else ("yes" if filecmp.cmp(ref_csv, out, False) else "NO")
        c = r.get("comm")
        comm = "%.1f-%.1f %%" % (100 * c["min"], 100 * c["max"]) if c else ""
        lines.append("| %s | %.3f | %s | %.3f | %.2f | %s | %s | %s |" % (
            name, med, ", ".join("%.3f" % v for v in r["solve"]),
            statistics.median(r["process"]), be_base / med,
            ", ".join("%.0f" % (k / 1024) for k in r["rss"]), comm, same_be))
    _, prefix, extra, _ = bk["mpi 3"]
    out = os.path.join(work, "be_jacobi_ref.csv")
    t0 = time.perf_counter()
    doc, wall, _ = run_one(a.decosim, prefix, extra + ["--coupling", "jacobi"], model,
                           "backward-euler", out, out[:-4] + ".json", a.t_end, env,
                           ref="estimate")
    lines += ["", "jacobi on mpi 3 with the reference (estimate) and the stage run beside it: "
              "process %.3f s, coupling radius %s (%s)" % (
                  wall, doc.get("coupling_radius"), doc.get("coupling_radius_method")), ""]
    lines += ["| output | coupling_error | max_abs_error (vs estimate) |", "|---|---|---|"]
    for o in doc["outputs"]:
        cells = [o[k] for k in ("coupling_error", "max_abs_error")]
        lines.append("| %s | %s | %s |" % (o["name"], *("null" if v is None else "%.3g" % v
                                                          for v in cells)))
    text = "\n".join(lines)
    if peers:
        text += "\n\nPeers at the same N, same sitting (bench.py one; t_end 10 s):\n"
        for tool, rows in peers.items():
            text += "\n- %s: %s" % (tool, "; ".join(" ".join(r) for r in rows))
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    if not a.work:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
