#!/bin/sh
# The Python package as a user installs it: `make install` into a scratch
# prefix, a fresh virtual environment OUTSIDE the checkout, `pip install
# ./bindings/python`, then (from a directory outside the checkout, without
# PYTHONPATH, SUBSFM_LIBRARY or LD_LIBRARY_PATH) an import, a solve, and the
# command-line tool on the real-data fixture, whose written poses are checked
# against the provided cameras (scripts/check_fixture_poses.py).
# Usage: sh scripts/check-python-install.sh   (from the repository root; needs
# the network for pip unless its cache holds cffi, numpy and setuptools)
set -eu
root=$(pwd)
scratch=$(mktemp -d /tmp/subsfm-pip.XXXXXX)
trap 'rm -rf "$scratch"' EXIT
make --no-print-directory -s install PREFIX="$scratch/prefix" >/dev/null
python3 -m venv "$scratch/venv"
PKG_CONFIG_PATH="$scratch/prefix/lib/pkgconfig" \
  "$scratch/venv/bin/python" -m pip install --disable-pip-version-check -q "$root/bindings/python"
cd "$scratch"
unset PYTHONPATH SUBSFM_LIBRARY LD_LIBRARY_PATH 2>/dev/null || true
"$scratch/venv/bin/python" - "$scratch/prefix" <<'PY'
import sys
import subsfm
assert subsfm._lib.LIBRARY.startswith(sys.argv[1]), subsfm._lib.LIBRARY
s = subsfm.scene_small_baseline(seed=1)
r = subsfm.small_baseline(s.x)
err = subsfm.rotation_error_mean(s.R, r.R)
assert r.status == 0 and err < 1e-6, (r.status, err)
print("check-python-install: subsfm %s from %s, library %s; noise-free solve: rotation "
      "error %.1e deg" % (subsfm.__version__, subsfm.__file__, subsfm._lib.LIBRARY, err))
PY
# a Python solve and the command-line tool on the fixture (corridor frames 0-4),
# the written poses checked against the provided cameras
fix="$root/tests/fixtures/corridor"
"$scratch/venv/bin/subsfm" solve "$fix/tracks.txt" --cameras "$fix/cameras" --frames 0-4 \
  --out "$scratch/out" > "$scratch/summary.txt"
cat "$scratch/summary.txt"
"$scratch/venv/bin/python" "$root/scripts/check_fixture_poses.py" "$fix" "$scratch/out/poses-0-4.json"
echo "check-python-install: ok"
