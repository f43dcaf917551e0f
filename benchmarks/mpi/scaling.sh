#!/usr/bin/env bash
# Weak and strong scaling of two sharded commands across MPI ranks, one
# thread per rank:
#
#   stress power-14   (prior samples split by index across ranks)
#   predict search-3v5 (failure chains split by index across ranks)
#
# Strong scaling: the same total work on 1 and 2 ranks.
# Weak scaling:   the same work per rank (the total grows with the ranks).
# Each point is also run without mpirun (launcher "none"), the single-process
# baseline, so the cost of starting MPI shows up separately.
#
# Writes, under $OUT (default benchmarks/results/mpi-scaling):
#   machine.txt      CPU model, cores, load, date, commit, MPI version
#   scaling.csv      command,scaling,launcher,ranks,threads,size,repeat,wall_seconds,command_seconds
#   runs/...         every command's own output folder (stress.json, …)
#   identity.txt     whether the result files of each strong-scaling point
#                    match the single process's (timings aside)
#
# Usage (from the repository root, on a quiet machine):
#   cargo build --release --features mpi
#   benchmarks/mpi/scaling.sh
# For a check that the script works, in seconds:
#   TINY=1 FAILMODE=target/debug/failmode benchmarks/mpi/scaling.sh
#
# Environment: FAILMODE (binary; default target/release/failmode), OUT,
# RANKS (default "1 2"), REPEATS (default 3), TINY (1: tiny sizes),
# MPIRUN_FLAGS (default "--bind-to core"; add --oversubscribe for more
# ranks than cores).
set -euo pipefail

FAILMODE=${FAILMODE:-target/release/failmode}
OUT=${OUT:-benchmarks/results/mpi-scaling}
RANKS=${RANKS:-"1 2"}
REPEATS=${REPEATS:-3}
TINY=${TINY:-0}
MPIRUN_FLAGS=${MPIRUN_FLAGS:-"--bind-to core"}

if [ "$TINY" = 1 ]; then
    STRESS_SAMPLES=4000      # strong scaling: total samples
    STRESS_PER_RANK=2000     # weak scaling: samples per rank
    STRESS_CHUNK=500
    PREDICT_FAILURES=64      # strong scaling: total failure chains
    PREDICT_PER_RANK=32      # weak scaling: chains per rank
    PREDICT_ROUNDS=2
    PREDICT_STEPS=2
    REPEATS=${REPEATS_TINY:-1}
else
    STRESS_SAMPLES=1000000
    STRESS_PER_RANK=500000
    STRESS_CHUNK=16384
    PREDICT_FAILURES=16384
    PREDICT_PER_RANK=8192
    PREDICT_ROUNDS=10
    PREDICT_STEPS=10
fi

[ -x "$FAILMODE" ] || { echo "no binary at $FAILMODE (cargo build --release --features mpi)" >&2; exit 2; }
command -v mpirun >/dev/null || { echo "mpirun not found (apt-get install openmpi-bin)" >&2; exit 2; }

ROOT_FLAG=""
[ "$(id -u)" = 0 ] && ROOT_FLAG="--allow-run-as-root"

mkdir -p "$OUT/runs"
{
    echo "date: $(date -u +%FT%TZ)"
    echo "cpu: $(lscpu | sed -n 's/^Model name: *//p')"
    echo "cores: $(nproc)"
    echo "load (1, 5, 15 min): $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
    echo "binary: $FAILMODE"
    echo "mpi: $(mpirun --version | head -1)"
    echo "mpirun flags: $ROOT_FLAG $MPIRUN_FLAGS"
    echo "tiny: $TINY, repeats: $REPEATS"
} >"$OUT/machine.txt"
load=$(cut -d' ' -f1 /proc/loadavg)
if awk -v l="$load" 'BEGIN { exit !(l > 0.5) }'; then
    echo "warning: load average $load; scaling figures on a busy machine are meaningless" >&2
fi

# Designs to stress and to predict against: the chosen design of a short
# run of each system (fixed seed, made once). Its failure rate does not
# matter here: every sample is evaluated whatever its cost.
design_of() {
    local sys=$1 dir="$OUT/runs/design-$1"
    if [ ! -f "$dir/designs.csv" ]; then
        "$FAILMODE" run "$sys" --seed 0 --rounds 2 --steps 2 --designs 4 --failures 4 \
            --set test_size=100 --threads 1 --backend cpu --out "$dir" --overwrite >/dev/null
    fi
    echo "$dir/designs.csv"
}
POWER_DESIGN=$(design_of power-14)
SEARCH_DESIGN=$(design_of search-3v5)

