#!/usr/bin/python3
"""One network, two ways in: a random-weight reference LaserNet converted from its checkpoint and
from its ONNX export (opset 17, dynamic height and width), timed side by side by lasernet-infer
(median of --repeat runs), alternating the two, at every precision and thread count asked for.
int8 is calibrated for both on the shipped sample sweep. The two should agree within the machine's
noise: the imported graph runs the same steps (tests/parity/onnx_parity_test.py checks that).

usage: import_routes.py --bin BUILD/tools [--config models/lasernet-64x512.json] [--threads 1,2]
                        [--precisions fp32,bf16,int8] [--repeat 9] [--rounds 2] [--work DIR]
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools", "reference"))
from lasernet_model import LaserNet, detector_config, randomize  # noqa: E402


def run(command):
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"import_routes.py: {' '.join(command)} failed:\n{result.stderr.strip()}")
    return result.stdout


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin", required=True)
    parser.add_argument("--config", default=os.path.join(ROOT, "models", "lasernet-64x512.json"))
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--precisions", default="fp32,bf16,int8")
    parser.add_argument("--repeat", type=int, default=9)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--work", default=None)
    args = parser.parse_args()
    work = args.work or tempfile.mkdtemp(prefix="lasernet-routes-")
    os.makedirs(work, exist_ok=True)
    config = json.load(open(args.config))
    model = randomize(LaserNet(config), 11).eval()
    h, w = config["input"]["height"], config["input"]["width"]
    path = lambda name: os.path.join(work, name)  # noqa: E731
    torch.save({"state_dict": model.state_dict(), "config": json.dumps(config)}, path("model.pt"))
    torch.onnx.export(
        model,
        torch.zeros(1, config["input"]["channels"], h, w),
        path("model.onnx"),
        opset_version=17,
        input_names=["range_image"],
        output_names=["head"],
        dynamic_axes={"range_image": {2: "h", 3: "w"}, "head": {2: "h", 3: "w"}},
    )
    with open(path("detector-only.json"), "w", encoding="utf-8") as f:
        json.dump(detector_config(config), f)
    np.save(
        path("x.npy"), np.random.default_rng(1).standard_normal((config["input"]["channels"], h, w)).astype(np.float32)
    )
    convert = os.path.join(args.bin, "convert", "lasernet-convert")
    run([convert, "--checkpoint", path("model.pt"), "--output", path("checkpoint.lnw")])
    run([convert, "--onnx", path("model.onnx"), "--config", path("detector-only.json"), "--output", path("onnx.lnw")])
    routes = ("checkpoint", "onnx")
    if "int8" in args.precisions.split(","):
        for route in routes:
            run(
                [
                    os.path.join(args.bin, "quantize", "lasernet-quantize"),
                    "--model",
                    path(route + ".lnw"),
                    "--calibration",
                    os.path.join(ROOT, "models", "sample", "000000.bin"),
                    "--output",
                    path(route + "-int8.lnw"),
                ]
            )
    print(f"{args.config} at {h}x{w}, median of {args.repeat} runs, ms: checkpoint / ONNX, one column per round")
    for threads in args.threads.split(","):
        for precision in args.precisions.split(","):
            cells = []
            for _ in range(args.rounds):
                times = []
                for route in routes:
                    model_path = path(route + ("-int8" if precision == "int8" else "") + ".lnw")
                    out = run(
                        [
                            os.path.join(args.bin, "infer", "lasernet-infer"),
                            "--model",
                            model_path,
                            "--input",
                            path("x.npy"),
                            "--output",
                            path("y.npy"),
                            "--threads",
                            threads,
                            "--repeat",
                            str(args.repeat),
                            "--precision",
                            precision,
                        ]
                    )
                    times.append(float(re.search(r"median ([0-9.]+) ms", out).group(1)))
                cells.append(f"{times[0]:.1f} / {times[1]:.1f}")
            print(f"{threads} thread(s) {precision}: " + ", ".join(cells), flush=True)


if __name__ == "__main__":
    main()
