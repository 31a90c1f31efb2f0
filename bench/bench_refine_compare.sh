#!/bin/sh
# bench_refine_compare.sh - the refinement before and after, in one run: builds the
# static library of a baseline commit (default f712dd9, issue 12's starting commit) in a
# temporary git worktree, compiles bench/bench_refine.c against it and against this
# checkout's build/libsubsfm.a, and prints for each problem the instruction count of one
# solve (callgrind, only the refine entry points counted) and the median CPU time of
# repeated solves, both libraries in the same run, interleaved.
#
#   sh bench/bench_refine_compare.sh [BASE_COMMIT]     (after make; needs valgrind)
#   SUBSFM_BENCH_QUICK=1: fewer repetitions of the timing runs.
#   SUBSFM_BENCH_PROBLEMS="cal20x8 ...": the problems counted by callgrind (default: all
#   but cal100000x8, whose count takes tens of minutes; the timing tables have it).
set -eu
cd "$(dirname "$0")/.."
root=$(pwd)
base=${1:-f712dd9}
tmp=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$tmp/base" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git worktree add --detach "$tmp/base" "$base" >/dev/null 2>&1
make -C "$tmp/base" build/libsubsfm.a >/dev/null
make build/libsubsfm.a >/dev/null
libs=$(pkg-config --libs lapacke blas)
for side in base new; do
  if [ $side = base ]; then lib="$tmp/base/build/libsubsfm.a"; inc="$tmp/base/include"
  else lib="$root/build/libsubsfm.a"; inc="$root/include"; fi
  cc -std=c99 -O2 -g -I"$inc" -Ibench bench/bench_refine.c -o "$tmp/bench_$side" "$lib" $libs -lm
done
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
problems=${SUBSFM_BENCH_PROBLEMS:-"cal20x8 cal20x8conv cal20x8opt planar20x8 cal100x8 cal1000x8 cal10000x8 cal1000x30 proj30x10 proj100x10 proj1000x10 proj1000x30"}
echo "Refinement before ($base) and after (this checkout, on $(git rev-parse --short HEAD)), same run, $(date -u "+%Y-%m-%d %H:%M UTC"),"
echo "load average $(cut -d' ' -f1-3 /proc/loadavg). Instructions: callgrind, one solve, refine entry points only."
echo
echo "| problem | iterations before / after | instructions before | after | ratio |"
echo "|---|---|---|---|---|"
for p in $problems; do
  row=""
  for side in base new; do
    out=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null \
          --toggle-collect=subsfm_refine_solve --toggle-collect=subsfm_refine_projective_solve \
          "$tmp/bench_$side" one $p 2>&1)
    ir=$(echo "$out" | sed -n 's/.*refs: *\([0-9,]*\).*/\1/p' | tr -d ,)
    it=$(echo "$out" | sed -n 's/.*iterations \([0-9]*\).*/\1/p')
    row="$row $ir $it"
  done
  set -- $row
  echo "| $p | $2 / $4 | $1 | $3 | $(awk "BEGIN { printf \"%.2f\", $3 / $1 }") |"
done
echo
echo "Median CPU time (the full tables, before then after):"
echo
"$tmp/bench_base" ${SUBSFM_BENCH_QUICK:+quick} | sed 's/^| /| before: /'
echo
"$tmp/bench_new" ${SUBSFM_BENCH_QUICK:+quick} | sed 's/^| /| after: /'
