#!/usr/bin/env bash
# Idempotent setup of the NumPy spline peer: a virtual environment in .venv/
# beside this script (gitignored) with pinned NumPy. Prints the python:
#   PY=$(bash benches/peers/spline_numpy/setup.sh)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
VENV=$HERE/.venv
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV" >&2
fi
if ! "$VENV/bin/python" -c 'import numpy, sys; sys.exit(numpy.__version__ != "1.26.4")' 2>/dev/null; then
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "numpy==1.26.4" >&2
fi
echo "$VENV/bin/python"
