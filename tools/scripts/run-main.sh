#!/usr/bin/env bash
# Installs what is missing, builds lasernet-cpu (Release) and runs its main job: the shipped model
# (models/lasernet-small.lnw, trained on lasernet-sim data) on the shipped sample sweep
# (models/sample/000000.bin, with its labels next to it), printing the detections as JSON and the
# time of each stage. Arguments replace the defaults: run-main.sh [SWEEP.bin|SWEEP.pcd [MODEL.lnw]].
# run-main.sh --benchmark [args] instead times the full LaserNet, fp32, bf16 and int8, against PyTorch
# fp32 and bf16 autocast side by side (bench/network_vs_pytorch.py: --width, --threads,
# --precisions, --repeat).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bash "$root/tools/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$root/build" -j "$(nproc)"
if [[ "${1:-}" == "--benchmark" ]]; then
  shift
  exec /usr/bin/python3 "$root/bench/network_vs_pytorch.py" --convert "$root/build/tools/convert/lasernet-convert" \
    --infer "$root/build/tools/infer/lasernet-infer" --work "$root/build/main-job" "$@"
fi
sweep="${1:-$root/models/sample/000000.bin}"
model="${2:-$root/models/lasernet-small.lnw}"
exec "$root/build/tools/detect/lasernet-detect" --model "$model" --input "$sweep" --threads "$(nproc)" --profile
