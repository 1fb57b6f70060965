#!/usr/bin/env bash
# Installs the Debian packages the tests use as independent references, idempotently.
#
# tests/msg_package.rs runs Debian's ROS 2 IDL tools (`rosidl translate --to idl`) over
# every msg/*.msg file. Debian 12's rosidl-tools lacks two of its real dependencies
# (python3-catkin-pkg, python3-empy): without them `rosidl translate` only says
# "No translate extensions found", so they are listed explicitly.
#
# DDS-Security (issue 17): the `security` feature (default) builds openssl-sys against
# libssl-dev (found through pkg-config), and scripts/sros2-keystore.sh, which
# tests/node_sros2.rs and the security unit tests run, needs the openssl command.
#
# Runs as root (CI: a fresh Debian 12 machine) or through sudo when available.
# `apt-get update` runs only when a package is missing, so repeated runs are quick.
set -euo pipefail

packages=(python3-rosidl rosidl-tools python3-catkin-pkg python3-empy openssl libssl-dev pkg-config)

. "$(dirname "$0")/lib/apt-install.sh"
apt_install system-deps.sh "${packages[@]}"
