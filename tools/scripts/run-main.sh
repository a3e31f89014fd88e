#!/usr/bin/env bash
# Installs what is missing, builds lasernet-cpu (Release) and runs its main job. Until the detector
# lands (see README), that job is the kernel benchmark: the machine's FMA peak, our SGEMM and
# Eigen's on LaserNet's shapes, and LaserNet's 3x3 convolution, side by side in one run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bash "$root/tools/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$root/build" -j "$(nproc)"
"$root/build/bench/lasernet_bench_kernels" "$@"
