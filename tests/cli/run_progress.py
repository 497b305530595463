#!/usr/bin/env python3
"""The progress line: on a terminal (a pseudo-terminal here) a long run of the
aircraft (t_end = 1000, h = dt_out = 1e-5) shows its phase and a percentage
within 2 s; --quiet shows nothing; with standard error a pipe nothing is
shown, unless --progress asks for it.  Each run is stopped by SIGINT after
2.5 s.

Usage: run_progress.py --decosim PATH --source SRCDIR
"""

import os
import pty
import re
import select
import signal
import subprocess
import time

from clitest import arguments, check, finish

LINE = re.compile(rb"decosim: (reading|analysis|reference|integration|writing)\s+[0-9.]+ %")


def on_pty(argv, seconds=2.5):
    """What argv writes to a terminal in `seconds`, with the time of the first
    progress line (or None)."""
    pid, fd = pty.fork()
    if pid == 0:
        os.execv(argv[0], argv)
    t0, buf, first = time.monotonic(), b"", None
    while time.monotonic() - t0 < seconds:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            try:
                buf += os.read(fd, 65536)
            except OSError:
                break
            if first is None and LINE.search(buf):
                first = time.monotonic() - t0
    os.kill(pid, signal.SIGINT)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.1)
        if not r:
            if os.waitpid(pid, os.WNOHANG)[0]:
                break
            continue
        try:
            buf += os.read(fd, 65536)
        except OSError:
            break
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
    os.close(fd)
    return buf, first


def on_pipe(argv, seconds=2.5):
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(seconds)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    return err


def main():
    exe, src = arguments(__doc__)
    long_run = [exe, "run", os.path.join(src, "examples", "aircraft.deco"), "--t-end", "1000",
                "--step", "1e-5", "--dt-out", "1e-5"]
    buf, first = on_pty(long_run)
    check("a terminal shows the phase and a percentage within 2 s (%s)" % first,
          first is not None and first <= 2.0, repr(buf[-300:]))
    check("the line is cleared before the stop message",
          b"\r\x1b[Kdecosim: stopped by SIGINT" in buf, repr(buf[-200:]))
    buf, first = on_pty(long_run + ["--quiet"])
    check("--quiet: no progress on a terminal", first is None and b"%" not in buf,
          repr(buf[-300:]))
    err = on_pipe(long_run)
    check("stderr a pipe: no progress", not LINE.search(err), repr(err[-300:]))
    err = on_pipe(long_run + ["--progress"])
    check("--progress on a pipe: progress", LINE.search(err) is not None, repr(err[-300:]))
    finish()


if __name__ == "__main__":
    main()
