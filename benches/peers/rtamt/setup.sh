#!/usr/bin/env bash
# Creates (once) a virtual environment with RTAMT pinned, for the STL
# cross-check and benchmark. Idempotent; prints the python to use.
set -euo pipefail
VENV="${XDG_CACHE_HOME:-$HOME/.cache}/failmode-peers-rtamt"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import rtamt, antlr4' 2>/dev/null \
   || [ "$("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("rtamt"))')" != "0.4.10" ]; then
  "$VENV/bin/pip" install --quiet "rtamt==0.4.10" "antlr4-python3-runtime==4.7"
fi
echo "$VENV/bin/python"
