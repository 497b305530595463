#!/usr/bin/python3
"""Exact reference of the chain benchmark (bench/gen_chain.py), by its modal decomposition.

usage: chain_ref.py N OUT.csv

Writes OUT.csv with the header `t [s],first,middle,last` (the columns decosim writes for
the model of gen_chain.py) and the rows t_k = k*0.01, k = 0 .. 1000, values with %.17g.

The model: x_j' = A0 x_j + EPS (x_{j-1} + x_{j+1}) + e4 u, j = 1 .. N, free ends, u = 1
from t = 0, x(0) = 0; A0 the companion form of D(s) = s^4 + 1.1338 s^3 + 62.7975 s^2 +
28.6585 s + 4.09291; outputs x_{j,1} for the blocks j = 1, N//2 + 1 and N (1-based).

The full matrix is I (x) A0 + EPS T (x) I with T the path adjacency matrix.  T = S L S
with S the orthogonal, symmetric DST-I matrix S_jk = sqrt(2/(N+1)) sin(j k pi/(N+1)) and
L = diag(2 cos(k pi/(N+1))), so z_k = sum_j S_jk x_j decouples into N 4x4 systems

    z_k' = (A0 + sigma_k I) z_k + b_k e4 u,   sigma_k = 2 EPS cos(k pi/(N+1)),
    b_k  = sum_j S_jk = sqrt(2/(N+1)) cot(k pi/(2(N+1)))  (k odd),  0  (k even),

and x_{j,1}(t) = sum_k S_jk b_k f_k(t).  With A0 = V diag(p_i) V^-1 (mpmath eigenvalues
and eigenvectors, 40 digits) and the residues r_i = V[0,i] (V^-1)[i,3], the first state
of mode k under a unit step is

    f_k(t) = sum_i r_i (exp((p_i + sigma_k) t) - 1) / (p_i + sigma_k),

evaluated in double (complex expm1, so small t loses nothing), the conjugate poles
folded into 2 Re(.).  The weights S_jk b_k and sigma_k are computed in mpmath from
exactly reduced rational arguments and rounded once.  The sum over modes is done in
chunks of modes by a matrix product, the chunk sums added with Neumaier's compensated
summation.

This is independent of decosim (no code shared) and of the peers' ref.py (eigenvectors
instead of polynomial roots and 1/D'(p), trigonometry in mpmath); tests/cli/
run_chain_ref.py checks it against a dense expm of the whole system for small N, against
mpmath for N = 1 and against the peers' ref/chain_1000.txt.
"""
import sys

import mpmath as mp
import numpy as np

D_COEFFS = ["4.09291", "28.6585", "62.7975", "1.1338"]   # a0 a1 a2 a3 of D(s)
EPS = "0.05"
T_END_STEPS, DT_OUT = 1000, 0.01
CHUNK = 2048           # modes per chunk: T x CHUNK complex values in memory at a time


def grid():
    """The output grid t_k = k*0.01 as a product, as decosim computes it (DESIGN 5)."""
    return np.arange(T_END_STEPS + 1) * DT_OUT


def a0_modes(dps=40):
    """Poles p_i of D(s) (eigenvalues of A0) and residues r_i = e1^T v_i w_i^T e4, mpmath."""
    with mp.workdps(dps):
        A = mp.zeros(4, 4)
        for r in range(3):
            A[r, r + 1] = 1
        for c in range(4):
            A[3, c] = -mp.mpf(D_COEFFS[c])
        E, V = mp.eig(A)
        W = mp.inverse(V)
        poles = [E[i] for i in range(4)]
        res = [V[0, i] * W[i, 3] for i in range(4)]
    return poles, res


def folded_modes(dps=40):
    """The poles with Im >= 0 as doubles, their residues and weights (2 for a conjugate
    pair, 1 for a real pole): sum over all poles = Re(sum of weight * term)."""
    poles, res = a0_modes(dps)
    p, r = [], []
    with mp.workdps(dps):
        for pi, ri in zip(poles, res):
            if mp.im(pi) < -mp.mpf(10) ** (-dps // 2):
                continue
            w = 2 if mp.im(pi) > mp.mpf(10) ** (-dps // 2) else 1
            p.append(complex(pi))
            r.append(complex(w * ri))
    return np.array(p), np.array(r)


def mode_weights(N, dps=30):
    """sigma_k and S_jk b_k for the odd modes k and the three output blocks (mpmath)."""
    ks = range(1, N + 1, 2)          # b_k = 0 for even k
    blocks = (1, N // 2 + 1, N)      # 1-based
    sig = np.empty(len(ks))
    W = np.empty((len(ks), 3))
    with mp.workdps(dps):
        eps2 = 2 * mp.mpf(EPS)
        scale = mp.mpf(2) / (N + 1)               # sqrt(2/(N+1))^2
        for m, k in enumerate(ks):
            sig[m] = float(eps2 * mp.cospi(mp.mpf(k) / (N + 1)))
            bk = scale * mp.cot(mp.pi * k / (2 * (N + 1)))
            for c, j in enumerate(blocks):
                # sin(j k pi/(N+1)), argument reduced exactly modulo 2 (N+1)
                W[m, c] = float(bk * mp.sinpi(mp.mpf((j * k) % (2 * (N + 1))) / (N + 1)))
    return sig, W


def chain_ref(N, t=None):
    """x1 of blocks 0, N//2, N-1 at the times t (default the 0.01 s grid): (len(t), 3)."""
    t = grid() if t is None else np.asarray(t, dtype=float)
    p, r = folded_modes()
    sig, W = mode_weights(N)
    acc = np.zeros((len(t), 3))
    comp = np.zeros((len(t), 3))
    for lo in range(0, len(sig), CHUNK):
        z = p[None, :] + sig[lo:lo + CHUNK, None]            # (modes, poles)
        rz = r[None, :] / z
        f = np.zeros((len(t), z.shape[0]))
        for i in range(z.shape[1]):
            f += (np.expm1(t[:, None] * z[None, :, i]) * rz[None, :, i]).real
        part = f @ W[lo:lo + CHUNK]                          # (times, 3)
        s = acc + part                                       # Neumaier's summation
        big = np.abs(acc) >= np.abs(part)
        comp += np.where(big, (acc - s) + part, (part - s) + acc)
        acc = s
    return acc + comp


def write_csv(path, t, Y):
    with open(path, "w") as f:
        f.write("t [s],first,middle,last\n")
        for tk, row in zip(t, Y):
            f.write("%.17g,%.17g,%.17g,%.17g\n" % (tk, row[0], row[1], row[2]))


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: chain_ref.py N OUT.csv")
    N = int(sys.argv[1])
    if N < 1:
        sys.exit("chain_ref.py: N must be >= 1")
    t = grid()
    write_csv(sys.argv[2], t, chain_ref(N, t))


if __name__ == "__main__":
    main()
