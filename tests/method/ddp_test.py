"""Data-parallel training (tools/reference/train_lasernet.py under torchrun) computes what one
process accumulating gradients computes.

usage: /usr/bin/python3 -m pytest tests/method/ddp_test.py [--work DIR]

Two gloo processes of micro-batch 2 against one process accumulating two micro-batches of 2, on the
same synthetic data, 4 Adam steps each: the trained parameters must agree within TOLERANCE. What
may differ is the order of the gradient sums (DistributedDataParallel's all-reduce against
accumulation) and of the threads' partial sums; after Adam's normalisation that moves a parameter
by about 1e-7 of the largest move a step allows (lr x steps = 8e-3). Averaging only one process's
gradient, or summing instead of averaging, moves the updates by O(lr) per step; the negative
control below (one process of one micro-batch per step) must differ by more than 100 x TOLERANCE,
so the comparison can fail. Running statistics of batch norm are per process by design and are not
compared. Also checked: only rank 0 writes the checkpoint and the log, and a resumed run continues
under torchrun.
"""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest
import torch

from lasernet_testing import ROOT, Checks


TRAINER = os.path.join(ROOT, "tools", "reference", "train_lasernet.py")
TOLERANCE = 1e-5  # absolute, in parameter units; the moves are up to 8e-3 (see above)
STEPS = 4
# The rendezvous port, away from torchrun's default 29400 and from other runs of this test.
PORT = 20000 + os.getpid() % 20000
CONFIG = {
    "input": {"channels": 5, "height": 8, "width": 32},
    "modules": {n: {"width": 4, "blocks": 1} for n in ("1a", "2a", "3a", "1b", "2b", "1c")},
    "downsample_stride": [1, 2],
    "upsample_kernel": [1, 4],
    "head": {"classes": ["vehicle", "bike", "pedestrian"], "components": [3, 1, 1]},
}


def write_data(root, samples=16, seed=5):
    """A sequence of range images with a vehicle, a bike and a pedestrian each, in the layout
    train_lasernet.py prepare writes (images, points, labels, label_uncertainty.json)."""
    rng = np.random.default_rng(seed)
    sequence = os.path.join(root, "seq001")
    os.makedirs(os.path.join(sequence, "images"), exist_ok=True)
    os.makedirs(os.path.join(sequence, "labels"), exist_ok=True)
    h, w = CONFIG["input"]["height"], CONFIG["input"]["width"]
    scales = []
    for n in range(samples):
        name = f"{n:06d}"
        angle = np.linspace(-np.pi / 4, np.pi / 4, w)[None, :].repeat(h, 0)
        distance = rng.uniform(5, 30, (h, w))
        points = np.stack([distance * np.cos(angle), distance * np.sin(angle), rng.uniform(-2, 1, (h, w))]).astype(
            np.float32
        )
        image = np.concatenate(
            [distance[None], points[2:3], angle[None], rng.uniform(0, 1, (1, h, w)), np.ones((1, h, w))]
        ).astype(np.float32)
        np.save(os.path.join(sequence, "images", name + ".image.npy"), image)
        np.save(os.path.join(sequence, "images", name + ".points.npy"), points)
        objects = []
        for track, (cls, size) in enumerate(
            (("vehicle", (4.5, 2.0)), ("bike", (1.8, 0.7)), ("pedestrian", (0.7, 0.7)))
        ):
            row, col = rng.integers(0, h), rng.integers(0, w)
            objects.append(
                {
                    "class": cls,
                    "track": track,
                    "label_sensor": {
                        "center": [float(points[0, row, col]), float(points[1, row, col])],
                        "heading": float(rng.uniform(-3, 3)),
                        "length": size[0],
                        "width": size[1],
                    },
                }
            )
            scales.append({"sweep": n, "track": track, "label_scale": float(rng.uniform(0.05, 0.5))})
        with open(os.path.join(sequence, "labels", name + ".json"), "w", encoding="utf-8") as f:
            json.dump({"sweep": n, "objects": objects}, f)
    with open(os.path.join(sequence, "label_uncertainty.json"), "w", encoding="utf-8") as f:
        json.dump(scales, f)


def train(work, name, config, data, processes=1, extra=(), steps=STEPS):
    out = os.path.join(work, name)
    args = [
        TRAINER,
        "train",
        "--data",
        data,
        "--config",
        config,
        "--out",
        out,
        "--steps",
        str(steps),
        "--threads",
        "1",
        "--minutes",
        "10",
        *extra,
    ]
    if processes > 1:
        # --redirects 2 --tee 2: torchrun's default (0) fails on Python 3.11 with PyTorch 1.13 (docs/guide.md).
        command = [
            "torchrun",
            "--nnodes",
            "1",
            "--nproc_per_node",
            str(processes),
            "--redirects",
            "2",
            "--tee",
            "2",
            "--rdzv_backend",
            "c10d",
            "--rdzv_endpoint",
            f"localhost:{PORT}",
            *args,
        ]
    else:
        command = ["/usr/bin/python3", *args]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        pytest.fail(f"{name}: {' '.join(command)}\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}")
    return out, result.stdout


def parameters(run_dir):
    model = torch.load(os.path.join(run_dir, "model.pt"))["state_dict"]
    return {k: v for k, v in model.items() if not k.endswith(("running_mean", "running_var", "num_batches_tracked"))}


def max_difference(a, b):
    return max(float((a[k] - b[k]).abs().max()) for k in a)


def test_data_parallel_training(work):
    os.makedirs(work, exist_ok=True)
    # The trainer appends to a run's log, so runs left by an earlier test in the same --work would
    # add their lines to the count checked below.
    for run in ("ddp", "accumulate", "single"):
        shutil.rmtree(os.path.join(work, run), ignore_errors=True)
    data = os.path.join(work, "data")
    write_data(data)
    config = os.path.join(work, "config.json")
    with open(config, "w", encoding="utf-8") as f:
        json.dump(CONFIG, f)
    check = Checks()

    ddp, ddp_out = train(work, "ddp", config, data, processes=2)
    accumulated, _ = train(work, "accumulate", config, data, extra=("--accumulate", "2"))
    single, _ = train(work, "single", config, data)
    moved = max_difference(parameters(accumulated), parameters(single))
    difference = max_difference(parameters(ddp), parameters(accumulated))
    check(
        f"2 processes x batch 2 against 1 process accumulating 2 x batch 2, {STEPS} steps: max |parameter difference| "
        f"{difference:.2e} (tolerance {TOLERANCE:.0e})",
        difference <= TOLERANCE,
    )
    check(
        f"negative control: 1 process of batch 2 per step differs by {moved:.2e} from the accumulated run "
        f"(must exceed {100 * TOLERANCE:.0e})",
        moved > 100 * TOLERANCE,
    )
    log_lines = open(os.path.join(ddp, "log.txt"), encoding="utf-8").read().splitlines()
    check(
        f"rank 0 alone logs: {len(log_lines)} line(s) for 1 epoch ({log_lines[:1]}); "
        f"'{ddp_out.strip().splitlines()[-1] if ddp_out.strip() else ''}'",
        len(log_lines) == 1 and "step 4" in log_lines[0] and "4 samples per step" in ddp_out,
    )
    resumed, resumed_out = train(work, "ddp", config, data, processes=2, extra=("--resume",), steps=STEPS + 2)
    state = torch.load(os.path.join(resumed, "checkpoint.pt"))
    check(
        f"resumed under torchrun to step {state['step']}",
        "resumed at epoch 1, step 4" in resumed_out and state["step"] == STEPS + 2,
    )
    check.verify()
