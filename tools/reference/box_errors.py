#!/usr/bin/python3
"""Where a class's boxes go wrong: for each object of that class in the evaluated region (front
90 deg, 70 m, as lasernet-eval scores), the highest-scoring detection of the class whose centre
lies within --radius of the true centre, compared with the simulator's true box; the annotated
label's own error beside it, which is what training was shown.

usage: box_errors.py --detections DIR --heldout DIR --class bike [--radius 1.0]

--detections: lasernet-detect's per-sweep JSON files, named sSEQ_NNNNNN.json (evaluate_model.py's
and low_precision_accuracy_test.py's merged/detections); --heldout: the folder holding seqSEQ/
labels/NNNNNN.json (lasernet-sim's output). Length and width are compared long side to long
side (the detector's fusion lists a box long side first) and heading modulo 180 deg, since a box
turned by a half-turn is the same rectangle. Prints medians and 90th percentiles, and the heading
error by the number of LiDAR points on the object.
"""

import argparse
import glob
import json
import math
import os
import sys

import numpy as np


def axis_difference(a, b):
    """a - b modulo 180 deg, in [-90, 90) deg, in radians."""
    return (a - b + math.pi / 2) % math.pi - math.pi / 2


def in_region(center, fov_deg=90.0, max_range=70.0):
    return center[0] > 0 and abs(math.degrees(math.atan2(center[1], center[0]))) <= fov_deg / 2 and \
        math.hypot(*center) <= max_range


def long_side_first(box):
    length, width, heading = box["length"], box["width"], box["heading"]
    return (length, width, heading) if length >= width else (width, length, heading + math.pi / 2)


def errors(box, truth):
    length, width, heading = long_side_first(box)
    t_length, t_width, t_heading = long_side_first(truth)
    return (length - t_length, width - t_width, axis_difference(heading, t_heading),
            math.dist(box["center"], truth["center"]))


def collect(detections_dir, heldout_dir, cls, radius):
    """Per object of cls in the region: the label's errors, and those of the best detection within
    radius where there is one, with the object's LiDAR points. Raises ValueError naming a missing
    file."""
    files = sorted(glob.glob(os.path.join(detections_dir, "s*_*.json")))
    if not files:
        raise ValueError(f"no sSEQ_NNNNNN.json detection files in {detections_dir}")
    found, labelled, points_of_found = [], [], []
    for path in files:
        sequence, sweep = os.path.basename(path)[1:-len(".json")].split("_")
        label_path = os.path.join(heldout_dir, f"seq{sequence}", "labels", f"{sweep}.json")
        if not os.path.exists(label_path):
            raise ValueError(f"{path} has no labels at {label_path}")
        detections = [d for d in json.load(open(path))["detections"] if d["class"] == cls]
        for o in json.load(open(label_path))["objects"]:
            truth = o["true_sensor"]
            if o["class"] != cls or not in_region(truth["center"]):
                continue
            labelled.append(errors(o["label_sensor"], truth))
            near = [d for d in detections if math.dist(d["center"], truth["center"]) < radius]
            if near:
                found.append(errors(max(near, key=lambda d: d["score"]), truth))
                points_of_found.append(o["points"])
    return len(files), labelled, found, points_of_found


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detections", required=True)
    parser.add_argument("--heldout", required=True)
    parser.add_argument("--class", dest="cls", required=True)
    parser.add_argument("--radius", type=float, default=1.0)
    args = parser.parse_args()
    try:
        sweeps, labelled, found, points_of_found = collect(args.detections, args.heldout, args.cls, args.radius)
    except ValueError as error:
        sys.exit(f"box_errors.py: {error}")
    objects = len(labelled)
    if not objects:
        sys.exit(f"box_errors.py: no '{args.cls}' object in the evaluated region of {sweeps} sweeps")
    print(f"{args.cls}: {objects} objects in the region of {sweeps} sweeps, {len(found)} with a detection "
          f"within {args.radius} m")
    print("| boxes | length error, median | width error, median | heading error, median / 90th pct. | "
          "centre error, median / 90th pct. |")
    print("| --- | --- | --- | --- | --- |")
    for name, rows in (("labels", labelled), ("detections", found)):
        if not rows:
            continue
        e = np.array(rows)
        heading = np.degrees(np.abs(e[:, 2]))
        print(f"| {name} | {np.median(e[:, 0]):+.2f} m | {np.median(e[:, 1]):+.2f} m | "
              f"{np.median(heading):.1f} / {np.percentile(heading, 90):.1f} deg | "
              f"{np.median(e[:, 3]):.2f} / {np.percentile(e[:, 3], 90):.2f} m |")
    if found:
        e, points = np.array(found), np.array(points_of_found)
        print("\n| points on the object | detections | heading error, median |")
        print("| --- | --- | --- |")
        for low, high in ((0, 20), (20, 50), (50, 100), (100, 200), (200, None)):
            chosen = (points >= low) & (points < (high if high is not None else np.inf))
            if chosen.any():
                span = f"{low}-{high - 1}" if high is not None else f"{low} or more"
                print(f"| {span} | {int(chosen.sum())} | {np.degrees(np.median(np.abs(e[chosen, 2]))):.1f} deg |")


if __name__ == "__main__":
    main()
