#!/usr/bin/python3
"""The observation pipeline's cost: the sink thread and the CSV against the
same run with no sink, and the real-time pacing's lateness, in one sitting.

usage: observe.py --decosim BIN [--old BIN] [--reps 5] [--work DIR] [--out FILE.md]
                  [--realtime-s 60]

1. Narrow: the chain of N = 10^4 blocks (bench/gen_chain.py 10000), its 3
   outputs at dt_out = 0.01, rk4 h = 1e-3, t_end 10, --reference none: no sink,
   against -o CSV.  The measure is the run's wall_s (the producer: the
   integration with the samples handed to the sink thread); target: at most 5 %
   more.
2. Wide: the same chain with every block's first state an output (10^4
   outputs, gen_chain.py --every-output), dt_out = h = 1e-3, t_end 1: no sink,
   against -o CSV.  Reported: wall_s, the time the producer waited on a full
   queue (sink.wait_s, target at most 25 % of wall_s), the drain after the
   integration (sink.drain_s), the whole process, and the CSV's throughput in
   cells/s and MB/s over wall_s + drain_s (from the first sample to the last
   byte).
   With --old (a decosim built before the sink thread, writing from the
   producer with printf), the same wide run for the before/after ratio.
3. Real time: the aircraft at 100 Hz (--realtime, dt_out 0.01) for
   --realtime-s seconds: frames, overruns, lateness p50/p99/max from the
   JSON.  Shared machine: the figures are this sitting's.

Repetitions are interleaved (no sink, CSV, old, then again); medians reported.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def run(cmd, cwd):
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    took = time.monotonic() - t0
    if p.returncode != 0:
        sys.exit("observe.py: %s failed (%d): %s" % (" ".join(cmd), p.returncode, p.stderr))
    return took


def one(exe, model, work, tag, csv):
    js = os.path.join(work, tag + ".json")
    cmd = [exe, "run", model, "--reference", "none", "--quiet", "--json", js]
    out = None
    if csv:
        out = os.path.join(work, tag + ".csv")
        cmd += ["-o", out]
    took = run(cmd, work)
    d = json.load(open(js))
    sink = d.get("sink") or {}
    size = os.path.getsize(out) if out else 0
    if out:
        os.unlink(out)
    return {"wall": d["wall_s"], "wait": sink.get("wait_s"), "drain": sink.get("drain_s"),
            "process": took, "bytes": size, "samples": round(d["t_end"] / d["dt_out"]) + 1,
            "outputs": len(d["outputs"])}


def med(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None]
    return statistics.median(vals) if vals else float("nan")


def low(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None]
    return min(vals) if vals else float("nan")


def pipeline(exe, old, model, work, reps):
    plain, csv, olds = [], [], []
    for _ in range(reps):
        plain.append(one(exe, model, work, "plain", False))
        csv.append(one(exe, model, work, "csv", True))
        if old:
            olds.append(one(old, model, work, "old", True))
    return plain, csv, olds


def realtime(exe, work, seconds):
    js = os.path.join(work, "rt.json")
    aircraft = os.path.join(ROOT, "examples", "aircraft.deco")
    run([exe, "run", aircraft, "--t-end", str(seconds), "--dt-out", "0.01", "--realtime",
         "--reference", "none", "--quiet", "--json", js], work)
    return json.load(open(js))["realtime"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--decosim", required=True)
    ap.add_argument("--old", help="a decosim without the sink thread, for before/after")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--work")
    ap.add_argument("--out")
    ap.add_argument("--realtime-s", type=float, default=60.0)
    a = ap.parse_args()
    exe = os.path.abspath(a.decosim)
    old = os.path.abspath(a.old) if a.old else None
    work = a.work or tempfile.mkdtemp(prefix="deco-observe-")
    gen = os.path.join(HERE, "gen_chain.py")
    subprocess.run([sys.executable, gen, "10000", work], check=True)
    subprocess.run([sys.executable, gen, "10000", work, "--every-output"], check=True)
    lines = ["# Observation pipeline, %s" % time.strftime("%Y-%m-%d %H:%M"),
             "", "decosim: %s; %d repetitions, interleaved, medians." % (exe, a.reps), ""]

    # The narrow run's wall_s jumps between two levels 10 % apart from run to
    # run (seen with and without a sink), so it gets more repetitions and
    # its minima too.
    plain, csv, _ = pipeline(exe, None, os.path.join(work, "chain_10000.deco"), work,
                             2 * a.reps - 1)
    w0, w1 = med(plain, "wall"), med(csv, "wall")
    m0, m1 = low(plain, "wall"), low(csv, "wall")
    lines += ["## Narrow: chain N = 1e4, 3 outputs, dt_out 0.01, t_end 10", "",
              "| run | wall_s median | wall_s min | sink wait_s | drain_s | process s |",
              "|---|---|---|---|---|---|",
              "| no sink | %.3f | %.3f | - | - | %.2f |" % (w0, m0, med(plain, "process")),
              "| -o CSV | %.3f | %.3f | %.4f | %.4f | %.2f |"
              % (w1, m1, med(csv, "wait"), med(csv, "drain"), med(csv, "process")),
              "", "pipeline cost: %+.1f %% of wall_s by the medians, %+.1f %% by the minima "
              "(target <= 5 %%)" % (100 * (w1 / w0 - 1), 100 * (m1 / m0 - 1)), ""]

    plain, csv, olds = pipeline(exe, old, os.path.join(work, "chain_10000_all.deco"), work,
                                a.reps)
    w0, w1 = med(plain, "wall"), med(csv, "wall")
    wait, drain = med(csv, "wait"), med(csv, "drain")
    cells = csv[0]["samples"] * (csv[0]["outputs"] + 1)
    span = w1 + drain
    lines += ["## Wide: chain N = 1e4, 1e4 outputs, dt_out = h = 1e-3, t_end 1", "",
              "| run | wall_s | sink wait_s | drain_s | process s |",
              "|---|---|---|---|---|",
              "| no sink | %.3f | - | - | %.2f |" % (w0, med(plain, "process")),
              "| -o CSV | %.3f | %.3f | %.3f | %.2f |" % (w1, wait, drain, med(csv, "process"))]
    if olds:
        lines.append("| -o CSV, before the sink thread | %.3f | - | - | %.2f |"
                     % (med(olds, "wall"), med(olds, "process")))
    lines += ["",
              "producer waiting: %.1f %% of wall_s (target <= 25 %%)" % (100 * wait / w1),
              "CSV: %d cells, %.1f MB in %.3f s (wall_s + drain_s): %.3g cells/s, %.0f MB/s"
              % (cells, csv[0]["bytes"] / 1e6, span, cells / span, csv[0]["bytes"] / 1e6 / span),
              ""]
    if olds:
        lines += ["before/after: wall_s %.2fx, whole process %.2fx"
                  % (med(olds, "wall") / w1, med(olds, "process") / med(csv, "process")), ""]

    if a.realtime_s > 0:
        rt = realtime(exe, work, a.realtime_s)
        lines += ["## Real time: the aircraft at 100 Hz for %g s" % a.realtime_s, "",
                  "frames %d, overruns %d, lateness p50 %.0f us, p99 %.0f us, max %.0f us"
                  % (rt["frames"], rt["overruns"], rt["lateness_p50_us"], rt["lateness_p99_us"],
                     rt["lateness_max_us"]), ""]
    text = "\n".join(lines)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
