#!/bin/sh
# Run from the repository root.
PY=${PY:-python3}
P=benches/peers/formation_numpy/formation.py
D=benchmarks/results/formation-start
for integ in semi-implicit explicit; do
  for links in pair symmetrised; do
    $PY $P rate --samples 1000 --seed 7 --integrator $integ --links $links
    $PY $P rate --samples 1000 --seed 7 --integrator $integ --links $links --design $D/reference-final-r1.csv
  done
done
