#!/usr/bin/env bash
# Run one of the property-test fuzz targets for SECONDS of wall time, in
# rounds of CASES cases (each round a new random seed), and print how many
# cases ran. CI runs the same targets briefly (proptest's default 256 cases).
#
#   scripts/fuzz-long.sh parser 600      # the v2 link parser and sessions
#   scripts/fuzz-long.sh model 600       # model.json loader
#   scripts/fuzz-long.sh checkpoint 600  # checkpoint.json loader
#   scripts/fuzz-long.sh mavlink 600     # the MAVLink frame reader
set -euo pipefail
cd "$(dirname "$0")/.."
target=${1:?parser, model, checkpoint or mavlink}
seconds=${2:-600}
cases=${CASES:-50000}
case "$target" in
  parser) args=(-p blimp-link --test parser_props) ;;
  model) args=(-p blimp-learn --test model_file_fuzz) ;;
  checkpoint) args=(-p blimp-online --test pilot -- an_edited_or_arbitrary_checkpoint_is_refused) ;;
  mavlink) args=(-p blimp-link --test mavlink_frames) ;;
  *) echo "unknown target $target" >&2; exit 64 ;;
esac
cargo test --release "${args[@]:0:4}" --no-run >/dev/null 2>&1
start=$(date +%s)
rounds=0
while (( $(date +%s) - start < seconds )); do
  PROPTEST_CASES=$cases cargo test --release "${args[@]}" -q >/dev/null 2>"/tmp/fuzz-$target.err" || {
    echo "FAILED in round $((rounds + 1)); see /tmp/fuzz-$target.err" >&2
    exit 1
  }
  rounds=$((rounds + 1))
done
echo "$target: $rounds rounds of $cases cases per property in $(( $(date +%s) - start )) s, no failure"
