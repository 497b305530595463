#!/usr/bin/env python3
"""check --method M --step H --plot FILE: the step check and the check figure.

- The step check (text and JSON) against the largest stable steps of
  tests/data/num_stable_steps.txt (mpmath, independent of decosim): euler on
  the aircraft at h = 0.05 is unstable (limit 0.0108199 s), at h = 0.005
  stable; run would take h = 0.01 for 0.05 (dt_out = 0.01), which is stable;
  the default is the simulate line's rk4 at h = 1e-3.  Every new JSON field
  is there, in order.
- PNG: a valid file of 1600x1200 pixels (run_plot.py's decoder: signature,
  every chunk's CRC, the image decoded), white at its corners, not blank; the
  exact responses' blue in each of the aircraft's four panels; the chosen
  method's fill colour in the pole map; the pole marks' colours: all green
  (inside) at h = 0.005, red (outside) at h = 0.05, and the two figures
  differ in the map's rows.
- SVG: well-formed XML, an svg root of 1600pt x 1200pt, with paths.  PDF: a
  %PDF- header, a %%EOF trailer, a page of aspect 4:3.
- A stiff model (poles -1e4 and -1): rk4 at its h = 1e-3 is unstable, the far
  pole (h lambda = -10) drawn in red in the lower map (the window fitted to
  the poles); at h = 0.1 (h lambda = -1000, beyond the clipped window) an
  arrow and its value at the lower map's edge, in red too.
- Refused with exit status 2 and no file (nor a temporary): an unknown
  method (from --method, and from the model at its line and column), a bad
  step, a figure name without .png/.svg/.pdf, a directory, --plot without a
  step to draw (no h, no t_end).
- Above the dense limit (bench/gen_chain.py, 4000 states): the figure draws
  the extreme poles and says there are no exact responses.

Usage: run_check_plot.py --decosim PATH --source SRCDIR
"""

import json
import os
import re
import subprocess
import sys
import tempfile

from clitest import arguments, check, finish, partials
from run_plot import check_vector_formats, near, png_pixels

BLUE = (31, 90, 180)        # the exact responses
FILL = (196, 218, 244)      # the chosen method's region
INSIDE = (0, 100, 0)        # h lambda inside the region
OUTSIDE = (215, 25, 25)     # h lambda outside, and the arrows of far poles
W, H = 1600, 1200
LEFT = int(0.6 * W)         # the responses left of this column, the maps right of it

STIFF = """input u = step(1)
block fast = tf(1e4 / (s + 1e4), in = u)
block slow = tf(1 / (s + 1), in = fast)
output y = slow [V]
output f = fast [V]
simulate t_end = 8, h = 1e-3, method = rk4
"""

