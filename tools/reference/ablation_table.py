#!/usr/bin/python3
"""Prints the ablation table (Markdown) from each run in RUNS_DIR: its steps (log.txt), AP at the
strict IoU thresholds (eval.json) and at the relaxed ones (eval_relaxed.json), and the calibration
gap per class."""

import json
import os
import re
import sys

ROWS = [
    ("nll", "NLL", "0 / 0 / 0"),
    ("kl-0.50", "KL", "0.50 / 0.50 / 0.50"),
    ("kl-0.10", "KL", "0.10 / 0.10 / 0.10"),
    ("kl-0.01", "KL", "0.01 / 0.01 / 0.01"),
    ("kl-heuristic-uniform", "KL", "1.00->0.05->0.01 for all"),
    ("kl-heuristic-paper", "KL", "2.00 / 1.00 / 0.50 ->0.05->0.01"),
]


CLASSES = ("vehicle", "bike", "pedestrian")


def average_precisions(path):
    if not os.path.exists(path):
        return None
    r = json.load(open(path))
    return [100 * r["classes"][c]["average_precision"] for c in CLASSES], r


def cells(aps):
    return " | ".join(f"{a:.2f}" for a in aps + [sum(aps) / len(aps)])


def steps_taken(run_dir):
    steps = re.findall(r"\bstep (\d+)", open(os.path.join(run_dir, "log.txt")).read())
    return steps[-1] if steps else "?"


def gap_cell(r, c):
    gap = r["classes"][c]["calibration_gap"]
    return "n/a" if gap is None else f"{gap:.3f}"


def main():
    runs = sys.argv[1]
    print(
        "| loss | label scale (vehicle / bike / pedestrian) | steps | AP vehicle | AP bike | AP pedestrian | mean AP | "
        "relaxed AP vehicle | bike | pedestrian | mean | calibration gap vehicle | bike | pedestrian |"
    )
    print("| --- " * 15 + "|")
    for name, loss, scale in ROWS:
        strict = average_precisions(os.path.join(runs, name, "eval.json"))
        if strict is None:
            continue
        aps, r = strict
        relaxed = average_precisions(os.path.join(runs, name, "eval_relaxed.json"))
        relaxed_cells = cells(relaxed[0]) if relaxed else " | ".join(["n/a"] * 4)
        gaps = " | ".join(gap_cell(r, c) for c in CLASSES)
        print(
            f"| {loss} | {scale} | {steps_taken(os.path.join(runs, name))} | {cells(aps)} | {relaxed_cells} | {gaps} |"
        )


if __name__ == "__main__":
    main()
