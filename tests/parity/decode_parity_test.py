"""Decoding parity: the detector's decoding (through tests/detector/decode_dump.cpp) against the
reference's torch decode() in float64, on random head values at random points.

usage: /usr/bin/python3 -m pytest tests/parity/decode_parity_test.py --dump BUILD/tests/decode_dump [--work DIR]

Tolerances (float32 engine vs float64 torch): probabilities and mixture weights 1e-6 (softmax of
float logits carries a few ulp of 1); centres 1e-4 m (points up to 85 m from the sensor have float
ulps of 8e-6 m, and the rotation adds a few of them); headings 1e-5 rad; lengths, widths and
sigmas 1e-5 relative. A wrong channel, sign or rotation is off by O(1).
"""

import json
import os
import subprocess

import numpy as np
import torch

from lasernet_model import decode, head_channels
from lasernet_testing import MODELS


def test_decode_parity(dump, work):
    os.makedirs(work, exist_ok=True)
    failures = 0
    for name, components in (("default", [3, 1, 1]), ("four-classes", [2, 4, 1, 3])):
        with open(os.path.join(MODELS, "lasernet-64x512.json"), encoding="utf-8") as f:
            config = json.load(f)
        config["head"] = {"classes": [f"class{i}" for i in range(len(components))], "components": components}
        config_path = os.path.join(work, name + ".json")
        with open(config_path, "w", encoding="utf-8") as f:
            json.dump(config, f)
        rng = np.random.default_rng(len(components))
        n = 4000
        head = (rng.standard_normal((head_channels(config), n)) * 2).astype(np.float32)
        xy = rng.uniform(-60, 60, (n, 2)).astype(np.float32)
        paths = [os.path.join(work, f"{name}-{part}.npy") for part in ("head", "xy", "probabilities", "decoded")]
        np.save(paths[0], head)
        np.save(paths[1], xy)
        subprocess.run([dump, config_path, *paths], check=True)
        probabilities, decoded = decode(torch.from_numpy(head).double(), torch.from_numpy(xy).double(), config)
        ours_p, ours_d = np.load(paths[2]), np.load(paths[3])
        expected_p, expected_d = probabilities.numpy(), decoded.numpy()
        checks = {
            "class probabilities": (np.abs(ours_p - expected_p).max(), 1e-6),
            "centres (m)": (np.abs(ours_d[..., :2] - expected_d[..., :2]).max(), 1e-4),
            "headings (rad)": (np.abs(ours_d[..., 2] - expected_d[..., 2]).max(), 1e-5),
            "sizes and sigmas (relative)": (np.abs(ours_d[..., 3:6] / expected_d[..., 3:6] - 1).max(), 1e-5),
            "mixture weights": (np.abs(ours_d[..., 6] - expected_d[..., 6]).max(), 1e-6),
        }
        for what, (error, tolerance) in checks.items():
            ok = error <= tolerance and ours_d.shape == expected_d.shape
            failures += 0 if ok else 1
            print(f"{'ok  ' if ok else 'FAIL'}  {name}: {what}: max error {error:.2e} (tolerance {tolerance:.0e})")
    assert not failures, f"{failures} decoded value(s) beyond their tolerance"
