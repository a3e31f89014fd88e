#!/usr/bin/env bash
# Reproduces the ablation of docs/log/results.md (the paper's Table II on simulator data) from
# scratch: simulate train (seeds 1-10, 30 sweeps) and held-out (seeds 101-103, 20 sweeps) data,
# train the small LaserNet six times (NLL; KL with constant label scales 0.5, 0.1, 0.01; KL with
# the heuristic at 1.00->0.05->0.01 for every class and at the paper's last row), STEPS optimizer
# steps each (default 600, capped at MINUTES, default 120) with one thread, two at a time, then
# evaluate each through the C++ pipeline. A step budget rather than a time budget keeps the runs
# comparable when the machine is shared. TRAIN_ARGS are given to every run (default: the shipped
# model's corner symmetry and class weights; TRAIN_ARGS="--corner-symmetry none" gives the
# trainer's behaviour before they existed). Its time on this machine is in docs/log/results.md
# ("The ablation (the paper's Table II)").
# Needs a Release build in build/ (bash tools/scripts/run-main.sh builds it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
tools="$root/build/tools"
data="${DATA:-$root/build/ablation-data}"
runs="${RUNS:-$root/build/ablation-runs}"
steps="${STEPS:-600}"
minutes="${MINUTES:-120}"
read -r -a train_args <<< "${TRAIN_ARGS---corner-symmetry quarter-turn --class-weights 1,1,4,4}"
config="$root/models/lasernet-small-64x512.json"
py=/usr/bin/python3
$py "$root/tools/reference/train_lasernet.py" prepare --bin "$tools" --data "$data/train" --config "$config" --seeds 1-10 --sweeps 30
$py "$root/tools/reference/train_lasernet.py" prepare --bin "$tools" --data "$data/val" --config "$config" --seeds 101-103 --sweeps 20
for sequence in "$data"/train/seq*; do
  "$tools/label_uncertainty/lasernet-label-uncertainty" --sequence "$sequence" --out "$sequence/label_uncertainty_uniform.json" \
    --anchors vehicle=1.0,0.05,0.01 --anchors bike=1.0,0.05,0.01 --anchors pedestrian=1.0,0.05,0.01 > /dev/null
done
run() {
  local name="$1"; shift
  $py "$root/tools/reference/train_lasernet.py" train --data "$data/train" --config "$config" --out "$runs/$name" \
    --steps "$steps" --minutes "$minutes" --threads 1 "${train_args[@]}" "$@" > "$runs/$name.log" 2>&1
  "$tools/convert/lasernet-convert" --checkpoint "$runs/$name/model.pt" --output "$runs/$name/model.lnw" > /dev/null
}
mkdir -p "$runs"
run nll --box-loss nll & run kl-0.50 --box-loss kl --label-scale 0.5 & wait
run kl-0.10 --box-loss kl --label-scale 0.1 & run kl-0.01 --box-loss kl --label-scale 0.01 & wait
run kl-heuristic-uniform --box-loss kl-heuristic --uncertainty-file label_uncertainty_uniform.json &
run kl-heuristic-paper --box-loss kl-heuristic & wait
for name in nll kl-0.50 kl-0.10 kl-0.01 kl-heuristic-uniform kl-heuristic-paper; do
  $py "$root/tools/reference/evaluate_model.py" --model "$runs/$name/model.lnw" --bin "$tools" --work "$runs/$name/eval" \
    --data "$data/val" --json "$runs/$name/eval.json" --plots "$runs/$name/plots" > /dev/null
  # Short runs localise coarsely: also score them at relaxed IoU thresholds.
  "$tools/eval/lasernet-eval" --labels "$runs/$name/eval/merged" --detections "$runs/$name/eval/merged/detections" \
    --iou vehicle=0.5 --iou bike=0.3 --iou pedestrian=0.3 --json "$runs/$name/eval_relaxed.json" > /dev/null
done
$py "$root/tools/reference/ablation_table.py" "$runs"
