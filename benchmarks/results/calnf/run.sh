#!/bin/sh
# Table 6.1's two-moons column and Table 6.2's ablations (thesis chapter 6),
# training seeds 0-3, as committed here. Each sweep is resumable: re-running
# skips the seeds already finished in its folder.
#   sh benchmarks/results/calnf/run.sh [FAILMODE] [OUT]
set -eu
F=${1:-target/release/failmode}
OUT=${2:-runs/calnf}
run() { name=$1; shift; nice -n 15 "$F" diagnose two-moons --seeds 4 --out "$OUT/$name" "$@"; }
run calnf
for b in 0.01 0.1 1; do run "beta-nsf-$b" --method beta-nsf --beta "$b"; done
run no-calibration --method no-calibration
run no-nominal --method no-nominal
run no-subsample --method no-subsample
run cumulative-no-calibration --method no-calibration --ablations cumulative
run cumulative-no-nominal --method no-nominal --ablations cumulative
run cumulative-no-subsample --method no-subsample --ablations cumulative
# The slowest: the continuous flow, 32 RK4 steps, hidden (128, 128).
for l in 0.01 0.1 1; do run "w2-$l" --method w2 --lambda "$l"; done
