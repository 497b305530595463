#!/usr/bin/python3
"""The seed paper's Table 1 (y at t = 25 s from its DM, SM and hybrid runs) beside
decosim's exact values, read from `decosim run --method exact --json -` on stdin.
Usage: build/decosim run examples/aircraft.deco --method exact --json - 2>/dev/null |
       /usr/bin/python3 scripts/table1.py"""
import json
import sys

# Table 1 of the paper, rows for equations 17, 18, 23, 24 (DM, SM, HYBRID).
PAPER = {"dV_fuel": (31.0192, 31.0174, 31.0178),
         "dV_elevator": (-15.6142, -15.6134, -15.6151),
         "dalpha_fuel": (-0.1237, -0.1247, -0.1248),
         "dalpha_elev": (-0.0714, -0.0721, -0.0705)}

run = json.load(sys.stdin)
print("| output | exact y(25) | DM | SM | hybrid | largest |paper| vs |exact| |")
print("|---|---|---|---|---|---|")
for o in run["outputs"]:
    e, p = o["final"], PAPER[o["name"]]
    cells = ["%g (%+.4g)" % (v, v - e) for v in p]
    worst = max(abs(abs(v) - abs(e)) / abs(e) for v in p)
    sign = "" if all((v > 0) == (e > 0) for v in p) else ", wrong sign"
    print("| %s | %.10g | %s | %.2f %%%s |" % (o["name"], e, " | ".join(cells), 100 * worst, sign))
