#!/usr/bin/python3
"""The layering rule of STYLE.md, and the floating-point build rule, as a test.

usage: check_layering.py --decosim PATH --source SRCDIR     (PATH is not used)

1. A file in src/<stage>/ includes only the public headers of its own or earlier
   stages, in pipeline order

       core -> model -> signal -> analysis -> integrate -> partition -> exec ->
       observe -> experiment -> lang

   (core.h dense.h -> core; poly.h model.h -> model; signal.h -> signal; analysis.h ->
   analysis; integrate.h -> integrate; partition.h -> partition; exec.h -> exec;
   observe.h -> observe; experiment.h -> experiment; lang.h -> lang), plus its own
   module's private headers (src/<stage>/*_impl.h and the like), never another
   module's.  The public headers obey the same order among themselves.
2. Nothing in src/ outside src/lang/ includes lang.h: only cli/ (and tests) do.
3. No build file or source asks for fast math (the fast-math and O-fast options, the unsafe-math
   flags, optimize("fast-math") attributes or pragmas) or for a contraction setting
   other than -ffp-contract=off (DESIGN section 6: every backend computes the same
   bits).

Prints every violation as FILE:LINE: message and exits 1 if there is any.
"""
import argparse
import os
import re
import sys

STAGES = ["core", "model", "signal", "analysis", "integrate", "partition", "exec",
          "observe", "experiment", "lang"]
HEADER_STAGE = {"core.h": "core", "dense.h": "core", "poly.h": "model", "model.h": "model",
                "signal.h": "signal", "analysis.h": "analysis", "freq.h": "analysis",
                "integrate.h": "integrate",
                "partition.h": "partition", "exec.h": "exec", "observe.h": "observe",
                "experiment.h": "experiment", "lang.h": "lang"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')
FAST_MATH = re.compile(r'(?<![\w-])-(ffast-math|Ofast|funsafe-math-optimizations|'
                       r'fassociative-math|freciprocal-math|fno-signed-zeros|'
                       r'ffinite-math-only)\b'
                       r'|optimize\s*\(\s*"(-?O?fast|-?f?fast-math)'
                       r'|-ffp-contract=(fast|on)\b')
SKIP_DIRS = {".git", "node_modules", "__pycache__"}
BUILD_EXT = (".c", ".h", ".txt", ".cmake", ".sh", ".py", ".json", ".in")
BUILD_NAMES = {"Makefile", "run", "CMakeLists.txt", "CMakePresets.json"}


def stage_of(path, src):
    """The stage of a file under src/, or None."""
    rel = os.path.relpath(path, src).split(os.sep)
    return rel[0] if len(rel) > 1 and rel[0] in STAGES else None


def resolve(name, here, src):
    """Where a quoted include points: beside the file, then under src/ (CMake's order)."""
    for base in (here, src):
        p = os.path.normpath(os.path.join(base, name))
        if os.path.isfile(p):
            return p
    return None


def check_include(f, lineno, kind, name, stage, src, out):
    """One #include in the file f (absolute) of src/<stage>/ (or of a public header,
    stage being the header's own)."""
    where = "%s:%d" % (os.path.relpath(f, os.path.dirname(src)), lineno)
    if name.startswith("decosim/"):
        hdr = name[len("decosim/"):]
        hs = HEADER_STAGE.get(hdr)
        if hs is None:
            out.append("%s: includes unknown public header %s" % (where, name))
        elif STAGES.index(hs) > STAGES.index(stage):
            out.append("%s: %s (stage %s) includes %s of the later stage %s"
                       % (where, stage, stage, name, hs))
        if hdr == "lang.h" and stage != "lang":
            out.append("%s: includes decosim/lang.h: only cli/ may" % where)
        return
    if kind == "<":
        return  # a system or third-party header
    target = resolve(name, os.path.dirname(f), src)
    if target is None:
        out.append("%s: includes \"%s\", which is not a file beside it or under src/"
                   % (where, name))
        return
    ts = stage_of(target, src)
    if ts is None:
        out.append("%s: includes %s from outside src/<stage>/" % (where, name))
    elif ts != stage:
        out.append("%s: %s includes %s, a private header of the module %s (only public "
                   "headers cross modules)" % (where, stage, name, ts))


def check_layers(root, out):
    src = os.path.join(root, "src")
    for d, dirs, files in os.walk(src):
        dirs[:] = sorted(x for x in dirs if x not in SKIP_DIRS)
        for fn in sorted(files):
            if not fn.endswith((".c", ".h")):
                continue
            f = os.path.join(d, fn)
            stage = stage_of(f, src)
            if stage is None:
                out.append("%s: not inside a known stage directory of src/ (%s)"
                           % (f, " ".join(STAGES)))
                continue
            with open(f, encoding="utf-8", errors="replace") as fp:
                for i, line in enumerate(fp, 1):
                    m = INCLUDE.match(line)
                    if m:
                        check_include(f, i, m.group(1), m.group(2), stage, src, out)
    inc = os.path.join(root, "include", "decosim")
    for fn in sorted(os.listdir(inc)) if os.path.isdir(inc) else []:
        f = os.path.join(inc, fn)
        if not fn.endswith(".h"):
            continue
        stage = HEADER_STAGE.get(fn)
        if stage is None:
            out.append("%s: a public header that no stage owns (add it to the map in "
                       "tests/check_layering.py and to STYLE.md)" % os.path.relpath(f, root))
            continue
        with open(f, encoding="utf-8", errors="replace") as fp:
            for i, line in enumerate(fp, 1):
                m = INCLUDE.match(line)
                if m and m.group(2).startswith("decosim/"):
                    check_include(f, i, m.group(1), m.group(2), stage,
                                  os.path.join(root, "src"), out)


def check_fast_math(root, out):
    me = os.path.abspath(__file__)
    for d, dirs, files in os.walk(root):
        dirs[:] = sorted(x for x in dirs if x not in SKIP_DIRS and not x.startswith("build"))
        for fn in sorted(files):
            f = os.path.join(d, fn)
            if os.path.abspath(f) == me:
                continue
            if not (fn.endswith(BUILD_EXT) or fn in BUILD_NAMES):
                continue
            try:
                with open(f, encoding="utf-8", errors="replace") as fp:
                    lines = fp.readlines()
            except OSError:
                continue
            for i, line in enumerate(lines, 1):
                m = FAST_MATH.search(line)
                if m:
                    out.append("%s:%d: asks for %s (DESIGN section 6: never fast-math, "
                               "-ffp-contract=off everywhere)"
                               % (os.path.relpath(f, root), i, m.group(0)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--decosim", help="not used")
    ap.add_argument("--source", required=True)
    a = ap.parse_args()
    root = os.path.abspath(a.source)
    out = []
    check_layers(root, out)
    check_fast_math(root, out)
    for v in out:
        print(v)
    if out:
        print("check_layering: %d violation(s)" % len(out))
        print("layering: 0 passed, 1 failed")
        return 1
    print("check_layering: no violations")
    print("layering: 1 passed, 0 failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
