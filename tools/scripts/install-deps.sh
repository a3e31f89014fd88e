#!/usr/bin/env bash
# Installs every Debian package that building, testing and benchmarking lasernet-cpu needs.
# Idempotent: packages already present are skipped, so CI and developers can call it every time.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libxsimd-dev libomp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev
  python3-torch python3-numpy
  clang libclang-rt-dev valgrind
  libdnnl-dev
  libonnx-dev libprotobuf-dev python3-onnx
  g++-aarch64-linux-gnu qemu-user googletest llvm-16
  pybind11-dev python3-dev python3-pytest python3-pip python3-setuptools
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
