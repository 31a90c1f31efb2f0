#!/bin/sh
# make check-targets: builds the library, the Check suites and the firmware
# example for 32- and 64-bit Linux targets with Debian's cross compilers and
# multiarch LAPACKE/OpenBLAS/Check, and runs them there:
#   i386   i686-linux-gnu-gcc (a real 32-bit size_t), run natively
#   armhf  arm-linux-gnueabihf-gcc, run under qemu-arm -L /
#   arm64  aarch64-linux-gnu-gcc, run under qemu-aarch64 -L /
# Every run is under `timeout`, with OPENBLAS_NUM_THREADS=1. Under qemu the
# thread test runs 40 of its 200 rounds (SUBSFM_THREAD_ROUNDS; the same code
# paths: 200 rounds took 382 s under qemu-arm); i386 runs all 200.
# Usage: sh scripts/check-targets.sh [i386] [armhf] [arm64]   (default: all three)
#
# What it installs (as root, with apt-get, only what is missing; it first adds
# the dpkg architectures i386, armhf and arm64 and runs apt-get update):
#   gcc-i686-linux-gnu gcc-arm-linux-gnueabihf gcc-aarch64-linux-gnu qemu-user
#   libc6-dev:ARCH liblapacke-dev:ARCH libopenblas-dev:ARCH check:ARCH for each ARCH
# (multiarch: Debian's cross compilers search /usr/include/TRIPLET, /usr/include
# and /usr/lib/TRIPLET, so the target's libraries and headers sit beside the
# host's; apt may upgrade a few host packages to the versions of their
# multiarch twins.)
# (i386 uses the i686 cross compiler rather than gcc -m32: Debian 12's
# gcc-multilib conflicts with every gcc-*-linux-gnu cross compiler.)
#
# The build is the ordinary Makefile with CROSS= and PKG_CONFIG= (a wrapper
# that answers from the target's multiarch .pc files only). The build log is
# checked for host (x86_64) paths.
set -u
cd "$(dirname "$0")/.."
targets=${*:-i386 armhf arm64}
out=build-targets
run_timeout=${SUBSFM_TARGET_TIMEOUT:-1200}

triplet_of() { case $1 in i386) echo i686-linux-gnu ;; armhf) echo arm-linux-gnueabihf ;;
  arm64) echo aarch64-linux-gnu ;; *) return 1 ;; esac; }
multiarch_of() { case $1 in i386) echo i386-linux-gnu ;; armhf) echo arm-linux-gnueabihf ;;
  arm64) echo aarch64-linux-gnu ;; esac; }
runner_of() { case $1 in i386) echo "" ;; armhf) echo "qemu-arm -L /" ;;
  arm64) echo "qemu-aarch64 -L /" ;; esac; }

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }

# apt-get waits for a dpkg lock another process holds (up to 10 min), and the
# whole command is retried 3 times.
apt_retry() {
  n=0
  while :; do
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 "$@" && return 0
    n=$((n + 1)); [ $n -ge 3 ] && return 1
    echo "check-targets: apt-get $1 failed, retrying in 20 s"; sleep 20
  done
}

ensure_packages() {
  need="" archs=""
  for t in $targets; do
    tr=$(triplet_of "$t") || { echo "check-targets: unknown target $t (i386, armhf, arm64)"; exit 2; }
    command -v "$tr-gcc" >/dev/null 2>&1 || need="$need gcc-$tr"
    for p in libc6-dev liblapacke-dev libopenblas-dev check; do
      installed "$p:$t" || { need="$need $p:$t"; archs="$archs $t"; }
    done
    case $t in armhf) command -v qemu-arm >/dev/null 2>&1 || need="$need qemu-user" ;;
      arm64) command -v qemu-aarch64 >/dev/null 2>&1 || need="$need qemu-user" ;; esac
  done
  need=$(printf '%s\n' $need | sort -u | tr '\n' ' ')
  [ -z "$(echo $need)" ] && return 0
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "check-targets: missing packages:$need" >&2
    echo "check-targets: as root: dpkg --add-architecture ARCH; apt-get update; apt-get install -y --no-install-recommends$need" >&2
    exit 1
  fi
  for a in $(printf '%s\n' $archs | sort -u); do
    dpkg --print-foreign-architectures | grep -qx "$a" || { echo "check-targets: dpkg --add-architecture $a"; dpkg --add-architecture "$a"; }
  done
  echo "check-targets: installing (apt-get, --no-install-recommends):$need"
  apt_retry update -qq || exit 1
  apt_retry install -y -qq --no-install-recommends $need >/dev/null || exit 1
}

# A pkg-config that sees only the target's multiarch .pc files.
write_pkg_config() {
  t=$1 tr=$(triplet_of "$1") ma=$(multiarch_of "$1")
  mkdir -p "$out/$t"
  cat > "$out/$t/pkg-config" <<EOF
#!/bin/sh
PKG_CONFIG_LIBDIR=/usr/lib/$ma/pkgconfig PKG_CONFIG_PATH= exec pkg-config "\$@"
EOF
  chmod +x "$out/$t/pkg-config"
}

