#!/usr/bin/env bash
# Idempotent setup of the NumPy renderer peer (and the JAX vision peer, which
# shares it): a virtual environment in benches/peers/render_numpy/.venv
# (gitignored) with pinned NumPy and CPU-only JAX; prints the python to use:
#   PY=$(bash benches/peers/render_numpy/setup.sh)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
exec bash "$HERE/../venv.sh" "$HERE/.venv" \
  "numpy==2.4.6 jax==0.10.2 jaxlib==0.10.2 scipy==1.17.1 ml_dtypes==0.7.0 opt_einsum==3.4.0"
