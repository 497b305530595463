#!/usr/bin/env python3
"""run --realtime: output frames paced to the wall clock.

- t_end = 5 at dt_out = 0.01 (501 frames) takes at least 5.0 s, as a whole
  process and as the run's own wall_s plus the sink thread's drain (the
  simulation stays within 4 frames of the clock), and the JSON's realtime object says
  501 frames, the factor and non-negative lateness figures (p50 <= p99 <= max).
- --realtime=4 takes at least a quarter of t_end; the CSV is the unpaced
  run's, byte for byte (pacing changes when, not what).
- Usage errors, exit 2: --realtime=0, --realtime=x, --overrun without
  --realtime, an unknown --overrun.

Usage: run_realtime.py --decosim PATH --source SRCDIR
"""

import filecmp
import json
import os
import subprocess
import tempfile
import time

from clitest import arguments, check, finish


def run(exe, args, cwd):
    t0 = time.monotonic()
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def main():
    exe, src = arguments(__doc__)
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    with tempfile.TemporaryDirectory() as work:
        js = os.path.join(work, "rt.json")
        rc, out, err, took = run(exe, ["run", aircraft, "--t-end", "5", "--dt-out", "0.01",
                                       "--realtime", "--json", js], work)
        check("--realtime runs", rc == 0, err)
        check("501 frames of 0.01 s take at least 5.0 s (%.3f s)" % took, took >= 5.0)
        if rc == 0:
            d = json.load(open(js))
            r = d.get("realtime") or {}
            check("JSON realtime: 501 frames, factor 1, catchup",
                  r.get("frames") == 501 and r.get("factor") == 1.0 and
                  r.get("overrun") == "catchup", str(r))
            check("JSON realtime: 0 <= p50 <= p99 <= max",
                  0 <= r["lateness_p50_us"] <= r["lateness_p99_us"] <= r["lateness_max_us"],
                  str(r))
            # The producer stays within 4 frames (0.04 s) of the clock; the
            # rest is the sink thread's drain.
            sk = d.get("sink") or {}
            check("the run's wall_s is at least 4.96 s (%.3f)" % d["wall_s"], d["wall_s"] >= 4.96)
            check("wall_s + the sink's drain_s is at least 5.0 s (%s)" % sk,
                  d["wall_s"] + sk.get("drain_s", 0) >= 5.0)
            check("the summary says real time", "real time  x1 (catchup): 501 frames" in out, out)
        a, b = os.path.join(work, "paced.csv"), os.path.join(work, "plain.csv")
        rc, _, err, took = run(exe, ["run", aircraft, "--t-end", "2", "--realtime=4",
                                     "--overrun", "skip", "-o", a, "--quiet"], work)
        check("--realtime=4 takes at least 0.5 s (%.3f s)" % took, rc == 0 and took >= 0.5, err)
        rc2, _, err2, _ = run(exe, ["run", aircraft, "--t-end", "2", "-o", b, "--quiet"], work)
        check("paced CSV == unpaced CSV", rc == 0 and rc2 == 0 and filecmp.cmp(a, b, False))
        rc, _, err, _ = run(exe, ["run", aircraft, "--t-end", "1", "--json", js, "--quiet"], work)
        check("unpaced: realtime null", rc == 0 and json.load(open(js))["realtime"] is None)
        for args, text in [(["--realtime=0"], "must be positive"),
                           (["--realtime=x"], "--realtime"),
                           (["--overrun", "skip"], "needs --realtime"),
                           (["--realtime", "--overrun", "late"], "unknown --overrun")]:
            rc, _, err, _ = run(exe, ["run", aircraft, "--t-end", "1"] + args, work)
            check("refused: %s" % " ".join(args), rc == 2 and text in err, err)
    finish()


if __name__ == "__main__":
    main()
