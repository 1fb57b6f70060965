#!/usr/bin/env bash
# Installs Fast DDS (Debian's libfastrtps-dev 2.9 and fastddsgen) and builds the Fast DDS
# peer of the tests and benches (tests/fastdds/: types generated from msg/ by rosidl and
# fastddsgen, as rmw_fastrtps names them). Idempotent: packages are installed only when
# missing, and the build is incremental. Prints the peer's path on its last line.
# Debian's libfastrtps2.9 is built with DDS-Security (its builtin PKI-DH,
# Access-Permissions and AES-GCM-GMAC plugins, over libssl3): tests/node_sros2.rs runs
# the peer with an SROS2 enclave (CENTROIDAL_FASTDDS_ENCLAVE), no other package needed.
#
# Runs as root (CI: a fresh Debian 12 machine) or through sudo when available.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/target/fastdds-peer"

# rosidl (msg -> IDL) as in scripts/system-deps.sh, the Fast DDS library and its code
# generator (which pulls in a Java runtime), a C++ toolchain, and nft + ip for the
# packet-loss test.
packages=(python3-rosidl rosidl-tools python3-catkin-pkg python3-empy
  libfastrtps-dev fastddsgen cmake make g++
  nftables iproute2)  # tests/node_fastdds.rs: packet loss in a network namespace

. "$(dirname "$0")/lib/apt-install.sh"
apt_install fastdds-peer.sh "${packages[@]}"

mkdir -p "$build"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root/tests/fastdds" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build" -j "$(nproc)" >&2
echo "$build/centroidal_fastdds_peer"
