#!/bin/sh
# Driver of `make bench`: sh bench/run.sh BUILD_DIR
#
# Creates (once) the bench-only Python environment .venv-bench with the pinned packages of
# bench/requirements.txt (numpy, cffi, pytest as for the shim, plus scipy, matplotlib,
# opencv-python-headless and poselib: about 520 MB, 20 s from the PyPI cache), then runs
# every benchmark listed at the end of this file on one core (OPENBLAS_NUM_THREADS=1),
# with `nice`. Each prints Markdown to stdout; plots go to bench/out/ (not committed).
#
# Environment (all optional, passed through make):
#   SUBSFM_BENCH_ONLY=WORD   run only the benchmarks whose title contains WORD
#   SUBSFM_BENCH_QUICK=1     benchmarks honour it with few trials (for development)
#   SUBSFM_DATA=DIR          the real datasets (default: ../shared/data from the checkout)
set -eu
cd "$(dirname "$0")/.."
root=$(pwd)
build=${1:-build}
case $build in /*) ;; *) build="$root/$build" ;; esac

sh scripts/ensure-venv.sh .venv-bench bench/requirements.txt

OPENBLAS_NUM_THREADS=1
OMP_NUM_THREADS=1
SUBSFM_LIBRARY="$build/libsubsfm.so"
PYTHONPATH="$root/bindings/python:$root/bench"
SUBSFM_BENCH_OUT="$root/bench/out"
export OPENBLAS_NUM_THREADS OMP_NUM_THREADS SUBSFM_LIBRARY PYTHONPATH SUBSFM_BENCH_OUT
mkdir -p "$SUBSFM_BENCH_OUT"

PY="$root/.venv-bench/bin/python"
printf '# subsfm benchmarks\n\ncommit %s, %s, %s, OPENBLAS_NUM_THREADS=1\n' \
  "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" "$(date -u '+%Y-%m-%d %H:%M UTC')" \
  "$(sed -n 's/^model name[^:]*: *//p' /proc/cpuinfo 2>/dev/null | head -n 1)"
BIN="$build/bench"
failed=""

# bench "TITLE (what it prints)" COMMAND ARGS...
# Prints a Markdown heading, runs the command under nice, records a failure and goes on.
bench() {
  title=$1
  shift
  if [ -n "${SUBSFM_BENCH_ONLY:-}" ]; then
    case $title in *"$SUBSFM_BENCH_ONLY"*) ;; *) return 0 ;; esac
  fi
  printf '\n## %s\n\n' "$title"
  if ! nice -n 10 "$@"; then
    echo "bench FAILED: $title" >&2
    failed="$failed
  $title"
  fi
}

# ---------------------------------------------------------------------------------------
# The benchmarks. One line each: bench "TITLE: what it prints" COMMAND ARGS...
# Python: "$PY" bench/NAME.py; C: "$BIN/NAME" (bench/NAME.c is built by make bench).
# Append your lines below; keep each title unique (SUBSFM_BENCH_ONLY selects by it).
# ---------------------------------------------------------------------------------------
bench "datasets: frames, tracks and GT reprojection RMS of every real dataset" "$PY" bench/datasets.py
bench "optimal: self-check of the least-squares baselines (noise-free recovery, 1 px, real windows)" "$PY" bench/optimal.py
bench "peers: self-check of OpenCV and PoseLib pairs (noise-free ~0, 1 px, real windows)" "$PY" bench/peers.py
bench "projective: paper 001 Tables 1-2, Figs. 2-5 (bench/figures), real data, n = 5000 scale run" "$PY" bench/bench_projective.py

bench "refine: against scipy least_squares (same cost, speed ratio), robust loss, paper 000 hybrid + refine vs optimal, paper 001 sigma-hat after refinement, real windows" "$PY" bench/bench_refine.py
bench "refine C: wall time of the refinement in C and its growth with the number of points" "$BIN/bench_refine" ${SUBSFM_BENCH_QUICK:+quick}
bench "refine stop: the statistical stop against the exact minimum (attempts, distance in standard errors)" "$BIN/bench_refine_stop" ${SUBSFM_BENCH_QUICK:+10}

bench "smallbase: accuracy against noise, against the optimal algorithm, motion detection, correction on/off (paper 000)" "$PY" bench/bench_smallbase.py
bench "smallbase C: median solve time and workspace, 20 x 8 and 100 x 10" "$BIN/bench_smallbase" ${SUBSFM_BENCH_QUICK:+quick}
bench "smallbase C scale: solve time and workspace against the number of points, 20 to 10^5 x 8" "$BIN/bench_smallbase_scale" ${SUBSFM_BENCH_QUICK:+quick}
bench "throughput C: 20 x 8 windows per second on 1 and 2 threads, each with its own workspace" "$BIN/bench_throughput"

bench "planar: paper 000 Table 2 and Figs. 3-5 (bench/figures/planar_*.png), optimal and peers" sh -c '"$0" bench/bench_planar.py && "$0" bench/plot_planar.py' "$PY"
bench "planar C: median solve time of each planar method (paper Table 3 ratios) and workspace, 20 x 8" "$BIN/bench_planar" ${SUBSFM_BENCH_QUICK:+quick}
bench "realwin: the default solve on the 56 corridor and model-house windows of 3-6 frames against the re-projection optimum, with PoseLib and OpenCV" "$PY" bench/realwin.py
bench "planar corridor: the planar methods on the VGG corridor windows of 3-6 frames against the GT, with the peers" "$PY" bench/corridor_planar.py
bench "speed: issue 12 table, C time (median, one core) and instructions (callgrind) of every solver row and size beside the baseline commit, output differences to it, log-log slope against np" sh bench/bench_speed.sh "$BIN" "$build/libsubsfm.so" ${SUBSFM_BENCH_QUICK:+quick}
bench "projective speed: issue 12 projective rows, C time (median, one core) and instructions (callgrind) of the batch solver and the stream (5000 x 36, 15 x 20) beside the baseline commit" sh bench/bench_projective_speed.sh "$BIN" "$build/libsubsfm.so" ${SUBSFM_BENCH_QUICK:+quick}
bench "smallbase linear statuses: linear scenes, statuses per 1000 windows (far points, failures)" "$PY" bench/linear_statuses.py
bench "refine visible: missing observations, accuracy against the fraction missing (Table 1 scenes) and on real windows with incomplete tracks" "$PY" bench/bench_refine_visible.py
bench "refine dinosaur: the whole dinosaur sequence refined projectively with its visibility mask (RMS, iterations, time)" "$PY" bench/bench_refine_dinosaur.py

# ---------------------------------------------------------------------------------------
if [ -n "$failed" ]; then
  echo "subsfm: these benchmarks failed:$failed" >&2
  exit 1
fi
