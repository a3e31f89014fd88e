#!/usr/bin/python3
"""Per-pixel probe of a trained checkpoint on prepared sequences: where AP cannot say why a class
is missed, this says whether its pixels are misclassified or its boxes are wrong.

usage: probe_pixels.py --checkpoint RUN/model.pt --data DIR [--threads T]

For the occupied pixels of each true class (background included): how many, the share given each
class by the arg-max, and the mean probability of each class. For the pixels inside labels, with
the component the decoder would pick (the largest mixture weight), decoded by
lasernet_model.decode: the median and 90th-percentile centre error and the median length and width
error (predicted minus labelled). Lengths and widths are compared long side to long side, as the
detector's fusion lists a box long side first.
"""

import argparse
import json
import sys

import numpy as np
import torch

from lasernet_model import LaserNet, decode
from train_lasernet import load_split, to_batch


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    state = torch.load(args.checkpoint)
    config = json.loads(state["config"])
    model = LaserNet(config)
    model.load_state_dict(state["state_dict"])
    model.eval()
    names = ["background"] + config["head"]["classes"]
    components = config["head"]["components"]
    confusion = np.zeros((len(names), len(names)), dtype=np.int64)
    probability_sum = np.zeros((len(names), len(names)))
    boxes = {c: [] for c in range(len(components))}
    samples = load_split(args.data, config)
    with torch.no_grad():
        for i in range(0, len(samples), 4):
            batch = to_batch(samples[i : i + 4])
            out = model(batch["image"]).permute(0, 2, 3, 1)
            occupied = batch["occupied"]
            head = out[occupied].T
            points = batch["xy"].permute(0, 2, 3, 1)[occupied]
            probabilities, decoded = decode(head, points, config)
            p = probabilities.numpy()
            truth = batch["cls"][occupied].numpy()
            for t in range(len(names)):
                mine = truth == t
                confusion[t] += np.bincount(p[mine].argmax(1), minlength=len(names))
                probability_sum[t] += p[mine].sum(0)
            label = batch["box"][occupied]
            first = 0
            for c, k in enumerate(components):
                mine = torch.from_numpy(truth == c + 1)
                own = decoded[mine, first : first + k]
                first += k
                if not bool(mine.any()):
                    continue
                box = own[torch.arange(len(own)), own[..., 6].argmax(1)]
                length, width = torch.maximum(box[:, 3], box[:, 4]), torch.minimum(box[:, 3], box[:, 4])
                label_length = torch.maximum(label[mine, 3], label[mine, 4])
                label_width = torch.minimum(label[mine, 3], label[mine, 4])
                centre_error = torch.hypot(box[:, 0] - label[mine, 0], box[:, 1] - label[mine, 1])
                boxes[c].append(
                    np.stack(
                        [
                            centre_error.numpy(),
                            (length - label_length).numpy(),
                            (width - label_width).numpy(),
                            label_length.numpy(),
                            label_width.numpy(),
                        ],
                        1,
                    )
                )
    print(
        "| true class | pixels | "
        + " | ".join(f"arg-max {n}" for n in names)
        + " | "
        + " | ".join(f"mean p({n})" for n in names)
        + " |"
    )
    print("| --- " * (2 + 2 * len(names)) + "|")
    for t, name in enumerate(names):
        pixels = confusion[t].sum()
        share = confusion[t] / max(pixels, 1)
        mean = probability_sum[t] / max(pixels, 1)
        print(
            f"| {name} | {pixels} | "
            + " | ".join(f"{100 * s:.1f}%" for s in share)
            + " | "
            + " | ".join(f"{m:.3f}" for m in mean)
            + " |"
        )
    print()
    print(
        "| class | pixels | centre error median / p90 (m) | length error median (m) | width error median (m) | "
        "labelled length / width median (m) |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for c, parts in boxes.items():
        if not parts:
            continue
        a = np.concatenate(parts)
        print(
            f"| {names[c + 1]} | {len(a)} | {np.median(a[:, 0]):.2f} / {np.percentile(a[:, 0], 90):.2f} | "
            f"{np.median(a[:, 1]):+.2f} | {np.median(a[:, 2]):+.2f} | "
            f"{np.median(a[:, 3]):.2f} / {np.median(a[:, 4]):.2f} |"
        )


if __name__ == "__main__":
    sys.exit(main())
