#!/bin/sh
# The benchmark of docs/performance.md, in one sitting:
#   (a) the aircraft, whole process, with hyperfine;
#   (b) decosim rk4 on the chain of bench/gen_chain.py for N = 10 .. 10^5
#       (--reference none --quiet; the solve time decosim reports and the whole process);
#   (c) bench/csr_hand over the same CSR matrix;
#   (d) the peers' structured hand loop (hand.c, gcc -O2 and -O3 -march=native).
#
# usage: sh bench/run.sh [BUILD_DIR]          (default build/, a Release build)
# environment: BENCH_SIZES="10 100 1000 10000 100000"  BENCH_REPS=3
#              BENCH_WORK=/tmp/decosim-bench (scratch: chains, peers, outputs)
#              DECO_PEERS=<repo>/../shared/peers  BENCH_OUT=BUILD_DIR/bench-results.md
# Takes about 12 minutes at the default sizes (mostly N = 10^5); the machine should
# be otherwise idle.
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=$(cd "${1:-$ROOT/build}" && pwd)
SIZES=${BENCH_SIZES:-"10 100 1000 10000 100000"}
REPS=${BENCH_REPS:-3}
WORK=${BENCH_WORK:-/tmp/decosim-bench}
PEERS=${DECO_PEERS:-$ROOT/../shared/peers}
OUT=${BENCH_OUT:-$BUILD/bench-results.md}
PY=/usr/bin/python3

for f in "$BUILD/decosim" "$BUILD/bench/csr_hand"; do
  [ -x "$f" ] || { echo "bench/run.sh: $f is missing: run make build first" >&2; exit 1; }
done
[ -f "$PEERS/hand.c" ] || { echo "bench/run.sh: no peers in $PEERS (set DECO_PEERS)" >&2; exit 1; }
grep -q 'CMAKE_BUILD_TYPE:STRING=Release' "$BUILD/CMakeCache.txt" ||
  echo "bench/run.sh: warning: $BUILD is not a Release build" >&2

mkdir -p "$WORK/chains"
# The peers' folder is read-only where it is laid out: build the hand loop in a copy
# (peers/README.md; only hand.c is needed here).
rm -rf "$WORK/peers"
cp -r "$PEERS" "$WORK/peers"
chmod -R u+w "$WORK/peers"
(cd "$WORK/peers" && mkdir -p bin &&
  gcc -O2 -Wall -o bin/hand_O2 hand.c -lm &&
  gcc -O3 -march=native -Wall -o bin/hand_O3n hand.c -lm)

for n in $SIZES; do
  [ -f "$WORK/chains/chain_$n.deco" ] || "$PY" "$ROOT/bench/gen_chain.py" "$n" "$WORK/chains"
done

FLAGS="$(sed -n 's/^CMAKE_C_FLAGS_RELEASE:STRING=//p' "$BUILD/CMakeCache.txt") -ffp-contract=off"
"$PY" "$ROOT/bench/bench.py" --decosim "$BUILD/decosim" --csr "$BUILD/bench/csr_hand" \
  --hand-o2 "$WORK/peers/bin/hand_O2" --hand-o3n "$WORK/peers/bin/hand_O3n" \
  --source "$ROOT" --work "$WORK" --refs "$WORK/peers/ref" \
  --sizes "$(printf '%s' "$SIZES" | tr -s ' ' ',')" --reps "$REPS" --flags "$FLAGS" --out "$OUT"
"$PY" "$ROOT/bench/target.py" --decosim "$BUILD/decosim" --n 100000 --reps "$REPS" \
  --work "$WORK" --peers "$PEERS" --out "${OUT%.md}-target.md"
echo "bench/run.sh: table written to $OUT"
