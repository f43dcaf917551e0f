#!/usr/bin/env bash
# Idempotent setup of the SciPy peer: a virtual environment in the user cache
# with pinned NumPy and SciPy; prints the python to use:
#   PY=$(bash benches/peers/scipy/setup.sh)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
exec bash "$HERE/../venv.sh" "${XDG_CACHE_HOME:-$HOME/.cache}/failmode-peers-scipy" \
  "numpy==1.26.4 scipy==1.11.4"
