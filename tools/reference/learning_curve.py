#!/usr/bin/python3
"""Held-out AP against training steps: every model-stepNNNNNN.pt that `train_lasernet.py train
--keep-epochs` wrote, converted and run through the C++ pipeline (evaluate_model.py), scored by
lasernet-eval against the annotated labels and against the simulator's true boxes.

usage: learning_curve.py (--run RUN_DIR | --model M.lnw --steps N) --bin BUILD/tools --work DIR
                         [--seeds 101-103,401-403] [--sweeps 20] [--batch-samples 2] [--markdown FILE]
                         [--threads 2]

--model scores one converted model as the row of N steps instead (the end of another run, for a
curve of final accuracy against run length).

--seeds is a comma-separated list of held-out seed ranges, each scored on its own (simulated once,
deterministically). --batch-samples is the samples per optimizer step, for the samples column.
Prints a markdown table (and writes it to --markdown): per checkpoint and seed range, AP at the
paper's IoU (vehicle 0.7, bike and pedestrian 0.5) and at a looser one (0.5, 0.3, 0.3), each
against true boxes and, in brackets, against the labels.
"""

import argparse
import glob
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
THRESHOLDS = (
    ("vehicle", 0.7),
    ("bike", 0.5),
    ("pedestrian", 0.5),
    ("vehicle", 0.5),
    ("bike", 0.3),
    ("pedestrian", 0.3),
)


def run(command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"learning_curve.py: {' '.join(command)} failed:\n{result.stderr.strip()}")
    return result.stdout


def average_precision(bin_dir, merged, cls, iou, truth, work):
    summary = os.path.join(work, "ap.json")
    run(
        [
            os.path.join(bin_dir, "eval", "lasernet-eval"),
            "--labels",
            merged,
            "--detections",
            os.path.join(merged, "detections"),
            "--iou",
            f"{cls}={iou}",
            "--truth",
            truth,
            "--json",
            summary,
        ]
    )
    return 100 * json.load(open(summary))["classes"][cls]["average_precision"]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--run")
    parser.add_argument("--model")
    parser.add_argument("--steps", type=int)
    parser.add_argument("--bin", required=True)
    parser.add_argument("--work", required=True)
    parser.add_argument("--seeds", default="101-103,401-403")
    parser.add_argument("--sweeps", type=int, default=20)
    parser.add_argument("--batch-samples", type=int, default=2)
    parser.add_argument("--markdown")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    if bool(args.run) == bool(args.model) or bool(args.model) != (args.steps is not None):
        sys.exit("learning_curve.py: give --run RUN_DIR, or --model M.lnw with --steps N")
    os.makedirs(args.work, exist_ok=True)
    if args.model:
        checkpoints = [(args.steps, args.model)]
    else:
        checkpoints = [
            (int(re.search(r"model-step(\d+)\.pt$", c).group(1)), c)
            for c in sorted(glob.glob(os.path.join(args.run, "model-step*.pt")))
        ]
        if not checkpoints:
            sys.exit(f"learning_curve.py: {args.run} has no model-step*.pt (train with --keep-epochs)")
    header = " | ".join(f"{c} {t}" for c, t in THRESHOLDS)
    lines = [f"| steps | samples | held-out seeds | {header} |", "| --- " * (3 + len(THRESHOLDS)) + "|"]
    data = {}
    for step, checkpoint in checkpoints:
        weights = checkpoint
        if not args.model:
            weights = os.path.join(args.work, f"step{step:06d}.lnw")
            run(
                [os.path.join(args.bin, "convert", "lasernet-convert"), "--checkpoint", checkpoint, "--output", weights]
            )
        for seeds in args.seeds.split(","):
            work = os.path.join(args.work, f"step{step:06d}-seeds{seeds}")
            command = [
                sys.executable,
                os.path.join(HERE, "evaluate_model.py"),
                "--model",
                weights,
                "--bin",
                args.bin,
                "--work",
                work,
                "--seeds",
                seeds,
                "--sweeps",
                str(args.sweeps),
                "--threads",
                str(args.threads),
                "--detect-only",
            ]
            if seeds in data:
                command += ["--data", data[seeds]]
            run(command)
            data.setdefault(seeds, os.path.join(work, "heldout"))
            merged = os.path.join(work, "merged")
            cells = [
                f"{average_precision(args.bin, merged, c, t, 'true', work):.1f} "
                f"({average_precision(args.bin, merged, c, t, 'label', work):.1f})"
                for c, t in THRESHOLDS
            ]
            lines.append(f"| {step} | {step * args.batch_samples} | {seeds} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    print(table)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as f:
            f.write(table)


if __name__ == "__main__":
    main()
