#!/usr/bin/env bash
# Times one convolution layer of this tree's build against the same layer built from another
# commit, both in one process, alternately (bench/ab/ab_conv2d.cpp): on a shared VM whose speed
# drifts by 5-15% between runs, timings taken minutes apart cannot show a 5% change.
#   ab-conv2d.sh COMMIT [channels height width stride_w threads [rounds]]
# Defaults: LaserNet's 64-channel 3x3 layer at 64 x 512, stride 1, 1 thread, 40 rounds. A is the
# commit, B this tree. The commit's kernels are built in a git worktree under build/ab/, and this
# tree's layer module is compiled against them, so the commit must have this tree's conv2d API.
# Within one process the ratio is steady, but two files holding byte-identical kernels read apart,
# run after run (docs/log/performance.md, "Figures moved from code comments"): each file's pages sit
# at fixed physical addresses in the page cache, and the cache sets they share with the data
# differ. So the driver runs AB_RUNS times (default 8),
# each time on fresh copies of both modules, loading each first in turn; the last line is the
# geometric mean of the runs' ratios.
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
cmake --build "$root/build" -j "$(nproc)" --target lasernet_ab_conv2d lasernet_kernels
base="$root/build/ab/$commit"
if [[ ! -d "$base/src" ]]; then git -C "$root" worktree add --detach "$base/src" "$commit"; fi
cmake -S "$base/src" -B "$base/build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$base/build" -j "$(nproc)" --target lasernet_kernels
# Both modules from one command line, each against its tree's headers and kernels library.
module() {
  "${CXX:-c++}" -std=c++17 -O2 -shared -fPIC -Wl,-Bsymbolic -fopenmp -I"$1/kernels/include" \
    "$root/bench/ab/conv2d_layer_module.cpp" "$2/kernels/liblasernet_kernels.a" -o "$3"
}
module "$base/src" "$base/build" "$base/layer.so"
module "$root" "$root/build" "$root/build/ab/this-tree-layer.so"
ratios=()
for ((run = 0; run < ${AB_RUNS:-8}; ++run)); do
  a="$root/build/ab/run-commit.so" b="$root/build/ab/run-tree.so"
  rm -f "$a" "$b"
  cp "$base/layer.so" "$a"
  cp "$root/build/ab/this-tree-layer.so" "$b"
  if ((run % 2 == 0)); then
    line="$("$root/build/bench/lasernet_ab_conv2d" "$a" "$b" "${layer[@]}")"
    echo "A=commit B=tree: $line"
    ratios+=("$(sed -E 's/.*B is ([0-9.]+)x.*/\1/' <<< "$line")")
  else
    line="$("$root/build/bench/lasernet_ab_conv2d" "$b" "$a" "${layer[@]}")"
    echo "A=tree B=commit: $line"
    ratios+=("$(sed -E 's/.*B is ([0-9.]+)x.*/\1/' <<< "$line" | awk '{printf "%.6f", 1 / $1}')")
  fi
done
printf '%s\n' "${ratios[@]}" | awk '{s += log($1); if (NR == 1 || $1 < lo) lo = $1; if ($1 > hi) hi = $1}
  END {printf "this tree is %.3fx as fast as the commit: geometric mean of %d runs, both load orders (runs %.3f-%.3f)\n", exp(s / NR), NR, lo, hi}'
