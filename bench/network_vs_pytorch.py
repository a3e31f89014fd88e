#!/usr/bin/python3
"""Latency of the full LaserNet per sweep: lasernet-cpu against PyTorch (same weights, same input,
same thread count), side by side in one run on this machine.

usage: network_vs_pytorch.py --convert PATH --infer PATH [--config models/lasernet-64x512.json]
                             [--width W] [--threads 1,2] [--repeat R] [--work DIR]

Each row: the median of R timed runs after one warm-up, for lasernet-infer (its own per-run
timer around Network::run) and for torch (torch.no_grad forward of the float32 module).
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
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--work")
    args = parser.parse_args()
    work = args.work or tempfile.mkdtemp(prefix="lasernet-bench-")
    os.makedirs(work, exist_ok=True)
    with open(args.config, encoding="utf-8") as f:
        config = json.load(f)
    width = args.width or config["input"]["width"]
    height = config["input"]["height"]

    model = randomize(LaserNet(config), seed=1).eval()
    checkpoint, weights = os.path.join(work, "model.pt"), os.path.join(work, "model.lnw")
    torch.save({"state_dict": model.state_dict(), "config": json.dumps(config)}, checkpoint)
    subprocess.run([args.convert, "--checkpoint", checkpoint, "--output", weights], check=True, capture_output=True)
    x = np.random.default_rng(0).standard_normal((config["input"]["channels"], height, width)).astype(np.float32)
    input_path, output_path = os.path.join(work, "x.npy"), os.path.join(work, "y.npy")
    np.save(input_path, x)

    print(f"LaserNet {height}x{width}, config {os.path.relpath(args.config, ROOT)}, {os.cpu_count()} CPUs, "
          f"torch {torch.__version__}")
    verbose = None
    rows = []
    for threads in [int(t) for t in args.threads.split(",")]:
        result = subprocess.run([args.infer, "--model", weights, "--input", input_path, "--output", output_path,
                                 "--threads", str(threads), "--repeat", str(args.repeat + 1), "--verbose"],
                                check=True, capture_output=True, text=True)
        engine_ms = float(re.search(r"median ([0-9.]+) ms", result.stdout).group(1))
        macs = float(re.search(r"\(([0-9.]+) GMAC\)", result.stdout).group(1))
        verbose = verbose or result.stdout.splitlines()[1]
        torch.set_num_threads(threads)
        tensor = torch.from_numpy(x)[None]
        times = []
        with torch.no_grad():
            model(tensor)
            for _ in range(args.repeat):
                start = time.perf_counter()
                expected = model(tensor)
                times.append((time.perf_counter() - start) * 1e3)
        torch_ms = statistics.median(times)
        ours = np.load(output_path)
        error = float(np.abs(ours - expected[0].numpy()).max() / np.abs(expected.numpy()).max())
        rows.append((threads, engine_ms, torch_ms, macs, error))
    print(verbose)
    print("| threads | lasernet-cpu ms | GFLOPS | PyTorch ms | GFLOPS | PyTorch / lasernet-cpu | max rel diff |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for threads, engine_ms, torch_ms, macs, error in rows:
        print(f"| {threads} | {engine_ms:.1f} | {2e3 * macs / engine_ms:.0f} | {torch_ms:.1f} | {2e3 * macs / torch_ms:.0f} | "
              f"{torch_ms / engine_ms:.2f}x | {error:.1e} |")


if __name__ == "__main__":
    main()
