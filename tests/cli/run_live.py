#!/usr/bin/env python3
"""run --live[=ADDR:PORT]: the live view (libmicrohttpd, a page with uPlot).

- The aircraft at --realtime=10 with --live=127.0.0.1:0: the URL names the
  port bound; /events, read from before the first sample, gives progress
  events (a phase, a fraction) before and during the run, then every sample
  as `id: k` with data {"k","t","y","err"} that equals the CSV's row k to the
  bit (y against the outputs, err against y - exact from --csv-exact, the
  same IEEE subtraction), ids increasing, the last sample (k = nsamples - 1)
  present, then `end`; /summary is 503 during the run and then equals the
  --json file; /meta names the outputs, their units and the samples.
- Thinning: 25001 samples unpaced keep every m-th (m = ceil(25001 / 5000) =
  6), the last, and few others (the 20 ms rule), each equal to its CSV row.
- Last-Event-ID: an id in the history resumes after it; a bogus or a newer
  one gets `reset` first and then the whole history.
- Safety: a Host header naming another host is 403 (localhost is allowed),
  an unknown path 404, POST 405, more than 8 KiB of headers 431; with 8
  connections held open (their requests half sent) a 9th gets no response
  (libmicrohttpd closes it at once); the 8 are then served, and a new one
  once they close.
- A busy port: exit 2 before the run, the message names the address, no CSV
  left; a malformed address is exit 2 too.
- Headless Chromium draws the page during --live-hold: a PNG that is not
  blank, with four panels (their border colour found in the image), each
  holding the run's blue and the error's red in quantity.
- SIGINT ends --live-hold at once.
- Under mpirun (when built), rank 0 serves the same events, equal to the CSV,
  and headless Chromium draws its page as above.

Usage: run_live.py --decosim PATH --source SRCDIR
"""

import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import tempfile
import threading
import time

from clitest import arguments, check, finish
from run_backends import MPIRUN_X, mpi_built, mpi_env
from run_plot import png_pixels

BLUE = (31, 90, 180)  # web/live.js: the run
RED = (200, 40, 40)  # web/live.js: its error
BORDER = (200, 208, 220)  # web/live.css: a panel's border
URL_RE = re.compile(r"decosim: live view at (http://127\.0\.0\.1:(\d+)/)")


class Run:
    """decosim (or mpirun) in the background, its stderr collected; url and
    port once the live view has said where it is."""

    def __init__(self, cmd, cwd, env=None):
        self.t0 = time.monotonic()
        self.p = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.err, self.out = [], []
        self.url = self.port = None
        self.ready = threading.Event()
        threading.Thread(target=self._read_err, daemon=True).start()
        threading.Thread(target=lambda: self.out.append(self.p.stdout.read()),
                         daemon=True).start()
        self.ready.wait(30)

    def _read_err(self):
        for line in self.p.stderr:
            self.err.append(line)
            m = URL_RE.search(line)
            if m and not self.url:
                self.url, self.port = m.group(1), int(m.group(2))
                self.ready.set()
        self.ready.set()

    def wait(self, timeout=120):
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = self.p.wait()
        time.sleep(0.05)
        return rc

    def stderr(self):
        return "".join(self.err)


def http(port, path, method="GET", headers=None, host=None, timeout=5):
    """(status, {header: value}, body) of one request on a raw socket (so that
    Host can be anything); status None when the server sent no response."""
    hdrs = {"Host": host or "127.0.0.1:%d" % port}
    hdrs.update(headers or {})
    req = "%s %s HTTP/1.1\r\n%s\r\n" % (method, path, "".join(
        "%s: %s\r\n" % kv for kv in hdrs.items()))
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        try:
            s.sendall(req.encode())
            f = s.makefile("rb")
            status, head = read_head(f)
            if status is None:
                return None, {}, b""
            body = read_body(f, head, method == "HEAD")
        except (ConnectionError, socket.timeout) as e:
            return None, {"error": repr(e)}, b""
    return status, head, body


def read_head(f):
    line = f.readline()
    if not line.startswith(b"HTTP/1."):
        return None, {}
    status = int(line.split()[1])
    head = {}
    while True:
        line = f.readline().rstrip(b"\r\n")
        if not line:
            break
        k, _, v = line.decode().partition(":")
        head[k.strip().lower()] = v.strip()
    return status, head


