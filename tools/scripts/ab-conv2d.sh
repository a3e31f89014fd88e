#!/usr/bin/env bash
# Times one convolution layer of this tree's build against the same layer built from another
# commit, both in one process, alternately (bench/ab/ab_conv2d.cpp): on a shared VM whose speed
# drifts by 5-15% between runs, timings taken minutes apart cannot show a 5% change.
#   ab-conv2d.sh COMMIT [channels height width stride_w threads [rounds]]
# Defaults: LaserNet's 64-channel 3x3 layer at 64 x 512, stride 1, 1 thread, 40 rounds. A is the
# commit, B this tree. The commit's kernels are built in a git worktree under build/ab/, and this
# tree's layer module is compiled against them, so the commit must have this tree's conv2d API.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
if [[ $# -lt 1 ]]; then
  echo "usage: $0 COMMIT [channels height width stride_w threads [rounds]]" >&2
  exit 2
fi
commit="$(git -C "$root" rev-parse --verify "$1^{commit}")"
shift
layer=("$@")
if [[ ${#layer[@]} -eq 0 ]]; then layer=(64 64 512 1 1); fi
bash "$root/tools/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$root/build" -j "$(nproc)" --target lasernet_ab_conv2d lasernet_ab_conv2d_layer
base="$root/build/ab/$commit"
if [[ ! -d "$base/src" ]]; then git -C "$root" worktree add --detach "$base/src" "$commit"; fi
cmake -S "$base/src" -B "$base/build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$base/build" -j "$(nproc)" --target lasernet_kernels
"${CXX:-c++}" -std=c++17 -O2 -shared -fPIC -Wl,-Bsymbolic -fopenmp -I"$base/src/kernels/include" \
  "$root/bench/ab/conv2d_layer_module.cpp" "$base/build/kernels/liblasernet_kernels.a" -o "$base/layer.so"
"$root/build/bench/lasernet_ab_conv2d" "$base/layer.so" "$root/build/bench/liblasernet_ab_conv2d_layer.so" "${layer[@]}"
