"""train_lasernet.py train --init-weights M.lnw starts from a converted model, and --warmup ramps
the learning rate of its fresh optimizer.

One Adam step from the shipped model on one prepared simulator sequence. Adam's first update is
exactly lr x sign(gradient) for every parameter whose gradient is well above its epsilon (1e-8),
so the largest move of any parameter is the step's learning rate, whatever the data: with
--lr 1e-3 --warmup 4 that is 2.5e-4, and every parameter starts within it of the file's value
(a random start is some 1e-2 away). The negative control, --warmup 0, must move a parameter by
the whole 1e-3, so the bound can fail. Batch norm's running statistics move by the momentum in
training mode and are not parameters; they are not compared. A configuration whose network
differs from the file's is refused by naming the section that differs.

usage: /usr/bin/python3 -m pytest tests/method/init_weights_test.py --bin BUILD/tools [--work DIR]
"""

import json
import math
import os
import shutil
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from lasernet_testing import ROOT, Checks
from quantization_aware import read_weight_file


TRAIN = os.path.join(ROOT, "tools", "reference", "train_lasernet.py")
MODEL = os.path.join(ROOT, "models", "lasernet-small.lnw")
CONFIG = os.path.join(ROOT, "models", "lasernet-small-64x512.json")

LR = 1e-3
WARMUP = 4


def run(command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        pytest.fail(f"{' '.join(command)}\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}")
    return result


def moves(out, parameters, bound):
    """The largest move of a learned parameter, and the largest by which a move exceeds `bound`
    beyond one float32 spacing of the weight (the stored weights are rounded: a weight of 2 holds
    a move of 2.5e-4 only to 2.4e-7)."""
    trained = torch.load(os.path.join(out, "model.pt"))["state_dict"]
    largest, excess = 0.0, -math.inf
    for name in (k for k in parameters if "running_" not in k):
        before = parameters[name].double()
        move = (trained[name].double() - before).abs()
        spacing = torch.from_numpy(np.spacing(before.abs().float().numpy())).double()
        largest = max(largest, float(move.max()))
        excess = max(excess, float((move - bound - spacing).max()))
    return largest, excess


def test_init_weights(bin_dir, work):
    args = SimpleNamespace(bin=bin_dir, work=work)
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    work = lambda *name: os.path.join(args.work, *name)  # noqa: E731
    check = Checks()

    data = work("data")
    run(
        [
            sys.executable,
            TRAIN,
            "prepare",
            "--bin",
            args.bin,
            "--data",
            data,
            "--config",
            CONFIG,
            "--seeds",
            "7",
            "--sweeps",
            "2",
        ]
    )
    _, parameters, _ = read_weight_file(MODEL)
    bound = LR / WARMUP
    measured = {}
    for warmup in (WARMUP, 0):
        out = work(f"warmup{warmup}")
        run(
            [
                sys.executable,
                TRAIN,
                "train",
                "--data",
                data,
                "--config",
                CONFIG,
                "--out",
                out,
                "--steps",
                "1",
                "--threads",
                "2",
                "--lr",
                str(LR),
                "--warmup",
                str(warmup),
                "--init-weights",
                MODEL,
            ]
        )
        measured[warmup] = moves(out, parameters, bound)
    largest, excess = measured[WARMUP]
    check(
        f"one step of warmup {WARMUP} from {os.path.basename(MODEL)} moved a parameter by at most {largest:.6e}, "
        f"the first step's rate {bound:.6e} (beyond it by one float32 spacing of the weight or less: "
        f"{excess:.1e})",
        excess <= 0 and largest >= bound * (1 - 1e-3),
    )
    check(
        f"negative control: without warmup the same step moves a parameter by {measured[0][0]:.6e}",
        measured[0][1] > bound,
    )

    other = json.load(open(CONFIG))
    other["modules"]["1a"]["width"] += 8
    json.dump(other, open(work("wider.json"), "w"))
    refused = subprocess.run(
        [
            sys.executable,
            TRAIN,
            "train",
            "--data",
            data,
            "--config",
            work("wider.json"),
            "--out",
            work("refused"),
            "--steps",
            "1",
            "--init-weights",
            MODEL,
        ],
        capture_output=True,
        text=True,
    )
    check(
        f"another network's configuration is refused: {refused.stderr.strip()[-300:]}",
        refused.returncode != 0 and "differ in modules" in refused.stderr,
    )
    check.verify()
