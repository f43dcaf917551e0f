#!/usr/bin/env bash
# Runs the commands whose result files must not change with BIN, into OUT.
# usage: same-results.sh BIN OUT; then compare_folders.py OUT_BEFORE OUT_AFTER
set -u
BIN=$1; OUT=$2; mkdir -p $OUT; cd $OUT
T="--threads 2 --backend cpu"
$BIN run search-3v5 --seed 0 $T --out run-search --overwrite > run-search.txt 2>&1; echo "run-search rc=$?"
$BIN run power-14 --seed 0 $T --out run-power --overwrite > run-power.txt 2>&1; echo "run-power rc=$?"
$BIN run formation-5 --rounds 3 --quench 1 $T --out run-formation --overwrite > run-formation.txt 2>&1; echo "run-formation rc=$?"
$BIN compare search-6v10 --seeds 2 --rounds 5 --quench 1 $T --out compare-search --overwrite > compare.txt 2>&1; echo "compare rc=$?"
$BIN stress power-14 --design run-power/designs.csv --samples 100000 $T --out stress-power > stress.txt 2>&1; echo "stress rc=$?"
$BIN optimize agv --seed 0 --out opt-agv > opt.txt 2>&1; echo "optimize rc=$?"
D=$(ls opt-agv/*.csv | head -5); echo "optimize files: $D"
$BIN certify agv --design opt-agv/design.csv $T --out certify-agv > certify.txt 2>&1; echo "certify rc=$?"
for a in r0 gd-r gd-a l2c; do $BIN run search-3v5 --algo $a --rounds 10 --quench 0 --seed 1 $T --out run-$a --overwrite > run-$a.txt 2>&1; echo "run-$a rc=$?"; done
$BIN run power-14 --algo gd-a --rounds 5 --quench 0 --seed 2 $T --out run-power-gda --overwrite > run-power-gda.txt 2>&1; echo "run-power-gda rc=$?"
$BIN run power-14 --rounds 5 --quench 2 --seed 3 --init-design run-power/designs.csv --centred-prior 0.01 $T --out run-power-centred --overwrite > run-power-centred.txt 2>&1; echo "run-power-centred rc=$?"
