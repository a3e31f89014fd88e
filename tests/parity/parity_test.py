#!/usr/bin/python3
"""End-to-end parity: PyTorch reference checkpoints -> lasernet-convert -> lasernet-infer, compared
with the reference's own forward pass, plus checkpoints that must be refused.

usage: parity_test.py --convert PATH --infer PATH [--work DIR] [--skip-full]

Pass criterion: max |engine - reference| <= 1e-4 * max |reference| per case. The engine is fp32
with a different summation order than PyTorch; over ~40 layers of K <= 1152 accumulations its
relative error stays near 1e-6 (measured), so 1e-4 leaves a 100x margin while a wrong layer,
a missed batch-norm fold or a misplaced channel slice moves the output by O(1) of its magnitude.
"""

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tools", "reference"))

from lasernet_model import LaserNet, randomize  # noqa: E402
from safetensors_io import save_safetensors  # noqa: E402

TOLERANCE = 1e-4


def small_config(widths=(16, 16, 32, 16, 32, 32), blocks=(2, 2, 2, 1, 1, 1), stride=(1, 2), kernel=(1, 4),
                 components=(3, 1, 1), channels=5, height=64):
    names = ("1a", "2a", "3a", "1b", "2b", "1c")
    return {
        "format": "lasernet-config", "version": 1,
        "input": {"channels": channels, "height": height, "width": 512},
        "modules": {n: {"width": w, "blocks": b} for n, w, b in zip(names, widths, blocks)},
        "downsample_stride": list(stride), "upsample_kernel": list(kernel), "batch_norm_eps": 1e-5,
        "head": {"classes": ["vehicle", "bike", "pedestrian"][: len(components)], "components": list(components)},
    }


def full_config():
    with open(os.path.join(ROOT, "models", "lasernet-64x512.json"), encoding="utf-8") as f:
        return json.load(f)


def run(cmd, env=None):
    return subprocess.run(cmd, capture_output=True, text=True, env=None if env is None else {**os.environ, **env})


class Harness:
    def __init__(self, convert, infer, work):
        self.convert, self.infer, self.work = convert, infer, work
        self.failures = []

    def path(self, name):
        return os.path.join(self.work, name)

    def check(self, ok, message):
        print(("ok    " if ok else "FAIL  ") + message, flush=True)
        if not ok:
            self.failures.append(message)

    def parity(self, name, config, width, seed, layout="bare", embed=False, dtype=torch.float32, fmt="torch",
               precision=torch.float64, batch=1, threads=2, extra_args=(), isa=None):
        start = time.time()
        model = randomize(LaserNet(config), seed).eval()
        state = model.state_dict()
        config_path = self.path(name + ".json")
        with open(config_path, "w", encoding="utf-8") as f:
            json.dump(config, f)
        if fmt == "safetensors":
            checkpoint = self.path(name + ".safetensors")
            save_safetensors({k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()}, checkpoint,
                             {"lasernet_config": json.dumps(config)} if embed else None)
        else:
            checkpoint = self.path(name + ".pt")
            stored = {k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()}
            payload = stored if layout == "bare" else {layout: stored, "epoch": 3, "config": json.dumps(config) if embed else None}
            torch.save(payload, checkpoint)
            state = stored
        # The reference runs on exactly the weights the file holds (rounded to its dtype).
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
        x = np.random.default_rng(seed).standard_normal((batch, config["input"]["channels"], config["input"]["height"], width)).astype(np.float32)
        input_path, output_path, weights = self.path(name + "-x.npy"), self.path(name + "-y.npy"), self.path(name + ".lnw")
        np.save(input_path, x if batch > 1 else x[0])
        args = [self.convert, "--checkpoint", checkpoint, "--output", weights, *extra_args]
        if not embed:
            args += ["--config", config_path]
        converted = run(args)
        if converted.returncode != 0:
            self.check(False, f"{name}: lasernet-convert failed: {converted.stderr.strip()}")
            return
        # LASERNET_ISA caps the kernels the engine chooses at load: each ISA's implementations in turn.
        inferred = run([self.infer, "--model", weights, "--input", input_path, "--output", output_path, "--threads", str(threads),
                        "--verbose"], env=None if isa is None else {"LASERNET_ISA": isa})
        if inferred.returncode != 0:
            self.check(False, f"{name}: lasernet-infer failed: {inferred.stderr.strip()}")
            return
        with torch.no_grad():
            expected = model.to(precision)(torch.from_numpy(x).to(precision)).numpy()
        ours = np.load(output_path)
        if batch == 1:
            ours = ours[None]
        if ours.shape != expected.shape:
            self.check(False, f"{name}: output shape {ours.shape}, reference {expected.shape}")
            return
        scale = float(np.abs(expected).max())
        error = float(np.abs(ours.astype(np.float64) - expected).max())
        summary = inferred.stdout.strip().splitlines()[0]
        convs = sorted({line.split()[-1] for line in inferred.stdout.splitlines() if line.strip().startswith("conv")})
        self.check(error <= TOLERANCE * scale,
                   f"{name}: {x.shape[2]}x{width}, max |diff| {error:.3g} = {error / scale:.2e} of max |out| {scale:.3g} "
                   f"({time.time() - start:.1f} s; {summary}; convolutions by {', '.join(convs)})")

    def refused(self, name, checkpoint, must_mention, args=()):
        result = run([self.convert, "--checkpoint", checkpoint, "--output", self.path(name + ".lnw"), *args])
        message = result.stderr.strip().splitlines()[0] if result.stderr.strip() else "(no message)"
        self.check(result.returncode == 1 and must_mention in result.stderr and not os.path.exists(self.path(name + ".lnw")),
                   f"{name}: refused with exit {result.returncode}: {message}")


