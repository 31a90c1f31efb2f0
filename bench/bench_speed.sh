#!/bin/sh
# The speed table of issue 12 in one command (SUBSFM_BENCH_ONLY=speed make bench):
#   sh bench/bench_speed.sh BIN_DIR LIB [quick]
# builds the baseline commit's shared library in a temporary directory (git archive,
# its own Makefile), runs build/bench/bench_speed with both libraries loaded in one
# process (median CPU time, one core), then again under callgrind (instruction counts
# of the solves alone), and prints the Markdown table of bench/speed_table.py: time and
# instructions per row and size, the ratio to the baseline, the output difference to it,
# and the fitted log-log slope against np.
# Environment: SUBSFM_SPEED_BASE (commit, default f712dd9: issue 12's start),
#   SUBSFM_SPEED_MAXNP (largest np timed, default 100000),
#   SUBSFM_SPEED_COUNT_MAXNP (largest np counted under callgrind, default 10000),
#   SUBSFM_SPEED_ROWS (only the rows whose name contains it, e.g. "hybrid").
set -eu
bin=$1
lib=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")
quick=${3:-}
root=$(cd "$(dirname "$0")/.." && pwd)
base=${SUBSFM_SPEED_BASE:-f712dd9}
maxnp=${SUBSFM_SPEED_MAXNP:-100000}
cmaxnp=${SUBSFM_SPEED_COUNT_MAXNP:-10000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
. "$root/bench/baseline_lib.sh"
build_baseline "$root" "$base" "$tmp"
echo
OPENBLAS_NUM_THREADS=1 "$bin/bench_speed" time "$lib" "$baselib" "$maxnp" $quick > "$tmp/time.tsv"
OPENBLAS_NUM_THREADS=1 valgrind -q --tool=callgrind --collect-atstart=no \
  --callgrind-out-file="$tmp/cg.out" "$bin/bench_speed" count "$lib" "$baselib" "$cmaxnp" $quick > "$tmp/count.tsv"
python3 "$root/bench/speed_table.py" "$tmp/time.tsv" "$tmp"/cg.out*
