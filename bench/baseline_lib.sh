# baseline_lib.sh - sourced by the speed scripts (bench_speed.sh,
# bench_projective_speed.sh): build_baseline ROOT COMMIT TMP builds COMMIT's
# shared library in TMP (git archive, its own Makefile), sets $baselib to it
# and prints the "baseline: ..., new: ..." line of the tables.
build_baseline() {
  mkdir -p "$3/src"
  git -C "$1" archive "$2" | tar -x -C "$3/src"
  make -C "$3/src" --no-print-directory -s BUILD="$3/build" lib >/dev/null
  baselib="$3/build/libsubsfm.so"
  echo "baseline: $2 ($(git -C "$1" log -1 --format='%h %cd' --date=short "$2")), new: $(git -C "$1" rev-parse --short HEAD)$(git -C "$1" diff --quiet HEAD -- src include || echo ' + local changes')"
}
