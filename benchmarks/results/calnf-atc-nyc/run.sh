#!/bin/sh
# Table 6.1's atc-nyc column and Table 6.2's ablations on atc-nyc (thesis
# chapter 6), training seeds 0-3, and the storm posterior with
# cancellations. Each sweep is resumable: re-running skips the seeds already
# finished in its folder, so an interrupted run continues where it stopped.
#   sh benchmarks/results/calnf-atc-nyc/run.sh [FAILMODE] [OUT]
# SEEDS (default 4) and EXTRA (flags added to every run, e.g. "--steps 2")
# make a small trial: SEEDS=1 EXTRA="--steps 2" sh .../run.sh F /tmp/trial
set -eu
F=${1:-target/debug/failmode}
OUT=${2:-runs/calnf-atc-nyc}
SEEDS=${SEEDS:-4}
EXTRA=${EXTRA:-}
run() {
  name=$1
  shift
  # shellcheck disable=SC2086
  nice -n 15 "$F" diagnose atc-nyc --seeds "$SEEDS" --out "$OUT/$name" "$@" $EXTRA
}
run calnf
for b in 0.01 0.1 1; do run "beta-nsf-$b" --method beta-nsf --beta "$b"; done
run no-calibration --method no-calibration
run no-nominal --method no-nominal
run no-subsample --method no-subsample
run calnf-cancellations --cancellations
# The slowest: the continuous flow, 32 RK4 steps, hidden (64, 64) on atc-nyc.
for l in 0.01 0.1 1; do run "w2-$l" --method w2 --lambda "$l"; done
