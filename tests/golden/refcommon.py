"""Shared helpers for the independent golden references (tests/golden/ref_*.py).

Nothing here uses decosim.  Every reference is computed in mpmath at 40 significant
digits from the model as a control engineer would write it down by hand:

* step-driven transfer functions by partial fractions (residues):
  L^-1{N(s) / (s D(s))}(t) = N(0)/D(0) + sum_i N(p_i) / (p_i D'(p_i)) e^{p_i t}
  for the distinct roots p_i of D (Kailath 1980, section 2.1; Ogata, Modern Control
  Engineering, section 5-3);
* anything else by the matrix exponential of the model augmented with the
  exosystem that generates its inputs between breakpoints (Kailath 1980, section
  2.5; the "exosystem" of Francis & Wonham 1976), restarted at every breakpoint;
* a cross-check by direct numerical quadrature of the convolution integral
  y(t) = C e^{At} x0 + int_0^t g(t - tau) u(tau) dtau + D u(t) (mpmath's
  tanh-sinh quadrature, split at the breakpoints so each piece is smooth).

A second, float64 numpy computation runs the integration method the example names
(rk4, backward-euler, ...) step by step with the breakpoint rule of DESIGN section 5:
it tells how large the method's own error is (so the tolerances in run_golden.py
can be justified) and gives the discrete solution the method must reproduce up to
round-off.

Polynomials are coefficient lists, highest degree first, of mpf built from the
decimal strings of the model file (so 1.1338 is 1.1338, not its binary neighbour).
"""
import os
import numpy as np
from mpmath import mp, mpf, mpc, matrix, expm, polyroots, quad, exp, sin, cos, pi

mp.dps = 40
HERE = os.path.dirname(os.path.abspath(__file__))


# ---------------------------------------------------------------- polynomials

def P(*coeffs):
    """Polynomial from decimal strings or ints, highest degree first."""
    return [mpf(str(c)) for c in coeffs]


