#!/usr/bin/env bash
# Creates (once) a virtual environment here (.venv, not committed) with NumPy
# for the smooth-STL peer, then writes the fixtures the Rust test reads:
#   benches/peers/stl_numpy/setup.sh
# Idempotent; CI does not run it (it reads tests/fixtures/stl/smooth.json).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
VENV="$HERE/.venv"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import numpy' 2>/dev/null; then
  "$VENV/bin/pip" install --quiet "numpy>=1.24"
fi
"$VENV/bin/python" "$HERE/smooth_stl.py" --out "$HERE/../../../tests/fixtures/stl/smooth.json"
