#!/bin/sh
# The determinism check of make test: tests/determinism/solve_digest runs a
# fixed set of solves (every solver kind, sizes that reach every BLAS/LAPACK
# path) under OPENBLAS_NUM_THREADS=1 and =2 (and OMP_NUM_THREADS, for an
# OpenMP build) and the output bits must agree. Usage: run.sh BINARY OUTDIR.
set -u
bin=$1 out=$2
mkdir -p "$out"
for t in 1 2; do
  OPENBLAS_NUM_THREADS=$t OMP_NUM_THREADS=$t "$bin" write "$out/threads$t.bin" ||
    { echo "check-determinism: FAIL: the solves did not run ($t threads)"; exit 1; }
done
if "$bin" compare "$out/threads1.bin" "$out/threads2.bin" > "$out/compare.txt"; then
  echo "check-determinism: ok: $(wc -l < "$out/compare.txt") outputs bit-identical under 1 and 2 BLAS threads"
else
  echo "check-determinism: FAIL: outputs differ between 1 and 2 BLAS threads:"
  grep -v 'identical bits' "$out/compare.txt"
  exit 1
fi
