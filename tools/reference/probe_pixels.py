#!/usr/bin/python3
"""Per-pixel probe of a trained checkpoint on prepared sequences: where AP cannot say why a class
is missed, this says whether its pixels are misclassified or its boxes are wrong.

usage: probe_pixels.py --checkpoint RUN/model.pt --data DIR [--threads T]

For the occupied pixels of each true class (background included): how many, the share given each
class by the arg-max, and the mean probability of each class. For the pixels inside labels, with
the component the decoder would pick (the largest mixture weight): the median and 90th-percentile
centre error and the median length and width error (predicted minus labelled). Lengths and widths
are compared long side to long side, as the detector's fusion lists a box long side first.
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lasernet_model import VALUES_PER_COMPONENT, LaserNet  # noqa: E402
from train_lasernet import load_split, to_batch  # noqa: E402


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
            batch = to_batch(samples[i: i + 4])
            out = model(batch["image"]).permute(0, 2, 3, 1)
            occupied = batch["occupied"]
            p = torch.softmax(out[..., : len(names)], -1)[occupied].numpy()
            truth = batch["cls"][occupied].numpy()
            for t in range(len(names)):
                mine = truth == t
                confusion[t] += np.bincount(p[mine].argmax(1), minlength=len(names))
                probability_sum[t] += p[mine].sum(0)
            positive = occupied & (batch["cls"] > 0)
            o, xy, label = out[positive], batch["xy"].permute(0, 2, 3, 1)[positive], batch["box"][positive]
            pixel_class = batch["cls"][positive] - 1
            theta = torch.atan2(xy[:, 1], xy[:, 0])
            channel = len(names)
            for c, k in enumerate(components):
                values = o[:, channel: channel + VALUES_PER_COMPONENT * k].reshape(-1, k, VALUES_PER_COMPONENT)
                channel += VALUES_PER_COMPONENT * k
                mine = pixel_class == c
                if not bool(mine.any()):
                    continue
                v = values[mine]
                v = v[torch.arange(len(v)), v[..., 7].argmax(1)]
                ct, st = torch.cos(theta[mine]), torch.sin(theta[mine])
                cx = xy[mine, 0] + ct * v[:, 0] - st * v[:, 1]
                cy = xy[mine, 1] + st * v[:, 0] + ct * v[:, 1]
                length, width = torch.maximum(v[:, 4].abs(), v[:, 5].abs()), torch.minimum(v[:, 4].abs(), v[:, 5].abs())
                label_length = torch.maximum(label[mine, 3], label[mine, 4])
                label_width = torch.minimum(label[mine, 3], label[mine, 4])
                boxes[c].append(np.stack([torch.hypot(cx - label[mine, 0], cy - label[mine, 1]).numpy(),
                                          (length - label_length).numpy(), (width - label_width).numpy(),
                                          label_length.numpy(), label_width.numpy()], 1))
    print("| true class | pixels | " + " | ".join(f"arg-max {n}" for n in names) + " | " +
          " | ".join(f"mean p({n})" for n in names) + " |")
    print("| --- " * (2 + 2 * len(names)) + "|")
    for t, name in enumerate(names):
        pixels = confusion[t].sum()
        share = confusion[t] / max(pixels, 1)
        mean = probability_sum[t] / max(pixels, 1)
        print(f"| {name} | {pixels} | " + " | ".join(f"{100 * s:.1f}%" for s in share) + " | " +
              " | ".join(f"{m:.3f}" for m in mean) + " |")
    print()
    print("| class | pixels | centre error median / p90 (m) | length error median (m) | width error median (m) | "
          "labelled length / width median (m) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for c, parts in boxes.items():
        if not parts:
            continue
        a = np.concatenate(parts)
        print(f"| {names[c + 1]} | {len(a)} | {np.median(a[:, 0]):.2f} / {np.percentile(a[:, 0], 90):.2f} | "
              f"{np.median(a[:, 1]):+.2f} | {np.median(a[:, 2]):+.2f} | {np.median(a[:, 3]):.2f} / {np.median(a[:, 4]):.2f} |")


if __name__ == "__main__":
    sys.exit(main())
