#!/usr/bin/python3
"""Command line of the PyTorch reference (run with Debian's /usr/bin/python3 and python3-torch).

  checkpoint  --config C --out M.pt [--seed S] [--layout bare|state_dict|model] [--embed-config]
              [--dtype float32|float64|float16]
  safetensors --config C --out M.safetensors [--seed S] [--embed-config]
  input       --config C --out X.npy [--width W] [--batch N] [--seed S]
  run         --config C --checkpoint M.pt --input X.npy --out Y.npy [--precision float32|float64]
"""

import argparse
import json
import sys

import numpy as np
import torch

from lasernet_model import LaserNet, load_config, randomize
from safetensors_io import save_safetensors


def build(config, seed):
    return randomize(LaserNet(config), seed).eval()


def command_checkpoint(args):
    config = load_config(args.config)
    state = build(config, args.seed).state_dict()
    dtype = getattr(torch, args.dtype)
    state = {k: (v.to(dtype) if v.is_floating_point() else v) for k, v in state.items()}
    if args.layout == "bare":
        payload = state
    else:
        payload = {args.layout: state, "epoch": 7, "note": "reference checkpoint"}
        if args.embed_config:
            payload["config"] = json.dumps(config)
    torch.save(payload, args.out)


def command_safetensors(args):
    config = load_config(args.config)
    state = build(config, args.seed).state_dict()
    metadata = {"lasernet_config": json.dumps(config)} if args.embed_config else None
    save_safetensors(state, args.out, metadata)


def command_input(args):
    config = load_config(args.config)
    generator = np.random.default_rng(args.seed)
    shape = (args.batch, config["input"]["channels"], config["input"]["height"], args.width or config["input"]["width"])
    np.save(args.out, generator.standard_normal(shape).astype(np.float32))


def load_state(path):
    payload = torch.load(path, map_location="cpu")
    for key in ("state_dict", "model"):
        if isinstance(payload, dict) and key in payload and isinstance(payload[key], dict):
            return payload[key]
    return payload


def command_run(args):
    config = load_config(args.config)
    model = LaserNet(config)
    model.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in load_state(args.checkpoint).items()}
    )
    dtype = getattr(torch, args.precision)
    model = model.to(dtype).eval()
    with torch.no_grad():
        out = model(torch.from_numpy(np.load(args.input)).to(dtype))
    np.save(args.out, out.numpy())


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("checkpoint")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--layout", choices=["bare", "state_dict", "model"], default="bare")
    p.add_argument("--embed-config", action="store_true")
    p.add_argument("--dtype", choices=["float32", "float64", "float16"], default="float32")
    p.set_defaults(run=command_checkpoint)
    p = sub.add_parser("safetensors")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--embed-config", action="store_true")
    p.set_defaults(run=command_safetensors)
    p = sub.add_parser("input")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--width", type=int, default=0)
    p.add_argument("--batch", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=command_input)
    p = sub.add_parser("run")
    p.add_argument("--config", required=True)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--input", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--precision", choices=["float32", "float64"], default="float64")
    p.set_defaults(run=command_run)
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    args.run(args)


if __name__ == "__main__":
    main(sys.argv[1:])
