#!/usr/bin/python3
"""The label-uncertainty heuristic fitted to the annotation noise of the training data: the
ablation's data row (docs/results.md, "The ablation campaign").

  fit_label_anchors.py --data DATA [--json FILE] [--apply NAME --bin BUILD/tools]

The paper's heuristic gives each label a Laplace scale b(iou) = alpha exp(-beta iou) + gamma from
the IoU of its box with the hull of its track's points, with the three constants set by hand
(lasernet-label-uncertainty's --anchors: b at IoU 0, 0.5 and 1). Here they are set from data:
lasernet-sim's labels carry their true boxes, so every training label's error is known, and per
class alpha, beta and gamma maximise the Laplace likelihood of those errors (the 8 corner
coordinates of the label against the true box's, in the sensor frame, corners paired in the order
closest to the true box's) given each label's IoU, as written by `train_lasernet.py prepare` in
DATA/seqNNN/label_uncertainty.json. Only DATA is read: no held-out sweep informs the fit.

It prints per class the fitted constants, the anchors b(0), b(0.5), b(1), and the mean absolute
corner error in IoU bins beside the fitted scale (for a Laplace, the scale is the mean absolute
error). --json writes them; --apply NAME runs lasernet-label-uncertainty with the fitted anchors on
every DATA/seqNNN, writing DATA/seqNNN/NAME, which the trainer reads with --uncertainty-file NAME.
"""

import argparse
import glob
import json
import math
import os
import subprocess
import sys

import numpy as np
import torch

CLASSES = ("vehicle", "bike", "pedestrian")
IOU_BINS = (0.0, 0.3, 0.5, 0.7, 0.8, 0.9, 1.0001)


def corners(box):
    (x, y), h = box["center"], box["heading"]
    c, s = math.cos(h), math.sin(h)
    half = ((box["length"] / 2, box["width"] / 2), (box["length"] / 2, -box["width"] / 2))
    offsets = [half[0], half[1], (-half[0][0], -half[0][1]), (-half[1][0], -half[1][1])]
    return np.array([[x + c * a - s * b, y + s * a + c * b] for a, b in offsets])


def corner_errors(label, truth):
    """The label's 8 corner coordinates minus the truth's, the label's corners taken from the
    starting corner that lies closest to the truth's (a rectangle may be listed from any)."""
    ours, theirs = corners(label), corners(truth)
    best = min(range(4), key=lambda r: float(np.abs(np.roll(ours, -r, axis=0) - theirs).sum()))
    return (np.roll(ours, -best, axis=0) - theirs).ravel()


def training_labels(data):
    """(class, IoU, |corner errors|) of every label the heuristic scored in DATA's sequences."""
    rows = {cls: ([], []) for cls in CLASSES}
    sequences = sorted(glob.glob(os.path.join(data, "seq*")))
    if not sequences:
        sys.exit(f"fit_label_anchors.py: {data} has no seqNNN folders (train_lasernet.py prepare makes them)")
    for sequence in sequences:
        scored = os.path.join(sequence, "label_uncertainty.json")
        if not os.path.exists(scored):
            sys.exit(f"fit_label_anchors.py: {scored} is missing (lasernet-label-uncertainty writes it)")
        iou = {(r["sweep"], r["track"]): r["iou"] for r in json.load(open(scored))}
        for path in sorted(glob.glob(os.path.join(sequence, "labels", "*.json"))):
            frame = json.load(open(path))
            for o in frame["objects"]:
                key = (frame["sweep"], o["track"])
                if o["class"] in rows and key in iou:
                    rows[o["class"]][0].append(iou[key])
                    rows[o["class"]][1].append(np.abs(corner_errors(o["label_sensor"], o["true_sensor"])))
    return {cls: (np.array(ious), np.array(errors)) for cls, (ious, errors) in rows.items() if ious}


def fit(ious, errors):
    """alpha, beta, gamma maximising sum over labels and coordinates of -log b - |e| / b, with
    b = alpha exp(-beta iou) + gamma; all three kept positive through their logarithms."""
    iou = torch.tensor(ious, dtype=torch.float64)
    absolute = torch.tensor(errors, dtype=torch.float64)
    mean = float(absolute.mean())
    parameters = torch.tensor([math.log(mean), 0.0, math.log(mean / 2)], dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.LBFGS([parameters], max_iter=500, tolerance_grad=1e-12, line_search_fn="strong_wolfe")

    def negative_log_likelihood():
        optimizer.zero_grad()
        alpha, beta, gamma = parameters.exp()
        b = (alpha * torch.exp(-beta * iou) + gamma)[:, None]
        loss = (torch.log(b) + absolute / b).mean()
        loss.backward()
        return loss

    optimizer.step(negative_log_likelihood)
    return [float(v) for v in parameters.detach().exp()]


def scale(constants, iou):
    alpha, beta, gamma = constants
    return alpha * math.exp(-beta * iou) + gamma


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--json")
    parser.add_argument("--apply", metavar="NAME")
    parser.add_argument("--bin")
    args = parser.parse_args()
    if args.apply and not args.bin:
        sys.exit("fit_label_anchors.py: --apply runs lasernet-label-uncertainty: give --bin BUILD/tools")
    fitted = {}
    for cls, (ious, errors) in training_labels(args.data).items():
        constants = fit(ious, errors)
        anchors = [scale(constants, v) for v in (0.0, 0.5, 1.0)]
        fitted[cls] = {"labels": len(ious), "alpha": constants[0], "beta": constants[1], "gamma": constants[2]}
        fitted[cls]["anchors"] = anchors
        print(
            f"{cls}: {len(ious)} labels; b(iou) = {constants[0]:.4f} exp(-{constants[1]:.3f} iou) + "
            f"{constants[2]:.4f}; anchors b(0) {anchors[0]:.4f}, b(0.5) {anchors[1]:.4f}, b(1) {anchors[2]:.4f}"
        )
        print("  | IoU | labels | mean abs corner error (m) | fitted scale at the bin's mean IoU (m) |")
        print("  | --- | --- | --- | --- |")
        for low, high in zip(IOU_BINS[:-1], IOU_BINS[1:]):
            inside = (ious >= low) & (ious < high)
            if inside.any():
                print(
                    f"  | {low:.1f}-{min(high, 1):.1f} | {int(inside.sum())} | {errors[inside].mean():.4f} | "
                    f"{scale(constants, float(ious[inside].mean())):.4f} |"
                )
    if args.json:
        json.dump(fitted, open(args.json, "w"), indent=1)
    if args.apply:
        options = [
            a
            for cls, f in fitted.items()
            for a in ("--anchors", f"{cls}=" + ",".join(f"{b:.6f}" for b in f["anchors"]))
        ]
        for sequence in sorted(glob.glob(os.path.join(args.data, "seq*"))):
            subprocess.run(
                [
                    os.path.join(args.bin, "label_uncertainty", "lasernet-label-uncertainty"),
                    "--sequence",
                    sequence,
                    "--out",
                    os.path.join(sequence, args.apply),
                    *options,
                ],
                check=True,
                capture_output=True,
            )
        print(f"wrote {args.apply} in {len(glob.glob(os.path.join(args.data, 'seq*')))} sequences")


if __name__ == "__main__":
    main()
