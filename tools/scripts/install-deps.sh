#!/usr/bin/env bash
# Installs every Debian package that building, testing and benchmarking lasernet-cpu needs (the ROS 1
# node's: roscpp, rosbag, the message definitions and gencpp, and roscore and rosbag for its test),
# and the viewer's npm packages (tools/view/package-lock.json: three.js, puppeteer-core) with npm ci.
# Idempotent: packages already present are skipped, so CI and developers can call it every time.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libxsimd-dev libomp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev
  python3-torch python3-numpy
  clang libclang-rt-dev valgrind
  clang-format black python3-pyflakes
  libdnnl-dev
  libonnx-dev libprotobuf-dev python3-onnx
  g++-aarch64-linux-gnu qemu-user googletest llvm-16
  pybind11-dev python3-dev python3-pytest python3-pip python3-setuptools
  chromium
  libroscpp-dev librosbag-dev libsensor-msgs-dev libvisualization-msgs-dev libstd-msgs-dev libgeometry-msgs-dev
  ros-std-msgs ros-geometry-msgs python3-genmsg python3-gencpp
  ros-core python3-rosbag python3-rospy python3-rostopic python3-sensor-msgs python3-std-msgs
)
# Node.js and npm from Debian unless a node is already installed (some images carry their own).
if ! command -v node > /dev/null; then packages+=(nodejs); fi
if ! command -v npm > /dev/null; then packages+=(npm); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
else
  echo "install-deps: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The viewer's npm packages, exactly as locked; skipped when the lockfile installed last is this one.
view="$root/tools/view"
if ! cmp -s "$view/package-lock.json" "$view/node_modules/.installed-package-lock.json"; then
  echo "install-deps: npm ci in tools/view"
  npm ci --prefix "$view" --no-audit --no-fund --loglevel=error
  cp "$view/package-lock.json" "$view/node_modules/.installed-package-lock.json"
else
  echo "install-deps: tools/view's npm packages present"
fi