def chunks(f, head):
    """The body's bytes as they come (chunked or by length)."""
    if head.get("transfer-encoding", "").lower() == "chunked":
        while True:
            line = f.readline()
            if not line:
                return
            n = int(line.split(b";")[0], 16)
            if n == 0:
                f.readline()
                return
            data = f.read(n)
            f.readline()
            yield data
    elif "content-length" in head:
        yield f.read(int(head["content-length"]))
    else:
        while True:
            d = f.read1(65536)
            if not d:
                return
            yield d


def read_body(f, head, is_head):
    return b"" if is_head else b"".join(chunks(f, head))


def stream(port, last_id=None, deadline=30.0, stop_after_end=True):
    """(status, headers, events) of /events: each event a dict with event,
    id, data (parsed JSON where it is), at (monotonic time); read until `end`
    or the stream closes or deadline seconds pass."""
    hdrs = {"Accept": "text/event-stream"}
    if last_id is not None:
        hdrs["Last-Event-ID"] = last_id
    req = "GET /events HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n%s\r\n" % (port, "".join(
        "%s: %s\r\n" % kv for kv in hdrs.items()))
    events, buf, cur = [], b"", {}
    end_at = time.monotonic() + deadline
    with socket.create_connection(("127.0.0.1", port), timeout=deadline) as s:
        s.sendall(req.encode())
        f = s.makefile("rb")
        status, head = read_head(f)
        try:
            for data in chunks(f, head):
                buf += data
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    line = line.decode()
                    if line == "":
                        # A block without data (retry: alone) is no event.
                        if "data" in cur:
                            cur.setdefault("event", "message")
                            cur["at"] = time.monotonic()
                            try:
                                cur["data"] = json.loads(cur.get("data", "null"))
                            except ValueError:
                                pass
                            events.append(cur)
                            if stop_after_end and cur["event"] == "end":
                                return status, head, events
                        cur = {}
                    elif line.startswith(":"):
                        continue
                    else:
                        k, _, v = line.partition(":")
                        cur[k] = v[1:] if v.startswith(" ") else v
                if time.monotonic() > end_at:
                    break
        except (socket.timeout, ConnectionError):
            pass
    return status, head, events


def bits(v):
    return struct.pack("<d", v)


def same(a, b):
    """Bitwise equality of two floats (None for a null)."""
    if a is None or b is None:
        return a is None and b is None
    return bits(float(a)) == bits(float(b))


def read_rows(path):
    """(header cells, rows as lists of floats; an empty cell as None)."""
    with open(path) as f:
        lines = f.read().splitlines()
    return lines[0].split(","), [[float(v) if v else None for v in ln.split(",")]
                                 for ln in lines[1:]]


def compare(events, rows, p, exact, what):
    """Every sample event against CSV row k: t, y, and err = y - exact."""
    bad = []
    for e in events:
        d = e["data"]
        k = d["k"]
        r = rows[k] if 0 <= k < len(rows) else None
        ok = r is not None and e.get("id") == str(k) and same(d["t"], r[0]) and \
            len(d["y"]) == p and all(same(d["y"][i], r[1 + i]) for i in range(p))
        if ok and exact:
            ok = all(same(d["err"][i], r[1 + i] - r[1 + p + i]) for i in range(p))
        elif ok:
            ok = all(v is None for v in d["err"])
        if not ok:
            bad.append((k, d, r))
    check("%s: %d sample events equal their CSV rows to the bit" % (what, len(events)),
          events and not bad, str(bad[:2]))


