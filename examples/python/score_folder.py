#!/usr/bin/python3
"""Detect every sweep of a lasernet-sim sequence from Python and score the result with lasernet-eval.

usage: PYTHONPATH=build/python score_folder.py SEQUENCE_DIR [MODEL.lnw] [--bin build/tools]
(SEQUENCE_DIR as `lasernet-sim --out SEQUENCE_DIR` writes it)
"""

import argparse
import json
import os
import subprocess

import lasernet

parser = argparse.ArgumentParser()
parser.add_argument("sequence")
parser.add_argument("model", nargs="?", default="models/lasernet-small.lnw")
parser.add_argument("--bin", default="build/tools")
args = parser.parse_args()

detector = lasernet.Detector(args.model, threads=2)
out = os.path.join(args.sequence, "python-detections")
os.makedirs(out, exist_ok=True)
sweeps = sorted(f for f in os.listdir(os.path.join(args.sequence, "sweeps")) if f.endswith(".bin"))
for name in sweeps:
    found = detector.detect(lasernet.read_kitti_bin(os.path.join(args.sequence, "sweeps", name)))
    rows = [
        {key: (value.tolist() if hasattr(value, "tolist") else value) for key, value in d.items()}
        for d in found.to_dicts()
    ]
    with open(os.path.join(out, name[:-4] + ".json"), "w", encoding="utf-8") as f:
        json.dump({"detections": rows, "calibrated": True}, f)
print(f"{len(sweeps)} sweeps detected into {out}")
print(
    subprocess.run(
        [
            os.path.join(args.bin, "eval", "lasernet-eval"),
            "--labels",
            args.sequence,
            "--detections",
            out,
            "--truth",
            "true",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
