"""End-to-end parity: PyTorch reference checkpoints -> lasernet-convert -> lasernet-infer, compared
with the reference's own forward pass, plus checkpoints that must be refused.

usage: /usr/bin/python3 -m pytest tests/parity/parity_test.py --bin BUILD/tools [--work DIR] [--arch aarch64]
       [--emulated]   (a cross build's tools under qemu: the full-size LaserNet is left out)
       [--sanitized]  (tools built with sanitizers: the full-size LaserNet once, as the engine plans it)

Pass criterion: max |engine - reference| <= 1e-4 * max |reference| per case. The engine is fp32
with a different summation order than PyTorch; over ~40 layers of K <= 1152 accumulations its
relative error stays near 1e-6 (measured), so 1e-4 leaves a 100x margin while a wrong layer,
a missed batch-norm fold or a misplaced channel slice moves the output by O(1) of its magnitude.
Winograd F(4x4, 3x3) (LASERNET_CONV=winograd, and where the engine picks it by itself on the full
LaserNet) rounds more per layer, in its transforms: its kernel tests hold each layer to the
bound those imply; here the whole network is held to the same 1e-4, and each line prints the
error measured.

The bf16 cases (lasernet-infer --precision bf16) are held to an emulation of what the engine
computes, written here in PyTorch from the model's own modules: batch norm folded in double,
weights and every convolution's output (after its bias, residual and ReLU) rounded to bf16, the
head's output left fp32, except that the convolutions reading the input (the first block's, over
the raw range image) keep the input and their weights fp32, as the engine's bf16 plan has them.
No fixed tolerance fits: with 8 significant bits, any change of summation order moves some sums
across a rounding boundary, and a random-weight network
carries those flips on to the output (the emulation summed in fp32 instead of double moves the
full LaserNet's output by 0.8% RMS, as much as bf16 itself moves it from fp32). So the emulation
is run twice, summing in double and in fp32, and the engine (fp32 sums in its own order) must
agree with the double one within BF16_MARGIN times the distance between the two, in RMS and in
max; a wrong layer, slice or conversion moves the output by O(1) of its magnitude.
"""

import json
import os
import pickle
import subprocess
import time

import numpy as np
import torch

import build_arch
from lasernet_model import LaserNet, randomize
from lasernet_testing import ROOT, tool
from safetensors_io import save_safetensors

TOLERANCE = 1e-4
BF16_MARGIN = 2.0


def bf16(t):
    """Round to the nearest bf16 (ties to even), as the engine's float_to_bf16."""
    return t.float().to(torch.bfloat16).to(torch.float64)


def folded(conv, bn, fp32=False):
    """The engine's batch-norm fold (kernels::fold_batch_norm): in double, rounded to float, then
    the weights to bf16 as the bf16 kernels pack them (unless `fp32`); the bias stays fp32."""
    w = conv.weight.double()
    b = (
        conv.bias.double()
        if conv.bias is not None
        else torch.zeros(w.shape[1 if isinstance(conv, torch.nn.ConvTranspose2d) else 0], dtype=torch.float64)
    )
    if bn is not None:
        scale = bn.weight.double() / torch.sqrt(bn.running_var.double() + bn.eps)
        shape = (1, -1, 1, 1) if isinstance(conv, torch.nn.ConvTranspose2d) else (-1, 1, 1, 1)
        w = (w * scale.reshape(shape)).float().double()
        b = ((b - bn.running_mean.double()) * scale + bn.bias.double()).float().double()
    return (w.float().double() if fp32 else bf16(w)), b


