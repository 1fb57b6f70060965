#!/usr/bin/env bash
# First-plan and first-service latency of `centroidal node` from freshly started rclpy
# processes (pip ROS 2 Jazzy, rmw_fastrtps_cpp; scripts/rclpy-env.sh), on loopback:
# RUNS processes for each (default 10), one after the other, against one node started
# here on a random domain. Prints one JSON line per run, then the sorted figures.
#   first_plan_s: the example's plan published at once -> its trajectory received, less
#                 the node's solve time;
#   first_service_s: the first GetParameters request, sent when wait_for_service
#                 returns -> its answer.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
runs=${1:-10}
python=$("$root/scripts/rclpy-env.sh")
node_bin=${CENTROIDAL_BIN:-$root/target/release/centroidal}
export ROS_DOMAIN_ID=$((150 + RANDOM % 60))
log=$(mktemp)
"$node_bin" node >"$log" 2>&1 &
node=$!
trap 'kill -TERM $node 2>/dev/null; wait $node 2>/dev/null; rm -f "$log"' EXIT
sleep 1
plan=() service=()
for _ in $(seq "$runs"); do
  line=$("$python" "$root/tests/python/rclpy_peer.py" latency-plan "$root/scenarios/capture_double_support.yaml")
  echo "plan    $line"
  plan+=("$(echo "$line" | sed -E 's/.*"first_plan_s": ([0-9.e-]+).*/\1/')")
done
for _ in $(seq "$runs"); do
  line=$("$python" "$root/tests/python/rclpy_peer.py" latency-service)
  echo "service $line"
  service+=("$(echo "$line" | sed -E 's/.*"first_service_s": ([0-9.e-]+).*/\1/')")
done
echo "first plan (s, sorted):    $(printf '%s\n' "${plan[@]}" | sort -g | xargs printf '%.3f ')"
echo "first service (s, sorted): $(printf '%s\n' "${service[@]}" | sort -g | xargs printf '%.3f ')"
