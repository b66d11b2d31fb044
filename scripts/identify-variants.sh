#!/bin/bash
# The identification benchmark of BENCHMARKS.md. For each variant blimp
# (and again with a faulty sensor: 5% false echoes, 10% dropouts):
#  1. three excitation flights of 160 s over the link, each against its own
#     `sim-server --config BLIMP` (switched on from the floor, seeds 101-103),
#     flown with the default configuration (the identifier is not told which
#     blimp it flies), in real time: at --speed 20 the host's scheduling
#     jitter of a few milliseconds becomes a tenth of a second of simulated
#     delay, which no real link has (SPEED=N to change it). The six blimps
#     fly at once, each on its own port: a flight in real time is idle;
#  2. `blimp identify` on the first two, validated on the third, compared
#     with the truth;
#  3. PD^2-T_2 tuned on the identified model and on the true one, and the DP
#     solved on each, all flown on the true blimp (`eval --plant`, the hold:
#     180 s from 0.5 m to 2 m, seeds 0-9).
# Usage: scripts/identify-variants.sh [OUT_DIR]   (blimp on the PATH, or $BLIMP;
# SPEED=N, REFLY=1)
# Then: scripts/identify-variants-table.py OUT_DIR
set -euo pipefail
B=${BLIMP:-blimp}
SPEED=${SPEED:-1}
out=${1:-runs/identify-variants}
mkdir -p "$out"
cd "$out"
export BLIMP_CACHE="$PWD/cache"
"$B" keygen --out link.key > /dev/null 2>&1 || true
cases=()
for blimp in large-heavy small-light leaky-payload; do
  for sensor in clean faulty; do
    cases+=("$blimp-$sensor")
  done
done

# The three flights of one case, against a fresh server each, on `port`.
fly_case() {
  local name=$1 port=$2 truth="$1.truth.toml" blimp=${1%-*} sensor=${1##*-}
  "$B" config --config "preset:$blimp" > "$truth"
  if [ "$sensor" = faulty ]; then
    sed -i -e 's/^spike_probability = .*/spike_probability = 0.05/' \
           -e 's/^dropout_probability = .*/dropout_probability = 0.1/' "$truth"
  fi
  for s in 101 102 103; do
    "$B" sim-server --listen "127.0.0.1:$port" --key-file link.key --config "$truth" \
      --seed "$s" --speed "$SPEED" --seconds 200 --truth "$name-$s.served.csv" --force > /dev/null 2>&1 &
    local server=$!
    sleep 0.5
    "$B" fly --link "udp://127.0.0.1:$port" --key-file link.key --controller excite \
      --seconds 160 --speed "$SPEED" --quiet --out "$name-$s" --force > /dev/null
    kill "$server" 2> /dev/null || true
    wait "$server" 2> /dev/null || true
  done
}

port=47311
pids=()
for name in "${cases[@]}"; do
  # Flights already flown are kept (REFLY=1 flies them again): a new
  # identifier is measured on the same flights.
  if [ -f "$name-103/summary.json" ] && [ -z "${REFLY:-}" ]; then
    port=$((port + 1))
    continue
  fi
  fly_case "$name" "$port" &
  pids+=($!)
  port=$((port + 1))
done
for pid in "${pids[@]}"; do wait "$pid"; done
echo "flights done"

for name in "${cases[@]}"; do
  truth="$name.truth.toml"
  "$B" identify "$name-101" "$name-102" --validate "$name-103" --out "$name.toml" --force \
    --truth "$truth" --json > "$name.identify.json"
  # PD^2-T_2 tuned on each model, then flown on the true blimp.
  cp "$name.toml" "$name.id-tuned.toml"
  "$B" baseline tune-pd2t2 --config "$name.toml" >> "$name.id-tuned.toml" 2> /dev/null
  cp "$truth" "$name.true-tuned.toml"
  sed -i '/^\[pd2t2\]/,/^\[/{/^\[pd2t2\]/d;/^[a-z_0-9]* = /d}' "$name.true-tuned.toml"
  "$B" baseline tune-pd2t2 --config "$truth" >> "$name.true-tuned.toml" 2> /dev/null
  "$B" eval --controller pd2t2 --config "$name.id-tuned.toml" --plant "$truth" --seeds 10 --json > "$name.pd2t2-id.json"
  "$B" eval --controller pd2t2 --config "$name.true-tuned.toml" --seeds 10 --json > "$name.pd2t2-true.json"
  "$B" eval --controller dp --config "$name.toml" --plant "$truth" --seeds 10 --json > "$name.dp-id.json"
  "$B" eval --controller dp --config "$truth" --seeds 10 --json > "$name.dp-true.json"
  echo "$name done"
done
