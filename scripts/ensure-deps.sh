#!/bin/sh
# Makes sure the system packages subsfm builds and tests with are present.
# Debian 12: liblapacke-dev libopenblas-dev check pkg-config, and python3 with venv.
# As root it installs what is missing with apt-get; otherwise it prints the command.
set -u
missing=""
command -v pkg-config >/dev/null 2>&1 || missing="$missing pkg-config"
if command -v pkg-config >/dev/null 2>&1; then
  pkg-config --exists lapacke 2>/dev/null || missing="$missing liblapacke-dev"
  pkg-config --exists blas 2>/dev/null || missing="$missing libopenblas-dev"
  pkg-config --exists check 2>/dev/null || missing="$missing check"
  [ -e /usr/include/x86_64-linux-gnu/cblas.h ] || [ -e /usr/include/cblas.h ] || \
    ls /usr/include/*/cblas.h >/dev/null 2>&1 || missing="$missing libopenblas-dev"
else
  missing="$missing liblapacke-dev libopenblas-dev check"
fi
command -v cc >/dev/null 2>&1 || missing="$missing gcc"
command -v make >/dev/null 2>&1 || missing="$missing make"
if ! command -v python3 >/dev/null 2>&1; then
  missing="$missing python3 python3-venv"
elif ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  missing="$missing python3-venv"
fi
# de-duplicate
missing=$(printf '%s\n' $missing | sort -u | tr '\n' ' ')
missing=$(echo $missing)
[ -z "$missing" ] && exit 0

cmd="apt-get install -y --no-install-recommends $missing"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "subsfm: installing missing Debian packages: $missing"
  echo "subsfm: running: apt-get update && $cmd"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq || exit 1
  DEBIAN_FRONTEND=noninteractive $cmd || exit 1
  echo "subsfm: system packages installed"
else
  echo "subsfm: missing Debian packages: $missing" >&2
  echo "subsfm: as root, run: apt-get update && $cmd" >&2
  exit 1
fi
