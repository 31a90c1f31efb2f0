#!/bin/sh
# Instructions of one call of each own kernel against the LAPACK / CBLAS
# routine it replaces (callgrind Ir, REPS 3 minus REPS 1, over 2), one BLAS
# thread. Usage: sh bench/kernels.sh BUILD_DIR   (after make lib and
# $(BUILD)/bench/bench_kernels). The table of docs/determinism.md.
set -u
bin=${1:-build}/bench/bench_kernels
ir() {
  OPENBLAS_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" "$3" 2>&1 |
    sed -n 's/.*Collected : *\([0-9]*\).*/\1/p'
}
printf '| %-22s | %14s | %14s | %6s |\n' case own LAPACK ratio
printf '|%s|%s|%s|%s|\n' ------------------------ ---------------- ---------------- --------
"$bin" list | while IFS= read -r c; do
  o1=$(ir "$c" own 1); o11=$(ir "$c" own 3); l1=$(ir "$c" lapack 1); l11=$(ir "$c" lapack 3)
  o=$(( (o11 - o1) / 2 )); l=$(( (l11 - l1) / 2 ))
  printf '| %-22s | %14d | %14d | %6s |\n' "$c" "$o" "$l" "$(awk "BEGIN{printf \"%.2f\", $o/$l}")"
done
