#!/bin/sh
# make install into a staging folder, then build and run a ten-line program
# against it with pkg-config, and check that make uninstall removes it all.
set -eu
MAKE_CMD=$1
CC_CMD=$2
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
$MAKE_CMD --no-print-directory -s install DESTDIR="$stage" PREFIX=/usr >/dev/null
cat > "$stage/hello.c" <<'C'
#include <stdio.h>
#include <string.h>
#include <subsfm.h>
int main(void)
{
    if (subsfm_version_number() != SUBSFM_VERSION_NUMBER) return 1;
    if (strcmp(subsfm_status_string(SUBSFM_OK), "ok") != 0) return 2;
    printf("subsfm %s installed and linked\n", subsfm_version_string());
    return 0;
}
C
export PKG_CONFIG_SYSROOT_DIR="$stage" PKG_CONFIG_PATH="$stage/usr/lib/pkgconfig"
flags=$(pkg-config --cflags --libs subsfm)
$CC_CMD -std=c99 "$stage/hello.c" -o "$stage/hello" $flags
LD_LIBRARY_PATH="$stage/usr/lib" "$stage/hello"
# the static library links too, with the dependencies `pkg-config --static`
# names (subsfm.pc lists LAPACKE and BLAS's own link flags: no Fortran runtime)
sflags="$(pkg-config --cflags subsfm) $stage/usr/lib/libsubsfm.a $(pkg-config --static --libs subsfm)"
$CC_CMD -std=c99 "$stage/hello.c" -o "$stage/hello-static" $sflags
"$stage/hello-static" >/dev/null
$MAKE_CMD --no-print-directory -s uninstall DESTDIR="$stage" PREFIX=/usr >/dev/null
left=$(find "$stage/usr" -type f -o -type l)
if [ -n "$left" ]; then echo "check-install: FAIL: uninstall left: $left"; exit 1; fi
echo "check-install: ok: install, pkg-config build (shared and static), uninstall"
