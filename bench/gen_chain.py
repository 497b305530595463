#!/usr/bin/python3
"""Write the chain benchmark model: N coupled fourth-order blocks as one ss block.

usage: gen_chain.py N OUTDIR [--decompose K] [--every-output]

Writes OUTDIR/chain_N.deco and its matrices OUTDIR/chain_N_{A,B,C}.mtx (Matrix Market
coordinate, real, general, entries sorted by row then column).  The problem is the
one of the peers' problems.h (in $DECO_PEERS, by default ../shared/peers beside the
repository, as bench/run.sh finds it), so their reference solutions apply:

  x_i' = A0 x_i + EPS (x_{i-1} + x_{i+1}) + e4 u,   i = 0 .. N-1, free ends,

A0 the companion form of the aircraft's D(s) = s^4 + 1.1338 s^3 + 62.7975 s^2
+ 28.6585 s + 4.09291 (ones on the superdiagonal, -a0 -a1 -a2 -a3 in the last row),
EPS = 0.05 coupling every state to the same state of both neighbours, u = 1 (a unit
step) into every block's last state, outputs the first state of blocks 0, N//2 and
N-1; t_end 10, dt_out 0.01, rk4 with h = 1e-3.  4N states, 15N - 8 nonzeros in A.

--every-output makes the first state of every block an output (N outputs, named
y0 .. y{N-1}; the model file is chain_N_all.deco, and t_end 1, dt_out = h = 1e-3):
the observation benchmark's wide case (bench/observe.py).

--decompose K appends `decompose chain into K` (1 <= K <= 4N), so that the partition
stage splits the one ss block into K subsystems (`decosim decompose`, docs/parallel.md).
"""
import argparse
import os
import sys

# D(s) coefficients as decimal strings, so the files carry the exact literals.
A_LAST = ["-4.09291", "-28.6585", "-62.7975", "-1.1338"]   # -a0 -a1 -a2 -a3
EPS = "0.05"


def a_entries(N):
    """Yield (row, col, value) of A, 0-based, sorted by row then column."""
    for b in range(N):
        for r in range(4):
            i = 4 * b + r
            row = []
            if b > 0:
                row.append((i - 4, EPS))
            if r < 3:
                row.append((i + 1, "1"))
            else:
                row += [(4 * b + c, A_LAST[c]) for c in range(4)]
            if b < N - 1:
                row.append((i + 4, EPS))
            row.sort()
            for j, v in row:
                yield i, j, v


def write_mtx(path, rows, cols, entries):
    entries = list(entries) if not isinstance(entries, list) else entries
    with open(path, "w") as f:
        f.write("%%MatrixMarket matrix coordinate real general\n")
        f.write("% written by bench/gen_chain.py\n")
        f.write("%d %d %d\n" % (rows, cols, len(entries)))
        f.writelines("%d %d %s\n" % (i + 1, j + 1, v) for i, j, v in entries)


def write_every_output(out, stem, N, n):
    write_mtx(os.path.join(out, stem + "_all_C.mtx"), N, n, [(b, 4 * b, "1") for b in range(N)])
    with open(os.path.join(out, stem + "_all.deco"), "w") as f:
        f.write("""# The chain benchmark, N = {N}, with every block's first state an output.
# Written by bench/gen_chain.py {N} OUTDIR --every-output; see docs/performance.md.

input u = step(1)

block chain = ss(A = mtx("{s}_A.mtx"), B = mtx("{s}_B.mtx"), C = mtx("{s}_all_C.mtx"),
                 in = u)

""".format(N=N, s=stem))
        f.writelines("output y%d = chain.y[%d]\n" % (b, b + 1) for b in range(N))
        f.write("\nsimulate t_end = 1, h = 1e-3, method = rk4, dt_out = 1e-3\n")


def main():
    ap = argparse.ArgumentParser(usage="gen_chain.py N OUTDIR [--decompose K] [--every-output]")
    ap.add_argument("N", type=int)
    ap.add_argument("outdir")
    ap.add_argument("--decompose", type=int, metavar="K",
                    help="append `decompose chain into K` to the model")
    ap.add_argument("--every-output", action="store_true",
                    help="every block's first state is an output")
    a = ap.parse_args()
    N, out, K = a.N, a.outdir, a.decompose
    if N < 1:
        sys.exit("gen_chain.py: N must be >= 1")
    if K is not None and not 1 <= K <= 4 * N:
        sys.exit("gen_chain.py: K must be between 1 and 4N = %d" % (4 * N))
    os.makedirs(out, exist_ok=True)
    n = 4 * N
    stem = "chain_%d" % N
    write_mtx(os.path.join(out, stem + "_A.mtx"), n, n, list(a_entries(N)))
    write_mtx(os.path.join(out, stem + "_B.mtx"), n, 1, [(4 * b + 3, 0, "1") for b in range(N)])
    if a.every_output:
        write_every_output(out, stem, N, n)
        return
    write_mtx(os.path.join(out, stem + "_C.mtx"), 3, n,
              [(k, 4 * b, "1") for k, b in enumerate((0, N // 2, N - 1))])
    with open(os.path.join(out, stem + ".deco"), "w") as f:
        f.write("""# The chain benchmark, N = {N}: {N} companion blocks of the aircraft's D(s),
# each state coupled to the same state of both neighbours by {eps}; {n} states.
# Written by bench/gen_chain.py {N}; see docs/performance.md.

input u = step(1)

block chain = ss(A = mtx("{s}_A.mtx"), B = mtx("{s}_B.mtx"), C = mtx("{s}_C.mtx"),
                 in = u)

output first  = chain.y[1]        # first state of block 0
output middle = chain.y[2]        # first state of block N//2 = {mid}
output last   = chain.y[3]        # first state of block N-1 = {last}

simulate t_end = 10, h = 1e-3, method = rk4, dt_out = 0.01
""".format(N=N, eps=EPS, n=n, s=stem, mid=N // 2, last=N - 1))
        if K is not None:
            f.write("\n# Split the block into %d subsystems (METIS; see docs/parallel.md).\n"
                    "decompose chain into %d\n" % (K, K))


if __name__ == "__main__":
    main()
