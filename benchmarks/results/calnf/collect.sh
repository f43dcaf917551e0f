#!/bin/sh
# Copies the small files of run.sh's folders here (the summaries, each seed's
# manifest, training curve and label; not the weights or samples) and
# rebuilds results.md.   sh collect.sh RUNS_DIR
set -eu
RUNS=${1:-runs/calnf}
HERE=$(dirname "$0")
for d in "$RUNS"/*/; do
  n=$(basename "$d")
  [ -f "$d/seed-0/manifest.json" ] || continue
  mkdir -p "$HERE/$n"
  for f in summary.csv summary.json; do [ -f "$d/$f" ] && cp "$d/$f" "$HERE/$n/"; done
  for s in "$d"/seed-*/; do
    [ -f "$s/manifest.json" ] || continue
    t="$HERE/$n/$(basename "$s")"; mkdir -p "$t"
    cp "$s/manifest.json" "$s/curve.csv" "$s/label.csv" "$t/"
  done
done
python3 "$HERE/tables.py" "$RUNS" > "$HERE/results.md"
