#!/usr/bin/python3
"""Writes the committed seed corpus of the fuzz targets (tests/fuzz/corpus/<target>/): small valid
inputs of each format, so the fuzzers start from files that reach deep into each parser.

usage: make_fuzz_corpus.py --convert PATH/lasernet-convert --quantize PATH/lasernet-quantize
"""

import argparse
import io
import json
import os
import struct
import subprocess
import tempfile
import zipfile

import numpy as np
import torch

from lasernet_model import LaserNet, detector_config, randomize
from safetensors_io import save_safetensors

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CORPUS = os.path.join(ROOT, "tests", "fuzz", "corpus")


def write(target, name, data):
    os.makedirs(os.path.join(CORPUS, target), exist_ok=True)
    with open(os.path.join(CORPUS, target, name), "wb") as f:
        f.write(data)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--convert", required=True)
    parser.add_argument("--quantize", required=True)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        write_seeds(args, tmp)


def write_seeds(args, tmp):
    config = json.load(open(os.path.join(ROOT, "models", "lasernet-64x512.json")))
    for name in config["modules"]:
        config["modules"][name] = {"width": 2, "blocks": 1}
    config["head"] = {"classes": ["vehicle"], "components": [1]}
    state = randomize(LaserNet(config), 0).state_dict()
    torch.save({"state_dict": state, "config": json.dumps(config)}, os.path.join(tmp, "tiny.pt"))
    subprocess.run(
        [args.convert, "--checkpoint", os.path.join(tmp, "tiny.pt"), "--output", os.path.join(tmp, "tiny.lnw")],
        check=True,
        capture_output=True,
    )
    write("weight_file", "tiny.lnw", open(os.path.join(tmp, "tiny.lnw"), "rb").read())
    # Version 2: the same with int8 activation scale records.
    subprocess.run(
        [
            args.quantize,
            "--model",
            os.path.join(tmp, "tiny.lnw"),
            "--calibration",
            os.path.join(ROOT, "models", "sample", "000000.bin"),
            "--output",
            os.path.join(tmp, "tiny-int8.lnw"),
        ],
        check=True,
        capture_output=True,
    )
    write("weight_file", "tiny-int8.lnw", open(os.path.join(tmp, "tiny-int8.lnw"), "rb").read())

    # Seeded, so that a rerun rewrites the committed seeds byte for byte.
    values = torch.Generator().manual_seed(0)
    small = {
        "w": torch.randn(2, 3, generator=values),
        "h": torch.randn(4, generator=values).half(),
        "t": torch.randn(3, 2, generator=values).t(),
        "n": torch.tensor(5),
    }
    buffer = io.BytesIO()
    torch.save(small, buffer)
    write("torch_checkpoint", "small.pt", buffer.getvalue())
    buffer = io.BytesIO()
    torch.save({"model": {"a.weight": torch.nn.Parameter(torch.ones(2, 2))}, "epoch": 1, "config": "{}"}, buffer)
    write("torch_checkpoint", "nested.pt", buffer.getvalue())
    with zipfile.ZipFile(io.BytesIO(buffer.getvalue())) as z:
        pickle_name = [n for n in z.namelist() if n.endswith("data.pkl")][0]
        write("pickle", "nested.pkl", z.read(pickle_name))
    with zipfile.ZipFile(os.path.join(tmp, "tiny.pt")) as z:
        write("pickle", "state_dict.pkl", z.read([n for n in z.namelist() if n.endswith("data.pkl")][0]))

    save_safetensors(
        {"w": torch.randn(2, 3, generator=values), "b": torch.randn(3, generator=values).bfloat16()},
        os.path.join(tmp, "s.safetensors"),
        {"lasernet_config": "{}"},
    )
    write("safetensors", "small.safetensors", open(os.path.join(tmp, "s.safetensors"), "rb").read())

    for name, array in (("f4.npy", np.arange(12, dtype=np.float32).reshape(3, 4)), ("f8.npy", np.ones((2, 1, 2)))):
        buffer = io.BytesIO()
        np.save(buffer, array)
        write("npy", name, buffer.getvalue())

    header = (
        "VERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
        "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\n"
    )
    write("pcd", "ascii.pcd", (header + "DATA ascii\n1 2 3 4 5\n-1 0.5 2 0 1\n10 -3 -1.5 0.2 63\n").encode())
    records = b"".join(
        struct.pack("<ffffH", *p) for p in ((1, 2, 3, 4, 5), (-1, 0.5, 2, 0, 1), (10, -3, -1.5, 0.2, 63))
    )
    write("pcd", "binary.pcd", (header + "DATA binary\n").encode() + records)
    # binary_compressed: every point's x, then every y, z, intensity and ring, as LZF literal runs of
    # up to 32 bytes (the fuzzer's mutations make the back-references).
    columns = [
        np.array(
            [p[f] for p in ((1, 2, 3, 4, 5), (-1, 0.5, 2, 0, 1), (10, -3, -1.5, 0.2, 63))],
            dtype=np.uint16 if f == 4 else np.float32,
        ).tobytes()
        for f in range(5)
    ]
    unpacked = b"".join(columns)
    stream = b"".join(
        bytes([len(unpacked[i : i + 32]) - 1]) + unpacked[i : i + 32] for i in range(0, len(unpacked), 32)
    )
    write(
        "pcd",
        "binary_compressed.pcd",
        (header + "DATA binary_compressed\n").encode() + struct.pack("<II", len(stream), len(unpacked)) + stream,
    )
    points = np.array([[10, 0, -1, 0.5], [5, 3, 0, 0.1], [20, -5, -1.5, 0.9], [np.nan, 1, 1, 1]], dtype=np.float32)
    write("kitti_bin", "four.bin", points.tobytes())
    hostile_input_seeds(config, state, tmp)
    onnx_seeds(args.convert, config, tmp)