# check_target T: build, then run every suite and the firmware example.
check_target() {
  t=$1 tr=$(triplet_of "$1") ma=$(multiarch_of "$1") run=$(runner_of "$1")
  write_pkg_config "$t"
  start=$(date +%s)
  log="$out/$t/build.log"
  # the Makefile does not track flags: a build with other flags starts afresh
  flags="$tr -O2 -g"
  [ "$(cat "$out/$t/flags" 2>/dev/null)" = "$flags" ] || rm -rf "$out/$t/build"
  echo "$flags" > "$out/$t/flags"
  make --no-print-directory BUILD="$out/$t/build" CROSS="$tr-" PKG_CONFIG="$CURDIR/$out/$t/pkg-config" \
    CFLAGS="-O2 -g" \
    LDFLAGS="-Wl,-rpath-link,/usr/lib/$ma:/usr/lib/$ma/openblas-pthread" \
    target-bins > "$log" 2>&1 || { tail -30 "$log"; echo "check-targets: FAIL: $t build (log $log)"; return 1; }
  if grep -q 'x86_64-linux-gnu' "$log"; then
    grep 'x86_64-linux-gnu' "$log" | head -3
    echo "check-targets: FAIL: $t build names a host (x86_64) path"; return 1
  fi
  built=$(date +%s)
  bits=$(file -L "$out/$t/build/tests/test_core" | cut -d, -f1,2 | sed 's/^[^:]*: *//')
  echo "check-targets: $t: built with $tr-gcc in $((built - start)) s ($bits)"
  suites=0 cases=0 fail=0 rounds=200 nknown=0 multiplier=1
  # under qemu (5-20x slower, more on a loaded machine) a case's own 120 s
  # tcase timeout is scaled by Check's multiplier; the binary stays bounded by
  # the outer timeout
  [ -n "$run" ] && rounds=40 multiplier=8
  for bin in "$out/$t/build/tests"/test_*; do
    name=$(basename "$bin")
    s0=$(date +%s)
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 CK_DEFAULT_TIMEOUT=$run_timeout \
      CK_TIMEOUT_MULTIPLIER=$multiplier \
      SUBSFM_THREAD_ROUNDS=$rounds \
      timeout "$run_timeout" $run "$bin" > "$out/$t/$name.log" 2>&1
    rc=$?
    line=$(grep -E '^[0-9]+%: Checks: ' "$out/$t/$name.log" | tail -1)
    n=$(echo "$line" | sed -n 's/.*Checks: \([0-9]*\).*/\1/p')
    suites=$((suites + 1)); cases=$((cases + ${n:-0}))
    failed=$(sed -n 's/^[^:]*:[0-9]*:[EF]:[^:]*:\([^:]*\):.*/\1/p' "$out/$t/$name.log" | sort -u)
    known=$(awk -v t="$t" -v s="$name" '$1 == t && $2 == s {print $3}' scripts/check-targets-known.txt | sort -u)
    unknown=""
    for f in $failed; do printf '%s\n' "$known" | grep -qxF "$f" || unknown="$unknown $f"; done
    for k in $known; do
      if printf '%s\n' "$failed" | grep -qxF "$k"; then
        echo "check-targets: KNOWN: $t $name $k: $(awk -v t="$t" -v s="$name" -v c="$k" \
          '$1 == t && $2 == s && $3 == c {$1 = $2 = $3 = ""; sub(/^ +/, ""); print}' scripts/check-targets-known.txt)"
        nknown=$((nknown + 1))
      else
        echo "check-targets: $t $name $k passes now: remove it from scripts/check-targets-known.txt"
      fi
    done
    if [ $rc -ne 0 ] && { [ -n "$unknown" ] || [ -z "$failed" ]; }; then
      fail=1; grep -E ':[EF]:' "$out/$t/$name.log" | head -10
      echo "check-targets: FAIL: $t $name (exit $rc${line:+, $line})"
    else
      echo "check-targets: $t $name: $line ($(( $(date +%s) - s0 )) s)"
    fi
    grep -E ':S?skip|SKIP' "$out/$t/$name.log" | head -5
  done
  for bin in "$out/$t/build/examples"/firmware*; do
    [ -x "$bin" ] || continue
    OPENBLAS_NUM_THREADS=1 timeout "$run_timeout" $run "$bin" > "$out/$t/$(basename "$bin").log" 2>&1 \
      && echo "check-targets: $t $(basename "$bin"): ok" \
      || { fail=1; tail -5 "$out/$t/$(basename "$bin").log"; echo "check-targets: FAIL: $t $(basename "$bin")"; }
  done
  total=$(( $(date +%s) - start ))
  if [ $fail -eq 0 ]; then
    note=""
    [ $nknown -gt 0 ] && note=" and $nknown listed in scripts/check-targets-known.txt fail"
    echo "check-targets: ok: $t: $suites suites, $cases cases: $((cases - nknown)) pass$note ($total s: build $((built - start)) s, run $((total - built + start)) s)"
  fi
  return $fail
}

CURDIR=$(pwd)
ensure_packages
status=0
for t in $targets; do
  check_target "$t" || status=1
done
exit $status
