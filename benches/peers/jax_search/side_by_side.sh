#!/bin/bash
cd "$(dirname "$0")/../../.."
: "${JAX_PEERS:?set JAX_PEERS to the directory of the independent JAX peers (jax_search.py, setup.sh); they are not part of this repository}"
PY=${PY:-$(bash "$JAX_PEERS/setup.sh")}
mkdir -p /tmp/benchrun
B=${B:-$(ls -t target/release/deps/search-* | grep -v "\.d$" | head -1)}
for round in 1 2; do
  echo "== round $round $(date -u +%H:%M:%S) $(cat /proc/loadavg)"
  $B --threads 2 --reps 20 --json > /tmp/benchrun/fm_$round.json
  echo "fm done $(cat /proc/loadavg)"
  ./target/release/failmode bench search-3v5 --threads 2 --reps 20 --json > /tmp/benchrun/lead_$round.json 2>&1
  echo "lead done $(cat /proc/loadavg)"
  $PY $JAX_PEERS/jax_search.py bench --preset 3v5 --batch 1000 --reps 20 --fwd-reps 0 --float32 > /tmp/benchrun/jax32_$round.json 2>/dev/null
  echo "jax32 done $(cat /proc/loadavg)"
  $PY $JAX_PEERS/jax_search.py bench --preset 3v5 --batch 1000 --reps 20 --fwd-reps 0 > /tmp/benchrun/jax64_$round.json 2>/dev/null
  echo "jax64 done $(cat /proc/loadavg)"
  $PY $JAX_PEERS/jax_search.py radium-round --preset 3v5 --float32 > /tmp/benchrun/jaxr32_$round.json 2>/dev/null
  $PY $JAX_PEERS/jax_search.py radium-round --preset 3v5 > /tmp/benchrun/jaxr64_$round.json 2>/dev/null
  echo "jax rounds done $(cat /proc/loadavg)"
done
echo "== end $(date -u +%H:%M:%S) $(cat /proc/loadavg)"