def onnx_seeds(convert, config, tmp):
    """The tiny LaserNet exported at opsets 11 (fixed size) and 17 (dynamic height and width, so
    the Shape/Gather/Unsqueeze chains are there), and what the ONNX route writes: a weight file and
    a configuration with a graph section."""
    model = randomize(LaserNet(config), 0).eval()
    x = torch.zeros(1, config["input"]["channels"], 8, 16)
    dynamic = {"range_image": {2: "h", 3: "w"}, "head": {2: "h", 3: "w"}}
    for opset, axes in ((11, None), (17, dynamic)):
        path = os.path.join(tmp, f"tiny-{opset}.onnx")
        torch.onnx.export(
            model,
            x,
            path,
            opset_version=opset,
            input_names=["range_image"],
            output_names=["head"],
            **({"dynamic_axes": axes} if axes else {}),
        )
        write("onnx", f"tiny-opset{opset}.onnx", open(path, "rb").read())
    given = detector_config(config)
    given["input"] = dict(given["input"], height=8, width=16)
    with open(os.path.join(tmp, "onnx.json"), "w", encoding="utf-8") as f:
        json.dump(given, f)
    weights = os.path.join(tmp, "tiny-graph.lnw")
    subprocess.run(
        [
            convert,
            "--onnx",
            os.path.join(tmp, "tiny-17.onnx"),
            "--config",
            os.path.join(tmp, "onnx.json"),
            "--output",
            weights,
        ],
        check=True,
        capture_output=True,
    )
    data = open(weights, "rb").read()
    write("weight_file", "tiny-graph.lnw", data)
    config_bytes = struct.unpack_from("<Q", data, 32)[0]
    write("config", "tiny-graph.json", data[64 : 64 + config_bytes])


