#!/usr/bin/env bash
# The full LaserNet's latency per precision and thread count from two builds' lasernet-infer, run
# alternately in one sitting (A, B, A, B, ...), so that the machine's drift between runs (5-15% on a
# shared VM) falls on both alike; prints each build's median over the rounds and the ratio B / A.
#   ab_network.sh INFER_A INFER_B MODEL_DIR [rounds [repeat]]
# MODEL_DIR is run-main.sh --benchmark's work folder (build/main-job): model.lnw, model-int8.lnw and
# projected/000000.image.npy. A precision this CPU cannot run is left out. Run it on a quiet
# machine: nothing else, no build, no training.
set -euo pipefail
if [[ $# -lt 3 ]]; then
  echo "usage: $0 INFER_A INFER_B MODEL_DIR [rounds [repeat]]" >&2
  exit 2
fi
infer_a="$1" infer_b="$2" models="$3" rounds="${4:-3}" repeat="${5:-5}"
image="$models/projected/000000.image.npy"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
latency() {  # infer precision threads -> the median latency in ms, or "" where refused
  local model="$models/model.lnw"
  [[ "$2" == int8 ]] && model="$models/model-int8.lnw"
  "$1" --model "$model" --input "$image" --output "$out/y.npy" --threads "$3" --repeat "$repeat" \
    --precision "$2" 2> /dev/null | sed -n 's/.*median \([0-9.]*\) ms.*/\1/p' | head -n 1
}
median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
printf '| precision | threads | A (ms) | B (ms) | B / A |\n| --- | --- | --- | --- | --- |\n'
for precision in fp32 bf16 int8; do
  for threads in 1 2; do
    : > "$out/a" && : > "$out/b"
    for ((round = 0; round < rounds; ++round)); do
      latency "$infer_a" "$precision" "$threads" >> "$out/a"
      latency "$infer_b" "$precision" "$threads" >> "$out/b"
    done
    if [[ ! -s "$out/a" || $(wc -w < "$out/a") -lt "$rounds" ]]; then continue; fi
    a=$(median < "$out/a") b=$(median < "$out/b")
    awk -v p="$precision" -v t="$threads" -v a="$a" -v b="$b" 'BEGIN {printf "| %s | %s | %.1f | %.1f | %.3f |\n", p, t, a, b, b / a}'
  done
done
