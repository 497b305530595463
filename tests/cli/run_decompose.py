#!/usr/bin/env python3
"""Tests of `decosim decompose`: the subsystems, couplings, placement and
pattern of A, as text and as JSON.

References are by hand: the aircraft is four independent fourth-order blocks in
companion form (7 nonzeros each: three ones on the superdiagonal and the four
coefficients of D(s) in the last row); the ring is eight blocks in a loop closed
through a sum, whose couplings are g8 -> g1 and g(k-1) -> gk, with two entries
where g2's output reads both of its states; the chain's split is checked for its
shape (eight parts named chain#1..chain#8 that add up to the 4000 states).
Errors against hand-written text: more workers than subsystems, a bad model
(file:line:col), bad options.

Usage: run_decompose.py --decosim PATH --source SRCDIR
"""
import json
import os
import re
import subprocess
import sys
import tempfile

from clitest import Runner, arguments, check, finish, partials

RING = """# Eight blocks in a ring, closed through a sum
input r = step(1)
block e  = sum(r - g8)
block g1 = tf(1 / (s + 1), in = e)
block g2 = tf((s + 3) / (s^2 + 3 s + 2), in = g1)
block g3 = tf(1 / (s + 3), in = g2)
block g4 = tf(1 / (s + 4), in = g3)
block g5 = tf(1 / (s + 5), in = g4)
block g6 = tf(1 / (s + 6), in = g5)
block g7 = tf(1 / (s + 7), in = g6)
block g8 = tf(1 / (s + 8), in = g7)
output y = g8
simulate t_end = 10
"""

BAD = """input u = step(1)
block g = tf(1 / (s + 1), in = v)
"""

SUB_FIELDS = ["index", "name", "blocks", "states", "nnz", "worker", "independent",
              "coupling", "component", "first_state"]
PLACE_FIELDS = ["worker", "first_subsystem", "last_subsystem", "states", "nnz", "load",
                "share"]


def is_usage_error(rc, err):
    return rc == 2 and err.startswith("decosim: ") and "Try 'decosim --help'." in err


def table_rows(out):
    """The rows of the subsystem table: [index, name, block, states, nnz, worker,
    coupling...]."""
    lines = out.splitlines()
    start = next(i for i, l in enumerate(lines) if l.startswith("subsystem  name"))
    rows = []
    for l in lines[start + 1:]:
        if not l.strip():
            break
        rows.append(l.split())
    return rows


def pattern(out):
    lines = out.splitlines()
    start = next(i for i, l in enumerate(lines) if l.startswith("pattern of A in"))
    return [l.strip() for l in lines[start + 1:] if l.startswith("  ")]


def test_aircraft(r, model):
    rc, out, err = r.run("decompose", model)
    check("aircraft: exit 0, nothing on stderr", rc == 0 and err == "", err)
    check("aircraft: header", "states      16\n" in out and
          "subsystems  4 (4 independent, 0 coupled; 0 feedback loops)\n" in out and
          "workers     1\n" in out, out)
    rows = table_rows(out)
    check("aircraft: four subsystems, one per block, 4 states and 7 nonzeros each",
          [row[:7] for row in rows] ==
          [[str(i + 1), b, b, "4", "7", "1", "independent"]
           for i, b in enumerate(["A11", "A12", "A21", "A22"])], repr(rows))
    check("aircraft: no coupling", "couplings   none" in out, out)
    check("aircraft: one worker holds everything",
          re.search(r"^\s+1\s+1-4\s+16\s+28\s+44\s+100\.0 %$", out, re.M) is not None, out)
    pat = pattern(out)
    block = [".x..", "..x.", "...x", "xxxx"]
    want = []
    for b in range(4):
        if b:
            want.append("----+----+----+----")
        for line in block:
            want.append("|".join(line if c == b else "...." for c in range(4)))
    check("aircraft: the pattern of A with subsystem lines", pat == want, "\n".join(pat))

    rc, out, err = r.run("decompose", model, "--workers", "2", "--json", "-")
    check("aircraft --json -: exit 0", rc == 0, err)
    try:
        doc = json.loads(out)
    except ValueError:
        doc = {}
        check("aircraft --json -: stdout is JSON alone", False, out)
    check("aircraft --json -: the tables go to stderr", "subsystem  name" in err, err)
    check("aircraft JSON: top-level fields in order",
          list(doc) == ["model", "states", "subsystems", "couplings", "workers", "placement"],
          repr(list(doc)))
    subs = doc.get("subsystems", [])
    check("aircraft JSON: subsystem fields in order",
          all(list(s) == SUB_FIELDS for s in subs) and len(subs) == 4, repr(subs))
    check("aircraft JSON: values",
          [(s["index"], s["name"], s["blocks"], s["states"], s["nnz"], s["worker"],
            s["independent"], s["coupling"], s["first_state"]) for s in subs] ==
          [(1, "A11", ["A11"], 4, 7, 1, True, "independent", 1),
           (2, "A12", ["A12"], 4, 7, 1, True, "independent", 5),
           (3, "A21", ["A21"], 4, 7, 2, True, "independent", 9),
           (4, "A22", ["A22"], 4, 7, 2, True, "independent", 13)], repr(subs))
    check("aircraft JSON: no couplings, two workers",
          doc.get("couplings") == [] and doc.get("workers") == 2, repr(doc))
    place = doc.get("placement", [])
    check("aircraft JSON: placement",
          [[p[k] for k in PLACE_FIELDS] for p in place] ==
          [[1, 1, 2, 8, 14, 22, 1.0], [2, 3, 4, 8, 14, 22, 1.0]] and
          all(list(p) == PLACE_FIELDS for p in place), repr(place))

    rc, out, err = r.run("decompose", model, "--workers=5")
    check("aircraft --workers 5: exit 2 naming both counts", rc == 2 and out == "" and
          err.startswith(model + ": error: 5 workers but only 4 subsystems; use at most 4"),
          repr(err))
    rc, out, err = r.run("decompose", model, "--quiet")
    check("--quiet prints nothing", rc == 0 and out == "" and err == "", out + err)


