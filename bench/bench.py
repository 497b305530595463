#!/usr/bin/python3
"""Measure decosim against the hand-written baselines, in one sitting; bench/run.sh
builds everything and calls this.

usage: bench.py --decosim BIN --csr BIN --hand-o2 BIN --hand-o3n BIN --source DIR
                --work DIR --refs DIR [--sizes 10,100,...] [--reps 3] [--out FILE.md]

(a) the aircraft, whole process, with hyperfine: `decosim run examples/aircraft.deco
    --quiet` beside the peers' hand loop on the same problem;
(b) the chain (bench/gen_chain.py N) with rk4, h = 1e-3: `decosim run chain_N.deco
    --reference none --quiet --json - -o out.csv`, the solve time decosim reports
    (wall_s) and the whole process;
(c) csr_hand over the same CSR matrix;
(d) the peers' structured hand loop (hand.c) at -O2 and at -O3 -march=native;
repetitions interleaved (decosim, csr_hand, hand_O2, hand_O3n, then again), medians
reported, so that a ratio comes from one stretch of machine time.  Every tool's
output is compared with the peers' reference solution (ref/chain_N.txt).
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

T_END, H = 10.0, 1e-3
NSTEPS = int(round(T_END / H))
TIMEOUT_S = 600


def run(cmd, cwd=None):
    """(returncode, stdout, stderr, seconds of the whole process)."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S,
                           stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return -1, "", "timed out after %d s" % TIMEOUT_S, time.perf_counter() - t0
    return p.returncode, p.stdout, p.stderr, time.perf_counter() - t0


def load_rows(path, sep=None):
    rows = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line[0] in "#t\"":
                continue
            try:
                rows.append([float(v) for v in line.replace(",", " ").split()])
            except ValueError:
                continue
    return rows


def max_err(path, ref):
    """max |y - ref| over the common grid (1001 samples, 3 outputs), or None."""
    try:
        rows = load_rows(path)
    except OSError:
        return None
    if len(rows) != len(ref) or any(len(r) != len(q) for r, q in zip(rows, ref)):
        return None
    e = 0.0
    for r, q in zip(rows, ref):
        if abs(r[0] - q[0]) > 1e-9:
            return None
        e = max(e, max(abs(a - b) for a, b in zip(r[1:], q[1:])))
    return e


def tool_decosim(a, N, outdir, first):
    model = os.path.join(a.work, "chains", "chain_%d.deco" % N)
    out = os.path.join(outdir, "decosim_%d.csv" % N)
    rc, so, se, wall = run([a.decosim, "run", model, "--reference", "none", "--quiet",
                            "--json", "-", "-o", out])
    if rc != 0:
        return {"error": "exit %d: %s" % (rc, se.strip()[-300:])}
    try:
        solve = float(json.loads(so)["wall_s"])
    except (ValueError, KeyError, TypeError) as e:
        return {"error": "no wall_s in the JSON (%s)" % e}
    return {"t": solve, "process": wall, "out": out}


def tool_timed(binary, args, out):
    """A baseline that prints TIME seconds ... on stdout."""
    rc, so, se, wall = run([binary] + args)
    if rc != 0:
        return {"error": "exit %d: %s" % (rc, se.strip()[-300:])}
    w = so.split()
    try:
        return {"t": float(w[w.index("TIME") + 1]), "process": wall, "out": out}
    except (ValueError, IndexError):
        return {"error": "no TIME in %r" % so[:200]}


def chain_sweep(a):
    res = {}
    outdir = os.path.join(a.work, "out")
    os.makedirs(outdir, exist_ok=True)
    for N in a.sizes:
        prefix = os.path.join(a.work, "chains", "chain_%d" % N)
        tools = {
            "decosim": lambda first, N=N: tool_decosim(a, N, outdir, first),
            "csr_hand": lambda first, N=N: tool_timed(
                a.csr, ["-o", os.path.join(outdir, "csr_%d.txt" % N), prefix],
                os.path.join(outdir, "csr_%d.txt" % N)),
            "hand_O2": lambda first, N=N: tool_timed(
                a.hand_o2, ["chain", str(N), "rk4", "1e-3", os.path.join(outdir, "o2_%d.txt" % N)],
                os.path.join(outdir, "o2_%d.txt" % N)),
            "hand_O3n": lambda first, N=N: tool_timed(
                a.hand_o3n, ["chain", str(N), "rk4", "1e-3",
                             os.path.join(outdir, "o3n_%d.txt" % N)],
                os.path.join(outdir, "o3n_%d.txt" % N)),
        }
        got = {k: [] for k in tools}
        for rep in range(a.reps):
            for name, fn in tools.items():
                if got[name] and "error" in got[name][-1]:
                    continue
                r = fn(rep == 0)
                got[name].append(r)
                print("  N=%-6d %-8s rep %d: %s" % (N, name, rep + 1,
                      "%.4f s" % r["t"] if "t" in r else r["error"]), flush=True)
        ref = load_rows(os.path.join(a.refs, "chain_%d.txt" % N))
        res[N] = {}
        for name, runs in got.items():
            ok = [r for r in runs if "t" in r]
            if not ok:
                res[N][name] = {"error": runs[-1]["error"] if runs else "not run"}
                continue
            res[N][name] = {"t": statistics.median(r["t"] for r in ok),
                            "t_min": min(r["t"] for r in ok),
                            "process": statistics.median(r["process"] for r in ok),
                            "reps": len(ok), "err": max_err(ok[0]["out"], ref)}
    return res


