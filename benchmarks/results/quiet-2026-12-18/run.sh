#!/bin/sh
# Quiet-machine figures (2026-12-18, machine A); run from the repository root with nothing else running.
set -u
F=target/debug/failmode
R=benchmarks/results/render-gpu
Q=benchmarks/results/quiet-2026-12-18
mkdir -p $Q
{ date -u; uptime; grep -m1 "model name" /proc/cpuinfo; nproc; } > $Q/machine.txt
t() { echo "== $* $(date -u +%T)"; /usr/bin/time -f "%e s wall, %U s user" "$@"; }
t $F bench render --backend cpu --size 32 --batch 64 --reps 10 --json > $R/cpu-size32-batch64.json
t $F bench render --backend cpu --size 64 --batch 64 --reps 3 --json > $R/cpu-size64-batch64.json
t $F bench render --backend gpu --size 32 --batch 32 --reps 5 --json > $R/gpu-lavapipe-size32-batch32.json
t $F bench render --backend gpu --size 64 --batch 32 --reps 3 --json > $R/gpu-lavapipe-size64-batch32.json
t cargo bench --profile dev --bench render -- --batch 64 --secs 2 --json > $R/counted-flops.json
t cargo bench --profile dev --bench flow -- --rows 100000 --reps 5 --gpu --values > $Q/flow-gpu-two-moons.txt
t cargo bench --profile dev --bench flow -- --dim 21 --context 5 --rows 100000 --reps 3 --gpu --values > $Q/flow-gpu-atc.txt
t $F bench formation-5 --batch 1000 --reps 5 --round-reps 2 --threads 2 --backend cpu --json > $Q/formation-5.json
t $F bench formation-10 --batch 1000 --threads 2 --backend cpu --json > $Q/formation-10.json
{ date -u; uptime; } >> $Q/machine.txt
echo "== quiet done $(date -u +%T)"
