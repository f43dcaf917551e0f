#!/usr/bin/env bash
# Idempotent setup of the NumPy spline peer: a virtual environment in .venv/
# beside this script (gitignored) with pinned NumPy. Prints the python:
#   PY=$(bash benches/peers/spline_numpy/setup.sh)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
exec bash "$HERE/../venv.sh" "$HERE/.venv" "numpy==1.26.4"
