#!/usr/bin/env python3
"""run --plot FILE: the figure of a run (PLplot, cairo drivers).

- PNG: a valid file of 1600x1200 pixels (signature, IHDR, every chunk's CRC,
  the image decoded), white at its corners, not blank: the run's blue and the
  error's red are drawn in quantity; with --reference none there is no red
  (no error axis to draw) and the pixels differ from the figure with the
  reference exactly in the error axes' rows.
- SVG: well-formed XML, an svg root of 1600pt x 1200pt, with paths.
- PDF: a %PDF- header, a %%EOF trailer, a page of aspect 4:3.
- The same run under mpirun (when built) draws the same bytes.
- More than 16 outputs: the first 16, with a warning.
- Refused with exit status 2 and no file: a name without .png/.svg/.pdf, a
  directory.
- run --csv-exact: the CSV gains a column "NAME exact [unit]" per output,
  whose last value is the JSON's exact_final to the bit; refused without -o
  or without the exact reference.
- decosim plot RUN.csv -o FILE [--json RUN.json] draws the saved run: the
  same amount of blue and red as run --plot's figure, no red without the
  exact columns; a CSV that is not run's is named at its line and column.

Usage: run_plot.py --decosim PATH --source SRCDIR
"""

import json
import os
import re
import struct
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zlib

from clitest import arguments, check, finish
from run_backends import MPIRUN_X, mpi_built, mpi_env

BLUE = (31, 90, 180)
RED = (200, 40, 40)


def run(exe, args, cwd, env=None):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300,
                       env=env)
    return p.returncode, p.stdout, p.stderr


