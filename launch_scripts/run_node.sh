#!/usr/bin/env bash
# Starts the centroidal_planner node without ros2 launch (no ROS install needed).
#
#   launch_scripts/run_node.sh [--params-file FILE] [--namespace NS]
#
# Defaults: the release binary of this checkout (built if missing) and
# launch_scripts/params.yaml. ROS_DOMAIN_ID is honoured. Stop with Ctrl-C (SIGINT) or
# SIGTERM; the node leaves the DDS domain cleanly either way.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
bin=${CENTROIDAL_BIN:-"$root/target/release/centroidal"}
params="$here/params.yaml"
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --params-file) params=$2; shift 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
if [ ! -x "$bin" ]; then
  (cd "$root" && cargo build --release --bin centroidal)
fi
exec "$bin" node --params-file "$params" "${args[@]}"
