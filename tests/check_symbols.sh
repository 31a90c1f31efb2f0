#!/bin/sh
# DESIGN.md contracts visible in the binaries:
#  1. the static library references no allocator, stdio, exit or abort symbol;
#  2. every symbol the shared library exports starts with subsfm_;
#  3. the functions it needs from outside (nm -u, less what it defines) are
#     exactly the list in docs/port.md: a new LAPACKE/CBLAS/libm/libc call
#     fails here until the port guide names it (and a name no longer used too).
set -u
static=$1
shared=$2
portdoc=${3:-docs/port.md}
fail=0
bad=$(nm -u "$static" | awk '{print $NF}' | sed 's/@.*//' | sort -u | \
  grep -E '^(malloc|calloc|realloc|free|aligned_alloc|posix_memalign|memalign|valloc|printf|fprintf|vfprintf|sprintf|snprintf|puts|fputs|putchar|fputc|fwrite|fopen|fclose|perror|exit|_exit|abort|__assert_fail|__printf_chk|__fprintf_chk|__sprintf_chk|__snprintf_chk|stdout|stderr)$')
if [ -n "$bad" ]; then
  echo "check-symbols: FAIL: $static references forbidden symbols:"; echo "$bad"; fail=1
else
  echo "check-symbols: ok: $static references no allocator, stdio, exit or abort"
fi
exported=$(nm -D --defined-only "$shared" | awk '$2 ~ /^[TDBRVW]$/ {print $3}' | sed 's/@.*//' | sort -u)
strays=$(printf '%s\n' "$exported" | grep -v '^subsfm_' | grep -v '^SUBSFM_' | grep -v '^$')
count=$(printf '%s\n' "$exported" | grep -c '^subsfm_')
if [ -n "$strays" ]; then
  echo "check-symbols: FAIL: $shared exports symbols without the subsfm_ prefix:"; echo "$strays"; fail=1
elif [ "$count" -eq 0 ]; then
  echo "check-symbols: FAIL: $shared exports no subsfm_ symbol"; fail=1
else
  echo "check-symbols: ok: $shared exports $count symbols, all subsfm_*"
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
nm --defined-only "$static" | awk 'NF == 3 {print $3}' | sort -u > "$tmp/defined"
nm -u "$static" | awk 'NF && $NF !~ /:$/ {print $NF}' | sed 's/@.*//' | sort -u | \
  comm -23 - "$tmp/defined" > "$tmp/needed"
sed -n '/<!-- external symbols: begin -->/,/<!-- external symbols: end -->/p' "$portdoc" | \
  grep -v -e '<!--' -e '^```' | tr -s ' \t,' '\n' | grep -E '^[A-Za-z_][A-Za-z0-9_]*$' | \
  sort -u > "$tmp/listed"
new=$(comm -23 "$tmp/needed" "$tmp/listed")
gone=$(comm -13 "$tmp/needed" "$tmp/listed")
if [ ! -s "$tmp/listed" ]; then
  echo "check-symbols: FAIL: no external symbol list in $portdoc"; fail=1
elif [ -n "$new$gone" ]; then
  [ -n "$new" ] && { echo "check-symbols: FAIL: $static calls functions $portdoc does not list:"; echo "$new"; }
  [ -n "$gone" ] && { echo "check-symbols: FAIL: $portdoc lists functions $static no longer calls:"; echo "$gone"; }
  fail=1
else
  echo "check-symbols: ok: $static calls the $(wc -l < "$tmp/needed") external functions $portdoc lists"
fi
soname=$(readelf -d "$shared" | sed -n 's/.*SONAME.*\[\(.*\)\].*/\1/p')
case "$soname" in
  libsubsfm.so.[0-9]*) echo "check-symbols: ok: soname $soname" ;;
  *) echo "check-symbols: FAIL: soname is '$soname'"; fail=1 ;;
esac
exit $fail
