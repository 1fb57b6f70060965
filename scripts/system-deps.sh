#!/usr/bin/env bash
# Installs the Debian packages the tests use as independent references, idempotently.
#
# tests/msg_package.rs runs Debian's ROS 2 IDL tools (`rosidl translate --to idl`) over
# every msg/*.msg file. Debian 12's rosidl-tools lacks two of its real dependencies
# (python3-catkin-pkg, python3-empy): without them `rosidl translate` only says
# "No translate extensions found", so they are listed explicitly.
#
# Runs as root (CI: a fresh Debian 12 machine) or through sudo when available.
# `apt-get update` runs only when a package is missing, so repeated runs are quick.
set -euo pipefail

packages=(python3-rosidl rosidl-tools python3-catkin-pkg python3-empy)

missing=()
for pkg in "${packages[@]}"; do
  if [ "$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null)" != "install ok installed" ]; then
    missing+=("$pkg")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1; then
  as_root=(sudo)
else
  echo "system-deps.sh: need root (or sudo) to install: ${missing[*]}" >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive
echo "system-deps.sh: installing ${missing[*]}" >&2
# A fresh image may carry no package lists; refresh them once, then retry the install
# after an update if the first attempt fails on stale lists.
if ! "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1; then
  "${as_root[@]}" apt-get update -qq >/dev/null
  "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
