#!/usr/bin/env python3
"""make install's files (cmake/install.cmake), installed from the build directory
into fresh temporary prefixes and used as a user would.

- `cmake --install BUILD --prefix P` puts every file where the layout says: the
  command, libdecosim.a, decosim.pc, every public header, the man page, every
  example and the data file table_input.deco reads, README.md and uPlot's licence;
  decosim.pc names P as its prefix and the version `decosim --version` prints.
- `DESTDIR=D cmake --install BUILD` puts the same files under D + the configured
  prefix, and nothing elsewhere under D.
- tests/install/consumer.c, a user's program that includes <decosim/core.h> and
  loads a model through lang.h, builds with `cc $(pkg-config --cflags --libs
  decosim)` (PKG_CONFIG_PATH the prefix's; nothing of the source or build tree on
  its command line) and prints what closed forms fix: 1/((s+1)(s+2)) has 2 states
  and trace(A) = -3 (the sum of the poles), and a missing ')' is a syntax error at
  line 2, column 24 (counted by hand).
- `man --warnings -l P/share/man/man1/decosim.1` renders with no warning on
  stderr, and has NAME, SYNOPSIS, EXIT STATUS, every command and the paper; every
  command `decosim --help` lists has its section, and every option its `decosim
  help COMMAND` names is in the page (the page is written by hand: this keeps it
  in step with the command).
- The installed decosim runs the installed aircraft.deco (`run --json -`) to the
  same JSON as the build tree's decosim on examples/aircraft.deco, but for the
  model's path and the wall time; table_input.deco runs from the installed tree
  with another working directory (its data/profile.csv is found beside it).

Usage: run_install.py --decosim PATH --source SRCDIR --build BUILDDIR
                      --cmake CMAKE --cc CC [--cflags "FLAGS"]
(--cflags: what a program linking this build's library needs besides pkg-config's
flags, e.g. the sanitizers.)
"""
import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "cli"))
from clitest import check, finish  # noqa: E402

COMMANDS = ["run", "check", "study", "compare", "decompose", "plot", "bode"]
# The commands `decosim --help` lists at least (bode is being added).
COMMAND_MIN = ["run", "check", "study", "compare", "decompose", "plot"]
PAPER = "The Accuracy of Mathematical Models in Simulator Distributed Computing"


