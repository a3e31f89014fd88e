#!/usr/bin/env bash
# Installs what is missing, builds lasernet-cpu (Release) and runs its main job: the full LaserNet
# (models/lasernet-64x512.json, random weights from the PyTorch reference) converted with
# lasernet-convert and run by the engine, timed side by side with PyTorch on the same input, with
# the engine's memory plan. Arguments go to bench/network_vs_pytorch.py (e.g. --width 2048).
# The kernel benchmarks are ./build/bench/lasernet_bench_kernels.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bash "$root/tools/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$root/build" -j "$(nproc)"
/usr/bin/python3 "$root/bench/network_vs_pytorch.py" --convert "$root/build/tools/convert/lasernet-convert" \
  --infer "$root/build/tools/infer/lasernet-infer" --work "$root/build/main-job" "$@"
