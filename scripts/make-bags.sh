#!/usr/bin/env bash
# Regenerates bags/<scenario>.mcap: each shipped scenario (but infeasible_slope, which
# has no trajectory to show) played by `centroidal demo` through the real node over DDS
# on this machine, recorded by the node (`--record`). See bags/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin centroidal
# A domain of our own, so that no other DDS traffic on this host ends up in the bags.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((100 + $$ % 100))}"
mkdir -p bags
for scenario in scenarios/*.yaml; do
  name="$(basename "$scenario" .yaml)"
  [ "$name" = infeasible_slope ] && continue
  rm -f "bags/$name.mcap"
  target/release/centroidal demo --scenario "$scenario" --record "bags/$name.mcap" >/dev/null 2>"bags/.$name.log" \
    || { cat "bags/.$name.log" >&2; exit 1; }
  rm -f "bags/.$name.log"
  echo "bags/$name.mcap $(stat -c %s "bags/$name.mcap") bytes"
done
