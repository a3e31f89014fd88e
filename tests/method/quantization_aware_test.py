"""tools/reference/quantization_aware.py computes what the engine's int8 plan computes, and
train_lasernet.py train --quantization-aware trains through it.

The shipped model, calibrated by lasernet-quantize on 4 simulator sweeps of their own (seed 301),
runs on 2 held-out sweeps (seed 101) in the engine at fp32 and int8 (lasernet-infer) and in
FakeQuantLaserNet. Both quantized networks round the same values, but their fp32 sums differ in
order, so a value near a rounding midpoint can land one step apart, and that difference travels
on: exact agreement is not expected. What is: the fake-quantized head differs from the engine's
int8 head by at most AGREEMENT of the int8 network's own change from fp32 (2026-12-21: 0.12 on the
shipped model, 0.14 on a 14,400-step one), and changes fp32's head by the same amount within 10%
(measured: 0.04%). Simulating the activations alone (weights unquantized) must miss the bound
(measured: 0.91 of int8's change away from it): what the bound resolves includes the weights'
quantization.

Then 2 steps of --quantization-aware training on one prepared simulator sequence: the trained
parameters moved, lasernet-convert takes the result, and a weight file without activation scales
is refused by name. Skipped (exit 77 for ctest) where the CPU cannot run int8.

usage: /usr/bin/python3 -m pytest tests/method/quantization_aware_test.py --bin BUILD/tools [--work DIR]
"""

import glob
import os
import shutil
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from lasernet_model import LaserNet
from lasernet_testing import ROOT, Checks
from quantization_aware import FakeQuantLaserNet, load_weights, read_weight_file


MODEL = os.path.join(ROOT, "models", "lasernet-small.lnw")
CONFIG = os.path.join(ROOT, "models", "lasernet-small-64x512.json")
TRAIN = os.path.join(ROOT, "tools", "reference", "train_lasernet.py")
AGREEMENT = 0.25


def run(command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        pytest.fail(f"{' '.join(command)}\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}")
    return result


def relative_rms(reference, other):
    return float(torch.sqrt(((reference - other) ** 2).mean() / (reference**2).mean()))


def test_quantization_aware(bin_dir, work):
    args = SimpleNamespace(bin=bin_dir, work=work)
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    tool = lambda *name: os.path.join(args.bin, *name)  # noqa: E731
    work = lambda *name: os.path.join(args.work, *name)  # noqa: E731
    check = Checks()

    run([tool("sim", "lasernet-sim"), "--out", work("calibration"), "--sweeps", "4", "--seed", "301"])
    run([tool("sim", "lasernet-sim"), "--out", work("heldout"), "--sweeps", "2", "--seed", "101"])
    quantized = work("lasernet-small-int8.lnw")
    run(
        [
            tool("quantize", "lasernet-quantize"),
            "--model",
            MODEL,
            "--calibration",
            work("calibration", "sweeps"),
            "--output",
            quantized,
            "--threads",
            "2",
        ]
    )
    run(
        [
            tool("project", "lasernet-project"),
            "--config",
            MODEL,
            "--sweeps",
            work("heldout", "sweeps"),
            "--out",
            work("images"),
        ]
    )
    images = np.stack([np.load(p) for p in sorted(glob.glob(work("images", "*.image.npy")))]).astype(np.float32)
    np.save(work("input.npy"), images)
    heads = {}
    for precision, model in (("fp32", MODEL), ("int8", quantized)):
        command = [
            tool("infer", "lasernet-infer"),
            "--model",
            model,
            "--input",
            work("input.npy"),
            "--output",
            work(f"{precision}.npy"),
            "--precision",
            precision,
            "--threads",
            "2",
        ]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0 and "needs" in result.stderr:
            pytest.skip(result.stderr.strip())
        run(command)
        heads[precision] = torch.from_numpy(np.load(work(f"{precision}.npy")))

    config, parameters, scales = read_weight_file(quantized)
    model = LaserNet(config)
    load_weights(model, parameters, quantized)
    model.eval()
    torch.set_num_threads(2)
    with torch.no_grad():
        fake = FakeQuantLaserNet(model, scales)(torch.from_numpy(images))
        activations_only = FakeQuantLaserNet(model, scales, quantize_weights=False)(torch.from_numpy(images))
    change = relative_rms(heads["fp32"], heads["int8"])
    check(
        f"the engine's int8 head differs from fp32's by {100 * change:.2f}% (relative RMS): "
        "there is a quantization to simulate",
        change > 1e-3,
    )
    agreement = relative_rms(heads["int8"], fake)
    check(
        f"fake-quantized head against the engine's int8 head: {100 * agreement:.3f}%, {agreement / change:.2f} of "
        f"int8's change (at most {AGREEMENT})",
        agreement <= AGREEMENT * change,
    )
    fake_change = relative_rms(heads["fp32"], fake)
    check(
        f"fake quantization changes fp32's head by {100 * fake_change:.3f}%, the engine's int8 by "
        f"{100 * change:.3f}% (within 10%)",
        abs(fake_change / change - 1) <= 0.1,
    )
    missed = relative_rms(heads["int8"], activations_only)
    check(
        f"negative control: the activations alone, weights unquantized, differ from the engine's int8 by "
        f"{missed / change:.2f} of its change (must exceed {AGREEMENT})",
        missed > AGREEMENT * change,
    )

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
    out = work("qat")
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
            "2",
            "--threads",
            "2",
            "--lr",
            "1e-3",
            "--quantization-aware",
            quantized,
        ]
    )
    trained = torch.load(os.path.join(out, "model.pt"))["state_dict"]
    moved = max(float((trained[k] - parameters[k]).abs().max()) for k in parameters)
    check(f"2 quantization-aware steps moved the parameters by up to {moved:.2e}", moved > 0)
    run(
        [
            tool("convert", "lasernet-convert"),
            "--checkpoint",
            os.path.join(out, "model.pt"),
            "--output",
            work("qat.lnw"),
        ]
    )
    refused = subprocess.run(
        [
            sys.executable,
            TRAIN,
            "train",
            "--data",
            data,
            "--config",
            CONFIG,
            "--out",
            work("refused"),
            "--steps",
            "1",
            "--quantization-aware",
            MODEL,
        ],
        capture_output=True,
        text=True,
    )
    check(
        f"a file without activation scales is refused: {refused.stderr.strip()[-200:]}",
        refused.returncode != 0 and "has no activation scales" in refused.stderr,
    )
    check.verify()
