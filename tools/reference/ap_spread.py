#!/usr/bin/python3
"""How far a low-precision network's AP lies from fp32's on small held-out sets: the detections a
run of tools/reference/compare_precisions.py left in WORK (WORK/fp32/merged and
WORK/PRECISION/merged, e.g. of --seeds 901-930), split into groups of --group consecutive seeds,
each group scored on its own against true boxes at the paper's IoU (vehicle 0.7, bike and
pedestrian 0.5). Prints per group PRECISION's AP minus fp32's, then per class their mean, standard
deviation and largest magnitude: the spread that a ctest on one such group has to allow.

usage: ap_spread.py --bin BUILD/tools --work WORK [--precision int8] [--group 3]
"""

import argparse
import glob
import os
import re
import shutil
import statistics
import sys

from eval_scores import average_precision

THRESHOLDS = (("vehicle", 0.7), ("bike", 0.5), ("pedestrian", 0.5))


def average_precisions(bin_dir, folder):
    return {cls: 100 * average_precision(bin_dir, folder, cls, iou) for cls, iou in THRESHOLDS}


def group_folder(merged, seeds, folder):
    """A lasernet-eval input of `merged`'s labels and detections of `seeds` only (symbolic links)."""
    shutil.rmtree(folder, ignore_errors=True)
    for sub in ("labels", "detections"):
        os.makedirs(os.path.join(folder, sub))
        for seed in seeds:
            for path in glob.glob(os.path.join(merged, sub, f"s{seed:03d}_*.json")):
                os.symlink(os.path.realpath(path), os.path.join(folder, sub, os.path.basename(path)))
    return folder


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bin", required=True)
    parser.add_argument("--work", required=True)
    parser.add_argument("--precision", default="int8")
    parser.add_argument("--group", type=int, default=3)
    args = parser.parse_args()
    merged = {p: os.path.join(args.work, p, "merged") for p in ("fp32", args.precision)}
    for path in merged.values():
        if not os.path.isdir(os.path.join(path, "detections")):
            sys.exit(f"ap_spread.py: {path} has no detections (run compare_precisions.py --work {args.work})")
    seeds = sorted(
        {
            int(re.match(r"s(\d+)_", os.path.basename(p)).group(1))
            for p in glob.glob(os.path.join(merged["fp32"], "labels", "s*_*.json"))
        }
    )
    if args.group < 1 or len(seeds) < 2 * args.group:
        sys.exit(f"ap_spread.py: {len(seeds)} seeds in {merged['fp32']} make fewer than two groups of {args.group}")
    differences = {cls: [] for cls, _ in THRESHOLDS}
    print(f"| seeds | {' | '.join(f'{cls} {iou}: fp32, {args.precision} - fp32' for cls, iou in THRESHOLDS)} |")
    print("| --- " * (1 + len(THRESHOLDS)) + "|")
    for first in range(0, len(seeds) - args.group + 1, args.group):
        group = seeds[first : first + args.group]
        aps = {
            p: average_precisions(args.bin, group_folder(merged[p], group, os.path.join(args.work, "spread", p)))
            for p in merged
        }
        cells = []
        for cls, _ in THRESHOLDS:
            difference = aps[args.precision][cls] - aps["fp32"][cls]
            differences[cls].append(difference)
            cells.append(f"{aps['fp32'][cls]:.2f}, {difference:+.2f}")
        print(f"| {group[0]}-{group[-1]} | " + " | ".join(cells) + " |", flush=True)
    for cls, values in differences.items():
        print(
            f"{cls}: mean {statistics.mean(values):+.2f}, standard deviation {statistics.pstdev(values):.2f}, "
            f"largest {max(abs(v) for v in values):.2f} points over {len(values)} groups"
        )


if __name__ == "__main__":
    main()
