"""ONNX route end to end: PyTorch modules -> torch.onnx.export -> lasernet-convert --onnx ->
lasernet-infer, compared with PyTorch's own forward pass; and ONNX models that must be refused.

usage: /usr/bin/python3 -m pytest tests/parity/onnx_parity_test.py --bin BUILD/tools [--work DIR] [--emulated]

Pass criterion: max |engine - reference| <= 1e-4 * max |reference|, the checkpoint parity test's
(parity_test.py says why 1e-4: the fp32 engine's own error is near 1e-6 of the output, a wrong layer
moves it by O(1)). The reference is the module in float64 on the same float32 weights; the exporter
folds batch norm into the convolutions in float32 before the engine sees them, which moves the
output by about 1e-7 of its magnitude, far inside the tolerance.

Cases: the reference LaserNet at opsets 11 and 17, exported with fixed sizes (the exporter writes
the crops' ends as constants) and with dynamic height and width (Shape, Gather and Unsqueeze chains
feeding each Slice, which the importer evaluates), run at the export size and at other widths,
including an odd one whose up-sampled maps really are cropped; two networks that the configuration
cannot describe (an extra skip connection into the head, and a different aggregation tree with
other block counts and a convolution with a bias and no batch norm); and the plan: the imported
reference LaserNet runs the same steps with the same kernels as the checkpoint-converted one, at
fp32, bf16 and int8 (both calibrated by lasernet-quantize on the shipped sample sweep).
"""

import copy
import json
import os
import time

import numpy as np
import onnx
import torch
from torch import nn

import parity_test
from lasernet_model import (
    AggregationModule,
    ExtractionModule,
    LaserNet,
    detector_config,
    head_channels,
    randomize,
)
from lasernet_testing import ROOT, tool
from parity_test import full_config, run, small_config

TOLERANCE = 1e-4
SAMPLE_SWEEP = os.path.join(ROOT, "models", "sample", "000000.bin")


class SkipHeadLaserNet(LaserNet):
    """The reference LaserNet with an extra skip connection: the head reads 1c and 1a together."""

    def __init__(self, config):
        super().__init__(config)
        m = config["modules"]
        self.head = nn.Conv2d(m["1c"]["width"] + m["1a"]["width"], head_channels(config), 1)

    def forward(self, x):
        f1a, f1c = self.features(x)
        return self.head(torch.cat([f1c, f1a], dim=1))


class ChainLaserNet(nn.Module):
    """Another aggregation tree: four extraction levels and a chain of three aggregations (coarse to
    fine) instead of the 1b/2b/1c tree, with block counts 3, 1, 2, 1 / 2, 1, 3, and a 3x3
    convolution with a bias and no batch norm before the head."""

    def __init__(
        self, config, widths=(16, 24, 32, 32), agg_widths=(32, 24, 16), blocks=(3, 1, 2, 1), agg_blocks=(2, 1, 3)
    ):
        super().__init__()
        c = config["input"]["channels"]
        stride, kernel = (1, 2), (1, 4)
        self.extract = nn.ModuleList()
        for i, (w, b) in enumerate(zip(widths, blocks)):
            self.extract.append(
                ExtractionModule(c if i == 0 else widths[i - 1], w, b, (1, 1) if i == 0 else stride, 1e-5)
            )
        self.aggregate = nn.ModuleList()
        coarse = widths[-1]
        for i, (w, b) in enumerate(zip(agg_widths, agg_blocks)):
            fine = widths[-2 - i]
            self.aggregate.append(AggregationModule(fine, coarse, w, b, stride, kernel, 1e-5))
            coarse = w
        self.smooth = nn.Conv2d(coarse, coarse, 3, padding=1, bias=True)
        self.head = nn.Conv2d(coarse, head_channels(config), 1)

    def forward(self, x):
        levels = []
        for module in self.extract:
            x = module(x)
            levels.append(x)
        y = levels[-1]
        for i, module in enumerate(self.aggregate):
            y = module(levels[-2 - i], y)
        return self.head(torch.relu(self.smooth(y)))


def export(model, path, opset, height, width, channels, dynamic):
    x = torch.zeros(1, channels, height, width)
    kwargs = {}
    if dynamic:
        kwargs["dynamic_axes"] = {"range_image": {2: "height", 3: "width"}, "head": {2: "height", 3: "width"}}
    torch.onnx.export(model, x, path, opset_version=opset, input_names=["range_image"], output_names=["head"], **kwargs)


