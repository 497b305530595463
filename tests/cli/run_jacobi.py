#!/usr/bin/env python3
"""coupling = jacobi (co-simulation): each subsystem integrates its own states
over a macro step, reading the others as they were at its start.

- A model whose subsystems read nothing of each other (the aircraft's four
  blocks) gives stage coupling's bits under jacobi, for every method whose
  steps do not change with the macro step (the fixed-step ones, the implicit
  ones and exact).
- The spectral radius of the macro-step map against its closed form on two
  blocks coupled both ways (tests/data/jacobi_pair.deco, exact sub-steps):
  sqrt(e^2 + 9 (1 - e)^2), e = exp(-H), to 1e-12; above 1 (H = 1) the run is
  warned about, below (H = 0.1) it is not.
- The coupling error (max |y_jacobi - y_stage|) falls in proportion to the
  macro step (a first-order hold) on the ring of tests/data/loop8.deco, is
  null with reference none, and is part of the JSON.
- Bad coupling steps are exit 2 with the place named.
- exact under jacobi above the dense limit (a 2400-state chain in 4 parts)
  runs, each subsystem's exponential being small, without a reference, and
  says why; under stage it is refused.
- Under mpirun (when built): backward-euler and exact, which need jacobi on
  mpi, give serial jacobi's JSON (errors, coupling error and radius, all
  computed on rank 0) and CSV.

Usage: run_jacobi.py --decosim PATH --source SRCDIR
"""

import filecmp
import json
import math
import os
import subprocess
import sys
import tempfile

from clitest import arguments, check, finish
from run_backends import MPIRUN_X, mpi_built, mpi_env


def run(exe, args, cwd):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=600)
    return p.returncode, p.stdout, p.stderr


def uncoupled(exe, work, aircraft):
    for m in ["euler", "heun", "rk4", "ab2", "ab3", "backward-euler", "trapezoid", "exact"]:
        a, b = os.path.join(work, "stage.csv"), os.path.join(work, "jacobi.csv")
        base = ["run", aircraft, "--method", m, "--t-end", "5", "--quiet"]
        rc1, _, e1 = run(exe, base + ["-o", a], work)
        rc2, _, e2 = run(exe, base + ["--coupling", "jacobi", "-o", b], work)
        check("aircraft %s: jacobi == stage (nothing coupled)" % m,
              rc1 == 0 and rc2 == 0 and filecmp.cmp(a, b, shallow=False),
              "rc %d %d %s %s" % (rc1, rc2, e1.strip()[-200:], e2.strip()[-200:]))


def radius(exe, work, pair):
    for H, grows in [(0.1, False), (1.0, True)]:
        out = os.path.join(work, "pair.json")
        rc, _, err = run(exe, ["run", pair, "--coupling", "jacobi", "--coupling-step", str(H),
                               "--json", out, "--quiet"], work)
        check("pair H=%g runs" % H, rc == 0, err)
        if rc != 0:
            continue
        d = json.load(open(out))
        e = math.exp(-H)
        want = math.sqrt(e * e + 9.0 * (1.0 - e) ** 2)
        got = d.get("coupling_radius")
        check("pair H=%g: radius %r == closed form %r" % (H, got, want),
              got is not None and abs(got - want) <= 1e-12 * want)
        check("pair H=%g: radius from the eigenvalues" % H,
              d.get("coupling_radius_method") == "eigenvalues")
        check("pair H=%g: coupling_step in the JSON" % H, d.get("coupling_step") == H)
        warned = "makes this model grow" in err
        check("pair H=%g: %s" % (H, "warned" if grows else "not warned"), warned == grows, err)


def coupling_error(exe, work, ring):
    errs = []
    for H in [0.02, 0.04]:
        out = os.path.join(work, "ring.json")
        rc, _, err = run(exe, ["run", ring, "--coupling", "jacobi", "--coupling-step", str(H),
                               "--json", out, "--quiet"], work)
        check("ring H=%g runs" % H, rc == 0, err)
        if rc != 0:
            return
        d = json.load(open(out))
        errs.append([o["coupling_error"] for o in d["outputs"]])
        check("ring H=%g: coupling recorded" % H, d["coupling"] == "jacobi")
    for i, (a, b) in enumerate(zip(errs[0], errs[1])):
        # First order in H: doubling the macro step doubles it (within 15 %).
        ratio = b / a
        check("ring output %d: coupling error first order in H (ratio %.3f)" % (i, ratio),
              1.7 <= ratio <= 2.3)
    out = os.path.join(work, "none.json")
    rc, _, err = run(exe, ["run", ring, "--coupling", "jacobi", "--reference", "none",
                           "--json", out, "--quiet"], work)
    check("ring reference none runs", rc == 0, err)
    if rc == 0:
        d = json.load(open(out))
        check("reference none: coupling_error null",
              all(o["coupling_error"] is None for o in d["outputs"]))
    out = os.path.join(work, "stage.json")
    rc, _, err = run(exe, ["run", ring, "--json", out, "--quiet"], work)
    if rc == 0:
        d = json.load(open(out))
        check("stage: coupling fields null",
              d["coupling_step"] is None and d["coupling_radius"] is None and
              all(o["coupling_error"] is None for o in d["outputs"]))


