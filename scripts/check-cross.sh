#!/bin/sh
# Firmware check: compiles every file of src/ for a Cortex-M7 with hardware
# double precision (arm-none-eabi-gcc + newlib, the strict warning set) and
# prints the code size; compiles examples/firmware_window.c there too (its
# static workspaces sized by the header's bounds). Compile only: Debian has no LAPACK for bare metal, so
# the robot's build links its own. LAPACKE's headers come from the host
# (they are platform-independent); no CBLAS is called (src/core/kernel_*.c).
# Installs gcc-arm-none-eabi and libnewlib-arm-none-eabi (without recommends)
# with apt-get when missing and run as root.
set -u
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1 || [ ! -e /usr/include/newlib/math.h ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "check-cross: installing gcc-arm-none-eabi libnewlib-arm-none-eabi (--no-install-recommends)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      gcc-arm-none-eabi libnewlib-arm-none-eabi >/dev/null || exit 1
  else
    echo "check-cross: as root run: apt-get install -y --no-install-recommends gcc-arm-none-eabi libnewlib-arm-none-eabi" >&2
    exit 1
  fi
fi
stage=$(mktemp -d)
example=$(mktemp -d)
trap 'rm -rf "$stage" "$example"' EXIT
for h in lapacke.h lapack.h lapacke_config.h lapacke_mangling.h; do
  src=$(ls /usr/include/$h /usr/include/*/$h 2>/dev/null | head -n 1)
  [ -n "$src" ] || { echo "check-cross: FAIL: $h not found (liblapacke-dev)"; exit 1; }
  cp "$src" "$stage/$h"
done
flags="-std=c99 -Wall -Wextra -Wpedantic -Wshadow -Wvla -Werror -mcpu=cortex-m7 -mthumb \
 -mfpu=fpv5-d16 -mfloat-abi=hard -Os -ffunction-sections -fvisibility=hidden -fstack-usage -fcallgraph-info=su \
 -DSUBSFM_BUILDING_LIBRARY -Iinclude -Isrc -I$stage"
fail=0
for f in src/*/*.c; do
  o="$stage/$(echo "$f" | tr '/' '_').o"
  arm-none-eabi-gcc $flags -c "$f" -o "$o" || { echo "check-cross: FAIL: $f"; fail=1; }
done
# the header's compile-time bounds as static array sizes, as a firmware build
# uses them (examples/firmware_window.c, compiled with -Iinclude alone; its
# object stays out of the library's checks below, in a folder of its own outside
# $stage, which check-stack.py scans recursively: it prints, and its static
# workspaces are .bss by design)
arm-none-eabi-gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 \
  -mfloat-abi=hard -Os -Iinclude -c examples/firmware_window.c -o "$example/firmware_window.o" || \
  { echo "check-cross: FAIL: examples/firmware_window.c (the SUBSFM_*_WORKSPACE_MAX bounds)"; fail=1; }
[ $fail -eq 0 ] || exit 1
bad=$(arm-none-eabi-nm -u "$stage"/*.o | awk '{print $NF}' | sort -u | \
  grep -E '^(malloc|calloc|realloc|free|printf|fprintf|puts|fopen|exit|abort|__assert_func)$')
if [ -n "$bad" ]; then echo "check-cross: FAIL: objects reference $bad"; exit 1; fi
text=$(arm-none-eabi-size -t "$stage"/*.o | awk 'END {print $1}')
echo "check-cross: ok: src/ compiles for Cortex-M7 (-Os, hard double float); code size $text bytes of .text"
# the stack and statics checks of make check-stack on the Cortex-M7 objects
# (the same bounds; frames are smaller than x86-64's at -O2)
out=$(python3 scripts/check-stack.py "$stage" 16384 11264 --report "$stage/stack-usage.txt")
st=$?
printf '%s\n' "$out" | sed 's/^check-stack:/check-cross: Cortex-M7 stack:/'
sed -n '/deepest chain per entry point/,/^$/p' "$stage/stack-usage.txt" | \
  grep -E ' (subsfm_sb_solve|subsfm_proj_solve|subsfm_proj_stream_add_frame|subsfm_refine_solve|subsfm_refine_projective_solve):' | \
  awk '{print "check-cross: Cortex-M7 deepest chain of " $2 " " $1 " bytes"}'
exit $st
