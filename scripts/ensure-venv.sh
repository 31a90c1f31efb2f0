#!/bin/sh
# Creates (once) a project-local Python virtual environment with the pinned
# packages the Python tests need. Usage: ensure-venv.sh VENV REQUIREMENTS
set -eu
venv=$1
req=$2
stamp="$venv/.subsfm-requirements"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then
  exit 0
fi
echo "subsfm: creating Python environment $venv with: $(grep -v '^#' "$req" | tr '\n' ' ')"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$req"
cp "$req" "$stamp"
echo "subsfm: Python environment ready"
