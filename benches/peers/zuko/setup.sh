#!/usr/bin/env bash
# Idempotent setup of the zuko peer: a virtual environment in .venv/ beside
# this script (gitignored) with torch 2.1.2 and zuko 1.0.1, the versions the
# authors' code pins, made by the shared benches/peers/venv.sh. Prints the
# python to use:
#   PY=$(bash benches/peers/zuko/setup.sh)
# The CPU-only torch wheel (2.1.2+cpu) is tried first; where its index cannot
# be reached the PyPI wheel is installed (it pulls the CUDA runtime packages,
# ~2.5 GB).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
VENV=$HERE/.venv
if PY=$(PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu PIP_DEFAULT_TIMEOUT=20 PIP_RETRIES=1 \
  bash "$HERE/../venv.sh" "$VENV" "numpy==1.26.4 torch==2.1.2+cpu zuko==1.0.1" 2>/dev/null); then
  echo "$PY"
  exit 0
fi
echo "setup.sh: the CPU wheel index is unreachable; torch 2.1.2 from PyPI" >&2
exec bash "$HERE/../venv.sh" "$VENV" "numpy==1.26.4 torch==2.1.2 zuko==1.0.1"
