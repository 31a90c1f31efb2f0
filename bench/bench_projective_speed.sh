#!/bin/sh
# The projective rows of issue 12's speed table in one command
# (SUBSFM_BENCH_ONLY=speed make bench):
#   sh bench/bench_projective_speed.sh BIN_DIR LIB [quick]
# builds the baseline commit's shared library in a temporary directory (git archive,
# its own Makefile), then runs build/bench/bench_projective_speed with both libraries
# loaded in one process: median thread CPU time (one core, runs interleaved), then the
# same solves under callgrind (instructions of the solves alone, per solve), and prints
# both tables and the instruction ratio to the baseline.
# Environment: SUBSFM_PROJ_SPEED_BASE (commit, default f712dd9: issue 12's start),
#   SUBSFM_PROJ_SPEED_RUNS (timed runs per case, default 9; quick: 3).
set -eu
bin=$1
lib=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")
quick=${3:-}
root=$(cd "$(dirname "$0")/.." && pwd)
base=${SUBSFM_PROJ_SPEED_BASE:-f712dd9}
runs=${SUBSFM_PROJ_SPEED_RUNS:-$([ -n "$quick" ] && echo 3 || echo 9)}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
. "$root/bench/baseline_lib.sh"
build_baseline "$root" "$base" "$tmp"
echo
echo "CPU time (median of $runs runs, n = 15 rows: of $((runs * 20)); thread CPU time, one core):"
echo
OPENBLAS_NUM_THREADS=1 "$bin/bench_projective_speed" time -r "$runs" "$lib" "$baselib" | sed "s#$lib#new#; s#$baselib#base#"
OPENBLAS_NUM_THREADS=1 valgrind -q --tool=callgrind --collect-atstart=no \
  --callgrind-out-file="$tmp/cg.out" "$bin/bench_projective_speed" count "$lib" "$baselib" > /dev/null
echo
echo "Instructions per solve (callgrind, the solves alone):"
echo
# each dump: "desc: Trigger: Client Request: LIB|CASE|SOLVES" then "summary: N"
for f in "$tmp"/cg.out.*; do
  awk -v new="$lib" -v base="$baselib" '
    /^desc: Trigger: Client Request: / { sub(/^desc: Trigger: Client Request: /, ""); split($0, p, "|"); l = p[1]; c = p[2]; s = p[3] }
    /^(summary|totals):/ && c != "" { print c "\t" (l == new ? "new" : (l == base ? "base" : l)) "\t" $2 / s; exit }' "$f"
done > "$tmp/count.tsv"
echo "| case | base (M instructions) | new (M instructions) | ratio base / new |"
echo "|---|---|---|---|"
sort "$tmp/count.tsv" | awk -F'\t' '
  { v[$1, $2] = $3; if (!($1 in seen)) { seen[$1] = 1; order[++n] = $1 } }
  END { for (i = 1; i <= n; ++i) { c = order[i]; printf "| %s | %.2f | %.2f | %.2fx |\n", c, v[c, "base"] / 1e6, v[c, "new"] / 1e6, v[c, "base"] / v[c, "new"] } }'
