#!/usr/bin/env bash
# Creates .venv-ros: ROS 2 Jazzy's rclpy with its default middleware (rmw_fastrtps_cpp,
# Fast DDS 2.14) from PyPI's ros-jazzy-* wheels, every distribution pinned
# (tests/python/requirements-ros.txt), and centroidal_msgs built from msg/ for it with
# cmake and make (no colcon) and installed into the venv's prefix. Idempotent (stamp
# files); prints the venv's interpreter, with which `import rclpy, centroidal_msgs.msg`
# works as it is (the wheels' bootstrapper sets LD_LIBRARY_PATH and re-executes).
#
# The wheels are CPython 3.11 builds. Their exported CMake targets name the Python
# include directory of the machine they were built on (/opt/python/cp311-cp311/...),
# which cmake rejects; the venv's copies of those files are pointed at this
# interpreter's headers and the venv's numpy.
#
# Runs as root (CI: a fresh Debian 12 machine) or through sudo when available, for
# cmake, make, g++ and the Python headers when they are missing.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv-ros"
req="$root/tests/python/requirements-ros.txt"
build="$root/target/rclpy-msgs"

python=$(command -v python3.11 || command -v python3)
if [ "$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" != 3.11 ]; then
  echo "rclpy-env.sh: the ros-jazzy wheels need CPython 3.11; $python is not" >&2
  exit 1
fi

packages=(cmake make g++)
if [ ! -f "$("$python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h" ]; then
  packages+=(python3-dev)
fi
. "$(dirname "$0")/lib/apt-install.sh"
apt_install rclpy-env.sh "${packages[@]}"

if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv" >&2
fi
stamp="$venv/.requirements.sha256"
want=$(cat "$req" "$0" | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "rclpy-env.sh: installing the ros-jazzy wheels into $venv" >&2
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req" >&2
  pyinc=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  npinc=$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')
  grep -rlZ --include='*.cmake' /opt/python/cp311-cp311/ "$venv/share" "$venv/lib" |
    xargs -0 -r sed -i -e "s#/opt/python/cp311-cp311/include/python3.11#$pyinc#g" \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$npinc#g"
  rm -f "$venv/.msgs.sha256"
  echo "$want" > "$stamp"
fi

# centroidal_msgs, as a user of the pip-installed ROS 2 builds it: the venv is the
# ament prefix (AMENT_PREFIX_PATH for rosidl's typesupport lookup at configure time).
msgs_stamp="$venv/.msgs.sha256"
msgs_want=$(cat "$root"/msg/* "$0" | sha256sum | cut -d' ' -f1)
if [ "$(cat "$msgs_stamp" 2>/dev/null)" != "$msgs_want" ]; then
  echo "rclpy-env.sh: building centroidal_msgs into $venv" >&2
  rm -rf "$build"
  mkdir -p "$build"
  (
    cd "$build"
    export AMENT_PREFIX_PATH="$venv"
    cmake "$root/msg" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$venv" \
      -DCMAKE_INSTALL_PREFIX="$venv" -DPython3_EXECUTABLE="$venv/bin/python" >/dev/null
    make -j "$(nproc)" >/dev/null
    make install >/dev/null
  ) >&2
  "$venv/bin/python" -c 'import rclpy, centroidal_msgs.msg' >&2
  echo "$msgs_want" > "$msgs_stamp"
fi
echo "$venv/bin/python"
