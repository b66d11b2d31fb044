#!/bin/bash
# The identification benchmark of BENCHMARKS.md: on each variant blimp,
# two excitation flights fitted and a third held out, the identifier
# starting from the default blimp (`--config /dev/null`: the flights'
# config.toml would tell it the truth), compared with the preset.
# Usage: scripts/identify-variants.sh [OUT_DIR]   (blimp on the PATH, or $BLIMP)
set -euo pipefail
B=${BLIMP:-blimp}
out=${1:-runs/identify-variants}
mkdir -p "$out"
cd "$out"
for blimp in large-heavy small-light leaky-payload; do
  for s in 101 102 103; do
    "$B" sim --controller excite --seconds 160 --seed "$s" --config "preset:$blimp" --out "$blimp-$s" --force > /dev/null
  done
  "$B" identify "$blimp-101" "$blimp-102" --validate "$blimp-103" --config /dev/null \
    --out "$blimp.toml" --force --truth "preset:$blimp" | tee "$blimp.txt"
done