def bf16_reference(model, x, sums=torch.float64):
    """The bf16 engine's computation, layer by layer (see the module docstring), its sums in `sums`."""
    F = torch.nn.functional

    def conv2d(t, w, b, **kw):
        return F.conv2d(t.to(sums), w.to(sums), b.to(sums), **kw).double()

    def conv_transpose2d(t, w, b, **kw):
        return F.conv_transpose2d(t.to(sums), w.to(sums), b.to(sums), **kw).double()

    def conv(c, bn, t, fp32=False):
        w, b = folded(c, bn, fp32)
        return conv2d(t, w, b, stride=c.stride, padding=c.padding)

    def block(blk, t, reads_input=False):
        y = bf16(torch.relu(conv(blk.conv1, blk.bn1, t, reads_input)))
        skip = bf16(conv(blk.skip_conv, blk.skip_bn, t, reads_input)) if blk.has_projection else bf16(t)
        return bf16(torch.relu(conv(blk.conv2, blk.bn2, y) + skip))

    def stack(module, t, reads_input=False):
        for k, blk in enumerate(module.blocks):
            t = block(blk, t, reads_input and k == 0)
        return t

    def aggregate(module, fine, coarse):
        w, b = folded(module.up, module.up_bn)
        up = conv_transpose2d(
            coarse, w, b, stride=module.up.stride, padding=module.up.padding, output_padding=module.up.output_padding
        )
        up = bf16(torch.relu(up))[:, :, : fine.shape[2], : fine.shape[3]]
        return stack(module, torch.cat([fine, up], dim=1))

    with torch.no_grad():
        t = torch.from_numpy(x).float().double()
        f1a = stack(model.extract_1a, t, reads_input=True)
        f2a = stack(model.extract_2a, f1a)
        f3a = stack(model.extract_3a, f2a)
        f1b = aggregate(model.aggregate_1b, f1a, f2a)
        f2b = aggregate(model.aggregate_2b, f2a, f3a)
        f1c = aggregate(model.aggregate_1c, f1b, f2b)
        w, b = folded(model.head, None)
        return conv2d(f1c, w, b).numpy()


