#!/usr/bin/env bash
# Idempotent setup of the PYPOWER peer: a virtual environment in the user cache
# with pinned PYPOWER, NumPy and SciPy; prints the python to use:
#   PY=$(bash benches/peers/pypower/setup.sh)
set -euo pipefail
VENV=${XDG_CACHE_HOME:-$HOME/.cache}/failmode-peers-pypower
PINS="PYPOWER==5.1.16 numpy==1.26.4 scipy==1.11.4"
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