def pmul(a, b):
    r = [mpf(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            r[i + j] += x * y
    return r


def padd(a, b):
    n = max(len(a), len(b))
    a = [mpf(0)] * (n - len(a)) + list(a)
    b = [mpf(0)] * (n - len(b)) + list(b)
    return [x + y for x, y in zip(a, b)]


def pscale(k, a):
    return [mpf(k) * x for x in a]


def pval(p, x):
    r = 0
    for c in p:
        r = r * x + c
    return r


def pderiv(p):
    n = len(p) - 1
    return [c * (n - i) for i, c in enumerate(p[:-1])]


def roots(p):
    return polyroots(p, maxsteps=500, extraprec=400)


def from_roots(rs, k=1):
    """k * prod (s - r); complex roots must come in conjugate pairs."""
    p = [mpc(k)]
    for r in rs:
        p = [x for x in pmul(p, [mpc(1), -mpc(r)])]
    for c in p:
        assert abs(c.imag) < mpf(10) ** (-30) * (1 + abs(c.real))
    return [mpf(c.real) for c in p]


# ---------------------------------------------------------------- closed forms

class StepResponse:
    """y(t) = amp * L^-1{N(s) / (s D(s))}(t - t0) for t >= t0 (0 before), by residues.

    D must have distinct roots, none at 0; deg N <= deg D."""

    def __init__(self, num, den, amp=1, t0=0):
        assert len(num) <= len(den)
        self.num, self.den, self.amp, self.t0 = num, den, mpf(amp), mpf(t0)
        self.poles = roots(den)
        d1 = pderiv(den)
        for i, p in enumerate(self.poles):
            for q in self.poles[:i]:
                assert abs(p - q) > mpf(10) ** -10, "repeated pole"
            assert abs(p) > mpf(10) ** -20, "pole at 0"
        self.dc = pval(num, 0) / pval(den, 0)
        self.res = [pval(num, p) / (p * pval(d1, p)) for p in self.poles]

    def __call__(self, t):
        t = mpf(t) - self.t0
        if t < 0:
            return mpf(0)
        y = self.dc + sum(r * exp(p * t) for r, p in zip(self.res, self.poles))
        return self.amp * mpf(mp.re(y))


# ---------------------------------------------------------------- signals

class Signal:
    """A right-continuous input made of pieces between breakpoints.

    piece(tb) -> (S, c, z0): on the piece that holds tb the signal is c' z(t) with
    z' = S z, z(tb) = z0 (the exosystem).  value(t, tb): the closed form of the piece
    starting at tb evaluated at t (t may be the piece's right end: the left limit)."""

    breaks = ()

    def piece_start(self, t):
        """The start of the piece that holds t (right-continuous)."""
        tb = mpf(0)
        for b in self.breaks:
            if b <= t:
                tb = b
        return tb

    def at(self, t):
        t = mpf(t)
        return self.value(t, self.piece_start(t))


class Step(Signal):
    def __init__(self, amp, t0=0):
        self.amp, self.t0 = mpf(str(amp)), mpf(str(t0))
        self.breaks = (self.t0,) if self.t0 > 0 else ()

    def value(self, t, tb):
        return self.amp if tb >= self.t0 else mpf(0)

    def piece(self, tb):
        return matrix([[0]]), [mpf(1)], [self.value(tb, tb)]


class Ramp(Signal):
    def __init__(self, slope, t0=0):
        self.slope, self.t0 = mpf(str(slope)), mpf(str(t0))
        self.breaks = (self.t0,) if self.t0 > 0 else ()

    def value(self, t, tb):
        return self.slope * (t - self.t0) if tb >= self.t0 else mpf(0)

    def piece(self, tb):
        on = tb >= self.t0
        return (matrix([[0, 1], [0, 0]]), [mpf(1), mpf(0)],
                [self.value(tb, tb), self.slope if on else mpf(0)])


class Sine(Signal):
    def __init__(self, amp, freq_hz, phase=0):
        self.amp, self.w, self.ph = mpf(str(amp)), 2 * pi * mpf(str(freq_hz)), mpf(str(phase))

    def value(self, t, tb):
        return self.amp * sin(self.w * t + self.ph)

    def piece(self, tb):
        w = self.w
        return (matrix([[0, 1], [-w * w, 0]]), [mpf(1), mpf(0)],
                [self.value(tb, tb), self.amp * w * cos(w * tb + self.ph)])


class Pulse(Signal):
    def __init__(self, amp, t0, width):
        self.amp, self.t0 = mpf(str(amp)), mpf(str(t0))
        self.t1 = self.t0 + mpf(str(width))
        self.breaks = tuple(b for b in (self.t0, self.t1) if b > 0)

    def value(self, t, tb):
        return self.amp if self.t0 <= tb < self.t1 else mpf(0)

    def piece(self, tb):
        return matrix([[0]]), [mpf(1)], [self.value(tb, tb)]


class Table(Signal):
    """Piecewise linear through (t_i, v_i); constant outside; every point a breakpoint."""

    def __init__(self, ts, vs):
        self.ts, self.vs = [mpf(str(t)) for t in ts], [mpf(str(v)) for v in vs]
        self.breaks = tuple(t for t in self.ts if t > 0)

    def _seg(self, tb):
        """(value at tb, slope) of the piece starting at tb."""
        ts, vs = self.ts, self.vs
        if tb < ts[0]:
            return vs[0], mpf(0)
        for i in range(len(ts) - 1):
            if ts[i] <= tb < ts[i + 1]:
                s = (vs[i + 1] - vs[i]) / (ts[i + 1] - ts[i])
                return vs[i] + s * (tb - ts[i]), s
        return vs[-1], mpf(0)

    def value(self, t, tb):
        v, s = self._seg(tb)
        return v + s * (t - tb)

    def piece(self, tb):
        v, s = self._seg(tb)
        return matrix([[0, 1], [0, 0]]), [mpf(1), mpf(0)], [v, s]


def read_table(path, column):
    """The (t, v) points of a CSV with a header row; column by header name."""
    with open(path) as f:
        rows = [ln.strip().split(",") for ln in f if ln.strip()]
    j = rows[0].index(column)
    return [r[0] for r in rows[1:]], [r[j] for r in rows[1:]]


# ---------------------------------------------------------------- state space

class LTI:
    """x' = A x + B u, y = C x + D u, x(0) = x0 (mpmath matrices), inputs signals."""

    def __init__(self, A, B, C, D, x0, signals):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.n, self.m, self.p = A.rows, B.cols, C.rows
        self.x0 = x0 if x0 is not None else matrix(self.n, 1)
        self.sig = signals
        assert len(signals) == self.m

    def breaks(self, t_end):
        bs = sorted({b for s in self.sig for b in s.breaks if 0 < b < t_end})
        return [mpf(0)] + bs

    def u_at(self, t, tb=None):
        return matrix([s.value(mpf(t), s.piece_start(mpf(t)) if tb is None else tb)
                       for s in self.sig])

    def output(self, t, x):
        return self.C * x + self.D * self.u_at(t)

    def _augmented(self, tb):
        """M and z(tb)'s exosystem part for the piece starting at tb."""
        pieces = [s.piece(tb) for s in self.sig]
        k = sum(S.rows for S, _, _ in pieces)
        M = matrix(self.n + k, self.n + k)
        for i in range(self.n):
            for j in range(self.n):
                M[i, j] = self.A[i, j]
        z0, off = [], self.n
        for col, (S, c, zs) in enumerate(pieces):
            d = S.rows
            for a in range(d):
                for b in range(d):
                    M[off + a, off + b] = S[a, b]
                for i in range(self.n):
                    M[i, off + a] += self.B[i, col] * c[a]
            z0 += zs
            off += d
        return M, z0

    def exact(self, times, t_end):
        """y at each time (sorted, in [0, t_end]), by the augmented matrix exponential."""
        times = [mpf(t) for t in times]
        bs = self.breaks(t_end) + [mpf(t_end) + 1]
        x, t_prev, out, cache = self.x0, mpf(0), [], {}
        for seg in range(len(bs) - 1):
            tb, te = bs[seg], bs[seg + 1]
            M, zexo = self._augmented(tb)
            # carry the model state to tb (it is continuous), then set the exosystem anew
            z = matrix(list(x) + zexo)
            assert t_prev == tb
            for t in [t for t in times if tb <= t < te]:
                dt = t - t_prev
                key = mp.nstr(dt, 30)
                if key not in cache:
                    cache[key] = expm(M * dt)
                z = cache[key] * z
                t_prev = t
                out.append(self.output(t, matrix(list(z)[:self.n])))
            # advance to the end of the segment for the next one
            if te <= t_end:
                z = expm(M * (te - t_prev)) * z
                t_prev = te
            x = matrix(list(z)[:self.n])
            cache = {}
        assert len(out) == len(times)
        return out

    # ---- cross-check: convolution by quadrature (SISO pieces, diagonalisable A)

    def quad_check(self, t):
        """y(t) by quadrature of the convolution integral with the modal impulse response."""
        t = mpf(t)
        E, V = mp.eig(self.A)
        Vi = mp.inverse(V)
        def eAt(tau):
            return V * mp.diag([exp(e * tau) for e in E]) * Vi
        y = self.C * eAt(t) * self.x0
        pts = [b for b in self.breaks(t)] + [t]
        for j in range(self.m):
            s = self.sig[j]
            for a, b in zip(pts[:-1], pts[1:]):
                tb = s.piece_start(a)
                for i in range(self.p):
                    g = lambda tau, i=i, j=j, s=s, tb=tb: \
                        (self.C[i, :] * eAt(t - tau) * self.B[:, j])[0] * s.value(tau, tb)
                    y[i] += quad(g, [a, b])
        return [mpf(mp.re(v)) for v in (y + self.D * self.u_at(t))]


def block_diag(*Ms):
    n = sum(M.rows for M in Ms)
    m = sum(M.cols for M in Ms)
    R = matrix(n, m)
    r = c = 0
    for M in Ms:
        for i in range(M.rows):
            for j in range(M.cols):
                R[r + i, c + j] = M[i, j]
        r += M.rows
        c += M.cols
    return R


def companion(num, den):
    """Controllable canonical form (A, B, C, D) of num/den, proper (Ogata 2010, 9-2)."""
    den = list(den)
    lead = den[0]
    den = [c / lead for c in den]
    num = [c / lead for c in num]
    n = len(den) - 1
    num = [mpf(0)] * (n + 1 - len(num)) + list(num)
    d = num[0]
    rem = [num[i] - d * den[i] for i in range(n + 1)][1:]   # degree n-1, highest first
    A = matrix(n, n)
    for i in range(n - 1):
        A[i, i + 1] = 1
    for j in range(n):
        A[n - 1, j] = -den[n - j]
    B = matrix(n, 1)
    B[n - 1] = 1
    C = matrix(1, n)
    for j in range(n):
        C[0, j] = rem[n - 1 - j]
    return A, B, C, matrix([[d]])


# ---------------------------------------------------------------- the method, in float64

def _f64(M):
    return np.array(M.tolist(), dtype=float)


def run_method(lti, method, h, t_end, times):
    """The fixed-step method's discrete solution at the given times (float64).

    Steps of h from 0; every breakpoint and every requested time must be a multiple of
    h.  Inside a step [t, t+h] the input is the closed form of the piece valid at t
    (so a stage at t+h takes the limit from the left); samples take the value after."""
    A, B, C, D = (_f64(M) for M in (lti.A, lti.B, lti.C, lti.D))
    x = _f64(lti.x0).reshape(-1)
    n = len(x)
    I = np.eye(n)
    nsteps = int(round(float(t_end) / h))
    hm = mpf(str(h))
    for b in lti.breaks(t_end):
        assert abs(b / hm - round(float(b / hm))) < 1e-20, "breakpoint off the step grid"
    want = {int(round(float(t) / h)): i for i, t in enumerate(times)}
    out = [None] * len(times)

    def u(k, c):
        """Input at t_k + c h inside step k (piece valid at t_k)."""
        tk = hm * k
        tau = tk + mpf(c) * hm
        return np.array([float(s.value(tau, s.piece_start(tk))) for s in lti.sig])

    def sample(k):
        return C @ x + D @ np.array([float(v) for v in lti.u_at(hm * k)])

    if 0 in want:
        out[want[0]] = sample(0)
    for k in range(nsteps):
        if method == "rk4":
            f = lambda xx, c: A @ xx + B @ u(k, c)
            k1 = f(x, 0)
            k2 = f(x + 0.5 * h * k1, 0.5)
            k3 = f(x + 0.5 * h * k2, 0.5)
            k4 = f(x + h * k3, 1)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        elif method == "backward-euler":
            x = np.linalg.solve(I - h * A, x + h * (B @ u(k, 1)))
        elif method == "trapezoid":
            rhs = x + 0.5 * h * (A @ x + B @ u(k, 0) + B @ u(k, 1))
            x = np.linalg.solve(I - 0.5 * h * A, rhs)
        else:
            raise ValueError(method)
        if k + 1 in want:
            out[want[k + 1]] = sample(k + 1)
    return out


# ---------------------------------------------------------------- output

def grid(t_end, dt_out):
    """Output times t_k = k dt_out, t_end last (exact decimals)."""
    t_end, dt_out = mpf(str(t_end)), mpf(str(dt_out))
    k = int(mp.floor(t_end / dt_out + mpf(10) ** -20))
    ts = [dt_out * i for i in range(k + 1)]
    if t_end - ts[-1] > mpf(10) ** -20:
        ts.append(t_end)
    return ts


def g17(x):
    return "%.17g" % float(x)


def write_ref(name, script, outputs, t_end, dt_out, times, exact, scale, schemes, notes):
    """Write tests/golden/NAME.ref.

    times/exact: the reference times and y_exact there (one row of len(outputs) each);
    scale: max |y_exact| per output over the output grid; schemes: list of
    (method, h, rows, err) with the method's float64 discrete solution at the same
    times and its max error against exact over those times, relative to scale."""
    path = os.path.join(HERE, name + ".ref")
    with open(path, "w") as f:
        f.write("# Independent reference for examples/%s.deco, written by %s\n" % (name, script))
        f.write("# (mpmath, %d digits; decosim is not used).  Do not edit: rerun the script.\n"
                % mp.dps)
        for n in notes:
            f.write("# %s\n" % n)
        f.write("example %s\n" % name)
        f.write("t_end %s\n" % g17(t_end))
        f.write("dt_out %s\n" % g17(dt_out))
        f.write("outputs %s\n" % " ".join(outputs))
        f.write("scale %s\n" % " ".join(g17(v) for v in scale))
        for t, row in zip(times, exact):
            f.write("exact %s %s\n" % (g17(t), " ".join(g17(v) for v in row)))
        for method, h, rows, err in schemes:
            f.write("scheme %s %s %s\n" % (method, g17(h), "%.3g" % err))
            for t, row in zip(times, rows):
                f.write("discrete %s %s\n" % (g17(t), " ".join(g17(v) for v in row)))
    return path


def method_error(exact, rows, scale):
    """max over the times and outputs of |y_method - y_exact| / scale."""
    e = 0.0
    for ex, r in zip(exact, rows):
        for j, (a, b) in enumerate(zip(ex, r)):
            e = max(e, abs(float(b) - float(a)) / float(scale[j]))
    return e


def finish(name, script, outputs, t_end, dt_out, times, lti, methods, notes, exact_fn=None,
           check_fn=None):
    """Compute everything for one example and write its .ref.

    times: the reference times (points of the output grid, t_end among them);
    exact_fn(times) -> rows: the primary exact solution (default: lti.exact);
    check_fn(t) -> row: an independent second computation compared at `times`;
    methods: (method, h) pairs run in float64 over the whole grid."""
    grid_t = grid(t_end, dt_out)
    ex = exact_fn or (lambda ts: [list(y) for y in lti.exact(ts, t_end)])
    all_rows = ex(grid_t)
    scale = [max(abs(r[j]) for r in all_rows) for j in range(len(outputs))]
    idx = []
    for t in times:
        t = mpf(str(t))
        k = min(range(len(grid_t)), key=lambda i: abs(grid_t[i] - t))
        assert abs(grid_t[k] - t) < mpf(10) ** -20, "reference time off the output grid"
        idx.append(k)
    assert idx[-1] == len(grid_t) - 1, "t_end must be the last reference time"
    times = [grid_t[k] for k in idx]
    rows = [all_rows[k] for k in idx]
    if check_fn is not None:
        worst = mpf(0)
        for t, r in zip(times, rows):
            c = check_fn(t)
            for j in range(len(outputs)):
                worst = max(worst, abs(c[j] - r[j]) / scale[j])
        assert worst < mpf(10) ** -25, "cross-check failed: %s" % mp.nstr(worst, 5)
        notes = notes + ["cross-check (an independent second computation) agrees to %s of scale"
                         % mp.nstr(worst, 3)]
    schemes = []
    for method, h in methods:
        d = run_method(lti, method, h, t_end, grid_t)
        err = method_error(all_rows, d, scale)
        schemes.append((method, h, [d[k] for k in idx], err))
        notes = notes + ["%s h=%g (float64, step by step): max error over the output grid "
                         "%.3g of scale" % (method, h, err)]
    path = write_ref(name, script, outputs, t_end, dt_out, times, rows, scale, schemes, notes)
    print("wrote", os.path.relpath(path))
    for n in notes:
        print("  " + n)
    return rows, scale
