#!/usr/bin/python3
"""The held-out calibration table of docs/results.md: for one or more detection folders (each
evaluate_model.py's WORK/merged), lasernet-eval against the true boxes and against the labels, and
per class the AP at the class's IoU with the calibration figures of all corner coordinates, each
with its bootstrap 95% interval.

usage: calibration_table.py --bin BUILD/tools NAME=FOLDER [NAME=FOLDER ...]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

CLASSES = ("vehicle", "bike", "pedestrian")


def summary(bin_dir, folder, truth):
    with tempfile.TemporaryDirectory() as work:
        path = os.path.join(work, "summary.json")
        subprocess.run(
            [
                os.path.join(bin_dir, "eval", "lasernet-eval"),
                "--labels",
                folder,
                "--detections",
                os.path.join(folder, "detections"),
                "--truth",
                truth,
                "--json",
                path,
            ],
            check=True,
            capture_output=True,
        )
        return json.load(open(path))


def cell(figure, digits=3):
    low, high = figure["interval_95"]
    return f"{figure['value']:.{digits}f} ({low:.{digits}f}-{high:.{digits}f})"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bin", required=True)
    parser.add_argument("folders", nargs="+", metavar="NAME=FOLDER")
    args = parser.parse_args()
    print(
        "| set | class | truth | AP (%) | gap | 50% interval holds | 90% interval holds | median scale (m) | "
        "mean NLL (nats) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    for item in args.folders:
        name, _, folder = item.partition("=")
        if not folder:
            sys.exit(f"calibration_table.py: '{item}' is not NAME=FOLDER")
        for truth in ("true", "label"):
            s = summary(args.bin, folder, truth)
            for cls in CLASSES:
                c = s["classes"].get(cls)
                if c is None or "calibration" not in c:
                    continue
                cal = c["calibration"]["all"]
                print(
                    f"| {name} | {cls} | {truth} | {100 * c['average_precision']:.2f} | {cell(cal['gap'])} | "
                    f"{cell(cal['coverage_50'])} | {cell(cal['coverage_90'])} | {cell(cal['median_scale'], 4)} | "
                    f"{cell(cal['mean_nll'], 2)} |"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
