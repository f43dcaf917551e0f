#!/usr/bin/env bash
# Creates (once) a virtual environment here (.venv, not committed) with NumPy
# for the formation peer, writes the fixtures the Rust test reads
# (tests/fixtures/formation/), and prints the failure rate at the
# straight-line design:
#   benches/peers/formation_numpy/setup.sh [SAMPLES]
# Idempotent; CI does not run it (tests/parity_formation.rs reads the fixtures).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
VENV="$HERE/.venv"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import numpy' 2>/dev/null; then
  "$VENV/bin/pip" install --quiet "numpy>=1.24"
fi
"$VENV/bin/python" "$HERE/formation.py" fixture --out "$HERE/../../../tests/fixtures/formation"
"$VENV/bin/python" "$HERE/formation.py" rate --samples "${1:-10000}"
