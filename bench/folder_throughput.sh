#!/usr/bin/env bash
# Throughput of a folder run (what a fleet's logs get): lasernet-detect over SWEEPS simulated sweeps
# with the shipped model, as K detectors of one thread each (--jobs K) against one detector of K
# threads, and one detector of one thread, alternating for ROUNDS rounds so that a drift of the
# shared machine's speed shows as spread rather than as a difference. Run alone on the machine.
#   bench/folder_throughput.sh [BUILD_DIR [SWEEPS [ROUNDS [K]]]]   (defaults: build 600 3 nproc)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}" sweeps="${2:-600}" rounds="${3:-3}" k="${4:-$(nproc)}"
detect="$build/tools/detect/lasernet-detect"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$build/tools/sim/lasernet-sim" --out "$work/sim" --sweeps "$sweeps" --seed 4800 > /dev/null
for round in $(seq "$rounds"); do
  for shape in "--jobs 1 --threads $k" "--jobs $k --threads 1" "--jobs 1 --threads 1"; do
    rm -rf "$work/out"
    # shellcheck disable=SC2086
    "$detect" --model "$root/models/lasernet-small.lnw" --input "$work/sim/sweeps" --output "$work/out" $shape 2>&1 |
      tail -n 1
  done
done