def test_main(exe, src, work):
    """The paced run, then, during its --live-hold, the resume, safety and
    browser tests; SIGINT ends the hold."""
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    csv, js = os.path.join(work, "live.csv"), os.path.join(work, "live.json")
    r = Run([exe, "run", aircraft, "--live=127.0.0.1:0", "-o", csv, "--csv-exact", "--json", js,
             "--realtime=10", "--live-hold", "60", "--quiet"], work)
    check("--live prints its URL with the bound port", r.url and r.port > 0, r.stderr())
    if not r.url:
        r.p.kill()
        return
    st, _, body = http(r.port, "/summary")
    check("/summary is 503 while the run goes on", st == 503, "%s %r" % (st, body))
    status, head, events = stream(r.port, deadline=30)
    check("/events: 200, text/event-stream, not cached",
          status == 200 and head.get("content-type", "").startswith("text/event-stream") and
          "no-store" in head.get("cache-control", ""), str((status, head)))
    samples = [e for e in events if e["event"] == "message"]
    progress = [e for e in events if e["event"] == "progress"]
    kinds = [e["event"] for e in events]
    first = kinds.index("message") if "message" in kinds else len(kinds)
    check("a progress event comes before the first sample", "progress" in kinds[:first],
          str(kinds[:5]))
    phases = {e["data"]["phase"] for e in progress}
    during = [e["data"] for e in progress if e["data"]["phase"] == "integration" and
              e["data"]["fraction"] is not None]
    check("progress says the phase and the fraction (%s, %d with a fraction)" %
          (sorted(phases), len(during)),
          during and all(0 <= d["fraction"] <= 1 and d["nsamples"] == 2501 for d in during))
    if len(progress) > 1:
        gaps = [b["at"] - a["at"] for a, b in zip(progress, progress[1:])]
        check("progress about every 250 ms (%d events, largest gap %.3f s)" %
              (len(progress), max(gaps)), len(progress) >= 6 and max(gaps) < 0.6)
    check("the stream ends with `end` (ok)", kinds and kinds[-1] == "end" and
          events[-1]["data"] == {"ok": True}, str(kinds[-3:]))
    ks = [e["data"]["k"] for e in samples]
    check("ids increase", all(a < b for a, b in zip(ks, ks[1:])))
    check("every sample is kept at m = 1 (%d events), the last is k = 2500" % len(ks),
          ks == list(range(2501)), str(ks[-3:]))
    meta = next((e["data"] for e in events if e["event"] == "meta"), None)
    summary = None
    for _ in range(100):
        st, head, body = http(r.port, "/summary")
        if st == 200:
            summary = json.loads(body)
            break
        time.sleep(0.1)
    if os.path.exists(csv):
        header, rows = read_rows(csv)
        compare(samples, rows, 4, True, "paced")
        names = [h.split(" [")[0] for h in header[1:5]]
        check("the meta event names the outputs and units", meta and meta["names"] == names and
              meta["units"] == ["m/s", "m/s", "rad", "rad"], str(meta))
    else:
        check("the CSV is written", False)
    st, head, body = http(r.port, "/meta")
    check("/meta: the names, 2501 samples, t_end 25, 4 shown",
          st == 200 and json.loads(body) == meta and meta["nsamples"] == 2501 and
          meta["t_end"] == 25 and meta["shown"] == 4 and meta["noutputs"] == 4, str(body[:200]))
    check("/summary after the run is the --json file",
          summary is not None and os.path.exists(js) and summary == json.load(open(js)))
    check_resume(r.port, ks)
    check_safety(r.port)
    check_browser(r.url, work)
    t0 = time.monotonic()
    r.p.send_signal(signal.SIGINT)
    rc = r.wait(10)
    took = time.monotonic() - t0
    check("SIGINT ends --live-hold at once (%.3f s, status %d)" % (took, rc),
          rc == -signal.SIGINT and took < 1.0, r.stderr()[-300:])


def check_resume(port, ks):
    _, _, ev = stream(port, last_id="1000")
    got = [e["data"]["k"] for e in ev if e["event"] == "message"]
    kinds = [e["event"] for e in ev]
    check("Last-Event-ID 1000 resumes after it (no reset, k from 1001, then end)",
          "reset" not in kinds and got == [k for k in ks if k > 1000] and kinds[-1] == "end",
          str(got[:3]))
    for bogus in ("abc", "999999"):
        _, _, ev = stream(port, last_id=bogus)
        kinds = [e["event"] for e in ev if e["event"] != "progress"]
        got = [e["data"]["k"] for e in ev if e["event"] == "message"]
        check("Last-Event-ID %s: `reset` first, then the whole history" % bogus,
              kinds[:2] == ["meta", "reset"] and got == ks, str(kinds[:4]))


