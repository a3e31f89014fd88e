#!/usr/bin/python3
"""Where a class's boxes go wrong: for each object of that class in the evaluated region (front
90 deg, 70 m, as lasernet-eval scores), the highest-scoring detection of the class whose centre
lies within --radius of the true centre, compared with the simulator's true box; the annotated
label's own error beside it, which is what training was shown.

usage: box_errors.py --detections DIR --heldout DIR --class bike [--radius 1.0]
       box_errors.py --detections DIR --heldout DIR --confusion [--radius 1.0]

--detections: lasernet-detect's per-sweep JSON files, named sSEQ_NNNNNN.json (evaluate_model.py's
and compare_precisions.py's merged/detections); --heldout: the folder holding seqSEQ/
labels/NNNNNN.json (lasernet-sim's output). Length and width are compared long side to long
side (the detector's fusion lists a box long side first) and heading modulo 180 deg, since a box
turned by a half-turn is the same rectangle. Prints medians and 90th percentiles, and the heading
error by the number of LiDAR points on the object.

--confusion: for every class, how many of its objects in the region have a detection of their own
class within --radius, how many only detections of another class (which), and how many none. An
object the detector found but named wrongly costs its class's AP as surely as one it missed, and
only this table tells the two apart.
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
    return (
        center[0] > 0
        and abs(math.degrees(math.atan2(center[1], center[0]))) <= fov_deg / 2
        and math.hypot(*center) <= max_range
    )


def long_side_first(box):
    length, width, heading = box["length"], box["width"], box["heading"]
    return (length, width, heading) if length >= width else (width, length, heading + math.pi / 2)


def errors(box, truth):
    length, width, heading = long_side_first(box)
    t_length, t_width, t_heading = long_side_first(truth)
    return (
        length - t_length,
        width - t_width,
        axis_difference(heading, t_heading),
        math.dist(box["center"], truth["center"]),
    )


def sweeps(detections_dir, heldout_dir):
    """(detections, objects in the evaluated region) per sweep. Raises ValueError naming a missing
    file."""
    files = sorted(glob.glob(os.path.join(detections_dir, "s*_*.json")))
    if not files:
        raise ValueError(f"no sSEQ_NNNNNN.json detection files in {detections_dir}")
    for path in files:
        sequence, sweep = os.path.basename(path)[1 : -len(".json")].split("_")
        label_path = os.path.join(heldout_dir, f"seq{sequence}", "labels", f"{sweep}.json")
        if not os.path.exists(label_path):
            raise ValueError(f"{path} has no labels at {label_path}")
        objects = [o for o in json.load(open(label_path))["objects"] if in_region(o["true_sensor"]["center"])]
        yield json.load(open(path))["detections"], objects


def collect(detections_dir, heldout_dir, cls, radius):
    """Per object of cls in the region: the label's errors, and those of the best detection within
    radius where there is one, with the object's LiDAR points. Raises ValueError naming a missing
    file."""
    found, labelled, points_of_found = [], [], []
    count = 0
    for all_detections, objects in sweeps(detections_dir, heldout_dir):
        count += 1
        detections = [d for d in all_detections if d["class"] == cls]
        for o in objects:
            if o["class"] != cls:
                continue
            truth = o["true_sensor"]
            labelled.append(errors(o["label_sensor"], truth))
            near = [d for d in detections if math.dist(d["center"], truth["center"]) < radius]
            if near:
                found.append(errors(max(near, key=lambda d: d["score"]), truth))
                points_of_found.append(o["points"])
    return count, labelled, found, points_of_found


def confusion(detections_dir, heldout_dir, radius):
    """{true class: {"objects": n, "own": n, "none": n, "only": {other class: n}}} over the objects
    in the region: "own" where a detection of the object's class lies within radius, "only" where
    detections lie within radius but none of its class (counted once per other class present),
    "none" where no detection does; and the number of sweeps."""
    table, count = {}, 0
    for detections, objects in sweeps(detections_dir, heldout_dir):
        count += 1
        for o in objects:
            row = table.setdefault(o["class"], {"objects": 0, "own": 0, "none": 0, "only": {}})
            row["objects"] += 1
            near = {d["class"] for d in detections if math.dist(d["center"], o["true_sensor"]["center"]) < radius}
            if o["class"] in near:
                row["own"] += 1
            elif near:
                for other in near:
                    row["only"][other] = row["only"].get(other, 0) + 1
            else:
                row["none"] += 1
    return table, count


def print_confusion(table, count, radius):
    others = sorted({c for row in table.values() for c in row["only"]} | set(table))
    print(f"{count} sweeps; each object in the region against the detections within {radius} m")
    print("| class | objects | found as itself | " + " | ".join(f"only as {c}" for c in others) + " | none |")
    print("| --- " * (4 + len(others)) + "|")
    for cls in sorted(table):
        row = table[cls]
        cells = [str(row["only"].get(c, 0)) if c != cls else "-" for c in others]
        print(f"| {cls} | {row['objects']} | {row['own']} | " + " | ".join(cells) + f" | {row['none']} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detections", required=True)
    parser.add_argument("--heldout", required=True)
    parser.add_argument("--class", dest="cls")
    parser.add_argument("--confusion", action="store_true")
    parser.add_argument("--radius", type=float, default=1.0)
    args = parser.parse_args()
    if args.confusion == (args.cls is not None):
        sys.exit("box_errors.py: give --class CLASS or --confusion")
    if args.confusion:
        try:
            table, count = confusion(args.detections, args.heldout, args.radius)
        except ValueError as error:
            sys.exit(f"box_errors.py: {error}")
        print_confusion(table, count, args.radius)
        return
    try:
        count, labelled, found, points_of_found = collect(args.detections, args.heldout, args.cls, args.radius)
    except ValueError as error:
        sys.exit(f"box_errors.py: {error}")
    objects = len(labelled)
    if not objects:
        sys.exit(f"box_errors.py: no '{args.cls}' object in the evaluated region of {count} sweeps")
    print(
        f"{args.cls}: {objects} objects in the region of {count} sweeps, {len(found)} with a detection "
        f"within {args.radius} m"
    )
    print(
        "| boxes | length error, median | width error, median | heading error, median / 90th pct. | "
        "centre error, median / 90th pct. |"
    )
    print("| --- | --- | --- | --- | --- |")
    for name, rows in (("labels", labelled), ("detections", found)):
        if not rows:
            continue
        e = np.array(rows)
        heading = np.degrees(np.abs(e[:, 2]))
        print(
            f"| {name} | {np.median(e[:, 0]):+.2f} m | {np.median(e[:, 1]):+.2f} m | "
            f"{np.median(heading):.1f} / {np.percentile(heading, 90):.1f} deg | "
            f"{np.median(e[:, 3]):.2f} / {np.percentile(e[:, 3], 90):.2f} m |"
        )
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