def aircraft(a):
    model = os.path.join(a.source, "examples", "aircraft.deco")
    js = os.path.join(a.work, "aircraft_hyperfine.json")
    cmds = ["%s run %s --quiet" % (a.decosim, model),
            "%s aircraft 0 rk4 1e-3" % a.hand_o2]
    rc, so, se, _ = run(["hyperfine", "--warmup", "3", "--min-runs", "20", "-N",
                         "--export-json", js] + cmds)
    if rc != 0:
        return {"error": (se or so).strip()[-400:]}
    with open(js) as f:
        data = json.load(f)["results"]
    return {"decosim": data[0], "hand_O2": data[1] if len(data) > 1 else None}


def fmt(v, nd=4):
    return "-" if v is None else ("%.*g" % (nd, v))


def machine(a):
    info = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "nproc": os.cpu_count(), "python": platform.python_version()}
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu"] = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        info["cpu"] = "?"
    info["load"] = " ".join("%.2f" % v for v in os.getloadavg())
    rc, so, _, _ = run(["gcc", "--version"])
    info["gcc"] = so.splitlines()[0] if rc == 0 and so else "?"
    info["flags"] = a.flags
    return info


def table(a, info, air, chain):
    L = []
    L.append("Measured %s on %s (nproc %s), load %s before the run; %s." %
             (info["date"], info["cpu"], info["nproc"], info["load"], info["gcc"]))
    L.append("decosim and csr_hand compiled with: `%s`; hand_O2: `gcc -O2`, hand_O3n: "
             "`gcc -O3 -march=native` (peers/build.sh)." % info["flags"])
    L.append("")
    L.append("### Aircraft, whole process (hyperfine, mean +- sd)")
    L.append("")
    if "error" in air:
        L.append("failed: `%s`" % air["error"].replace("\n", " "))
    else:
        L.append("| command | mean ms | sd ms | median ms | min ms | runs |")
        L.append("|---|---|---|---|---|---|")
        for name in ("decosim", "hand_O2"):
            r = air.get(name)
            if r:
                L.append("| %s | %.2f | %.2f | %.2f | %.2f | %d |" % (
                    "decosim run examples/aircraft.deco --quiet" if name == "decosim"
                    else "peers hand_O2 aircraft rk4 1e-3", 1e3 * r["mean"], 1e3 * r["stddev"],
                    1e3 * r["median"], 1e3 * r["min"], len(r["times"])))
    L.append("")
    L.append("### Chain, rk4 h = 1e-3, t in [0, 10] (%d steps), median of %d interleaved runs"
             % (NSTEPS, a.reps))
    L.append("")
    L.append("Times in s (medians): decosim's solve (the JSON's wall_s) and whole process, the "
             "baselines' step loop.  ns = ns per state per step.  \"same, fastest runs\": the "
             "ratio of the two tools' fastest repetitions, less sensitive to a shared machine's "
             "load.  err = max |y - ref| on the grid against peers/ref/chain_N.txt.")
    L.append("")
    L.append("| N | states | decosim solve | decosim process | csr_hand | hand_O2 | hand_O3n "
             "| ns decosim | ns csr_hand | ns hand_O2 | ns hand_O3n | decosim / csr_hand "
             "| same, fastest runs | err decosim | err csr_hand |")
    L.append("|" + "---|" * 15)
    for N in a.sizes:
        r = chain[N]
        n = 4 * N
        def t(k):
            return r[k].get("t")
        def ns(k):
            return None if t(k) is None else 1e9 * t(k) / (n * NSTEPS)
        ratio = t("decosim") / t("csr_hand") if t("decosim") and t("csr_hand") else None
        rmin = (r["decosim"]["t_min"] / r["csr_hand"]["t_min"]
                if ratio is not None else None)
        cells = [str(N), str(n), fmt(t("decosim")), fmt(r["decosim"].get("process")),
                 fmt(t("csr_hand")), fmt(t("hand_O2")), fmt(t("hand_O3n")),
                 fmt(ns("decosim"), 3), fmt(ns("csr_hand"), 3), fmt(ns("hand_O2"), 3),
                 fmt(ns("hand_O3n"), 3), fmt(ratio, 3), fmt(rmin, 3),
                 fmt(r["decosim"].get("err"), 2), fmt(r["csr_hand"].get("err"), 2)]
        L.append("| " + " | ".join(cells) + " |")
    errs = [(N, k, v["error"]) for N in a.sizes for k, v in chain[N].items() if "error" in v]
    if errs:
        L.append("")
        L.append("Failed runs:")
        for N, k, e in errs:
            L.append("- N=%d %s: `%s`" % (N, k, e.replace("\n", " ")[:300]))
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for k in ("--decosim", "--csr", "--hand-o2", "--hand-o3n", "--source", "--work", "--refs"):
        ap.add_argument(k, required=True)
    ap.add_argument("--sizes", default="10,100,1000,10000,100000")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--flags", default="?")
    ap.add_argument("--out")
    a = ap.parse_args()
    a.sizes = [int(s) for s in a.sizes.split(",") if s]
    info = machine(a)
    print("aircraft (hyperfine) ...", flush=True)
    air = aircraft(a)
    print("chain sweep ...", flush=True)
    chain = chain_sweep(a)
    md = table(a, info, air, chain)
    with open(os.path.join(a.work, "results.json"), "w") as f:
        json.dump({"machine": info, "aircraft": air, "chain": chain}, f, indent=1, default=str)
    if a.out:
        with open(a.out, "w") as f:
            f.write(md)
    print()
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
