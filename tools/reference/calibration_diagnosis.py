#!/usr/bin/python3
"""Where the corner distributions' over-confidence comes from: each pixel's own prediction before
fusion, the fused box under the two fusion rules, and the bias of both, against the simulator's
true boxes (or the annotated labels).

usage: calibration_diagnosis.py --folder DIR [--truth true|label] [--match-distance M]

DIR is evaluate_model.py's WORK/merged of a run with --proposals --uncalibrated:
DIR/labels, DIR/detections and DIR/proposals. A detection is paired with the truth box of its class
whose centre is nearest, within --match-distance (1 m); each of its pixels' proposals is scored
against the same box. Corner errors are taken in each prediction's own box frame (along and across
its heading) after pairing corners up to the rectangle's cyclic order, as lasernet-eval does.

Printed per class: calibration of single pixels (their network scale), of the fused box with the
correlated rule (the members' weighted mean scale) and with LaserNet's independent rule
((sum 1 / sigma^2)^-1/2); how the fused corner's error and each rule's scale change with the number
of pixels fused; and the centre's bias towards the sensor (radial component of truth - prediction).
"""

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

LEVELS = np.arange(1, 100) / 100.0
QUANTILES = np.where(LEVELS < 0.5, np.log(2 * LEVELS), -np.log(2 * (1 - LEVELS)))


def corners_of(box):
    c, s = math.cos(box["heading"]), math.sin(box["heading"])
    hl, hw = box["length"] / 2, box["width"] / 2
    return np.array(
        [
            [box["center"][0] + c * a * hl - s * b * hw, box["center"][1] + s * a * hl + c * b * hw]
            for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))
        ]
    )


def box_frame_errors(truth_corners, mean_corners):
    """[8] truth - mean per corner, along and across the mean's heading, corners paired up to the
    rotation of the list that brings them closest."""
    shift = min(
        range(4), key=lambda r: sum(np.hypot(*(truth_corners[(c + r) % 4] - mean_corners[c])) for c in range(4))
    )
    paired = np.array([truth_corners[(c + shift) % 4] for c in range(4)])
    front = (mean_corners[0] + mean_corners[1]) / 2 - (mean_corners[2] + mean_corners[3]) / 2
    heading = math.atan2(front[1], front[0])
    along = np.array([math.cos(heading), math.sin(heading)])
    across = np.array([-along[1], along[0]])
    e = paired - mean_corners
    return np.stack([e @ along, e @ across], 1).reshape(-1)


def figures(errors, scales):
    """Calibration gap, coverage of the central 50% and 90% intervals, median scale and median
    absolute error of corner coordinates with Laplace scales `scales`."""
    z = np.asarray(errors) / np.asarray(scales)
    observed = (z[None, :] <= QUANTILES[:, None]).mean(1)
    return {
        "gap": float(np.abs(observed - LEVELS).mean()),
        "cov50": float((np.abs(z) <= math.log(2)).mean()),
        "cov90": float((np.abs(z) <= math.log(10)).mean()),
        "scale": float(np.median(scales)),
        "abs_error": float(np.median(np.abs(errors))),
        "n": len(z),
    }