def test_ring(r):
    model = r.write("ring.deco", RING)
    rc, out, err = r.run("decompose", model, "--workers", "3")
    check("ring: exit 0", rc == 0 and err == "", err)
    check("ring: header", "subsystems  8 (0 independent, 8 coupled; 1 feedback loop)" in out, out)
    rows = table_rows(out)
    check("ring: every block in loop 1",
          [row[1] for row in rows] == ["g%d" % k for k in range(1, 9)] and
          all(row[6:] == ["loop", "1"] for row in rows), repr(rows))
    check("ring: g2 has two states", rows[1][3] == "2", repr(rows))
    want = ["8 g8 -> 1 g1: 1", "1 g1 -> 2 g2: 1", "2 g2 -> 3 g3: 2"] + \
        ["%d g%d -> %d g%d: 1" % (k - 1, k - 1, k, k) for k in range(4, 9)]
    got = [l.strip() for l in out.splitlines() if re.match(r"^  \d+ \S+ -> ", l)]
    check("ring: the couplings, sorted by (to, from)", got == want, repr(got))
    # Loads: g1 3, g2 6, g3 4, g4..g8 3 each: at best 9 | 10 | 9 on three workers.
    loads = [int(m.group(1)) for m in
             re.finditer(r"^\s+\d+\s+[\d-]+\s+\d+\s+\d+\s+(\d+)\s+[\d.]+ %$", out, re.M)]
    check("ring: the placement is optimal", loads == [9, 10, 9], repr(loads))
    pat = pattern(out)
    check("ring: pattern has 9 state rows and 7 lines", len(pat) == 16 and
          sum(1 for l in pat if l.startswith("-")) == 7, "\n".join(pat))
    check("ring: g1 reads g8 (top right corner)", pat[0].endswith("|x") and pat[0][0] == "x",
          pat[0])

    rc, out, err = r.run("decompose", model, "--json", "ring.json", "--workers", "2")
    check("ring --json FILE: exit 0, tables on stdout", rc == 0 and "subsystem  name" in out,
          err)
    with open(r.path("ring.json")) as f:
        doc = json.load(f)
    check("ring JSON: couplings 1-based and sorted",
          [(c["from"], c["to"], c["entries"]) for c in doc["couplings"]] ==
          [(8, 1, 1), (1, 2, 1), (2, 3, 2)] + [(k - 1, k, 1) for k in range(4, 9)],
          repr(doc["couplings"]))
    check("ring JSON: none independent, all in one loop component",
          all(not s["independent"] and s["coupling"] == "loop" and s["component"] == 1
              for s in doc["subsystems"]), repr(doc["subsystems"]))
    check("ring JSON: no temporary left", partials(r.dir) == [], repr(partials(r.dir)))