def small_config(
    widths=(16, 16, 32, 16, 32, 32),
    blocks=(2, 2, 2, 1, 1, 1),
    stride=(1, 2),
    kernel=(1, 4),
    components=(3, 1, 1),
    channels=5,
    height=64,
):
    names = ("1a", "2a", "3a", "1b", "2b", "1c")
    return {
        "format": "lasernet-config",
        "version": 1,
        "input": {"channels": channels, "height": height, "width": 512},
        "modules": {n: {"width": w, "blocks": b} for n, w, b in zip(names, widths, blocks)},
        "downsample_stride": list(stride),
        "upsample_kernel": list(kernel),
        "batch_norm_eps": 1e-5,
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

    def parity(
        self,
        name,
        config,
        width,
        seed,
        layout="bare",
        embed=False,
        dtype=torch.float32,
        fmt="torch",
        precision=torch.float64,
        batch=1,
        threads=2,
        extra_args=(),
        isa=None,
        engine_precision="fp32",
        conv=None,
    ):
        start = time.time()
        model = randomize(LaserNet(config), seed).eval()
        state = model.state_dict()
        config_path = self.path(name + ".json")
        with open(config_path, "w", encoding="utf-8") as f:
            json.dump(config, f)
        if fmt == "safetensors":
            checkpoint = self.path(name + ".safetensors")
            save_safetensors(
                {k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()},
                checkpoint,
                {"lasernet_config": json.dumps(config)} if embed else None,
            )
        else:
            checkpoint = self.path(name + ".pt")
            stored = {k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()}
            payload = (
                stored
                if layout == "bare"
                else {layout: stored, "epoch": 3, "config": json.dumps(config) if embed else None}
            )
            torch.save(payload, checkpoint)
            state = stored
        # The reference runs on exactly the weights the file holds (rounded to its dtype).
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
        x = (
            np.random.default_rng(seed)
            .standard_normal((batch, config["input"]["channels"], config["input"]["height"], width))
            .astype(np.float32)
        )
        input_path, output_path, weights = (
            self.path(name + "-x.npy"),
            self.path(name + "-y.npy"),
            self.path(name + ".lnw"),
        )
        np.save(input_path, x if batch > 1 else x[0])
        args = [self.convert, "--checkpoint", checkpoint, "--output", weights, *extra_args]
        if not embed:
            args += ["--config", config_path]
        converted = run(args)
        if converted.returncode != 0:
            self.check(False, f"{name}: lasernet-convert failed: {converted.stderr.strip()}")
            return
        # LASERNET_ISA caps the kernels the engine chooses at load: each ISA's implementations in turn;
        # LASERNET_CONV forces the 3x3 stride-1 convolutions' algorithm.
        env = {}
        if isa is not None:
            env["LASERNET_ISA"] = isa
        if conv is not None:
            env["LASERNET_CONV"] = conv
        inferred = run(
            [
                self.infer,
                "--model",
                weights,
                "--input",
                input_path,
                "--output",
                output_path,
                "--threads",
                str(threads),
                "--verbose",
                "--precision",
                engine_precision,
            ],
            env=env or None,
        )
        if inferred.returncode != 0 and engine_precision == "bf16" and self.bf16_refusal in inferred.stderr:
            print(f"skip  {name}: {inferred.stderr.strip()}", flush=True)
            return
        if inferred.returncode != 0:
            self.check(False, f"{name}: lasernet-infer failed: {inferred.stderr.strip()}")
            return
        if engine_precision == "bf16":
            self.bf16_parity(name, model, x, output_path, batch, start)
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
        self.check(
            error <= TOLERANCE * scale,
            f"{name}: {x.shape[2]}x{width}, max |diff| {error:.3g} = {error / scale:.2e} of max |out| {scale:.3g} "
            f"({time.time() - start:.1f} s; {summary}; convolutions by {', '.join(convs)})",
        )

    def bf16_parity(self, name, model, x, output_path, batch, start):
        expected = bf16_reference(model, x)
        reordered = bf16_reference(model, x, sums=torch.float32)
        ours = np.load(output_path).astype(np.float64)
        if batch == 1:
            ours = ours[None]

        def rms(a):
            return float(np.sqrt(((a - expected) ** 2).mean() / (expected**2).mean()))

        scale = float(np.abs(expected).max())
        ours_rms, ours_max = rms(ours), float(np.abs(ours - expected).max()) / scale
        self_rms, self_max = rms(reordered), float(np.abs(reordered - expected).max()) / scale
        self.check(
            ours_rms <= BF16_MARGIN * self_rms and ours_max <= BF16_MARGIN * self_max,
            f"{name}: {x.shape[2]}x{x.shape[3]}, against the bf16 emulation RMS {ours_rms:.2e} and max "
            f"{ours_max:.2e} of max |out| {scale:.3g}; fp32 sums in the emulation move it {self_rms:.2e} and "
            f"{self_max:.2e} ({time.time() - start:.1f} s)",
        )

    def refused(self, name, checkpoint, must_mention, args=()):
        result = run([self.convert, "--checkpoint", checkpoint, "--output", self.path(name + ".lnw"), *args])
        message = result.stderr.strip().splitlines()[0] if result.stderr.strip() else "(no message)"
        self.check(
            result.returncode == 1 and must_mention in result.stderr and not os.path.exists(self.path(name + ".lnw")),
            f"{name}: refused with exit {result.returncode}: {message}",
        )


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
    h.refused(
        "builtins.eval pickle",
        evil_eval,
        "global 'builtins.eval' is not allowed",
        ["--config", h.path("small-512.json")],
    )
    whole = h.path("whole-module.pt")
    torch.save(LaserNet(config), whole)
    h.refused(
        "pickled nn.Module",
        whole,
        "global 'lasernet_model.LaserNet' is not allowed",
        ["--config", h.path("small-512.json")],
    )
    truncated = h.path("truncated.pt")
    with open(truncated, "wb") as f:
        f.write(good[: len(good) // 2])
    h.refused("truncated checkpoint", truncated, "zip", ["--config", h.path("small-512.json")])
    other = small_config(widths=(8, 16, 32, 16, 32, 32))
    with open(h.path("other.json"), "w", encoding="utf-8") as f:
        json.dump(other, f)
    h.refused(
        "checkpoint of another configuration",
        h.path("small-512.pt"),
        "extract_1a.blocks.0.conv1.weight has shape [16, 5, 3, 3], the configuration implies [8, 5, 3, 3]",
        ["--config", h.path("other.json")],
    )
    h.refused("no configuration", h.path("small-512.pt"), "pass one with --config")
    partial = h.path("partial.pt")
    state = torch.load(h.path("small-512.pt"))
    del state["head.bias"]
    state["unexpected.weight"] = torch.zeros(3)
    torch.save(state, partial)
    h.refused("missing parameter", partial, "head.bias [44]", ["--config", h.path("small-512.json")])


def test_pytorch_parity(bin_dir, work, arch, emulated, sanitized):
    assert arch in build_arch.ARCHES, f"--arch {arch}: not one of {build_arch.ARCHES}"
    torch.set_num_threads(2)
    os.makedirs(work, exist_ok=True)
    h = Harness(tool(bin_dir, "lasernet-convert"), tool(bin_dir, "lasernet-infer"), work)
    h.bf16_refusal = build_arch.bf16_refusal(arch)
    lower_isas = build_arch.names(arch)["lower_isas"]
    small = small_config()
    h.parity("small-512", small, 512, seed=1)
    # The same network on every kernel family: the NHWC batch-reduce GEMM of each ISA, and the NCHW
    # GEMM that the scalar level runs.
    for isa in lower_isas:
        h.parity(f"small-333-{isa}", small, 333, seed=10, isa=isa)
    h.parity(
        f"stride-2x2-kernel-3x3-{lower_isas[0]}",
        small_config(stride=(2, 2), kernel=(3, 3)),
        200,
        seed=11,
        isa=lower_isas[0],
    )
    h.parity("small-2048-nested", small, 2048, seed=2, layout="state_dict", embed=True)
    h.parity("small-333-odd-width", small, 333, seed=3, layout="model", threads=1)
    h.parity("small-301-float16-weights", small, 301, seed=4, dtype=torch.float16)
    h.parity("small-safetensors-batch2", small, 96, seed=5, fmt="safetensors", embed=True, batch=2)
    h.parity("stride-2x2-kernel-3x3", small_config(stride=(2, 2), kernel=(3, 3)), 200, seed=6)
    h.parity("kernel-1x2-k2-classes2", small_config(kernel=(1, 2), components=(2, 1)), 150, seed=7)
    h.parity(
        "odd-height-45x257", small_config(stride=(2, 2), kernel=(3, 4), height=45), 257, seed=8, dtype=torch.float64
    )
    # Winograd on every 3x3 stride-1 layer, of each SIMD ISA (the scalar level has none), with
    # partial tiles at the edges (45 rows, 257 and 333 columns).
    for isa in [isa for isa in lower_isas if isa != "scalar"]:
        h.parity(f"winograd-small-333-{isa}", small, 333, seed=15, isa=isa, conv="winograd")
    h.parity("winograd-small-333", small, 333, seed=15, conv="winograd")
    h.parity(
        "winograd-odd-height-45x257",
        small_config(stride=(2, 2), kernel=(3, 3), height=45),
        257,
        seed=16,
        conv="winograd",
        threads=1,
    )
    h.parity("bf16-small-333", small, 333, seed=12, engine_precision="bf16")
    h.parity("bf16-small-batch2-threads1", small, 200, seed=13, batch=2, threads=1, engine_precision="bf16")
    h.parity(
        "bf16-stride-2x2-kernel-3x3-odd-45x257",
        small_config(stride=(2, 2), kernel=(3, 3), widths=(24, 16, 40, 24, 40, 40), height=45),
        257,
        seed=14,
        engine_precision="bf16",
    )
    refusals(h, small)
    if not emulated:
        # As the engine chooses (Winograd on the layers its cost model picks).
        h.parity(
            "lasernet-full-64x512", full_config(), 512, seed=9, layout="state_dict", embed=True, precision=torch.float32
        )
    # All direct, and in bf16. Not under sanitizers: there the full size is by far the slowest
    # case, and these two plans run no kernel that the kernel tests (every implementation, partial
    # blocks of channels and pixels) and the small cases above do not run there.
    if not emulated and not sanitized:
        h.parity(
            "lasernet-full-64x512-direct",
            full_config(),
            512,
            seed=9,
            layout="state_dict",
            embed=True,
            precision=torch.float32,
            conv="direct",
        )
        h.parity(
            "bf16-lasernet-full-64x512",
            full_config(),
            512,
            seed=9,
            layout="state_dict",
            embed=True,
            engine_precision="bf16",
        )
    assert not h.failures, f"{len(h.failures)} parity check(s) failed: {h.failures}"