def check_safety(port):
    st, _, body = http(port, "/", host="evil.example:%d" % port)
    check("a Host of another name is refused (403)", st == 403, "%s %r" % (st, body[:80]))
    st, _, _ = http(port, "/", host="127.0.0.1:%d" % (port + 1))
    check("a Host with another port is refused (403)", st == 403, str(st))
    st, head, body = http(port, "/", host="localhost:%d" % port)
    check("Host localhost:PORT is the page (200, text/html, a CSP)",
          st == 200 and head.get("content-type", "").startswith("text/html") and
          "default-src 'self'" in head.get("content-security-policy", "") and
          b"uPlot.iife.min.js" in body, str((st, head)))
    for path in ("/uPlot.iife.min.js", "/uPlot.min.css", "/live.js", "/live.css",
                 "/uPlot-LICENSE.txt"):
        st, head, body = http(port, path)
        check("%s is served (%d bytes)" % (path, len(body)), st == 200 and len(body) > 500)
    st, _, body = http(port, "/uPlot-LICENSE.txt")
    check("uPlot's licence is served", b"MIT License" in body)
    st, _, _ = http(port, "/nope")
    check("an unknown path is 404", st == 404, str(st))
    st, head, _ = http(port, "/meta", method="POST", headers={"Content-Length": "0"})
    check("POST is 405 (Allow: GET, HEAD)", st == 405 and head.get("allow") == "GET, HEAD",
          str((st, head)))
    st, _, _ = http(port, "/meta", headers={"X-Pad": "a" * 7000})
    check("a request of 7 KB is served", st == 200, str(st))
    st, _, _ = http(port, "/meta", headers={"X-Pad": "a" * 9000})
    check("a request over 8 KiB is refused (431)", st == 431, str(st))
    st, _, _ = http(port, "/meta", headers={"X-Pad": "a" * 40000})
    check("a request of 40 KB is refused (431)", st == 431, str(st))
    time.sleep(0.3)  # the connections above are gone
    # Eight requests held half sent (the run is over, so a stream would end
    # and free its connection): the server counts them, and a 9th is cut.
    held = []
    for _ in range(8):
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        s.sendall(b"GET /meta HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n" % port)
        held.append(s)
    time.sleep(0.2)
    st, head, _ = http(port, "/meta", timeout=3)
    check("with 8 connections open, a 9th gets no response (%s)" % head.get("error", st),
          st is None)
    served = 0
    for s in held:
        try:
            s.sendall(b"Connection: close\r\n\r\n")
            served += s.recv(12).startswith(b"HTTP/1.1 200")
        except OSError:
            pass
        s.close()
    check("the 8 held requests are then served (%d)" % served, served == 8)
    st = None
    for _ in range(50):
        st, _, _ = http(port, "/meta")
        if st == 200:
            break
        time.sleep(0.05)
    check("once they close, a new connection is served", st == 200, str(st))


def boxes(rows, colour, min_run):
    """The [lo, hi) intervals of rows (or of columns, given transposed) that
    hold at least min_run pixels of colour: a panel's top and bottom edges."""
    lines = [i for i, r in enumerate(rows) if sum(1 for px in r if px == colour) >= min_run]
    groups = []
    for i in lines:
        if groups and i - groups[-1][-1] <= 1:
            groups[-1].append(i)
        else:
            groups.append([i])
    return [g[0] for g in groups]


def check_browser(url, work, name="page"):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        check("chromium is installed (sh scripts/install-deps.sh installs it)", False)
        return
    png = os.path.join(work, name + ".png")
    p = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                        "--hide-scrollbars", "--window-size=1280,900",
                        "--virtual-time-budget=8000", "--user-data-dir=" +
                        os.path.join(work, "chromium-" + name), "--screenshot=" + png, url],
                       capture_output=True, text=True, timeout=120)
    check("headless chromium takes the page's screenshot", p.returncode == 0 and
          os.path.exists(png), p.stderr[-300:])
    if not os.path.exists(png):
        return
    w, h, rows = png_pixels(png)
    check("the screenshot is 1280x900", (w, h) == (1280, 900), "%dx%d" % (w, h))
    nonwhite = sum(1 for r in rows for px in r if px != (255, 255, 255))
    check("the page is not blank (%d drawn pixels)" % nonwhite, nonwhite > 20000)
    check("white background", rows[h - 1][0] == (255, 255, 255) and rows[0][w - 1] ==
          (255, 255, 255))
    # Panel edges: rows (and columns) with a long run of the border colour.
    ys = boxes(rows, BORDER, 300)
    xs = boxes(list(zip(*rows)), BORDER, 200)
    check("four panels in a 2x2 grid (edges at rows %s, columns %s)" % (ys, xs),
          len(ys) == 4 and len(xs) == 4)
    if len(ys) != 4 or len(xs) != 4:
        return
    for r in range(2):
        for c in range(2):
            cell = [row[xs[2 * c]:xs[2 * c + 1]] for row in rows[ys[2 * r]:ys[2 * r + 1]]]
            blue = sum(1 for row in cell for px in row if near(px, BLUE))
            red = sum(1 for row in cell for px in row if near(px, RED))
            check("panel %d,%d draws the run in blue (%d px) and its error in red (%d px)" %
                  (r, c, blue, red), blue > 400 and red > 400)