NO_STEP = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
"""

BAD_METHOD = """input u = step(1)
block lag = tf(1 / (s + 1), in = u)
output y = lag
simulate t_end = 5, method = rk7
"""


def run(exe, args, cwd):
    p = subprocess.run([exe] + args, cwd=cwd, capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def stable_steps(src):
    ref = {}
    with open(os.path.join(src, "tests", "data", "num_stable_steps.txt")) as f:
        for line in f:
            parts = line.split()
            if parts and not line.startswith("#") and parts[0] != "pole":
                ref[parts[0]] = float(parts[1])
    return ref


def count_in(rows, col, x0, x1, y0, y1):
    return sum(1 for y in range(y0, y1) for x in range(x0, x1) if near(rows[y][x], col))


def maps_count(rows, col):
    """Pixels of col in the two maps, not in the legend beside the upper one."""
    return (count_in(rows, col, LEFT, int(0.865 * W), 60, 650) +
            count_in(rows, col, LEFT, W, 650, H))


def decode(path, what):
    try:
        return png_pixels(path)
    except (ValueError, OSError) as e:
        check(what + " is a valid PNG", False, str(e))
        return None


def test_step_check(exe, src, work, ref):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    limit = ref["euler_aircraft"]
    rc, out, err = run(exe, ["check", aircraft, "--method", "euler", "--step", "0.05"], work)
    check("euler --step 0.05 runs", rc == 0, err)
    check("text: euler at h = 0.05 unstable, naming the fast pole and the limit",
          "step       euler at h = 0.05 s (--step): unstable: h*lambda of pole -0.337701 + "
          "7.89356j lies outside euler's region" in out and
          "the largest stable step is 0.0108199 s" in out, out)
    check("text: run takes h = 0.01 (dt_out), stable",
          "run takes h = 0.01 s (a whole number of steps in dt_out = 0.01 s): stable" in out, out)
    rc, out, err = run(exe, ["check", aircraft, "--method", "euler", "--step", "0.005"], work)
    check("text: euler at h = 0.005 stable",
          rc == 0 and "step       euler at h = 0.005 s (--step): stable (largest stable step "
          "0.0108199 s)" in out and "run takes" not in out, out + err)
    rc, out, err = run(exe, ["check", aircraft], work)
    check("text: the simulate line's rk4 at h = 0.001",
          rc == 0 and "step       rk4 at h = 0.001 s (simulate line): stable (largest stable "
          "step 0.367149 s)" in out, out + err)

    def doc(*args):
        rc, out, err = run(exe, ["check", aircraft, "--json", "-"] + list(args), work)
        try:
            return json.loads(out) if rc == 0 else None
        except ValueError:
            return None

    d = doc("--method", "euler", "--step", "0.05")
    if d is None:
        check("check --json with --method --step", False)
        return
    check("JSON ends with method, h, h_source, step_check",
          list(d)[-4:] == ["method", "h", "h_source", "step_check"], str(list(d)))
    sc = d["step_check"]
    check("step_check has its fields in order",
          list(sc) == ["stable", "largest_stable_step", "growth", "worst_pole", "outside",
                       "run_h", "run_stable", "note"], str(list(sc)))
    check("JSON euler 0.05: method, h, h_source",
          d["method"] == "euler" and d["h"] == 0.05 and d["h_source"] == "option", str(d["h"]))
    check("JSON euler 0.05: unstable, the limit is stable_step's and the reference's",
          sc["stable"] is False and sc["largest_stable_step"] == d["stable_step"]["euler"] and
          abs(sc["largest_stable_step"] - limit) <= 1e-9 * limit, str(sc))
    # |1 + h l| for l = -0.337701 + 7.89356j at h = 0.05: the fast poles (x4, conjugates) outside.
    lam = complex(-0.33770144629834675, 7.893559840612911)
    check("JSON euler 0.05: growth |1 + h lambda| of the fast pole, 8 poles outside",
          abs(sc["growth"] - abs(1 + 0.05 * lam)) <= 1e-9 and sc["outside"] == 8 and
          abs(complex(sc["worst_pole"]["re"], sc["worst_pole"]["im"]) - lam) <= 1e-6, str(sc))
    check("JSON euler 0.05: run_h 0.01, run stable",
          abs(sc["run_h"] - 0.01) <= 1e-15 and sc["run_stable"] is True and sc["note"] is None,
          str(sc))
    d = doc("--method", "euler", "--step", "0.005")
    check("JSON euler 0.005: stable, nothing outside, run_h 0.005",
          d is not None and d["step_check"]["stable"] is True and d["step_check"]["outside"] == 0
          and abs(d["step_check"]["run_h"] - 0.005) <= 1e-15 and d["step_check"]["growth"] < 1,
          str(d and d["step_check"]))
    d = doc()
    check("JSON default: rk4 at the model's h = 0.001, stable",
          d is not None and d["method"] == "rk4" and d["h"] == 0.001 and
          d["h_source"] == "model" and d["step_check"]["stable"] is True, str(d and d["h"]))
    d = doc("--method", "backward-euler", "--step", "0.5")
    check("JSON backward-euler: stable, no limit (null)",
          d is not None and d["step_check"]["stable"] is True and
          d["step_check"]["largest_stable_step"] is None, str(d and d["step_check"]))
    d = doc("--method", "dopri5", "--step", "0.5")
    check("JSON dopri5 (adaptive): the tableau's check, with a note",
          d is not None and d["step_check"]["stable"] is False and
          "adapts its step" in (d["step_check"]["note"] or ""), str(d and d["step_check"]))


def test_png(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    figs = {}
    for h in ["0.05", "0.005"]:
        fig = os.path.join(work, "euler_%s.png" % h)
        rc, out, err = run(exe, ["check", aircraft, "--method", "euler", "--step", h,
                                 "--plot", fig, "--quiet"], work)
        check("--plot (euler, h = %s) runs quietly" % h, rc == 0 and out == "", err)
        check("no temporary left", partials(work) == [], str(partials(work)))
        if rc == 0:
            figs[h] = decode(fig, "the figure (h = %s)" % h)
    if len(figs) < 2 or None in figs.values():
        return
    w, h, rows = figs["0.05"]
    check("PNG is 1600x1200", (w, h) == (W, H), "%dx%d" % (w, h))
    corners = [rows[0][0], rows[0][w - 1], rows[h - 1][0], rows[h - 1][w - 1]]
    check("white background", all(px == (255, 255, 255) for px in corners), str(corners))
    nonwhite = sum(1 for r in rows for px in r if px != (255, 255, 255))
    check("not blank (%d drawn pixels)" % nonwhite, nonwhite > 50000)
    # The four response panels: 2 x 2 in the left 60 % under the title.
    for name, (x0, x1, y0, y1) in [("dV_fuel", (0, LEFT // 2, 60, 600)),
                                   ("dV_elevator", (LEFT // 2, LEFT, 60, 600)),
                                   ("dalpha_fuel", (0, LEFT // 2, 600, 1130)),
                                   ("dalpha_elev", (LEFT // 2, LEFT, 600, 1130))]:
        n = count_in(rows, BLUE, x0, x1, y0, y1)
        check("the exact response of %s drawn in blue (%d px)" % (name, n), n > 500)
    fill = count_in(rows, FILL, LEFT, W, 60, 620)
    check("the chosen region filled in the fixed map (%d px)" % fill, fill > 3000)
    _, _, rows2 = figs["0.005"]
    out5, in5 = maps_count(rows, OUTSIDE), maps_count(rows, INSIDE)
    out05, in05 = maps_count(rows2, OUTSIDE), maps_count(rows2, INSIDE)
    check("h = 0.05: poles outside drawn red (%d px), others green (%d px)" % (out5, in5),
          out5 > 100 and in5 > 50)
    check("h = 0.005: every pole green (%d px), none red" % in05, in05 > in5 and out05 == 0)
    diff = [y for y in range(H) if rows[y][LEFT:] != rows2[y][LEFT:]]
    check("the maps differ between h = 0.05 and 0.005 (%d rows)" % len(diff), len(diff) > 100)
    same = all(rows[y][:LEFT] == rows2[y][:LEFT] for y in range(60, H))
    check("the responses do not depend on the method and step", same)


def test_formats(exe, src, work):
    check_vector_formats(exe, "check", work, 200)


def test_stiff(exe, work):
    model = os.path.join(work, "stiff.deco")
    with open(model, "w") as f:
        f.write(STIFF)
    fig = os.path.join(work, "stiff.png")
    rc, out, err = run(exe, ["check", model, "--plot", fig], work)
    check("stiff model: --plot runs", rc == 0, err)
    check("stiff model: rk4 at h = 0.001 unstable, the pole -10000 named",
          "rk4 at h = 0.001 s (simulate line): unstable: h*lambda of pole -10000 lies outside "
          "rk4's region" in out, out)
    px = decode(fig, "the stiff figure") if rc == 0 else None
    if px:
        _, _, rows = px
        # The lower map (the window fitted to the poles) shows h lambda = -10 in red.
        n = count_in(rows, OUTSIDE, LEFT, W, 700, 1150)
        check("stiff: the far pole marked red in the fitted map (%d px)" % n, n > 40)
    fig2 = os.path.join(work, "stiff_clip.png")
    rc, out, err = run(exe, ["check", model, "--step", "0.1", "--plot", fig2, "--quiet"], work)
    check("stiff model, h = 0.1 (h lambda = -1000, clipped): --plot runs", rc == 0, err)
    px = decode(fig2, "the clipped stiff figure") if rc == 0 else None
    if px:
        _, _, rows = px
        n = count_in(rows, OUTSIDE, LEFT, W, 700, 1150)
        check("stiff, clipped: the arrow and value of the far pole in red (%d px)" % n, n > 60)


def test_refused(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    fig = os.path.join(work, "refused.png")
    bad = os.path.join(work, "bad_method.deco")
    with open(bad, "w") as f:
        f.write(BAD_METHOD)
    nostep = os.path.join(work, "no_step.deco")
    with open(nostep, "w") as f:
        f.write(NO_STEP)
    d = os.path.join(work, "dir.png")
    os.mkdir(d)
    cases = [
        ("unknown --method", ["check", aircraft, "--method", "rk7", "--plot", fig],
         "decosim: unknown method 'rk7' (known: euler, "),
        ("--step 0", ["check", aircraft, "--step", "0", "--plot", fig],
         "--step must be positive"),
        ("--step abc", ["check", aircraft, "--step", "abc", "--plot", fig],
         "--step needs a number"),
        ("the model's method", ["check", bad, "--plot", fig],
         "bad_method.deco:4:"),
        ("a name without .png/.svg/.pdf", ["check", aircraft, "--plot",
                                           os.path.join(work, "fig.jpg")],
         ".png, .svg or .pdf"),
        ("a directory", ["check", aircraft, "--plot", d], "directory"),
        ("no step to draw", ["check", nostep, "--plot", fig], "give --step H"),
    ]
    for name, args, text in cases:
        rc, out, err = run(exe, args, work)
        check("refused with exit 2: %s" % name, rc == 2 and text in err, "rc=%d %r" % (rc, err))
    check("refused: no figure", not os.path.exists(fig) and
          not os.path.exists(os.path.join(work, "fig.jpg")))
    check("refused: no temporary", partials(work) == [], str(partials(work)))
    rc, out, err = run(exe, ["check", bad], work)
    check("the model's unknown method at its place, also without --plot",
          rc == 2 and re.search(r"bad_method\.deco:4:\d+: error: unknown method 'rk7'", err)
          is not None, err)
    rc, out, err = run(exe, ["check", nostep, "--step", "0.5", "--plot", fig, "--quiet"], work)
    check("no t_end but --step: the map alone", rc == 0 and os.path.exists(fig), err)


def test_large(exe, src, work):
    gen = os.path.join(src, "bench", "gen_chain.py")
    subprocess.run([sys.executable, gen, "1000", work], check=True, capture_output=True)
    model = os.path.join(work, "chain_1000.deco")
    fig = os.path.join(work, "chain.png")
    rc, out, err = run(exe, ["check", model, "--plot", fig, "--json", "-"], work)
    ok = rc == 0 and os.path.exists(fig)
    check("4000 states: --plot runs", ok, err[-400:])
    if not ok:
        return
    sc = json.loads(out)["step_check"]
    check("4000 states: the step check is an estimate from the extreme poles",
          sc["stable"] is True and "extreme poles" in (sc["note"] or ""), str(sc))
    px = decode(fig, "the large figure")
    if px:
        _, _, rows = px
        check("4000 states: no responses drawn, the extreme poles marked",
              count_in(rows, BLUE, 0, LEFT, 60, 1130) == 0 and
              maps_count(rows, INSIDE) > 100)


def main():
    exe, src = arguments(__doc__)
    ref = stable_steps(src)
    with tempfile.TemporaryDirectory(prefix="deco_check_plot_") as work:
        test_step_check(exe, src, work, ref)
        test_png(exe, src, work)
        test_formats(exe, src, work)
        test_stiff(exe, work)
        test_refused(exe, src, work)
        test_large(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
