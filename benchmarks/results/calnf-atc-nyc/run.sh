#!/bin/sh
# Table 6.1's atc-nyc column and Table 6.2's ablations on atc-nyc (thesis
# chapter 6), training seeds 0-3, as committed here, and the storm posterior
# with cancellations. Each sweep is resumable: re-running skips the seeds
# already finished in its folder.
#   sh benchmarks/results/calnf-atc-nyc/run.sh [FAILMODE] [OUT]
set -eu
F=${1:-target/release/failmode}
OUT=${2:-runs/calnf-atc-nyc}
run() { name=$1; shift; nice -n 15 "$F" diagnose atc-nyc --seeds 4 --out "$OUT/$name" "$@"; }
run calnf
for b in 0.01 0.1 1; do run "beta-nsf-$b" --method beta-nsf --beta "$b"; done
run no-calibration --method no-calibration
run no-nominal --method no-nominal
run no-subsample --method no-subsample
run calnf-cancellations --cancellations
# The continuous flow, hidden (64, 64) on atc-nyc.
for l in 0.01 0.1 1; do run "w2-$l" --method w2 --lambda "$l"; done
