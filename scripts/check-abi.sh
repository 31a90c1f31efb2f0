#!/bin/sh
# ABI guard: compares the shared library just built (with -g) against the ABI
# baseline committed in abi/, and fails on any change that breaks callers built
# against the baseline (a removed function, a changed struct layout or
# signature). Additions are allowed. After a deliberate break, bump
# SUBSFM_VERSION_MAJOR and regenerate with: sh scripts/check-abi.sh --update LIB
# Installs abigail-tools with apt-get when missing and run as root.
set -u
update=0
if [ "${1:-}" = "--update" ]; then update=1; shift; fi
lib=$1
major=$(sed -n 's/^#define SUBSFM_VERSION_MAJOR *\([0-9]*\).*/\1/p' include/subsfm.h)
baseline="abi/libsubsfm.so.$major.abi"
if ! command -v abidiff >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "check-abi: installing abigail-tools (abidw, abidiff) with apt-get"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq abigail-tools >/dev/null || \
      { DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq abigail-tools >/dev/null; } || exit 1
  else
    echo "check-abi: abigail-tools missing; as root run: apt-get install -y abigail-tools" >&2
    exit 1
  fi
fi
current=$(mktemp)
trap 'rm -f "$current"' EXIT
abidw --no-corpus-path --headers-dir include "$lib" > "$current" || exit 1
if [ $update -eq 1 ]; then
  mkdir -p abi && cp "$current" "$baseline" && echo "check-abi: wrote $baseline"
  exit 0
fi
if [ ! -f "$baseline" ]; then
  echo "check-abi: FAIL: no baseline $baseline (create it with: sh scripts/check-abi.sh --update $lib)"
  exit 1
fi
abidiff --no-added-syms --suppressions abi/suppressions.ini "$baseline" "$current" > "$current.report" 2>&1
rc=$?
# abidiff's exit code is a bit mask: 1 error, 2 usage, 4 ABI change, 8 incompatible change.
if [ $((rc & 3)) -ne 0 ]; then
  echo "check-abi: FAIL: abidiff could not compare (exit $rc)"; cat "$current.report"; rm -f "$current.report"; exit 1
fi
if [ $((rc & 12)) -ne 0 ]; then
  echo "check-abi: FAIL: the ABI changed against $baseline:"; cat "$current.report"; rm -f "$current.report"; exit 1
fi
rm -f "$current.report"
echo "check-abi: ok: the ABI is compatible with $baseline"
