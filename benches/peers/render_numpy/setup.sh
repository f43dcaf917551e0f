#!/usr/bin/env bash
# Idempotent setup of the NumPy renderer peer (and the JAX vision peer, which
# shares it): a virtual environment in benches/peers/render_numpy/.venv
# (gitignored) with pinned NumPy and CPU-only JAX; prints the python to use:
#   PY=$(bash benches/peers/render_numpy/setup.sh)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
VENV=$HERE/.venv
PINS="numpy==2.4.6 jax==0.10.2 jaxlib==0.10.2 scipy==1.17.1 ml_dtypes==0.7.0 opt_einsum==3.4.0"
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV" >&2
fi
have=$("$VENV/bin/python" - "$PINS" <<'PYEOF' 2>/dev/null || true
import sys, importlib.metadata as m
ok = True
for pin in sys.argv[1].split():
    name, ver = pin.split("==")
    try:
        ok = ok and m.version(name) == ver
    except m.PackageNotFoundError:
        ok = False
print("ok" if ok else "missing")
PYEOF
)
if [ "$have" != "ok" ]; then
  # shellcheck disable=SC2086
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check $PINS >&2
fi
echo "$VENV/bin/python"