def near(px, col, tol=40):
    return all(abs(a - b) <= tol for a, b in zip(px, col))


def test_thinning(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    csv = os.path.join(work, "thin.csv")
    # A hold long enough to read the history, then a normal end (in the
    # sanitizer build, LeakSanitizer's report would change the status).
    r = Run([exe, "run", aircraft, "--live=127.0.0.1:0", "-o", csv, "--dt-out", "0.001",
             "--reference", "none", "--live-hold", "3", "--quiet"], work)
    if not r.url:
        check("thinning run starts", False, r.stderr())
        return
    _, _, ev = stream(r.port, deadline=30)
    rc = r.wait(60)
    check("the run with --live-hold 3 ends 0 after the hold (%.2f s)" %
          (time.monotonic() - r.t0), rc == 0 and time.monotonic() - r.t0 >= 3.0,
          r.stderr()[-500:])
    ks = [e["data"]["k"] for e in ev if e["event"] == "message"]
    meta = next((e["data"] for e in ev if e["event"] == "meta"), {})
    m = meta.get("keep_every")
    extra = [k for k in ks if k % 6 and k != 25000]
    # The 20 ms rule keeps at most one sample per 20 ms of the run.
    most = (ev[-1]["at"] - r.t0) / 0.02 + 2 if ev else 0
    check("25001 samples: m = 6, every 6th kept, the last, %d others (at most %d) (%d events)"
          % (len(extra), most, len(ks)),
          m == 6 and set(range(0, 25001, 6)) <= set(ks) and ks[-1] == 25000 and
          len(extra) <= most)
    if os.path.exists(csv):
        _, rows = read_rows(csv)
        compare([e for e in ev if e["event"] == "message"], rows, 4, False, "thinned")


def test_refused(exe, src, work):
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    csv = os.path.join(work, "busy.csv")
    p = subprocess.run([exe, "run", aircraft, "--live=127.0.0.1:%d" % port, "-o", csv],
                       cwd=work, capture_output=True, text=True, timeout=60)
    busy.close()
    check("a busy port: exit 2, the address named", p.returncode == 2 and
          "cannot listen on 127.0.0.1:%d: Address already in use" % port in p.stderr,
          "%d %s" % (p.returncode, p.stderr))
    check("a busy port: no CSV, no temporary", not os.path.exists(csv) and
          not [f for f in os.listdir(work) if f.startswith("busy.csv")])
    for addr in ("nonsense", "127.0.0.1:99999", "example.com:80", "127.0.0.1:"):
        p = subprocess.run([exe, "run", aircraft, "--live=" + addr], cwd=work,
                           capture_output=True, text=True, timeout=60)
        check("--live=%s: exit 2, not HOST:PORT" % addr,
              p.returncode == 2 and "is not HOST:PORT" in p.stderr, p.stderr)


def test_mpi(exe, src, work):
    if not mpi_built(exe):
        print("skip mpi: this build has no mpi backend, or there is no mpirun")
        return
    aircraft = os.path.join(src, "examples", "aircraft.deco")
    csv = os.path.join(work, "mpi.csv")
    r = Run(["mpirun", "--oversubscribe", "-np", "3"] + MPIRUN_X +
            [exe, "run", aircraft, "--backend", "mpi", "--live=127.0.0.1:0", "--realtime=10",
             "-o", csv, "--csv-exact", "--live-hold", "10", "--quiet"], work, env=mpi_env(src))
    if not r.url:
        check("under mpirun: rank 0 prints the URL", False, r.stderr()[-500:])
        r.wait(60)
        return
    _, _, ev = stream(r.port, deadline=60)
    # The page as rank 0 serves it, during the hold.
    check_browser(r.url, work, "page-mpi")
    rc = r.wait(120)
    check("under mpirun: the run ends 0", rc == 0, r.stderr()[-500:])
    samples = [e for e in ev if e["event"] == "message"]
    check("under mpirun: every sample, then end",
          [e["data"]["k"] for e in samples] == list(range(2501)) and ev[-1]["event"] == "end")
    if os.path.exists(csv):
        compare(samples, read_rows(csv)[1], 4, True, "under mpirun")


def main():
    exe, src = arguments(__doc__)
    with tempfile.TemporaryDirectory() as work:
        test_refused(exe, src, work)
        test_main(exe, src, work)
        test_thinning(exe, src, work)
        test_mpi(exe, src, work)
    finish()


if __name__ == "__main__":
    main()
