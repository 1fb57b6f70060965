#!/usr/bin/env bash
# The test command of the README: installs what the tests need, then runs them all.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/system-deps.sh  # Debian packages: ROS 2 IDL tools for tests/msg_package.rs
export CENTROIDAL_PYTHON="$(scripts/python-env.sh)"
cargo build --release --locked --bins
cargo test --release --locked --all-targets