def sh(cmd, timeout=120, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    return p.returncode, p.stdout, p.stderr


def files_under(root):
    """Every file and symbolic link under root, relative to it, sorted."""
    out = []
    for d, _, names in os.walk(root):
        out += [os.path.relpath(os.path.join(d, n), root) for n in names]
    return sorted(out)


def cache_value(build, key):
    with open(os.path.join(build, "CMakeCache.txt")) as f:
        for line in f:
            m = re.match(r"%s:[A-Z]+=(.*)$" % re.escape(key), line.rstrip("\n"))
            if m:
                return m.group(1)
    return None


def expected_files(src, libdir):
    """The layout cmake/install.cmake promises, from the source tree itself."""
    want = ["bin/decosim", libdir + "/libdecosim.a", libdir + "/pkgconfig/decosim.pc",
            "share/man/man1/decosim.1", "share/doc/decosim/README.md",
            "share/doc/decosim/uPlot-LICENSE"]
    if os.path.isfile(os.path.join(src, "LICENSE")):
        want.append("share/doc/decosim/LICENSE")
    want += ["include/decosim/" + h for h in os.listdir(os.path.join(src, "include", "decosim"))
             if h.endswith(".h")]
    ex = os.path.join(src, "examples")
    for d, _, names in os.walk(ex):
        for n in names:
            if n.endswith((".deco", ".csv", ".mtx")):
                want.append("share/decosim/examples/" +
                            os.path.relpath(os.path.join(d, n), ex))
    return sorted(want)


def check_layout(prefix, src, libdir, version):
    got = files_under(prefix)
    want = expected_files(src, libdir)
    check("--prefix: the files are the layout's", got == want,
          "missing %s, extra %s" % (sorted(set(want) - set(got)), sorted(set(got) - set(want))))
    check("the data file of table_input.deco is installed",
          os.path.isfile(os.path.join(prefix, "share/decosim/examples/data/profile.csv")))
    check("decosim is executable", os.access(os.path.join(prefix, "bin/decosim"), os.X_OK))
    pc = os.path.join(prefix, libdir, "pkgconfig")
    env = dict(os.environ, PKG_CONFIG_PATH=pc)
    rc, out, err = sh(["pkg-config", "--variable=prefix", "decosim"], env=env)
    check("decosim.pc's prefix is the install's", rc == 0 and out.strip() == prefix,
          "rc %d %r %r" % (rc, out, err))
    rc, out, err = sh(["pkg-config", "--modversion", "decosim"], env=env)
    check("decosim.pc's version is the command's", rc == 0 and out.strip() == version,
          "%r against %r" % (out.strip(), version))
    return env


def check_destdir(cmake, build, src, libdir, tmp):
    dest = os.path.join(tmp, "dest")
    rc, out, err = sh([cmake, "--install", build], env=dict(os.environ, DESTDIR=dest))
    check("DESTDIR install succeeds", rc == 0, err[-2000:])
    configured = cache_value(build, "CMAKE_INSTALL_PREFIX")
    root = dest + configured
    got = files_under(dest)
    want = [os.path.relpath(os.path.join(root, f), dest) for f in expected_files(src, libdir)]
    check("DESTDIR: the files are under DESTDIR%s, nothing elsewhere" % configured,
          got == sorted(want),
          "missing %s, extra %s" % (sorted(set(want) - set(got)), sorted(set(got) - set(want))))


def check_consumer(src, cc, cflags, env, tmp):
    rc, flags, err = sh(["pkg-config", "--cflags", "--libs", "decosim"], env=env)
    check("pkg-config --cflags --libs decosim", rc == 0, err)
    if rc != 0:
        return
    words = shlex.split(flags)
    check("pkg-config's flags name no source or build tree",
          not any(src + os.sep in w for w in words), flags)
    exe = os.path.join(tmp, "consumer")
    cmd = [cc, "-std=c11", "-Wall", "-Wextra", "-Werror", "-o", exe,
           os.path.join(src, "tests", "install", "consumer.c")] + shlex.split(cflags) + words
    rc, out, err = sh(cmd, env=env)
    check("a program builds with pkg-config's flags alone", rc == 0, " ".join(cmd) + "\n" + err)
    if rc != 0:
        return
    rc, out, err = sh([exe], env=env)
    want = ("states 2 inputs 1 outputs 1\n"
            "output y [m]\n"
            "trace -3\n"
            "bad.deco:2:24: syntax error: expected ')' to close '(', found ','\n")
    check("the program runs: 2 states, trace -3, the syntax error at 2:24",
          rc == 0 and out == want, "rc %d\n%s%s" % (rc, out, err))


def help_options(decosim):
    """{command: set of --options} from `decosim --help` and `decosim help COMMAND`."""
    rc, top, _ = sh([decosim, "--help"])
    body = top.split("Commands:", 1)[-1].split("Options:", 1)[0]
    out = {}
    for c in re.findall(r"^  ([a-z]+) ", body, re.M):
        rc, text, err = sh([decosim, "help", c])
        names = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", text)) if rc == 0 else None
        # Every command's --help and --version, and the '--opt VALUE' of the
        # text, are the page's DESCRIPTION's.
        out[c] = names - {"--help", "--version", "--opt"} if names is not None else None
    return out


def check_man(prefix, decosim):
    page = os.path.join(prefix, "share/man/man1/decosim.1")
    env = dict(os.environ, LC_ALL="C.UTF-8", MANROFFSEQ="", MANPAGER="cat", PAGER="cat",
               MANWIDTH="80")
    rc, out, err = sh(["man", "--warnings", "-l", page], env=env)
    check("man -l renders the page", rc == 0 and out, "rc %d %s" % (rc, err))
    check("man --warnings: no warning", err == "", err)
    heads = set(re.findall(r"^([A-Z][A-Z ]+[A-Z])$", out, re.M))
    for h in ["NAME", "SYNOPSIS", "DESCRIPTION", "COMMANDS", "EXIT STATUS", "EXAMPLES",
              "FILES", "SEE ALSO"]:
        check("the page has " + h, h in heads, ", ".join(sorted(heads)))
    check("NAME is decosim's", re.search(r"^NAME\n\s+decosim - ", out, re.M) is not None)
    for c in COMMANDS:
        check("the page has decosim %s" % c,
              re.search(r"^\s+decosim %s\b" % c, out, re.M) is not None)
    check("the page cites the paper", PAPER in re.sub(r"\s+", " ", out))
    opts = help_options(decosim)
    check("decosim --help lists the commands", set(COMMAND_MIN) <= set(opts),
          " ".join(sorted(opts)))
    for c, names in sorted(opts.items()):
        # The subsection: its heading "   decosim C ..." up to the next heading.
        sec = re.search(r"^   decosim %s\b.*?\n(.*?)(?=^   \S|^\S)" % c, out, re.M | re.S)
        check("the page has a section for %s" % c, sec is not None)
        if names is None:
            check("decosim help %s" % c, False, "failed")
            continue
        body = sec.group(1) if sec else ""
        missing = sorted(n for n in names if not re.search(re.escape(n) + r"(?![\w-])", body))
        check("the page has every option of decosim help %s" % c, not missing, ", ".join(missing))
    # No line wider than MANWIDTH: what a terminal of 80 columns shows whole.
    wide = [ln for ln in out.splitlines() if len(ln) > 80]
    check("no line wider than 80 columns", not wide, "\n".join(wide[:3]))


def comparable(text):
    """A run's JSON without what differs from one install or run to another."""
    d = json.loads(text)
    d.pop("model", None)
    d.pop("wall_s", None)
    return d


def check_run(decosim, prefix, src, tmp):
    inst = os.path.join(prefix, "bin/decosim")
    ex = os.path.join(prefix, "share/decosim/examples")
    rc1, out1, err1 = sh([inst, "run", os.path.join(ex, "aircraft.deco"), "--json", "-"],
                         cwd=tmp)
    rc2, out2, err2 = sh([decosim, "run", os.path.join(src, "examples/aircraft.deco"),
                          "--json", "-"], cwd=tmp)
    check("the installed decosim runs the installed aircraft.deco", rc1 == 0, err1)
    check("the build tree's decosim runs examples/aircraft.deco", rc2 == 0, err2)
    if rc1 == 0 and rc2 == 0:
        a, b = comparable(out1), comparable(out2)
        check("the two runs' JSON agree (model path and wall time aside)", a == b,
              json.dumps(a)[:400] + "\n" + json.dumps(b)[:400])
        check("the run has the aircraft's four outputs", len(a.get("outputs", [])) == 4)
    rc, out, err = sh([inst, "run", os.path.join(ex, "table_input.deco"), "--quiet"], cwd=tmp)
    check("the installed table_input.deco finds its data/profile.csv", rc == 0, err)
    rc, out, err = sh([inst, "--version"])
    return out.split()[-1] if rc == 0 and out.split() else ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for a in ["--decosim", "--source", "--build", "--cmake", "--cc"]:
        ap.add_argument(a, required=True)
    ap.add_argument("--cflags", default="")
    a = ap.parse_args()
    src, build = os.path.abspath(a.source), os.path.abspath(a.build)
    libdir = cache_value(build, "CMAKE_INSTALL_LIBDIR") or "lib"
    with tempfile.TemporaryDirectory(prefix="decosim-install-") as tmp:
        prefix = os.path.join(tmp, "prefix")
        rc, out, err = sh([a.cmake, "--install", build, "--prefix", prefix])
        check("cmake --install --prefix succeeds", rc == 0, err[-2000:])
        if rc != 0:
            finish()
        version = check_run(os.path.abspath(a.decosim), prefix, src, tmp)
        env = check_layout(prefix, src, libdir, version)
        check_destdir(a.cmake, build, src, libdir, tmp)
        check_consumer(src, a.cc, a.cflags, env, tmp)
        check_man(prefix, os.path.abspath(a.decosim))
    finish()


if __name__ == "__main__":
    main()
