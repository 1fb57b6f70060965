#!/usr/bin/env bash
# The test command of the README: installs what the tests need, then runs them all and
# ends with one line "N passed, N failed" summing every test binary's result.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/system-deps.sh  # Debian packages: ROS 2 IDL tools for tests/msg_package.rs
export CENTROIDAL_PYTHON="$(scripts/python-env.sh)"
export CENTROIDAL_FASTDDS_PEER="$(scripts/fastdds-peer.sh)"  # tests/fastdds: the Fast DDS peer
export CENTROIDAL_RCLPY_PYTHON="$(scripts/rclpy-env.sh)"  # tests/node_rclpy.rs: pip ROS 2 Jazzy + centroidal_msgs
cargo build --release --locked --workspace --bins
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
# The patches carried in vendor/rustdds (vendor/README.md), by the crate's own unit tests
# of the code they change (repair_waits_for_control_backlog is left out: it sends to a
# documentation address, 192.0.2.1). Release, with the workspace's target dir and
# release settings (debug = 1), so it reuses the dependencies built above where their
# versions and features agree instead of building them all again in debug.
CARGO_PROFILE_RELEASE_DEBUG=1 cargo test --release --locked --manifest-path vendor/rustdds/Cargo.toml \
  --target-dir target --lib -- repair:: path_mtu_ preemptive_acknack writer_send_buffer:: writer_locators_ \
  rediscovered_participant_ pubsub::tests:: own_participant_reader_ \
  --skip repair_waits_for_control_backlog \
  2>&1 | tee "$log" || status=$?
# The DDS-Security patches (issue 17), with the crate's `security` feature (crypto_transform::
# holds the fragmented-samples tests too: rustdds-0.15.1-security-fragmented-samples-tests.patch).
CARGO_PROFILE_RELEASE_DEBUG=1 cargo test --release --locked --manifest-path vendor/rustdds/Cargo.toml \
  --target-dir target --features security --lib -- security::certificate:: crypto_transform:: \
  protected_fragment_runs_ handshake_resend_ \
  2>&1 | tee -a "$log" || status=$?
# Every bench (benches/*.rs) runs in its smoke mode (benches/support/smoke.rs): a small
# run that checks it works, not the measurement.
CENTROIDAL_BENCH_SMOKE=1 cargo test --release --locked --no-fail-fast --workspace --all-targets 2>&1 | tee -a "$log" || status=$?
# The core's optional `serde` feature (off in the workspace run above): its round trips
# through serde_json (crates/core/src/serde_tests.rs).
cargo test --release --locked -p centroidal-core --features serde --lib serde 2>&1 | tee -a "$log" || status=$?
awk '/^test result:/ { for (i = 1; i < NF; i++) { if ($(i + 1) ~ /^passed/) p += $i; if ($(i + 1) ~ /^failed/) f += $i } }
     END { printf "%d passed, %d failed\n", p, f }' "$log"
exit "$status"
