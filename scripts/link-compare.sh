#!/usr/bin/env bash
# Fly the same learning flight over the text protocol and over MAVLink
# against the simulator served on 127.0.0.1, for each seed given, and print
# what the server saw: the true hold RMS over the last 60 s before fly
# stopped, contacts with floor or ceiling until then, ticks commanded, and
# fly's outages. Both links are signed with one fresh key.
#
#   scripts/link-compare.sh 0 1 2 3 4        # 300 s learning + 60 s hold at 20x
#   SECONDS_LEARN=120 SPEED=10 scripts/link-compare.sh 7
set -euo pipefail
cd "$(dirname "$0")/.."
speed=${SPEED:-20}
learn=${SECONDS_LEARN:-300}
hold=60
cargo build --release -q
bin=target/release/blimp
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" keygen --out "$work/key" >/dev/null
port=47310
printf '%-8s %-5s %12s %9s %10s %8s\n' link seed hold_rms_m contacts commanded outages
for seed in "$@"; do
  for link in text mavlink; do
    port=$((port + 1))
    if [ "$link" = text ]; then address="udp://127.0.0.1:$port"; else address="mavlink+udp://127.0.0.1:$port"; fi
    dir="$work/$link-$seed"
    mkdir -p "$dir"
    "$bin" sim-server --protocol "$link" --listen "127.0.0.1:$port" --speed "$speed" --seed "$seed" \
      --seconds $((learn + hold + 40)) --truth "$dir/truth.csv" --key-file "$work/key" >/dev/null 2>&1 &
    server=$!
    sleep 0.3
    "$bin" fly --link "$address" --speed "$speed" --seed "$seed" --seconds "$learn" --hold-seconds "$hold" \
      --link-timeout 5 --quiet --out "$dir/fly" --cache runs/cache --key-file "$work/key" >/dev/null
    wait "$server" || true
    python3 - "$dir" "$link" "$seed" <<'EOF'
import csv, json, math, sys
folder, link, seed = sys.argv[1:]
rows = [r for r in csv.DictReader(open(f"{folder}/truth.csv"))]
commanded = [r for r in rows if r["failsafe"] == "0"]
end = float(commanded[-1]["t_s"])
hold = [float(r["height_m"]) for r in rows if end - 60 < float(r["t_s"]) <= end]
rms = math.sqrt(sum((h - 2.0) ** 2 for h in hold) / len(hold))
# Contacts while fly commanded (after it stops, the vehicle's failsafe
# has the blimp, motors off).
contacts = int(commanded[-1]["collisions"])
outages = json.load(open(f"{folder}/fly/summary.json"))["link_health"]["outages"]
print(f"{link:<8} {seed:<5} {rms:12.3f} {contacts:9d} {len(commanded):10d} {outages:8d}")
EOF
  done
done
