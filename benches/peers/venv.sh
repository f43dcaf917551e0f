#!/usr/bin/env bash
# Shared by the peers' setup scripts: makes (once) a virtual environment at
# VENV with exactly the pinned packages, and prints its python.
#   bash benches/peers/venv.sh VENV "name==version name==version ..."
# Idempotent: an environment that already has every pin is left alone.
set -euo pipefail
VENV=$1
PINS=$2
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