class RunsAShellCommand:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, ("touch " + self.marker,))


def refusals(h, config):
    marker = h.path("pwned")
    evil = h.path("evil.pt")
    torch.save({"extract_1a.blocks.0.conv1.weight": RunsAShellCommand(marker)}, evil)
    h.refused("os.system pickle", evil, "global 'posix.system' is not allowed", ["--config", h.path("small-512.json")])
    h.check(not os.path.exists(marker), "os.system pickle: the command did not run")
    with open(h.path("small-512.pt"), "rb") as f:
        good = f.read()
    # The same zip with its data.pkl replaced by a program that calls builtins.eval.
    evil_eval = h.path("eval.pt")
    import zipfile
    with zipfile.ZipFile(h.path("small-512.pt")) as src, zipfile.ZipFile(evil_eval, "w", zipfile.ZIP_STORED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith("/data.pkl"):
                data = pickle.dumps(eval, protocol=4)
            dst.writestr(item, data)
    h.refused("builtins.eval pickle", evil_eval, "global 'builtins.eval' is not allowed", ["--config", h.path("small-512.json")])
    whole = h.path("whole-module.pt")
    torch.save(LaserNet(config), whole)
    h.refused("pickled nn.Module", whole, "global 'lasernet_model.LaserNet' is not allowed", ["--config", h.path("small-512.json")])
    truncated = h.path("truncated.pt")
    with open(truncated, "wb") as f:
        f.write(good[: len(good) // 2])
    h.refused("truncated checkpoint", truncated, "zip", ["--config", h.path("small-512.json")])
    other = small_config(widths=(8, 16, 32, 16, 32, 32))
    with open(h.path("other.json"), "w", encoding="utf-8") as f:
        json.dump(other, f)
    h.refused("checkpoint of another configuration", h.path("small-512.pt"),
              "extract_1a.blocks.0.conv1.weight has shape [16, 5, 3, 3], the configuration implies [8, 5, 3, 3]",
              ["--config", h.path("other.json")])
    h.refused("no configuration", h.path("small-512.pt"), "pass one with --config")
    partial = h.path("partial.pt")
    state = torch.load(h.path("small-512.pt"))
    del state["head.bias"]
    state["unexpected.weight"] = torch.zeros(3)
    torch.save(state, partial)
    h.refused("missing parameter", partial, "head.bias [44]", ["--config", h.path("small-512.json")])


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--convert", required=True)
    parser.add_argument("--infer", required=True)
    parser.add_argument("--work")
    parser.add_argument("--skip-full", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(2)
    work = args.work or tempfile.mkdtemp(prefix="lasernet-parity-")
    os.makedirs(work, exist_ok=True)
    h = Harness(args.convert, args.infer, work)
    small = small_config()
    h.parity("small-512", small, 512, seed=1)
    # The same network on every kernel family: the NHWC batch-reduce GEMM of each ISA, and the NCHW
    # GEMM that a CPU without AVX2 runs.
    for isa in ("avx2", "scalar"):
        h.parity(f"small-333-{isa}", small, 333, seed=10, isa=isa)
    h.parity("stride-2x2-kernel-3x3-avx2", small_config(stride=(2, 2), kernel=(3, 3)), 200, seed=11, isa="avx2")
    h.parity("small-2048-nested", small, 2048, seed=2, layout="state_dict", embed=True)
    h.parity("small-333-odd-width", small, 333, seed=3, layout="model", threads=1)
    h.parity("small-301-float16-weights", small, 301, seed=4, dtype=torch.float16)
    h.parity("small-safetensors-batch2", small, 96, seed=5, fmt="safetensors", embed=True, batch=2)
    h.parity("stride-2x2-kernel-3x3", small_config(stride=(2, 2), kernel=(3, 3)), 200, seed=6)
    h.parity("kernel-1x2-k2-classes2", small_config(kernel=(1, 2), components=(2, 1)), 150, seed=7)
    h.parity("odd-height-45x257", small_config(stride=(2, 2), kernel=(3, 4), height=45), 257, seed=8, dtype=torch.float64)
    refusals(h, small)
    if not args.skip_full:
        h.parity("lasernet-full-64x512", full_config(), 512, seed=9, layout="state_dict", embed=True,
                 precision=torch.float32)
    if h.failures:
        print(f"{len(h.failures)} parity check(s) failed")
        return 1
    print("all parity checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
