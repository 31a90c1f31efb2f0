#!/bin/sh
# Builds the library and the harness tests/fuzz/*.c with clang's libFuzzer,
# AddressSanitizer and UBSan, and fuzzes every public function for SECONDS seconds
# from a fixed seed; then a second build with -DSUBSFM_FAULT_INJECTION, where
# the input also picks a numerical kernel call that fails (as LAPACK can), for
# SECONDS / 2 seconds. Any crash, hang (120 s per input: the harness solves each
# input twice, and ASan + UBSan at -O1 run the small-baseline robust stage about
# 20x slower than the release build: the slowest input known, 10 frames x 10
# tracks with 2 gross entries (base64 5BF+JA==), makes 175 consensus solves,
# 1.07 s in the release build, 40 s here; 30 s failed it), sanitizer report or
# broken contract (see the harness) fails; the executions per entry point are
# printed. Installs clang with apt-get when missing and run as root.
set -u
seconds=${1:-60}
if ! command -v clang >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "check-fuzz: installing clang (libFuzzer) with apt-get"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq clang >/dev/null || exit 1
  else
    echo "check-fuzz: as root run: apt-get install -y clang" >&2
    exit 1
  fi
fi
san="-fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all"
flags="-std=c99 -O1 -g -Iinclude -Isrc $(pkg-config --cflags lapacke blas)"
libs="$(pkg-config --libs lapacke blas) -lm"

# fuzz OUT SECONDS WHAT [EXTRA_CFLAGS]: build into OUT, fuzz for SECONDS.
fuzz() {
  out=$1 secs=$2 what=$3 extra=${4:-}
  mkdir -p "$out/corpus"
  rm -f "$out"/*.o
  ( cd "$out" && clang $(echo "$flags" | sed "s|-I|-I$OLDPWD/|g") $extra \
      -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all \
      -DSUBSFM_BUILDING_LIBRARY -c "$OLDPWD"/src/*/*.c ) || { echo "check-fuzz: FAIL: library build ($what)"; exit 1; }
  clang $flags $extra $san tests/fuzz/*.c "$out"/*.o -o "$out/fuzz_entry_points" $libs || \
    { echo "check-fuzz: FAIL: harness build ($what)"; exit 1; }
  echo "check-fuzz: fuzzing the public solvers for $secs s ($what, seed 1)"
  OPENBLAS_NUM_THREADS=1 "$out/fuzz_entry_points" -seed=1 -max_total_time="$secs" -timeout=120 \
    -rss_limit_mb=4096 -max_len=256 -len_control=0 -print_final_stats=1 "$out/corpus" > "$out/fuzz.log" 2>&1
  rc=$?
  grep -E 'stat::number_of_executed_units|stat::peak_rss_mb' "$out/fuzz.log"
  echo "check-fuzz: executions per entry point ($what):"
  sed -n 's/^fuzz-executions /  /p' "$out/fuzz.log"
  grep '^fuzz-known-violations' "$out/fuzz.log" | sed 's/^/  /' || true
  if [ $rc -ne 0 ]; then
    echo "check-fuzz: FAIL ($what, exit $rc):"; grep -v '^#' "$out/fuzz.log" | tail -40; exit 1
  fi
}

fuzz build-fuzz "$seconds" "inputs"
fuzz build-fuzz-faults $(( (seconds + 1) / 2 )) "inputs and failing kernels" -DSUBSFM_FAULT_INJECTION
echo "check-fuzz: ok: no crash, hang, sanitizer report or contract violation"
