#!/usr/bin/env bash
# Idempotent setup of the zuko peer: a virtual environment in .venv/ beside
# this script (gitignored) with torch 2.1.2 and zuko 1.0.1, the versions the
# authors' code pins. Prints the python to use:
#   PY=$(bash benches/peers/zuko/setup.sh)
# The CPU-only torch wheel is tried first; where its index cannot be reached
# the PyPI wheel is installed (it pulls the CUDA runtime packages, ~2.5 GB).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
VENV=$HERE/.venv
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV" >&2
fi
have=$("$VENV/bin/python" - <<'PYEOF' 2>/dev/null || true
import importlib.metadata as m
try:
    ok = m.version("torch").split("+")[0] == "2.1.2" and m.version("zuko") == "1.0.1"
    import torch, zuko  # noqa: F401  (the wheel must also import)
except Exception:
    ok = False
print("ok" if ok else "missing")
PYEOF
)
if [ "$have" != "ok" ]; then
  PIP=("$VENV/bin/python" -m pip install --quiet --disable-pip-version-check)
  "${PIP[@]}" "numpy==1.26.4" >&2
  if ! timeout 120 "${PIP[@]}" "torch==2.1.2" --index-url https://download.pytorch.org/whl/cpu >&2; then
    echo "setup.sh: CPU wheel index unreachable; installing torch 2.1.2 from PyPI" >&2
    "${PIP[@]}" "torch==2.1.2" >&2
  fi
  "${PIP[@]}" "zuko==1.0.1" >&2
fi
echo "$VENV/bin/python"
