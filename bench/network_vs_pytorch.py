#!/usr/bin/python3
"""Latency of the full LaserNet per sweep: lasernet-cpu against PyTorch (same weights, same input,
same thread count), side by side in one run on this machine.

usage: network_vs_pytorch.py --convert PATH --infer PATH [--config models/lasernet-64x512.json]
                             [--width W] [--threads 1,2] [--precisions fp32,fp32-direct,bf16,int8] [--repeat R]
                             [--work DIR] [--sweep models/sample/000000.bin]

The input is a simulator sweep (--sweep, the shipped held-out one), projected by lasernet-project
with the configuration's projection (at --width, where given), the same for every row. For int8
the random-weight model is first calibrated by lasernet-quantize (its defaults) on that sweep.
Each row: the median of R timed runs after one warm-up, for lasernet-infer at each precision (its
own per-run timer around Network::run) and for torch: the torch.no_grad forward of the float32
module, and the same under torch.autocast("cpu", dtype=torch.bfloat16), PyTorch's BF16 path.
A precision the CPU cannot run (bf16 without avx512_bf16, int8 without avx512_vnni) is left out
with the engine's message. fp32 is the engine as it chooses (Winograd on the 3x3 layers its cost
model picks); fp32-direct the same precision with LASERNET_CONV=direct, every layer direct. The max rel diff columns compare each output with PyTorch's FP32 one,
relative to its largest magnitude.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools", "reference"))

from lasernet_model import LaserNet, randomize  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--convert", required=True)
    parser.add_argument("--infer", required=True)
    parser.add_argument("--config", default=os.path.join(ROOT, "models", "lasernet-64x512.json"))
    parser.add_argument("--width", type=int, default=0)
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--precisions", default="fp32,fp32-direct,bf16,int8")
    parser.add_argument("--sweep", default=os.path.join(ROOT, "models", "sample", "000000.bin"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--work")
    args = parser.parse_args()
    work = args.work or tempfile.mkdtemp(prefix="lasernet-bench-")
    os.makedirs(work, exist_ok=True)
    with open(args.config, encoding="utf-8") as f:
        config = json.load(f)
    width = args.width or config["input"]["width"]
    height = config["input"]["height"]
    config["input"]["width"] = width
    tools = os.path.dirname(os.path.dirname(args.infer))

    model = randomize(LaserNet(config), seed=1).eval()
    checkpoint, weights = os.path.join(work, "model.pt"), os.path.join(work, "model.lnw")
    torch.save({"state_dict": model.state_dict(), "config": json.dumps(config)}, checkpoint)
    subprocess.run([args.convert, "--checkpoint", checkpoint, "--output", weights], check=True, capture_output=True)
    sweeps, projected = os.path.join(work, "sweeps"), os.path.join(work, "projected")
    os.makedirs(sweeps, exist_ok=True)
    with open(args.sweep, "rb") as src, open(os.path.join(sweeps, "000000.bin"), "wb") as dst:
        dst.write(src.read())
    subprocess.run(
        [
            os.path.join(tools, "project", "lasernet-project"),
            "--config",
            weights,
            "--sweeps",
            sweeps,
            "--out",
            projected,
        ],
        check=True,
        capture_output=True,
    )
    input_path, output_path = os.path.join(projected, "000000.image.npy"), os.path.join(work, "y.npy")
    x = np.load(input_path).astype(np.float32)
    if "int8" in args.precisions.split(","):
        calibrated = os.path.join(work, "model-int8.lnw")
        subprocess.run(
            [
                os.path.join(tools, "quantize", "lasernet-quantize"),
                "--model",
                weights,
                "--calibration",
                sweeps,
                "--output",
                calibrated,
                "--threads",
                "2",
            ],
            check=True,
            capture_output=True,
        )
        weights = calibrated

    print(
        f"LaserNet {height}x{width}, config {os.path.relpath(args.config, ROOT)}, {os.cpu_count()} CPUs, "
        f"torch {torch.__version__}, input {os.path.relpath(args.sweep, ROOT)} projected"
    )
    precisions = args.precisions.split(",")
    verbose = None
    rows = []
    skipped = {}
    for threads in [int(t) for t in args.threads.split(",")]:
        engine = {}
        for precision in precisions:
            engine_precision, _, algorithm = precision.partition("-")
            result = subprocess.run(
                [
                    args.infer,
                    "--model",
                    weights,
                    "--input",
                    input_path,
                    "--output",
                    output_path,
                    "--threads",
                    str(threads),
                    "--repeat",
                    str(args.repeat + 1),
                    "--verbose",
                    "--precision",
                    engine_precision,
                ],
                capture_output=True,
                text=True,
                env={**os.environ, "LASERNET_CONV": algorithm or "auto"},
            )
            if result.returncode != 0:
                skipped[precision] = result.stderr.strip()
                continue
            engine_ms = float(re.search(r"median ([0-9.]+) ms", result.stdout).group(1))
            macs = float(re.search(r"\(([0-9.]+) GMAC\)", result.stdout).group(1))
            verbose = verbose or result.stdout.splitlines()[1]
            engine[precision] = (engine_ms, np.load(output_path))
        torch.set_num_threads(threads)
        tensor = torch.from_numpy(x)[None]
        peers = {}
        for mode in ("fp32", "bf16 autocast"):
            times = []
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=mode != "fp32"):
                out = model(tensor)
                for _ in range(args.repeat):
                    start = time.perf_counter()
                    out = model(tensor)
                    times.append((time.perf_counter() - start) * 1e3)
            peers[mode] = (statistics.median(times), out.float()[0].numpy())
        rows.append((threads, macs, engine, peers))
    print(verbose)
    for precision, message in skipped.items():
        print(f"lasernet-cpu {precision} left out: {message}")
    ran = [p for p in precisions if p not in skipped]
    header = ["threads"] + [f"lasernet-cpu {p} ms" for p in ran] + ["PyTorch fp32 ms", "PyTorch bf16 autocast ms"]
    header += [f"PyTorch best / lasernet-cpu {p}" for p in ran]
    header += [f"{p} max rel diff" for p in ran] + ["PyTorch bf16 max rel diff"]
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for threads, macs, engine, peers in rows:
        reference = peers["fp32"][1]
        scale = float(np.abs(reference).max())
        best = min(ms for ms, _ in peers.values())
        cells = [str(threads)]
        cells += [
            f"{engine[p][0]:.1f} ({2e3 * macs / engine[p][0]:.0f} G{'OP' if p == 'int8' else 'FLOP'}/s)" for p in ran
        ]
        cells += [f"{peers[m][0]:.1f}" for m in ("fp32", "bf16 autocast")]
        cells += [f"{best / engine[p][0]:.2f}x" for p in ran]
        cells += [f"{float(np.abs(engine[p][1] - reference).max()) / scale:.1e}" for p in ran]
        cells += [f"{float(np.abs(peers['bf16 autocast'][1] - reference).max()) / scale:.1e}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
