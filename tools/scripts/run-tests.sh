#!/usr/bin/env bash
# Installs what is missing, checks the sources' format (check-format.sh), builds lasernet-cpu
# (Release) and runs the whole test suite, then the same suite built with AddressSanitizer +
# UndefinedBehaviorSanitizer, then the fuzz targets for a bounded time (FUZZ_SECONDS each, default
# 20), then the AArch64 cross build's suite under qemu-aarch64 (LASERNET_SKIP_AARCH64=1 leaves that
# out). Run from anywhere.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
jobs="$(nproc)"

bash "$root/tools/scripts/install-deps.sh"
bash "$root/tools/scripts/check-format.sh"

cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$root/build" -j "$jobs"
ctest --test-dir "$root/build" --output-on-failure -j "$jobs"

# Sanitizers: no benchmarks (they are not tests), no optimisation beyond -O1 so reports are exact.
cmake -S "$root" -B "$root/build-asan" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DLASERNET_SANITIZE=address,undefined -DLASERNET_BUILD_BENCH=OFF
cmake --build "$root/build-asan" -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir "$root/build-asan" --output-on-failure -j "$jobs"

# Fuzzing: every parser of untrusted bytes, under ASan + UBSan, from the committed seed corpus.
FUZZ_SECONDS="${FUZZ_SECONDS:-20}" bash "$root/tools/scripts/run-fuzzers.sh"

# AArch64: the cross build, its suite under qemu-aarch64 on a CPU with every extension the kernels
# use (bf16, dotprod, i8mm), then the dispatch tests again on Neoverse N1 (dotprod alone: the SDOT
# int8 tile) and on Cortex-A57 (none of them: plain NEON).
# The tests labelled emulated-slow (hundreds of emulated detector runs) are left out here; the
# accuracy subset test stands in for the held-out accuracy tests (tests/CMakeLists.txt).
if [ "${LASERNET_SKIP_AARCH64:-0}" != "1" ]; then
  cmake -S "$root" -B "$root/build-aarch64" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_TOOLCHAIN_FILE="$root/cmake/aarch64-linux-gnu.cmake"
  cmake --build "$root/build-aarch64" -j "$jobs"
  ctest --test-dir "$root/build-aarch64" --output-on-failure -j "$jobs" -LE emulated-slow
  for cpu in neoverse-n1 cortex-a57; do
    LASERNET_QEMU_CPU=$cpu ctest --test-dir "$root/build-aarch64" --output-on-failure -j "$jobs" -L dispatch
  done
fi
