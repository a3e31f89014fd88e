#!/usr/bin/python3
"""Held-out accuracy of a model through the C++ pipeline: lasernet-detect on every sweep of the
held-out simulator sequences, then lasernet-eval (AP per class, calibration) over all of them.

usage: evaluate_model.py --model M.lnw --bin BUILD/tools --work DIR [--seeds 101-103] [--sweeps 20]
                         [--data DIR] [--plots DIR] [--json FILE] [--precision fp32|bf16|int8] [--detect-only]
                         [--truth label|true] [--uncalibrated] [--proposals] [--poses]

Without --data the held-out sequences are simulated here (lasernet-sim is deterministic for a
seed, so the set is fixed). --detect-only stops before lasernet-eval, for a caller that scores the
detections (in WORK/merged) at thresholds of its own. --uncalibrated gives the fused scales
without the model's scale maps (what lasernet-calibrate fits on); --proposals also keeps every
pixel's proposal in WORK/merged/proposals (calibration_diagnosis.py reads them). --poses runs each
sequence with its poses.txt (lasernet-detect --poses): boxes face the way their tracks move.
"""

import argparse
import glob
import os
import subprocess
import sys

from seed_ranges import seeds_of


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", required=True)
    parser.add_argument("--bin", required=True)
    parser.add_argument("--work", required=True)
    parser.add_argument("--data")
    parser.add_argument("--seeds", default="101-103")
    parser.add_argument("--sweeps", type=int, default=20)
    parser.add_argument("--plots")
    parser.add_argument("--json")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--precision", default="fp32")
    parser.add_argument("--detect-only", action="store_true")
    parser.add_argument("--truth", default="label", choices=("label", "true"))
    parser.add_argument("--uncalibrated", action="store_true")
    parser.add_argument("--proposals", action="store_true")
    parser.add_argument("--poses", action="store_true")
    args = parser.parse_args()
    try:
        seeds = seeds_of(args.seeds)
    except ValueError as error:
        sys.exit(f"evaluate_model.py: --seeds: {error}")
    data = args.data or os.path.join(args.work, "heldout")
    merged = os.path.join(args.work, "merged")
    for sub in ("labels", "sweeps", "detections") + (("proposals",) if args.proposals else ()):
        os.makedirs(os.path.join(merged, sub), exist_ok=True)
    for seed in seeds:
        sequence = os.path.join(data, f"seq{seed:03d}")
        if not os.path.exists(os.path.join(sequence, "labels")):
            subprocess.run(
                [
                    os.path.join(args.bin, "sim", "lasernet-sim"),
                    "--out",
                    sequence,
                    "--sweeps",
                    str(args.sweeps),
                    "--seed",
                    str(seed),
                ],
                check=True,
                capture_output=True,
            )
        # One lasernet-detect over the sequence's folder: loading and planning the model once is
        # most of what a run per sweep would take.
        detected = os.path.join(args.work, "detections", f"seq{seed:03d}")
        proposed = os.path.join(args.work, "proposals", f"seq{seed:03d}")
        subprocess.run(
            [
                os.path.join(args.bin, "detect", "lasernet-detect"),
                "--model",
                args.model,
                "--input",
                os.path.join(sequence, "sweeps"),
                "--output",
                detected,
                "--threads",
                str(args.threads),
                "--precision",
                args.precision,
            ]
            + (["--uncalibrated"] if args.uncalibrated else [])
            + (["--proposals", proposed] if args.proposals else [])
            + (["--poses", os.path.join(sequence, "poses.txt")] if args.poses else []),
            check=True,
        )
        for label in sorted(glob.glob(os.path.join(sequence, "labels", "*.json"))):
            stem = os.path.basename(label)[:-5]
            name = f"s{seed:03d}_{stem}"
            sweep = os.path.join(sequence, "sweeps", stem + ".bin")
            for src, dst in (
                (label, os.path.join(merged, "labels", name + ".json")),
                (sweep, os.path.join(merged, "sweeps", name + ".bin")),
            ):
                if not os.path.exists(dst):
                    os.symlink(os.path.abspath(src), dst)
            os.replace(os.path.join(detected, stem + ".json"), os.path.join(merged, "detections", name + ".json"))
            if args.proposals:
                os.replace(os.path.join(proposed, stem + ".json"), os.path.join(merged, "proposals", name + ".json"))
    if args.detect_only:
        return 0
    command = [
        os.path.join(args.bin, "eval", "lasernet-eval"),
        "--labels",
        merged,
        "--detections",
        os.path.join(merged, "detections"),
        "--truth",
        args.truth,
    ]
    if args.plots:
        command += ["--plots", args.plots]
    if args.json:
        command += ["--json", args.json]
    print(subprocess.run(command, check=True, capture_output=True, text=True).stdout)


if __name__ == "__main__":
    sys.exit(main())
