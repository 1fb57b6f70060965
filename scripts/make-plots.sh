#!/usr/bin/env bash
# Regenerates docs/plots/<scenario>/*.svg, the pictures the README shows.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin centroidal
for name in capture_double_support wall_run quadruped_slope; do
  target/release/centroidal plan "scenarios/$name.yaml" --plot "docs/plots/$name" >/dev/null
  echo "docs/plots/$name"
done