class Harness(parity_test.Harness):
    def write_config(self, name, config):
        path = self.path(name + ".json")
        with open(path, "w", encoding="utf-8") as f:
            json.dump(config, f)
        return path

    def convert_onnx(self, name, onnx_path, config):
        weights = self.path(name + ".lnw")
        result = run(
            [self.convert, "--onnx", onnx_path, "--config", self.write_config(name, config), "--output", weights]
        )
        return weights, result

    def infer_npy(self, weights, x, name, precision="fp32"):
        input_path, output_path = self.path(name + "-x.npy"), self.path(name + "-y.npy")
        np.save(input_path, x[0])
        result = run(
            [
                self.infer,
                "--model",
                weights,
                "--input",
                input_path,
                "--output",
                output_path,
                "--threads",
                "2",
                "--verbose",
                "--precision",
                precision,
            ]
        )
        return (np.load(output_path)[None] if result.returncode == 0 else None), result

    def parity(self, name, model, config, opset, dynamic, export_width, widths, seed=1):
        start = time.time()
        model = randomize(model, seed).eval()
        channels, height = config["input"]["channels"], config["input"]["height"]
        onnx_path = self.path(name + ".onnx")
        export(model, onnx_path, opset, height, export_width, channels, dynamic)
        given = detector_config(config)
        given["input"] = dict(given["input"], width=export_width)
        weights, converted = self.convert_onnx(name, onnx_path, given)
        if converted.returncode != 0:
            self.check(False, f"{name}: lasernet-convert --onnx failed: {converted.stderr.strip()}")
            return
        for width in widths:
            x = np.random.default_rng(seed + width).standard_normal((1, channels, height, width)).astype(np.float32)
            ours, inferred = self.infer_npy(weights, x, f"{name}-{width}")
            if ours is None:
                self.check(False, f"{name} at {height}x{width}: lasernet-infer failed: {inferred.stderr.strip()}")
                continue
            with torch.no_grad():
                expected = copy.deepcopy(model).double()(torch.from_numpy(x).double()).numpy()
            if ours.shape != expected.shape:
                self.check(False, f"{name} at {height}x{width}: output shape {ours.shape}, PyTorch {expected.shape}")
                continue
            scale = float(np.abs(expected).max())
            error = float(np.abs(ours.astype(np.float64) - expected).max())
            self.check(
                error <= TOLERANCE * scale,
                f"{name} (opset {opset}, {'dynamic' if dynamic else 'fixed'} export at {height}x{export_width}) "
                f"at {height}x{width}: max |diff| {error:.3g} = {error / scale:.2e} of max |out| {scale:.3g} "
                f"({converted.stdout.strip().split(':')[1].split(' from')[0].strip()}; {time.time() - start:.1f} s)",
            )

    def same_plan_as_checkpoint(self, config):
        """The imported graph goes through the same folding, fusion and per-layer plan: the steps
        (kind, layout, type and kernel of each) equal the checkpoint-converted model's, in order."""
        model = randomize(LaserNet(config), 3).eval()
        onnx_path, checkpoint = self.path("plan.onnx"), self.path("plan.pt")
        export(
            model, onnx_path, 17, config["input"]["height"], config["input"]["width"], config["input"]["channels"], True
        )
        torch.save(model.state_dict(), checkpoint)
        imported, converted = self.convert_onnx("plan-onnx", onnx_path, detector_config(config))
        configured = self.path("plan-checkpoint.lnw")
        converted2 = run(
            [
                self.convert,
                "--checkpoint",
                checkpoint,
                "--config",
                self.write_config("plan-checkpoint", config),
                "--output",
                configured,
            ]
        )
        if converted.returncode != 0 or converted2.returncode != 0:
            self.check(False, f"plan: conversion failed: {converted.stderr.strip()} {converted2.stderr.strip()}")
            return
        x = (
            np.random.default_rng(5)
            .standard_normal((1, config["input"]["channels"], config["input"]["height"], 256))
            .astype(np.float32)
        )
        calibrated = []
        for weights in (imported, configured):
            calibrated.append(weights.replace(".lnw", "-int8.lnw"))
            quantized = run(
                [self.quantize, "--model", weights, "--calibration", SAMPLE_SWEEP, "--output", calibrated[-1]]
            )
            if quantized.returncode != 0:
                self.check(False, f"plan: lasernet-quantize {weights} failed: {quantized.stderr.strip()}")
                return
        for precision in ("fp32", "bf16", "int8"):
            steps = []
            for weights in calibrated if precision == "int8" else (imported, configured):
                _, result = self.infer_npy(weights, x, "plan-" + precision, precision)
                if result.returncode != 0:
                    if "needs avx512_bf16" in result.stderr or "needs avx512_vnni" in result.stderr:
                        print(f"skip  plan at {precision}: {result.stderr.strip()}", flush=True)
                        break
                    self.check(False, f"plan at {precision}: lasernet-infer failed: {result.stderr.strip()}")
                    break
                lines = [line.split() for line in result.stdout.splitlines() if line.startswith("  ")]
                steps.append([(w[0], *w[2:]) for w in lines])
            if len(steps) == 2:
                differences = [(a, b) for a, b in zip(*steps) if a != b]
                verdict = (
                    "the same kinds, shapes, layouts and kernels in the same order"
                    if steps[0] == steps[1]
                    else f"first difference {differences[0] if differences else 'in length'}"
                )
                self.check(
                    steps[0] == steps[1] and len(steps[0]) >= 20,
                    f"plan at {precision}: the imported LaserNet runs {len(steps[0])} steps, the checkpoint's "
                    f"{len(steps[1])}: {verdict}",
                )

    def refuse(self, name, onnx_model, config, expected, folder=None):
        folder = folder or self.work
        path = os.path.join(folder, name + ".onnx")
        if isinstance(onnx_model, bytes):
            with open(path, "wb") as f:
                f.write(onnx_model)
        else:
            onnx.save(onnx_model, path)
        weights = self.path(name + ".lnw")
        if os.path.exists(weights):
            os.remove(weights)
        _, result = self.convert_onnx(name, path, config)
        message = result.stderr.strip().splitlines()[0] if result.stderr.strip() else ""
        self.check(
            result.returncode == 1
            and all(e in result.stderr for e in expected)
            and not os.path.exists(weights)
            and "Traceback" not in result.stderr,
            f"refuses {name}: exit {result.returncode}: {message}",
        )

    def refusals(self, config):
        model = randomize(LaserNet(config), 7).eval()
        base_path = self.path("base.onnx")
        export(
            model, base_path, 17, config["input"]["height"], config["input"]["width"], config["input"]["channels"], True
        )
        given = detector_config(config)

        m = onnx.load(base_path)
        relu = next(n for n in m.graph.node if n.op_type == "Relu")
        relu.op_type = "LeakyRelu"
        self.refuse(
            "unsupported-op",
            m,
            given,
            [f"node '{relu.name}' (op LeakyRelu, inputs {relu.input[0]})", "is not supported"],
        )

        m = onnx.load(base_path)
        init = next(t for t in m.graph.initializer if len(t.dims) == 4)
        init.raw_data = init.raw_data[:-4]
        size = int(np.prod(init.dims)) * 4
        self.refuse(
            "short-initializer",
            m,
            given,
            [f"initializer '{init.name}' holds {size - 4} bytes of data", f"needs {size}"],
        )

        m = onnx.load(base_path)
        conv = next(n for n in m.graph.node if n.op_type == "Conv")
        next(a for a in conv.attribute if a.name == "group").i = 2
        self.refuse("grouped-conv", m, given, [f"node '{conv.name}' (op Conv", "has group 2"])

        m = onnx.load(base_path)
        conv = next(
            n
            for n in m.graph.node
            if n.op_type == "Conv" and any(a.name == "pads" and a.ints[0] == 1 for a in n.attribute)
        )
        pads = next(a for a in conv.attribute if a.name == "pads")
        pads.ints[2] = 0
        self.refuse("asymmetric-pads", m, given, [f"node '{conv.name}'", "has asymmetric pads"])

        m = onnx.load(base_path)
        conv = next(n for n in m.graph.node if n.op_type == "Conv")
        next(a for a in conv.attribute if a.name == "dilations").ints[:] = [2, 2]
        self.refuse("dilated-conv", m, given, [f"node '{conv.name}'", "has dilations other than 1"])

        # External data: a location outside the model's folder is refused whether or not the file
        # exists, by a relative path that climbs out and by an absolute one.
        inner = os.path.join(self.work, "external")
        os.makedirs(inner, exist_ok=True)
        m = onnx.load(base_path)
        onnx.save_model(
            m,
            os.path.join(inner, "ok.onnx"),
            save_as_external_data=True,
            all_tensors_to_one_file=True,
            location="ok.bin",
            size_threshold=0,
        )
        _, accepted = self.convert_onnx("external-ok", os.path.join(inner, "ok.onnx"), given)
        self.check(
            accepted.returncode == 0,
            f"converts a model whose weights are external data in its folder: "
            f"{(accepted.stdout + accepted.stderr).strip()}",
        )
        outside = os.path.join(self.work, "outside.bin")
        with open(os.path.join(inner, "ok.bin"), "rb") as src, open(outside, "wb") as dst:
            dst.write(src.read())
        for label, location in (("relative", "../outside.bin"), ("absolute", outside)):
            m = onnx.load(os.path.join(inner, "ok.onnx"), load_external_data=False)
            t = next(t for t in m.graph.initializer if t.data_location == onnx.TensorProto.EXTERNAL)
            next(e for e in t.external_data if e.key == "location").value = location
            expected = "lies outside the model's folder" if label == "relative" else "by an absolute path"
            self.refuse(f"external-{label}", m, given, [f"initializer '{t.name}'", expected], folder=inner)
        m = onnx.load(os.path.join(inner, "ok.onnx"), load_external_data=False)
        t = next(t for t in m.graph.initializer if t.data_location == onnx.TensorProto.EXTERNAL)
        next(e for e in t.external_data if e.key == "offset").value = str(
            os.path.getsize(os.path.join(inner, "ok.bin"))
        )
        self.refuse("external-past-end", m, given, [f"initializer '{t.name}'", "which has"], folder=inner)

        with open(base_path, "rb") as f:
            data = f.read()
        self.refuse("truncated", data[: len(data) // 2], given, ["is not an ONNX model"])

        wrong_head = dict(given, head={"classes": ["vehicle", "bike"], "components": [3, 1]})
        self.refuse(
            "head-channels",
            onnx.load(base_path),
            wrong_head,
            ["graph.output", f"has {head_channels(config)} channels", f"need {head_channels(wrong_head)}"],
        )
        self.refuse(
            "config-with-modules",
            onnx.load(base_path),
            config,
            ["has a 'modules' field", "the ONNX graph is the network"],
        )
        self.refuse(
            "input-channels",
            onnx.load(base_path),
            dict(given, input=dict(given["input"], channels=4)),
            ["input.channels is 4", "'range_image' has 5"],
        )


def test_onnx_parity(bin_dir, work, emulated):
    os.makedirs(work, exist_ok=True)
    torch.manual_seed(0)
    torch.set_num_threads(2)
    h = Harness(tool(bin_dir, "lasernet-convert"), tool(bin_dir, "lasernet-infer"), work)
    h.quantize = tool(bin_dir, "lasernet-quantize")
    small = small_config()
    h.parity("reference-opset11-fixed", LaserNet(small), small, 11, False, 512, [512])
    h.parity("reference-opset17-fixed", LaserNet(small), small, 17, False, 512, [512])
    h.parity("reference-opset11-dynamic", LaserNet(small), small, 11, True, 512, [512, 384, 510])
    h.parity("reference-opset17-dynamic", LaserNet(small), small, 17, True, 512, [512, 510])
    h.parity("skip-head-opset17", SkipHeadLaserNet(small), small, 17, True, 512, [512, 510], seed=2)
    h.parity("chain-opset11", ChainLaserNet(small), small, 11, True, 512, [512, 382], seed=4)
    if not emulated:
        full = full_config()
        h.parity("full-opset17", LaserNet(full), full, 17, True, full["input"]["width"], [full["input"]["width"]])
    h.same_plan_as_checkpoint(small)
    h.refusals(small)
    assert not h.failures, f"{len(h.failures)} failure(s): {h.failures}"