def test_chain(r, src):
    subprocess.run([sys.executable, os.path.join(src, "bench", "gen_chain.py"), "100", r.dir,
                    "--decompose", "8"], check=True)
    with open(r.path("chain_100.deco")) as f:
        text = f.read()
    check("gen_chain --decompose appends the request",
          text.rstrip().endswith("decompose chain into 8"), text[-200:])
    rc, out, err = r.run("decompose", "chain_100.deco", "--workers", "4", "--json", "-")
    check("chain: exit 0", rc == 0, err)
    doc = json.loads(out) if rc == 0 else {"subsystems": [], "placement": []}
    subs = doc["subsystems"]
    check("chain: eight parts of the one block",
          [s["name"] for s in subs] == ["chain#%d" % k for k in range(1, 9)] and
          all(s["blocks"] == ["chain"] for s in subs) and
          sum(s["states"] for s in subs) == 400 and min(s["states"] for s in subs) > 0,
          repr(subs))
    check("chain: four workers, contiguous",
          [(p["first_subsystem"], p["last_subsystem"]) for p in doc["placement"]][0][0] == 1 and
          all(a["last_subsystem"] + 1 == b["first_subsystem"]
              for a, b in zip(doc["placement"], doc["placement"][1:])) and
          doc["placement"][-1]["last_subsystem"] == 8, repr(doc["placement"]))
    check("chain: the pattern is left out above 64 states",
          "pattern of A: not shown above 64 states" in err, err)
    rc, out, err = r.run("decompose", "chain_100.deco", "--workers", "9")
    check("chain --workers 9: exit 2", rc == 2 and
          "9 workers but only 8 subsystems" in err, err)


def test_no_states(r):
    model = r.write("gains.deco", "input u = step(1)\nblock k = gain(2, in = u)\noutput y = k\n")
    rc, out, err = r.run("decompose", model, "--workers", "2")
    check("gains only: exit 0, no subsystems", rc == 0 and
          "no subsystems: the model has no states" in out, out + err)
    rc, out, err = r.run("decompose", model, "--json", "-", "--quiet")
    doc = json.loads(out) if rc == 0 else {}
    check("gains only: JSON", doc.get("subsystems") == [] and doc.get("couplings") == [] and
          doc.get("placement") == [] and doc.get("states") == 0, out)


def test_errors(r, src):
    bad = r.write("bad.deco", BAD)
    rc, out, err = r.run("decompose", bad)
    check("bad model: exit 2 at file:line:col", rc == 2 and out == "" and
          re.match(r"bad\.deco:2:\d+: error: ", err) is not None, repr(err))
    rc, out, err = r.run("decompose", "missing.deco")
    check("missing model: exit 2", rc == 2 and "cannot open 'missing.deco'" in err, err)
    model = os.path.join(src, "examples", "aircraft.deco")
    cases = [
        (["--workers", "0"], "--workers needs a whole number of at least 1, not '0'"),
        (["--workers", "2x"], "--workers needs a whole number of at least 1, not '2x'"),
        (["--workers", "-1"], "--workers needs a whole number of at least 1, not '-1'"),
        (["--workers", "99999999999"], "--workers: '99999999999' is more than"),
        (["--workers", "2", "--workers", "3"], "--workers is given twice"),
        (["--workers"], "--workers needs a value"),
        (["--json="], "--json needs a file name or '-'"),
        (["--quiet=1"], "--quiet takes no value"),
        (["--method", "rk4"], "unknown option '--method'"),
        ([model], "unexpected argument"),
    ]
    for args, text in cases:
        rc, out, err = r.run("decompose", model, *args)
        check("usage: " + " ".join(args), is_usage_error(rc, err) and text in err, err)
    rc, out, err = r.run("decompose")
    check("usage: no MODEL", is_usage_error(rc, err) and "decompose needs a MODEL" in err, err)
    rc, out, err = r.run("decompose", "--help")
    check("decompose --help", rc == 0 and "--workers P" in out and
          out.startswith("Usage: decosim decompose MODEL"), out)
    rc, out, err = r.run("help", "decompose")
    check("help decompose", rc == 0 and out.startswith("Usage: decosim decompose"), out)
    rc, out, err = r.run("--help")
    check("--help lists decompose", re.search(r"^  decompose MODEL", out, re.M) is not None, out)
    rc, out, err = r.run("decompose", model, "--json", r.dir)
    check("--json DIR refused before reading", rc == 2 and out == "", err)
    rc, out, err = r.run("decompose", "--", model, "--quiet")
    check("-- ends the options", is_usage_error(rc, err) and "unexpected argument '--quiet'"
          in err, err)


def main():
    decosim, src = arguments(__doc__)
    with tempfile.TemporaryDirectory(prefix="deco_decompose_") as d:
        r = Runner(decosim, d)
        test_aircraft(r, os.path.join(src, "examples", "aircraft.deco"))
        test_ring(r)
        test_chain(r, src)
        test_no_states(r)
        test_errors(r, src)
    finish()


if __name__ == "__main__":
    main()
