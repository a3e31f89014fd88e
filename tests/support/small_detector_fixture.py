#!/usr/bin/python3
"""Writes a narrow LaserNet config (every module WIDTH channels, one block, HEIGHT x COLUMNS input)
derived from models/lasernet-64x512.json, and a random KITTI sweep of POINTS points in front of the
sensor, for the shell tests that run the installed or instrumented binaries end to end.

  small_detector_fixture.py --source SRC --out DIR --height H --columns W --width C --points N
                            [--seed S] [--nan-every K]
"""

import argparse
import json

import numpy as np


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--height", type=int, required=True)
    p.add_argument("--columns", type=int, required=True)
    p.add_argument("--width", type=int, required=True)
    p.add_argument("--points", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--nan-every", type=int, default=0, help="make every K-th point's x NaN (0: none)")
    args = p.parse_args()
    config = json.load(open(f"{args.source}/models/lasernet-64x512.json"))
    config["input"].update(height=args.height, width=args.columns)
    for name in config["modules"]:
        config["modules"][name] = {"width": args.width, "blocks": 1}
    json.dump(config, open(f"{args.out}/small.json", "w"))
    rng = np.random.default_rng(args.seed)
    n = args.points
    r, az, el = rng.uniform(3, 60, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-0.4, 0.03, n)
    points = np.stack(
        [r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el), rng.uniform(0, 1, n)], 1
    )
    if args.nan_every > 0:
        points[:: args.nan_every, 0] = np.nan
    points.astype(np.float32).tofile(f"{args.out}/sweep.bin")


if __name__ == "__main__":
    main()