CSV="$OUT/scaling.csv"
echo "command,scaling,launcher,ranks,threads,size,repeat,wall_seconds,command_seconds" >"$CSV"
: >"$OUT/identity.txt"

now() { date +%s.%N; }

# run_point COMMAND SCALING LAUNCHER RANKS SIZE REPEAT
run_point() {
    local cmd=$1 scaling=$2 launcher=$3 ranks=$4 size=$5 rep=$6
    local dir="$OUT/runs/$cmd-$scaling-$launcher-r$ranks-n$size-$rep"
    local args
    case $cmd in
        stress)
            args=(stress power-14 --design "$POWER_DESIGN" --samples "$size" --chunk "$STRESS_CHUNK"
                --threads 1 --backend cpu --out "$dir" --overwrite) ;;
        predict)
            args=(predict search-3v5 --design "$SEARCH_DESIGN" --failures "$size"
                --rounds "$PREDICT_ROUNDS" --steps "$PREDICT_STEPS"
                --threads 1 --backend cpu --out "$dir" --overwrite) ;;
    esac
    local t0 t1
    t0=$(now)
    if [ "$launcher" = none ]; then
        "$FAILMODE" "${args[@]}" >"$dir.log" 2>&1 || { cat "$dir.log" >&2; exit 1; }
    else
        # shellcheck disable=SC2086
        mpirun $ROOT_FLAG $MPIRUN_FLAGS -n "$ranks" "$FAILMODE" "${args[@]}" >"$dir.log" 2>&1 \
            || { cat "$dir.log" >&2; exit 1; }
    fi
    t1=$(now)
    local own
    own=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("seconds", ""))' \
        "$dir/manifest.json" 2>/dev/null || true)
    printf '%s,%s,%s,%s,1,%s,%s,%s,%s\n' "$cmd" "$scaling" "$launcher" "$ranks" "$size" "$rep" \
        "$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }')" "${own:-}" >>"$CSV"
    echo "$dir"
}

# The result files of two folders of one command, timings aside: every CSV
# (a "seconds" column dropped) and every JSON file (keys "seconds",
# "samples_per_second", "threads" and "device" dropped at any depth: the
# device string names the thread count, which mpirun's core binding changes).
same_result() {
    python3 - "$1" "$2" <<'PY'
import csv, json, os, sys
a, b = sys.argv[1], sys.argv[2]
TIMING = {"seconds", "samples_per_second", "threads", "device"}
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if k not in TIMING}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
def load(path):
    if path.endswith(".json"):
        return clean(json.load(open(path)))
    rows = list(csv.reader(open(path)))
    keep = [i for i, h in enumerate(rows[0]) if h != "seconds"] if rows else []
    return [[r[i] for i in keep] for r in rows]
names = sorted(f for f in os.listdir(a) if f.endswith((".csv", ".json")))
ok = names == sorted(f for f in os.listdir(b) if f.endswith((".csv", ".json")))
ok = ok and all(load(os.path.join(a, f)) == load(os.path.join(b, f)) for f in names)
sys.exit(0 if ok else 1)
PY
}

for rep in $(seq 1 "$REPEATS"); do
    for cmd in stress predict; do
        if [ $cmd = stress ]; then total=$STRESS_SAMPLES per=$STRESS_PER_RANK; else total=$PREDICT_FAILURES per=$PREDICT_PER_RANK; fi
        base=$(run_point $cmd strong none 1 "$total" "$rep")
        for r in $RANKS; do
            d=$(run_point $cmd strong mpirun "$r" "$total" "$rep")
            if same_result "$base" "$d"; then
                verdict="same result files as the single process"
            else
                verdict="DIFFERS from the single process"
            fi
            # A sharded command prints its summary from rank 0 alone; one
            # summary per rank means every rank did all the work.
            said=$(grep -c "results in" "$d.log" || true)
            [ "$said" -gt 1 ] && verdict="$verdict; NOT SHARDED ($said ranks printed a summary)"
            echo "$cmd strong r$r repeat $rep: $verdict" >>"$OUT/identity.txt"
        done
        run_point $cmd weak none 1 "$per" "$rep" >/dev/null
        for r in $RANKS; do
            run_point $cmd weak mpirun "$r" $((per * r)) "$rep" >/dev/null
        done
    done
done

column -s, -t <"$CSV"
cat "$OUT/identity.txt"