def refusals(exe, work, ring):
    for val, text in [("0", "--coupling-step must be positive"),
                      ("-1", "--coupling-step must be positive"),
                      ("x", "--coupling-step")]:
        rc, _, err = run(exe, ["run", ring, "--coupling", "jacobi", "--coupling-step", val,
                               "--quiet"], work)
        check("--coupling-step %s refused" % val, rc == 2 and text in err, "rc %d %s" % (rc, err))
    model = os.path.join(work, "bad.deco")
    with open(model, "w") as f:
        f.write("input u = step(1)\nblock G = tf(1 / (s + 1), in = u)\n"
                "simulate t_end = 1, coupling = jacobi, coupling_step = -0.5\n")
    rc, _, err = run(exe, ["run", model, "--quiet"], work)
    check("coupling_step = -0.5 refused at its place",
          rc == 2 and "bad.deco:3:" in err and "coupling_step" in err, "rc %d %s" % (rc, err))


def under_mpi(exe, src, work, ring):
    if not mpi_built(exe):
        print("skip mpi: not built, or no mpirun")
        return
    env = mpi_env(src)
    for m in ["backward-euler", "exact"]:
        base = ["run", ring, "--t-end", "3", "--method", m, "--coupling", "jacobi",
                "--coupling-step", "0.05", "--quiet"]
        sj, sc = os.path.join(work, "s.json"), os.path.join(work, "s.csv")
        mj, mc = os.path.join(work, "m.json"), os.path.join(work, "m.csv")
        rc, _, err = run(exe, base + ["--json", sj, "-o", sc], work)
        check("%s serial jacobi runs" % m, rc == 0, err)
        p = subprocess.run(["mpirun", "--oversubscribe", "-np", "3"] + MPIRUN_X + [exe] + base +
                           ["--backend", "mpi", "--json", mj, "-o", mc], cwd=work,
                           capture_output=True, text=True, timeout=600, env=env)
        check("%s mpi jacobi runs" % m, p.returncode == 0, p.stderr[-400:])
        if rc != 0 or p.returncode != 0:
            continue
        a, b = json.load(open(sj)), json.load(open(mj))
        for k in ("backend", "workers", "wall_s", "comm_share", "sink"):
            a.pop(k)
            b.pop(k)
        check("%s: mpi jacobi JSON == serial's" % m, a == b, "%s\n%s" % (a, b))
        check("%s: mpi jacobi CSV == serial's" % m, filecmp.cmp(sc, mc, shallow=False))
        check("%s: coupling error reported" % m,
              all(o["coupling_error"] is not None and o["coupling_error"] > 0
                  for o in a["outputs"]))


def exact_large(exe, src, work):
    """exact under jacobi above the dense limit: each subsystem's exponential
    is small, the whole one is not: the run goes, without a reference."""
    subprocess.run([sys.executable, os.path.join(src, "bench", "gen_chain.py"), "600", work,
                    "--decompose", "4"], check=True, capture_output=True)
    chain = os.path.join(work, "chain_600.deco")
    out = os.path.join(work, "big.json")
    rc, _, err = run(exe, ["run", chain, "--method", "exact", "--coupling", "jacobi",
                           "--t-end", "0.1", "--step", "0.01", "--json", out, "--quiet"], work)
    check("exact jacobi on 2400 states runs", rc == 0, err)
    check("exact jacobi on 2400 states: says why there is no reference",
          "no reference" in err and "limited to 2000" in err, err)
    if rc == 0:
        d = json.load(open(out))
        check("exact jacobi on 2400 states: reference none", d["reference"] == "none", str(d))
    rc, _, err = run(exe, ["run", chain, "--method", "exact", "--t-end", "0.1", "--step", "0.01",
                           "--quiet"], work)
    check("exact stage on 2400 states: refused", rc != 0 and "limited to 2000" in err, err)


def main():
    exe, src = arguments(__doc__)
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    pair = os.path.join(src, "tests", "data", "jacobi_pair.deco")
    ring = os.path.join(src, "tests", "data", "loop8.deco")
    with tempfile.TemporaryDirectory() as work:
        uncoupled(exe, work, aircraft)
        radius(exe, work, pair)
        coupling_error(exe, work, ring)
        refusals(exe, work, ring)
        under_mpi(exe, src, work, ring)
        exact_large(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
