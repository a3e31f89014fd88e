#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan + coverage) in build-fuzz/ and runs each for
# FUZZ_SECONDS (default 20) over a scratch copy of its committed seed corpus (tests/fuzz/corpus/).
# A crash leaves its input in build-fuzz/artifacts/ and fails the script; make it a regression
# test before fixing it. Prints executions per target.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
seconds="${FUZZ_SECONDS:-20}"
build="$root/build-fuzz"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DLASERNET_FUZZ=ON \
  -DLASERNET_SANITIZE=address,undefined -DLASERNET_BUILD_TESTS=OFF -DLASERNET_BUILD_BENCH=OFF > /dev/null
cmake --build "$build" -j "$(nproc)" > "$build/build.log" || { tail -30 "$build/build.log"; exit 1; }
mkdir -p "$build/artifacts"
status=0
for seeds in "$root"/tests/fuzz/corpus/*/; do
  target="$(basename "$seeds")"
  if [ ! -x "$build/tests/fuzz/fuzz_$target" ]; then
    echo "fuzz_$target: not built (its optional dependency was not found at configure time)"
    continue
  fi
  work="$build/corpus/$target"
  mkdir -p "$work"
  log="$build/fuzz_$target.log"
  if ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1 "$build/tests/fuzz/fuzz_$target" -max_total_time="$seconds" \
      -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$build/artifacts/${target}-" \
      "$work" "$seeds" > "$log" 2>&1; then
    runs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')"
    echo "fuzz_$target: ${runs:-?} executions in ${seconds} s, no crash"
  else
    echo "fuzz_$target: FAILED, see $log"
    tail -40 "$log"
    status=1
  fi
done
exit $status