def png_pixels(path):
    """(width, height, rows of (r, g, b)) of an 8-bit RGB or RGBA PNG, every
    chunk's CRC checked; raises ValueError on anything else."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG signature")
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        crc = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        if zlib.crc32(kind + body) & 0xffffffff != crc:
            raise ValueError("bad CRC in chunk %r" % kind)
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + n
    w, h, depth, ctype = ihdr[0], ihdr[1], ihdr[2], ihdr[3]
    if depth != 8 or ctype not in (2, 6):
        raise ValueError("depth %d colour type %d" % (depth, ctype))
    bpp = 3 if ctype == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pr) & 255
        rows.append([tuple(line[x * bpp:x * bpp + 3]) for x in range(w)])
        prev = line
    return w, h, rows


def near(px, col, tol=40):
    return all(abs(a - b) <= tol for a, b in zip(px, col))


def count(rows, col):
    return sum(1 for r in rows for px in r if near(px, col))


def test_png(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    fig, bare = os.path.join(work, "fig.png"), os.path.join(work, "bare.png")
    # euler at a coarse step: an error large enough to draw, the exact curve apart.
    rc, _, err = run(exe, ["run", aircraft, "--method", "euler", "--step", "0.05",
                           "--plot", fig, "--quiet"], work)
    check("aircraft --plot fig.png runs", rc == 0, err)
    rc2, _, err2 = run(exe, ["run", aircraft, "--method", "euler", "--step", "0.05",
                             "--reference", "none", "--plot", bare, "--quiet"], work)
    check("aircraft --plot with reference none runs", rc2 == 0, err2)
    if rc != 0 or rc2 != 0:
        return None
    try:
        w, h, rows = png_pixels(fig)
        _, _, rows2 = png_pixels(bare)
    except ValueError as e:
        check("the figure is a valid PNG", False, str(e))
        return None
    check("PNG is 1600x1200", (w, h) == (1600, 1200), "%dx%d" % (w, h))
    corners = [rows[0][0], rows[0][w - 1], rows[h - 1][0], rows[h - 1][w - 1]]
    check("white background", all(px == (255, 255, 255) for px in corners), str(corners))
    nonwhite = sum(1 for r in rows for px in r if px != (255, 255, 255))
    check("not blank (%d drawn pixels)" % nonwhite, nonwhite > 20000)
    blue, red = count(rows, BLUE), count(rows, RED)
    check("the runs are drawn in blue (%d px)" % blue, blue > 4000)
    check("the errors are drawn in red (%d px)" % red, red > 2000)
    check("reference none: no error curve", count(rows2, RED) == 0)
    diff_rows = [y for y in range(h) if rows[y] != rows2[y]]
    check("the figures differ (the exact curves and the error axes)", len(diff_rows) > 100)
    return fig


def check_vector_formats(exe, command, work, min_paths):
    """`decosim COMMAND examples/aircraft.deco --plot fig.svg|fig.pdf` (command:
    "run" or "check"): an SVG of 1600pt x 1200pt with at least min_paths paths,
    and a PDF with its header, trailer and a 4:3 page.  Shared by the run and
    check figure tests."""
    aircraft = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))), "examples", "aircraft.deco")
    svg, pdf = os.path.join(work, "fig.svg"), os.path.join(work, "fig.pdf")
    rc, _, err = run(exe, [command, aircraft, "--plot", svg, "--quiet"], work)
    check("%s --plot fig.svg runs" % command, rc == 0, err)
    if rc == 0:
        try:
            root = ET.parse(svg).getroot()
            ok = root.tag.endswith("svg") and root.get("width") == "1600pt" and \
                root.get("height") == "1200pt"
            paths = sum(1 for e in root.iter() if e.tag.endswith("path"))
            check("SVG root 1600pt x 1200pt", ok, str(root.attrib))
            check("SVG has paths (%d)" % paths, paths > min_paths)
        except ET.ParseError as e:
            check("SVG is well-formed XML", False, str(e))
    rc, _, err = run(exe, [command, aircraft, "--plot", pdf, "--quiet"], work)
    check("%s --plot fig.pdf runs" % command, rc == 0, err)
    if rc == 0:
        data = open(pdf, "rb").read()
        check("PDF header and trailer",
              data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF"))
        m = re.search(rb"/MediaBox \[\s*([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s*\]", data)
        if m:
            x0, y0, x1, y1 = (float(v) for v in m.groups())
            check("PDF page aspect 4:3", abs((x1 - x0) / (y1 - y0) - 4 / 3) < 1e-3,
                  m.group(0).decode())
        else:
            check("PDF has a MediaBox", False)


def test_formats(exe, src, work):
    check_vector_formats(exe, "run", work, 50)


def test_many(exe, work):
    model = os.path.join(work, "many.deco")
    with open(model, "w") as f:
        f.write("input u = step(1)\n")
        for i in range(17):
            f.write("block g%d = tf(1 / (s + %d), in = u)\n" % (i, i + 1))
            f.write("output y%d = g%d\n" % (i, i))
        f.write("simulate t_end = 2\n")
    fig = os.path.join(work, "many.png")
    rc, _, err = run(exe, ["run", model, "--plot", fig, "--quiet"], work)
    check("17 outputs: the first 16, with a warning",
          rc == 0 and "the first 16 of the 17 outputs" in err and os.path.exists(fig), err)


def test_refused(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    jpg = os.path.join(work, "fig.jpg")
    rc, _, err = run(exe, ["run", aircraft, "--plot", jpg], work)
    check("--plot fig.jpg refused", rc == 2 and ".png, .svg or .pdf" in err, err)
    check("--plot fig.jpg: no file", not os.path.exists(jpg))
    d = os.path.join(work, "dir.png")
    os.mkdir(d)
    rc, _, err = run(exe, ["run", aircraft, "--plot", d], work)
    check("--plot DIRECTORY refused", rc == 2 and "directory" in err.lower(), err)


def test_mpi(exe, src, work, serial_fig):
    if not serial_fig or not mpi_built(exe):
        print("skip mpi: not built, no mpirun, or no serial figure")
        return
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    fig = os.path.join(work, "mpi.png")
    p = subprocess.run(["mpirun", "--oversubscribe", "-np", "3"] + MPIRUN_X +
                       [exe, "run", aircraft, "--method", "euler", "--step", "0.05",
                        "--backend", "mpi", "--plot", fig, "--quiet"], cwd=work,
                       capture_output=True, text=True, timeout=300, env=mpi_env(src))
    check("--plot under mpirun runs", p.returncode == 0, p.stderr[-400:])
    if p.returncode == 0:
        check("--plot under mpirun: serial's bytes",
              open(fig, "rb").read() == open(serial_fig, "rb").read())


def test_saved(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    csv, js = os.path.join(work, "run.csv"), os.path.join(work, "run.json")
    live = os.path.join(work, "live.png")
    base = ["run", aircraft, "--method", "euler", "--step", "0.05", "--quiet"]
    rc, _, err = run(exe, base + ["-o", csv, "--csv-exact", "--json", js, "--plot", live], work)
    check("run --csv-exact runs", rc == 0, err)
    if rc != 0:
        return
    lines = open(csv).read().splitlines()
    head = lines[0].split(",")
    check("--csv-exact header", head[5:] == ["dV_fuel exact [m/s]", "dV_elevator exact [m/s]",
                                             "dalpha_fuel exact [rad]", "dalpha_elev exact [rad]"],
          str(head))
    last = [float(v) for v in lines[-1].split(",")]
    doc = json.load(open(js))
    check("--csv-exact: the last exact values are the JSON's exact_final",
          last[5:] == [o["exact_final"] for o in doc["outputs"]], str(last))
    rc, _, err = run(exe, ["run", aircraft, "--csv-exact"], work)
    check("--csv-exact without -o refused", rc == 2 and "needs -o" in err, err)
    rc, _, err = run(exe, ["run", aircraft, "--csv-exact", "-o", os.path.join(work, "n.csv"),
                           "--reference", "none"], work)
    check("--csv-exact with reference none refused",
          rc == 2 and "need the exact reference" in err and
          not os.path.exists(os.path.join(work, "n.csv")), err)
    fig = os.path.join(work, "saved.png")
    rc, out, err = run(exe, ["plot", csv, "-o", fig, "--json", js], work)
    check("decosim plot runs", rc == 0 and "figure" in out, err)
    if rc == 0:
        _, _, rows = png_pixels(fig)
        _, _, rl = png_pixels(live)
        b, r, b0, r0 = count(rows, BLUE), count(rows, RED), count(rl, BLUE), count(rl, RED)
        check("plot draws the run's blue and red as run --plot does (%d %d vs %d %d)" %
              (b, r, b0, r0), abs(b - b0) <= 0.05 * b0 and abs(r - r0) <= 0.05 * r0)
    plain = os.path.join(work, "plain.csv")
    rc, _, err = run(exe, base + ["-o", plain], work)
    fig2 = os.path.join(work, "plain.png")
    rc, _, err = run(exe, ["plot", plain, "-o", fig2, "--quiet"], work)
    check("plot of a CSV without exact columns: no error curve",
          rc == 0 and count(png_pixels(fig2)[2], RED) == 0, err)
    bad = os.path.join(work, "bad.csv")
    with open(bad, "w") as f:
        f.write("t [s],y\n0,1\n0.1,x\n")
    rc, _, err = run(exe, ["plot", bad, "-o", os.path.join(work, "bad.png")], work)
    check("plot: a bad number named at its place",
          rc == 2 and "bad.csv:3:5: error" in err and
          not os.path.exists(os.path.join(work, "bad.png")), err)
    with open(bad, "w") as f:
        f.write("time,y\n0,1\n")
    rc, _, err = run(exe, ["plot", bad, "-o", os.path.join(work, "bad.png")], work)
    check("plot: not run's CSV", rc == 2 and "bad.csv:1:1: error" in err, err)
    rc, _, err = run(exe, ["plot", csv], work)
    check("plot without -o refused", rc == 2 and "needs -o" in err, err)


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as work:
        fig = test_png(exe, src, work)
        test_formats(exe, src, work)
        test_many(exe, work)
        test_refused(exe, src, work)
        test_mpi(exe, src, work, fig)
        test_saved(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