def hostile_input_seeds(config, state, tmp):
    """Issue 17's defects, one seed each, so every fuzz run starts from them."""
    # Deep nesting: 300,000 levels used to overflow the stack when freed (tests/tools/ has that case);
    # 20,000 here leads the fuzzer there without slowing every execution of the corpus tenfold.
    write("pickle", "regression-deep-tuple", b"\x80\x02)" + b"\x85" * 20000 + b".")
    # A two-tensor state dict: the layouts are what these seeds are for, and a whole network's
    # state would make every execution of the target slower.
    small = {"a.weight": torch.ones(2, 2), "a.bias": torch.zeros(2)}
    for name, payload in (
        (
            "numpy-scalars.pt",
            {"state_dict": {**small, "best": np.float64(0.5)}, "epoch": np.int64(3), "config": json.dumps(config)},
        ),
        ("model-state-dict.pt", {"model_state_dict": small, "optimizer_state_dict": {}}),
        ("config-dict.pt", {"net": small, "config": config}),
        # A lone surrogate, which pickle stores with surrogatepass: not UTF-8, so the configuration
        # cannot be written as JSON (nlohmann threw from dump() before the reader checked).
        ("regression-config-not-utf8.pt", {"net": small, "config": {"input": {"name": "\udc8b"}}}),
    ):
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        write("torch_checkpoint", name, buffer.getvalue())
        if name == "numpy-scalars.pt":
            with zipfile.ZipFile(io.BytesIO(buffer.getvalue())) as z:
                write("pickle", "numpy-scalars.pkl", z.read([n for n in z.namelist() if n.endswith("data.pkl")][0]))
    header = (
        "VERSION 0.7\nFIELDS x y z {field}\nSIZE 4 4 4 {size}\nTYPE F F F {type}\nCOUNT 1 1 1 1\n"
        "WIDTH 2\nHEIGHT 1\nPOINTS 2\n"
    )
    write(
        "pcd",
        "ascii-nan.pcd",
        (header.format(field="intensity", size=4, type="F") + "DATA ascii\nnan nan nan 0\n1 -inf 2 0.5\n").encode(),
    )
    write(
        "pcd",
        "intensity-u8.pcd",
        (header.format(field="intensity", size=1, type="U") + "DATA binary\n").encode()
        + struct.pack("<fffB", 1, 2, 3, 255)
        + struct.pack("<fffB", 4, 5, 6, 51),
    )
    write(
        "pcd",
        "field-i.pcd",
        (header.format(field="i", size=2, type="U") + "DATA ascii\n1 2 3 65535\n4 5 6 0\n").encode(),
    )
    write("pcd", "regression-negative-width", b"FIELDS x y z intensity\nWIDTH -5\nDATA ascii\n")
    tensors = {"a": torch.ones(4), "b": torch.ones(4)}
    path = os.path.join(tmp, "overlap.safetensors")
    save_safetensors(tensors, path, {"lasernet_config": "{}"})
    blob = open(path, "rb").read()
    length = struct.unpack("<Q", blob[:8])[0]
    st_header = json.loads(blob[8 : 8 + length])
    st_header["b"]["data_offsets"] = [8, 24]
    encoded = json.dumps(st_header).encode().ljust(length)
    write("safetensors", "regression-overlap", struct.pack("<Q", len(encoded)) + encoded + blob[8 + length :])
    buffer = io.BytesIO()
    np.save(buffer, np.zeros((0, 5, 4, 8), np.float32))
    write("npy", "empty-batch.npy", buffer.getvalue())
    # c_api_points: count, stride, x/y/z/intensity offsets as little-endian uint64, then point bytes
    # (count's lowest bit clear keeps it small; see fuzz_c_api_points.cpp).
    records = np.array([[10, 0, -1, 0.5], [5, 3, 0, 0.1], [20, -5, -1.5, 0.9]], dtype=np.float32).tobytes()
    layout = lambda count, stride, *offsets: struct.pack("<6Q", count << 1, stride, *offsets)
    write("c_api_points", "packed", layout(3, 16, 0, 4, 8, 12) + records)
    write("c_api_points", "pointcloud2-padded", layout(3, 32, 0, 4, 8, 16) + records * 2)
    write("c_api_points", "regression-offset-wraps", layout(3, 16, 2**64 - 4, 4, 8, 12) + records)
    write("c_api_points", "regression-stride-wraps", layout(3, 2**64 - 1, 0, 4, 8, 12) + records)
    for name in ("lasernet-64x512.json", "lasernet-small-64x512.json"):
        write("config", name, open(os.path.join(ROOT, "models", name), "rb").read())
    typo = json.load(open(os.path.join(ROOT, "models", "lasernet-small-64x512.json")))
    typo["postprocess"]["score_treshold"] = 0.5
    write("config", "regression-misspelt-key.json", json.dumps(typo).encode())
    wide = json.load(open(os.path.join(ROOT, "models", "lasernet-small-64x512.json")))
    wide["input"]["width"] = 1000000
    write("config", "regression-wide.json", json.dumps(wide).encode())
    write("npy_shapes", "two-by-three", b"2, 3\n" + np.arange(6, dtype=np.float32).tobytes())
    write("npy_shapes", "empty-batch", b"0, 5, 4, 8\n")
    write("npy_shapes", "huge", b"18446744073709551615, 2\n" + bytes(8))


if __name__ == "__main__":
    main()
