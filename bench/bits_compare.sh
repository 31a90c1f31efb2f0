#!/bin/sh
# Bit-identity of two commits over bench/bits_compare.c's fixed scenes (issue 10).
#
#   sh bench/bits_compare.sh BASE [NEW] [quick]
#
# BASE and NEW are commits (NEW defaults to the work tree as it is, "." ).
# Each is built in a scratch directory (git worktree for a commit) with the
# default CFLAGS, bench/bits_compare.c OF THIS CHECKOUT is linked against
# its static library and run; the dumps (one line per solve: kind, id, status,
# hash of every output bit) go to bench/out/bits-<sha>.txt (a commit's dump is
# reused when present) and are compared line by line. Exit status 0 when every
# line is identical. OPENBLAS_NUM_THREADS=1, as for every measurement.
set -eu
cd "$(dirname "$0")/.."
root=$(pwd)
base=${1:?usage: bits_compare.sh BASE [NEW] [quick]}
new=${2:-.}
mode=${3:-}
out="$root/bench/out"
mkdir -p "$out"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
deps=$(pkg-config --libs lapacke blas 2>/dev/null || echo "-llapacke -lopenblas")

# dump REV FILE: build REV (a commit, or "." for this work tree) and run the tool.
dump() {
  rev=$1 file=$2
  if [ "$rev" = "." ]; then
    src=$root
    make -s -C "$src" BUILD=build-bits lib >/dev/null
  else
    src=$(mktemp -d /tmp/subsfm-bits.XXXXXX)
    git worktree add -q --detach "$src" "$rev"
    make -s -C "$src" BUILD=build-bits lib >/dev/null
  fi
  cc -std=c99 -O2 -I"$src/include" -I"$root/bench" "$root/bench/bits_compare.c" \
     -o "$src/build-bits/bits_compare" "$src/build-bits/libsubsfm.a" $deps -lm
  nice -n 5 "$src/build-bits/bits_compare" $mode > "$file.tmp"
  mv "$file.tmp" "$file"
  if [ "$rev" != "." ]; then git worktree remove --force "$src"; fi
}

name() { if [ "$1" = "." ]; then echo worktree; else git rev-parse --short=10 "$1"; fi; }
na=$(name "$base") nb=$(name "$new")
fa="$out/bits-$na${mode:+-$mode}.txt"
fb="$out/bits-$nb${mode:+-$mode}.txt"
[ -f "$fa" ] && [ "$base" != "." ] || dump "$base" "$fa"
[ -f "$fb" ] && [ "$new" != "." ] || dump "$new" "$fb"

total=$(grep -vc '^total' "$fa" || true)
same=$(paste -d'\n' "$fa" "$fb" | awk 'NR % 2 == 1 { a = $0 } NR % 2 == 0 && $0 == a && a !~ /^total/ { n++ } END { print n + 0 }')
echo "bits_compare: $na vs $nb: $same of $total solves identical"
if [ "$same" -ne "$total" ] || [ "$(wc -l < "$fa")" -ne "$(wc -l < "$fb")" ]; then
  diff "$fa" "$fb" | head -n 40
  exit 1
fi
