#!/bin/sh
# Copies the small files of run.sh's folders here (the summaries, each seed's
# manifest, training curve and label; not the weights or samples) and
# rebuilds results.md.   sh collect.sh RUNS_DIR [DEST PROBLEM]
# (atc-nyc: sh collect.sh runs/calnf-atc-nyc benchmarks/results/calnf-atc-nyc atc-nyc)
set -eu
RUNS=${1:-runs/calnf}
HERE=${2:-$(dirname "$0")}
PROBLEM=${3:-two-moons}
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
python3 "$(dirname "$0")/tables.py" "$HERE" "$PROBLEM" > "$HERE/results.md"