def row(name, f):
    return (
        f"| {name} | {f['n']} | {f['gap']:.3f} | {f['cov50']:.3f} | {f['cov90']:.3f} | {f['scale']:.4f} | "
        f"{f['abs_error']:.4f} |"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--folder", required=True)
    parser.add_argument("--truth", default="true", choices=("true", "label"))
    parser.add_argument("--match-distance", type=float, default=1.0)
    args = parser.parse_args()
    key = "true_sensor" if args.truth == "true" else "label_sensor"
    per_class = {}
    for label_path in sorted(glob.glob(os.path.join(args.folder, "labels", "*.json"))):
        name = os.path.basename(label_path)
        detections_path = os.path.join(args.folder, "detections", name)
        proposals_path = os.path.join(args.folder, "proposals", name)
        if not (os.path.exists(detections_path) and os.path.exists(proposals_path)):
            sys.exit(f"calibration_diagnosis.py: {name}: no detections or proposals beside the labels")
        detections = json.load(open(detections_path))
        if detections.get("calibrated"):
            sys.exit(f"calibration_diagnosis.py: {detections_path}: calibrated scales; run with --uncalibrated")
        detections = detections["detections"]
        members = {}
        for p in json.load(open(proposals_path))["proposals"]:
            members.setdefault(p["detection"], []).append(p)
        for obj in json.load(open(label_path))["objects"]:
            truth = obj[key]
            best, best_distance = None, args.match_distance
            for i, d in enumerate(detections):
                distance = math.hypot(d["center"][0] - truth["center"][0], d["center"][1] - truth["center"][1])
                if d["class"] == obj["class"] and distance < best_distance:
                    best, best_distance = i, distance
            if best is None or best not in members:
                continue
            d, own = detections[best], members[best]
            truth_corners = corners_of(truth)
            radial = np.asarray(truth["center"]) / np.linalg.norm(truth["center"])
            pixel_errors = np.stack([box_frame_errors(truth_corners, np.asarray(p["corners"])) for p in own])
            sigmas = np.array([p["scale"] for p in own])
            weights = 1 / sigmas**2
            pixel_centres = np.array([np.asarray(p["corners"]).mean(0) for p in own])
            per_class.setdefault(obj["class"], []).append(
                {
                    "pixels": len(own),
                    "pixel_errors": pixel_errors,
                    "pixel_scales": sigmas,
                    "fused_errors": box_frame_errors(truth_corners, np.asarray(d["corners"])),
                    "correlated": float((weights * sigmas).sum() / weights.sum()),
                    "independent": float(weights.sum() ** -0.5),
                    "fused_radial": float((np.asarray(truth["center"]) - np.asarray(d["center"])) @ radial),
                    "pixel_radial": float(np.median((np.asarray(truth["center"])[None] - pixel_centres) @ radial)),
                }
            )
    for cls, matched in per_class.items():
        print(f"\n## {cls}: {len(matched)} matched objects ({args.truth} boxes)\n")
        print(
            "| prediction | corner coordinates | gap | 50% holds | 90% holds | median scale (m) "
            "| median abs error (m) |\n"
            "| --- | --- | --- | --- | --- | --- | --- |"
        )
        pixel_e = np.concatenate([m["pixel_errors"].reshape(-1) for m in matched])
        pixel_s = np.concatenate([np.repeat(m["pixel_scales"], 8) for m in matched])
        print(row("single pixels, network scale", figures(pixel_e, pixel_s)))
        fused_e = np.concatenate([m["fused_errors"] for m in matched])
        for rule in ("correlated", "independent"):
            print(row(f"fused, {rule} rule", figures(fused_e, np.repeat([m[rule] for m in matched], 8))))
        print(
            "\n| pixels fused | objects | median abs error, pixels (m) | fused (m) | ratio | median pixel scale |"
            " correlated scale | independent scale |\n| --- | --- | --- | --- | --- | --- | --- | --- |"
        )
        for low, high in ((1, 4), (5, 16), (17, 64), (65, 256), (257, 100000)):
            chosen = [m for m in matched if low <= m["pixels"] <= high]
            if not chosen:
                continue
            pe = np.median(np.concatenate([np.abs(m["pixel_errors"]).reshape(-1) for m in chosen]))
            fe = np.median(np.concatenate([np.abs(m["fused_errors"]) for m in chosen]))
            ps = np.median(np.concatenate([m["pixel_scales"] for m in chosen]))
            print(
                f"| {low}-{high} | {len(chosen)} | {pe:.4f} | {fe:.4f} | {fe / pe:.2f} | {ps:.4f} | "
                f"{np.median([m['correlated'] for m in chosen]):.4f} | "
                f"{np.median([m['independent'] for m in chosen]):.4f} |"
            )
        fused_radial = np.array([m["fused_radial"] for m in matched])
        pixel_radial = np.array([m["pixel_radial"] for m in matched])
        print(
            f"\ncentre bias, truth - prediction along the ray from the sensor: fused mean {fused_radial.mean():+.3f} m "
            f"(median {np.median(fused_radial):+.3f}, "
            f"standard error {fused_radial.std() / math.sqrt(len(matched)):.3f});"
            f" per object the median pixel's {np.median(pixel_radial):+.3f} m"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
