#!/usr/bin/python3
"""Prints the ablation table (Markdown) from the eval.json of each run in RUNS_DIR."""

import json
import os
import sys

ROWS = [("nll", "NLL", "0 / 0 / 0"), ("kl-0.50", "KL", "0.50 / 0.50 / 0.50"), ("kl-0.10", "KL", "0.10 / 0.10 / 0.10"),
        ("kl-0.01", "KL", "0.01 / 0.01 / 0.01"),
        ("kl-heuristic-uniform", "KL", "1.00->0.05->0.01 for all"),
        ("kl-heuristic-paper", "KL", "2.00 / 1.00 / 0.50 ->0.05->0.01")]


def main():
    runs = sys.argv[1]
    print("| loss | label scale (vehicle / bike / pedestrian) | AP vehicle | AP bike | AP pedestrian | mean AP | "
          "mean AP, relaxed IoU 0.5 / 0.3 / 0.3 | vehicle calibration gap |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, loss, scale in ROWS:
        path = os.path.join(runs, name, "eval.json")
        if not os.path.exists(path):
            continue
        r = json.load(open(path))
        ap = [100 * r["classes"][c]["average_precision"] for c in ("vehicle", "bike", "pedestrian")]
        gap = r["classes"]["vehicle"]["calibration_gap"]
        relaxed_path = os.path.join(runs, name, "eval_relaxed.json")
        relaxed = "n/a"
        if os.path.exists(relaxed_path):
            rr = json.load(open(relaxed_path))
            relaxed = f"{sum(100 * rr['classes'][c]['average_precision'] for c in ('vehicle', 'bike', 'pedestrian')) / 3:.2f}"
        print(f"| {loss} | {scale} | {ap[0]:.2f} | {ap[1]:.2f} | {ap[2]:.2f} | {sum(ap) / 3:.2f} | {relaxed} | "
              f"{'n/a' if gap is None else f'{gap:.3f}'} |")


if __name__ == "__main__":
    main()
