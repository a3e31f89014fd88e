"""End-to-end regression tests of the command-line tools against what a hostile or careless user
gives them (issue 17): each case either gets a clear error that names the problem, with exit status
1 or 2 and never a signal or a hang, or gives the right result, checked independently.

usage: /usr/bin/python3 -m pytest tests/tools/hostile_inputs_test.py --bin BUILD/tools --work DIR
       [--arch aarch64] [--emulated]

Every tool runs under a timeout (60 s; 900 s with --emulated, a cross build's tools under qemu): a case
that hangs (a FIFO, /dev/zero) fails instead of blocking CI. A return code below 0 (a signal such
as SIGSEGV) is always a failure.
"""

import json
import os
import shutil
import struct
import subprocess
import zipfile
from types import SimpleNamespace

import numpy as np
import torch

import build_arch
from lasernet_model import LaserNet, randomize
from lasernet_testing import ROOT, SAMPLE_SWEEP, SHIPPED_MODEL, tool
from quantization_aware import read_weight_file
from safetensors_io import save_safetensors


def tiny_config():
    with open(os.path.join(ROOT, "models", "lasernet-64x512.json"), encoding="utf-8") as f:
        config = json.load(f)
    config["input"].update(height=8, width=32)
    for name in config["modules"]:
        config["modules"][name] = {"width": 4, "blocks": 1}
    return config


class Harness:
    def __init__(self, args):
        self.args, self.work = args, args.work
        self.timeout = args.timeout
        self.failures, self.passed = [], 0
        self.config = tiny_config()
        self.state = randomize(LaserNet(self.config), 3).eval().state_dict()

    def path(self, name):
        return os.path.join(self.work, name)

    def run(self, tool, *arguments, stdout=subprocess.PIPE):
        try:
            result = subprocess.run(
                [getattr(self.args, tool), *arguments],
                stdout=stdout,
                stderr=subprocess.PIPE,
                text=True,
                timeout=self.timeout,
            )
        except subprocess.TimeoutExpired:
            return None
        return result

    def check(self, name, condition, detail=""):
        if condition:
            self.passed += 1
            print(f"ok    {name}")
        else:
            self.failures.append(name)
            print(f"FAIL  {name} {detail}")

    def expect_error(self, name, tool, arguments, message, stdout=subprocess.PIPE):
        result = self.run(tool, *arguments, stdout=stdout)
        if result is None:
            return self.check(name, False, "(hung: timed out after 60 s)")
        self.check(
            name,
            result.returncode in (1, 2) and message in result.stderr,
            f"(rc {result.returncode}, expected 1 or 2 and '{message}' in: {result.stderr.strip()[:400]})",
        )

    def expect_success(self, name, tool, arguments):
        result = self.run(tool, *arguments)
        ok = result is not None and result.returncode == 0
        self.check(name, ok, "(hung)" if result is None else f"(rc {result.returncode}: {result.stderr.strip()[:400]})")
        return result if ok else None

    def write_json(self, name, value):
        with open(self.path(name), "w", encoding="utf-8") as f:
            json.dump(value, f)
        return self.path(name)

    def checkpoint(self, name, payload):
        torch.save(payload, self.path(name))
        return self.path(name)

    def convert(self, checkpoint, out, *extra):
        return ["--checkpoint", checkpoint, "--output", self.path(out), *extra]

    # ---- crashes -------------------------------------------------------------------------------

    def deep_tuple_pickles(self):
        """A tuple nested 300,000 deep used to overflow the stack when freed (SIGSEGV)."""
        deep = b")" + b"\x85" * 300000
        valid = self.checkpoint("valid.pt", {"state_dict": self.state, "config": json.dumps(self.config)})
        with zipfile.ZipFile(valid) as z:
            entries = {n: z.read(n) for n in z.namelist()}
        pickle_name = next(n for n in entries if n.endswith("/data.pkl"))
        for label, program in [
            ("alone", b"\x80\x02" + deep + b"."),
            # The same beside a valid state dict: SETITEM 'deep' -> the tuple on the root dict, then STOP.
            ("inside", entries[pickle_name][:-1] + b"X" + struct.pack("<I", 4) + b"deep" + deep + b"s."),
        ]:
            path = self.path(f"deep-{label}.pt")
            with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
                for n, data in entries.items():
                    z.writestr(n, program if n == pickle_name else data)
            if label == "alone":
                self.expect_error(
                    "convert: 300,000-deep tuple alone",
                    "convert",
                    self.convert(path, "deep.lnw"),
                    "holds a tuple, expected a dict",
                )
            else:
                self.expect_success(
                    "convert: 300,000-deep tuple beside a valid state dict", "convert", self.convert(path, "deep.lnw")
                )

    def empty_batch(self):
        np.save(self.path("empty.npy"), np.zeros((0, 5, 8, 32), np.float32))
        self.convert_valid()
        self.expect_error(
            "infer: .npy batch of 0",
            "infer",
            ["--model", self.path("valid.lnw"), "--input", self.path("empty.npy"), "--output", self.path("out.npy")],
            "the batch holds 0 samples",
        )

    def convert_valid(self):
        if not os.path.exists(self.path("valid.lnw")):
            path = self.checkpoint("valid.pt", {"state_dict": self.state, "config": json.dumps(self.config)})
            subprocess.run(
                [self.args.convert, "--checkpoint", path, "--output", self.path("valid.lnw")],
                check=True,
                capture_output=True,
            )

    # ---- unbounded reads and hangs -------------------------------------------------------------

    def devices_and_fifos(self):
        for name in ("zero.bin", "zero.pcd", "zero.npy", "zero.pt"):
            link = self.path(name)
            if os.path.lexists(link):
                os.remove(link)
            os.symlink("/dev/zero", link)
        self.convert_valid()
        for name in ("zero.bin", "zero.pcd"):
            self.expect_error(
                f"detect: --input {name} -> /dev/zero",
                "detect",
                ["--model", SHIPPED_MODEL, "--input", self.path(name)],
                "is not a regular file and gives more than 256 MiB",
            )
        self.expect_error(
            "infer: --input -> /dev/zero",
            "infer",
            ["--model", self.path("valid.lnw"), "--input", self.path("zero.npy"), "--output", self.path("out.npy")],
            "is not a regular file and gives more than 256 MiB",
        )
        self.expect_error(
            "convert: --checkpoint -> /dev/zero",
            "convert",
            self.convert(self.path("zero.pt"), "z.lnw"),
            "is not a regular file and gives more than 256 MiB",
        )
        fifo = self.path("nowriter.pcd")
        if os.path.lexists(fifo):
            os.remove(fifo)
        os.mkfifo(fifo)
        self.expect_error(
            "detect: --input a FIFO with no writer",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", fifo],
            "PCD header ends before its DATA line",
        )
        self.expect_error(
            "detect: --model a FIFO", "detect", ["--model", fifo, "--input", SAMPLE_SWEEP], "not a regular file"
        )

    # ---- errors ignored ------------------------------------------------------------------------

    def full_output(self):
        for fmt in ("json", "kitti"):
            with open("/dev/full", "w") as full:
                self.expect_error(
                    f"detect: --format {fmt} > /dev/full",
                    "detect",
                    ["--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--format", fmt],
                    "writing standard output failed",
                    stdout=full,
                )

    # ---- silently wrong results ----------------------------------------------------------------

    def misspelt_keys(self):
        checkpoint = self.checkpoint("bare.pt", self.state)
        for label, mutate, message in [
            (
                "postprocess.score_treshold",
                lambda c: c["postprocess"].update(score_treshold=0.5),
                "'postprocess.score_treshold' is not a known field; did you mean 'score_threshold'?",
            ),
            (
                "postproces",
                lambda c: c.update(postproces={}),
                "'postproces' is not a known field; did you mean 'postprocess'?",
            ),
            (
                "input.widht",
                lambda c: c["input"].update(widht=32),
                "'input.widht' is not a known field; did you mean 'width'?",
            ),
        ]:
            config = json.loads(json.dumps(self.config))
            mutate(config)
            self.expect_error(
                f"convert: misspelt key {label}",
                "convert",
                self.convert(checkpoint, "typo.lnw", "--config", self.write_json("typo.json", config)),
                message,
            )

    def contradicting_config(self):
        stored = self.checkpoint("embedded.pt", {"state_dict": self.state, "config": json.dumps(self.config)})
        other = json.loads(json.dumps(self.config))
        other["batch_norm_eps"] = 0.1
        given = self.write_json("eps.json", other)
        self.expect_error(
            "convert: --config contradicting the embedded one",
            "convert",
            self.convert(stored, "eps.lnw", "--config", given),
            "'batch_norm_eps' is 0.1 in --config and 1e-05 in the checkpoint; pass --override-config",
        )
        self.expect_success(
            "convert: the same with --override-config",
            "convert",
            self.convert(stored, "eps.lnw", "--config", given, "--override-config"),
        )
        self.expect_success(
            "convert: a --config equal to the embedded one",
            "convert",
            self.convert(stored, "same.lnw", "--config", self.write_json("same.json", self.config)),
        )

    def non_finite_weights(self):
        for label, value in [("NaN", float("nan")), ("+inf", float("inf"))]:
            state = {k: v.clone() for k, v in self.state.items()}
            name = next(k for k in state if k.endswith("conv1.weight"))
            state[name].view(-1)[5] = value
            path = self.checkpoint(f"nonfinite-{label}.pt", {"state_dict": state, "config": json.dumps(self.config)})
            self.expect_error(
                f"convert: a {label} weight",
                "convert",
                self.convert(path, "nan.lnw"),
                f"element 5 (of {state[name].numel()}) is {label}: weights must be finite",
            )

    def absurd_normalization(self):
        checkpoint = self.checkpoint("bare.pt", self.state)
        for label, pair in [("scale 1e-40", [0.0, 1e-40]), ("offset 1e300", [1e300, 1.0])]:
            config = json.loads(json.dumps(self.config))
            config["projection"]["normalization"]["range"] = pair
            self.expect_error(
                f"convert: normalisation {label}",
                "convert",
                self.convert(checkpoint, "norm.lnw", "--config", self.write_json("norm.json", config)),
                "'projection.normalization.range' must be [offset, scale] with |offset| <= 1e6",
            )

    def pcd_intensity_ranges(self):
        """A sweep with intensities 0-255 (uint8, or float with --intensity-scale 255) detects what the
        same sweep with 0-1 floats does; read raw, it used to give the 200-detection cap against 39."""
        points = np.fromfile(SAMPLE_SWEEP, np.float32).reshape(-1, 4)
        n = len(points)
        header = (
            "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 {size}\nTYPE F F F {type}\nCOUNT 1 1 1 1\n"
            f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
        )
        xyz = points[:, :3].astype("<f4")
        u8 = np.clip(np.round(points[:, 3] * 255), 0, 255).astype(np.uint8)
        records = np.zeros(n, dtype=[("xyz", "<f4", 3), ("i", "u1")])
        records["xyz"], records["i"] = xyz, u8
        with open(self.path("u8.pcd"), "wb") as f:
            f.write(header.format(size=1, type="U").encode() + records.tobytes())
        # The reference: the same sweep with the uint8-rounded intensities as 0-1 floats.
        with open(self.path("f01.pcd"), "wb") as f:
            f.write(
                header.format(size=4, type="F").encode()
                + np.concatenate([xyz, (u8 / 255.0).astype("<f4")[:, None]], 1).tobytes()
            )
        with open(self.path("f255.pcd"), "wb") as f:
            f.write(
                header.format(size=4, type="F").encode() + np.concatenate([xyz, u8.astype("<f4")[:, None]], 1).tobytes()
            )

        def detections(*extra):
            result = self.run("detect", "--model", SHIPPED_MODEL, *extra)
            if result is None or result.returncode != 0:
                return None
            return sorted(
                (d["class"], round(d["center"][0], 2), round(d["center"][1], 2))
                for d in json.loads(result.stdout)["detections"]
            )

        reference = detections("--input", self.path("f01.pcd"))
        self.check(
            "detect: reference 0-1 float PCD",
            reference is not None and 0 < len(reference) < 100,
            f"({reference and len(reference)} detections)",
        )
        uint8 = detections("--input", self.path("u8.pcd"))
        self.check(
            "detect: uint8 0-255 PCD detects what the 0-1 float one does",
            uint8 == reference,
            f"({uint8 and len(uint8)} against {reference and len(reference)})",
        )
        scaled = detections("--input", self.path("f255.pcd"), "--intensity-scale", "255")
        self.check(
            "detect: float 0-255 PCD with --intensity-scale 255 likewise",
            scaled == reference,
            f"({scaled and len(scaled)} against {reference and len(reference)})",
        )

    def overlapping_safetensors(self):
        path = self.path("overlap.safetensors")
        save_safetensors({"a": torch.ones(4), "b": torch.ones(4)}, path, {"lasernet_config": json.dumps(self.config)})
        with open(path, "rb") as f:
            blob = f.read()
        length = struct.unpack("<Q", blob[:8])[0]
        header = json.loads(blob[8 : 8 + length])
        header["b"]["data_offsets"] = [8, 24]  # over a's last 8 bytes
        encoded = json.dumps(header).encode().ljust(length)
        with open(path, "wb") as f:
            f.write(struct.pack("<Q", len(encoded)) + encoded + blob[8 + length :])
        self.expect_error(
            "convert: overlapping safetensors offsets",
            "convert",
            self.convert(path, "o.lnw"),
            "overlap tensor 'a' at [0, 16]",
        )

    def output_over_input(self):
        path = self.checkpoint("self.pt", {"state_dict": self.state, "config": json.dumps(self.config)})
        before = open(path, "rb").read()
        self.expect_error(
            "convert: --output equal to --checkpoint",
            "convert",
            ["--checkpoint", path, "--output", path],
            "is the checkpoint itself",
        )
        self.check("convert: the checkpoint is left intact", open(path, "rb").read() == before)

    # ---- real files that used to be refused ----------------------------------------------------

    def real_checkpoint_layouts(self):
        config = self.write_json("tiny.json", self.config)
        state_with_metric = dict(self.state)
        state_with_metric["best_ap"] = np.float64(0.61)
        cases = [
            (
                "numpy scalars beside and inside the state dict",
                {
                    "state_dict": state_with_metric,
                    "best": np.float32(0.5),
                    "epoch": np.int64(12),
                    "config": json.dumps(self.config),
                },
                [],
            ),
            (
                "{'model_state_dict': ...} (the PyTorch tutorial's layout)",
                {"model_state_dict": self.state, "optimizer_state_dict": {}},
                ["--config", config],
            ),
            ("{'net': ...}", {"net": self.state}, ["--config", config]),
            (
                "--state-dict-key weights",
                {"weights": self.state, "model": {"x": torch.ones(1)}},
                ["--config", config, "--state-dict-key", "weights"],
            ),
            ("a configuration stored as a dict", {"state_dict": self.state, "config": self.config}, []),
        ]
        self.convert_valid()
        result = self.run(
            "infer",
            "--model",
            self.path("valid.lnw"),
            "--input",
            self.path("x.npy"),
            "--output",
            self.path("y-reference.npy"),
        )
        self.check("infer: the plain checkpoint's output", result is not None and result.returncode == 0)
        reference = np.load(self.path("y-reference.npy"))
        for label, payload, extra in cases:
            path = self.checkpoint("layout.pt", payload)
            out = self.path("layout.lnw")
            if self.expect_success(f"convert: {label}", "convert", ["--checkpoint", path, "--output", out, *extra]):
                # The weights written are the state dict's: inference equals the plain checkpoint's.
                result = self.run(
                    "infer", "--model", out, "--input", self.path("x.npy"), "--output", self.path("y.npy")
                )
                y = np.load(self.path("y.npy")) if result is not None and result.returncode == 0 else None
                self.check(f"infer: {label} gives the same output", y is not None and np.array_equal(y, reference))
        self.expect_error(
            "convert: --state-dict-key that is absent",
            "convert",
            self.convert(
                self.checkpoint("net.pt", {"net": self.state}),
                "x.lnw",
                "--config",
                config,
                "--state-dict-key",
                "missing",
            ),
            "has no top-level entry 'missing' (--state-dict-key); its entries are 'net'",
        )

    def pcd_variants(self):
        nan_pcd = (
            "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\n"
            "HEIGHT 2\nPOINTS 4\nDATA ascii\nnan nan nan 0\n10 1 -1 0.5\nnan nan nan 0\n12 -2 -1 0.2\n"
        )
        with open(self.path("organized.pcd"), "w") as f:
            f.write(nan_pcd)
        result = self.expect_success(
            "detect: ascii PCD with nan (PCL's organized clouds)",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", self.path("organized.pcd")],
        )
        if result:
            summary = json.loads(result.stdout)["points"]
            self.check(
                "detect: the nan points are counted as dropped",
                summary["total"] == 4 and summary["dropped_not_finite"] == 2,
                str(summary),
            )
        for field in ("i", "reflectance", None):
            fields = "x y z" + (f" {field}" if field else "")
            count = 4 if field else 3
            text = (
                f"FIELDS {fields}\nSIZE {' '.join(['4'] * count)}\nTYPE {' '.join(['F'] * count)}\n"
                f"COUNT {' '.join(['1'] * count)}\nPOINTS 1\nDATA ascii\n10 1 -1{' 0.5' if field else ''}\n"
            )
            with open(self.path("field.pcd"), "w") as f:
                f.write(text)
            result = self.expect_success(
                f"detect: PCD intensity field {field or '(none)'}",
                "detect",
                ["--model", SHIPPED_MODEL, "--input", self.path("field.pcd")],
            )
            if result:
                self.check(
                    f"detect: points without intensity counted ({field or 'none'})",
                    json.loads(result.stdout)["points"]["without_intensity"] == (0 if field else 1),
                )

    # ---- unclear messages ----------------------------------------------------------------------

    def clear_messages(self):
        wide = json.loads(json.dumps(self.config))
        wide["input"]["width"] = 1000000
        self.expect_error(
            "convert: a configuration 1e6 wide",
            "convert",
            self.convert(
                self.checkpoint("bare.pt", self.state), "w.lnw", "--config", self.write_json("wide.json", wide)
            ),
            "'input.width' must be in [1, 16384], found 1000000",
        )
        self.expect_error(
            "detect: --threads 1000000",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--threads", "1000000"],
            "threads must be 1 to 256, got 1000000",
        )
        self.convert_valid()
        np.save(self.path("wide.npy"), np.zeros((5, 8, 20000), np.float32))
        self.expect_error(
            "infer: an input 20000 wide",
            "infer",
            ["--model", self.path("valid.lnw"), "--input", self.path("wide.npy"), "--output", self.path("out.npy")],
            "input size 8x20000 exceeds the largest range image taken",
        )
        self.expect_error(
            "detect: an unknown last option",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--bogus"],
            "unknown argument '--bogus'",
        )
        self.expect_error(
            "detect: a known option missing its value",
            "detect",
            ["--model", SHIPPED_MODEL, "--input"],
            "'--input' needs a value",
        )
        self.expect_error(
            "detect: an unknown precision",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--precision", "int4"],
            "unknown precision 'int4': expected fp32, bf16 or int8",
        )
        self.expect_error(
            "infer: an unknown precision",
            "infer",
            [
                "--model",
                self.path("valid.lnw"),
                "--input",
                self.path("x.npy"),
                "--output",
                self.path("out.npy"),
                "--precision",
                "fp16",
            ],
            "unknown precision 'fp16'",
        )
        # A CPU without bf16 dot products is simulated by withholding the feature: the error names it.
        feature = build_arch.names(self.args.arch)["bf16_feature"]
        result = subprocess.run(
            [self.args.detect, "--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--precision", "bf16"],
            capture_output=True,
            text=True,
            timeout=self.timeout,
            env={**os.environ, "LASERNET_ISA_MASK": feature},
        )
        self.check(
            f"detect: bf16 where {feature} is withheld",
            result.returncode == 1 and build_arch.bf16_refusal(self.args.arch) in result.stderr and result.stdout == "",
            f"(rc {result.returncode}: {result.stderr.strip()[:400]})",
        )

    def quantization(self):
        """lasernet-quantize and int8 against what a careless user gives them."""
        self.expect_error(
            "detect: int8 with a model that has no scales",
            "detect",
            ["--model", SHIPPED_MODEL, "--input", SAMPLE_SWEEP, "--precision", "int8"],
            "has no activation scales: calibrate it with lasernet-quantize first",
        )
        os.makedirs(self.path("no-sweeps"), exist_ok=True)
        self.expect_error(
            "quantize: a folder without sweeps",
            "quantize",
            ["--model", SHIPPED_MODEL, "--calibration", self.path("no-sweeps"), "--output", self.path("q.lnw")],
            "holds no .bin or .pcd sweep",
        )
        self.expect_error(
            "quantize: a missing calibration path",
            "quantize",
            ["--model", SHIPPED_MODEL, "--calibration", self.path("nowhere"), "--output", self.path("q.lnw")],
            "no such sweep file or folder",
        )
        self.expect_error(
            "quantize: an unknown method",
            "quantize",
            ["--model", SHIPPED_MODEL, "--calibration", SAMPLE_SWEEP, "--output", self.path("q.lnw"), "--method", "kl"],
            "unknown scale method 'kl': expected max, percentile or mse",
        )
        self.expect_error(
            "quantize: a percentile above 100",
            "quantize",
            [
                "--model",
                SHIPPED_MODEL,
                "--calibration",
                SAMPLE_SWEEP,
                "--output",
                self.path("q.lnw"),
                "--percentile",
                "250",
            ],
            "--percentile must be in (0, 100], got 250",
        )
        with open(self.path("torn.bin"), "wb") as f:
            f.write(b"\0" * 23)
        os.makedirs(self.path("torn"), exist_ok=True)
        os.replace(self.path("torn.bin"), self.path(os.path.join("torn", "000000.bin")))
        self.expect_error(
            "quantize: a torn sweep",
            "quantize",
            ["--model", SHIPPED_MODEL, "--calibration", self.path("torn"), "--output", self.path("q.lnw")],
            "not a multiple of 16",
        )
        # A calibrated model detects at int8 (where the CPU can) and still loads at fp32.
        result = self.run(
            "quantize", "--model", SHIPPED_MODEL, "--calibration", SAMPLE_SWEEP, "--output", self.path("q.lnw")
        )
        self.check(
            "quantize: the sample sweep",
            result is not None and result.returncode == 0 and "scales of" in result.stdout,
            f"({result.stderr.strip()[:300] if result else 'timeout'})",
        )
        self.expect_success(
            "detect: the calibrated model at fp32", "detect", ["--model", self.path("q.lnw"), "--input", SAMPLE_SWEEP]
        )
        result = subprocess.run(
            [self.args.detect, "--model", self.path("q.lnw"), "--input", SAMPLE_SWEEP, "--precision", "int8"],
            capture_output=True,
            text=True,
            timeout=self.timeout,
            env={**os.environ, "LASERNET_ISA_MASK": build_arch.names(self.args.arch)["int8_feature"]},
        )
        self.check(
            f"detect: int8 where {build_arch.names(self.args.arch)['int8_feature']} is withheld",
            result.returncode == 1 and build_arch.int8_refusal(self.args.arch) in result.stderr and result.stdout == "",
            f"(rc {result.returncode}: {result.stderr.strip()[:400]})",
        )

    def reconfigured_model(self):
        """--model swaps a converted model's post-processing without its checkpoint: the tensors and
        activation scales come through byte for byte (read back by the Python reader of the file's
        table, not the C++ one), and a configuration that changes the network is refused unless asked for."""
        self.convert_valid()
        calibrated = self.path("q.lnw")  # from quantization(): it has activation scales to keep
        stored_config, stored_parameters, stored_scales = read_weight_file(calibrated)
        config = json.loads(json.dumps(stored_config))
        config["postprocess"].update(score_threshold=0.5, min_detection_score=0.5, max_detections=3)
        given = self.write_json("post.json", config)
        out = self.path("reconfigured.lnw")
        self.expect_success(
            "convert: --model with new post-processing",
            "convert",
            ["--model", calibrated, "--config", given, "--output", out],
        )
        written_config, written_parameters, written_scales = read_weight_file(out)

        def raw(parameters, scales):
            return (
                {name: (tuple(t.shape), t.numpy().tobytes()) for name, t in parameters.items()},
                {name: (kind, values.shape, values.tobytes()) for name, (kind, values) in scales.items()},
            )

        self.check(
            "convert: --model keeps every tensor and scale record byte for byte",
            raw(written_parameters, written_scales) == raw(stored_parameters, stored_scales) and len(stored_scales) > 0,
            f"({len(written_parameters)} tensors and {len(written_scales)} scale records against "
            f"{len(stored_parameters)} and {len(stored_scales)})",
        )
        self.check("convert: --model writes the configuration given", written_config == config)
        result = self.run("detect", "--model", out, "--input", SAMPLE_SWEEP)
        scores = (
            [d["score"] for d in json.loads(result.stdout)["detections"]] if result and result.returncode == 0 else None
        )
        self.check(
            "detect: the reconfigured model applies its post-processing",
            scores is not None and 0 < len(scores) <= 3 and min(scores) >= 0.5,
            f"(scores {scores})",
        )
        network = json.loads(json.dumps(stored_config))
        network["batch_norm_eps"] = 0.1
        changed = self.write_json("network.json", network)
        self.expect_error(
            "convert: --model with a configuration that changes the network",
            "convert",
            ["--model", calibrated, "--config", changed, "--output", self.path("r2.lnw")],
            "changes more than the post-processing of " + calibrated + ": 'batch_norm_eps' is 0.1 in "
            "--config and 1e-05 in the model; pass --override-config",
        )
        wider = json.loads(json.dumps(stored_config))
        first = next(iter(wider["modules"]))
        wider["modules"][first]["width"] = 2 * wider["modules"][first]["width"]
        self.expect_error(
            "convert: --model --override-config with tensors the configuration does not fit",
            "convert",
            [
                "--model",
                calibrated,
                "--config",
                self.write_json("wider.json", wider),
                "--override-config",
                "--output",
                self.path("r3.lnw"),
            ],
            "has shape",
        )
        self.expect_error(
            "convert: --model without --config",
            "convert",
            ["--model", calibrated, "--output", self.path("r4.lnw")],
            "--model needs --config",
        )
        self.expect_error(
            "convert: --model beside --checkpoint",
            "convert",
            [
                "--model",
                calibrated,
                "--checkpoint",
                self.path("valid.pt"),
                "--config",
                given,
                "--output",
                self.path("r5.lnw"),
            ],
            "three routes: give one of them",
        )
        self.expect_error(
            "convert: --model over itself",
            "convert",
            ["--model", out, "--config", given, "--output", out],
            "is the --model file itself",
        )

    def fresh_sweep_folder(self, name, output):
        """The valid tiny model, an empty folder `name` for sweeps, no `output` folder, and the
        sample sweep's points to write sweeps from."""
        self.convert_valid()
        folder, out = self.path(name), self.path(output)
        shutil.rmtree(folder, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(folder)
        return self.path("valid.lnw"), folder, out, np.fromfile(SAMPLE_SWEEP, np.float32).reshape(-1, 4)

    def calibration_per_frame(self):
        """KITTI's layout, a calib file per frame: two that differ in the camera's offset, so that a
        folder run that took one file for both would write the other's boxes."""
        calibrations = self.path("calib")
        os.makedirs(calibrations, exist_ok=True)
        for stem, offset in (("000000", 0.0), ("000001", 0.5)):
            with open(os.path.join(calibrations, stem + ".txt"), "w", encoding="utf-8") as f:
                f.write(
                    "P2: 700 0 600 0 0 700 180 0 0 0 1 0\nR0_rect: 1 0 0 0 1 0 0 0 1\n"
                    f"Tr_velo_to_cam: 0 -1 0 {offset} 0 0 -1 0 1 0 0 0\n"
                )
        return calibrations

    def sweep_folders(self):
        """A folder --input runs every sweep through one detector: each output is byte for byte what
        the same sweep detected alone writes; a sweep that cannot be read is named, skipped and makes
        the exit status 1 while the others are written; a folder without --output, a folder with no
        sweeps and a --calib folder for one sweep are refused by name."""
        model, folder, out, points = self.fresh_sweep_folder("sweeps", "detected")
        points[::2].tofile(os.path.join(folder, "000000.bin"))
        points[1::2].tofile(os.path.join(folder, "000001.bin"))
        with open(os.path.join(folder, "broken.bin"), "wb") as f:
            f.write(points.tobytes()[:5])
        with open(os.path.join(folder, "notes.txt"), "w", encoding="utf-8") as f:
            f.write("not a sweep\n")
        for fmt, extension in (("json", ".json"), ("kitti", ".txt")):
            result = self.run("detect", "--model", model, "--input", folder, "--output", out, "--format", fmt)
            self.check(
                f"detect: folder ({fmt}) with a broken sweep: rc 1, the sweep named",
                result is not None
                and result.returncode == 1
                and "broken.bin: KITTI .bin size 5" in result.stderr
                and "1 of 3 sweeps" in result.stderr,
                "(hung)" if result is None else f"(rc {result.returncode}: {result.stderr.strip()[:400]})",
            )
            written = sorted(os.listdir(out)) if os.path.isdir(out) else []
            self.check(
                f"detect: folder ({fmt}) wrote the two good sweeps, nothing for the others",
                [n for n in written if n.endswith(extension)] == ["000000" + extension, "000001" + extension],
                f"({written})",
            )
            for stem in ("000000", "000001"):
                alone = self.run(
                    "detect", "--model", model, "--input", os.path.join(folder, stem + ".bin"), "--format", fmt
                )
                path = os.path.join(out, stem + extension)
                folder_text = open(path, encoding="utf-8").read() if os.path.exists(path) else None
                self.check(
                    f"detect: folder ({fmt}) output of {stem} is the single sweep's",
                    alone is not None and alone.returncode == 0 and folder_text == alone.stdout,
                    f"({len(folder_text or '')} against {len(alone.stdout) if alone else None} characters)",
                )
        single = self.path("single.json")
        written = self.run(
            "detect", "--model", model, "--input", os.path.join(folder, "000000.bin"), "--output", single
        )
        alone = self.run("detect", "--model", model, "--input", os.path.join(folder, "000000.bin"))
        self.check(
            "detect: one sweep with --output FILE writes what standard output gets",
            written is not None
            and written.returncode == 0
            and written.stdout == ""
            and alone is not None
            and os.path.exists(single)
            and open(single, encoding="utf-8").read() == alone.stdout,
        )
        calibrations = self.calibration_per_frame()
        calibrated = self.path("detected-calib")
        shutil.rmtree(calibrated, ignore_errors=True)
        self.run(
            "detect",
            "--model",
            model,
            "--input",
            folder,
            "--output",
            calibrated,
            "--format",
            "kitti",
            "--calib",
            calibrations,
        )
        outputs = []
        for stem in ("000000", "000001"):
            alone = self.run(
                "detect",
                "--model",
                model,
                "--input",
                os.path.join(folder, stem + ".bin"),
                "--format",
                "kitti",
                "--calib",
                os.path.join(calibrations, stem + ".txt"),
            )
            path = os.path.join(calibrated, stem + ".txt")
            outputs.append(open(path, encoding="utf-8").read() if os.path.exists(path) else None)
            self.check(
                f"detect: folder with a calib folder: {stem} placed by its own calib file",
                alone is not None and alone.returncode == 0 and outputs[-1] == alone.stdout and alone.stdout,
                f"({len(outputs[-1] or '')} against {len(alone.stdout) if alone else None} characters)",
            )
        self.expect_error(
            "detect: a folder without --output",
            "detect",
            ["--model", model, "--input", folder],
            "is a folder: name the folder for the detections with --output",
        )
        empty = self.path("no-sweeps")
        os.makedirs(empty, exist_ok=True)
        self.expect_error(
            "detect: a folder without sweeps",
            "detect",
            ["--model", model, "--input", empty, "--output", out],
            "no .bin or .pcd sweeps",
        )
        self.expect_error(
            "detect: a --calib folder for one sweep",
            "detect",
            ["--model", model, "--input", SAMPLE_SWEEP, "--format", "kitti", "--calib", empty],
            "which only a folder --input takes",
        )

    def poses_files(self):
        """--poses: bad pose files are named by file, line and field; a sweep without a pose, a
        sweep not named by its index, a single sweep, --resume and --shard are refused by name, with
        nothing written; a valid file gives every detection a track id, and a calib folder places each
        held sweep by its own file."""
        model, folder, out, points = self.fresh_sweep_folder("posed", "posed-detected")
        points.tofile(os.path.join(folder, "000000.bin"))
        points.tofile(os.path.join(folder, "000001.bin"))
        detect = ["--model", model, "--input", folder, "--output", out, "--poses"]
        for name, text, message in (
            ("three fields", "0 0 0\n1 0 0 0\n", "poses.txt:1: expected INDEX X Y YAW [TIME], found 3 fields"),
            ("a word", "0 0 0 0\n1 0 zero 0\n", "poses.txt:2: Y 'zero' is not a finite number"),
            ("indices out of order", "1 0 0 0\n0 0 0 0\n", "poses.txt:2: index 0 after 1: indices must increase"),
            ("a missing sweep", "0 0 0 0\n2 1 0 0\n", "poses.txt: no pose for sweep 1"),
            ("no lines", "\n", "poses.txt: no poses"),
        ):
            poses = self.path("poses.txt")
            with open(poses, "w", encoding="utf-8") as f:
                f.write(text)
            self.expect_error(f"detect --poses: {name}", "detect", detect + [poses], message)
            self.check(f"detect --poses: {name}: nothing written", not os.listdir(out) if os.path.isdir(out) else True)
        self.expect_error(
            "detect --poses: a missing file", "detect", detect + [self.path("nowhere.txt")], "nowhere.txt"
        )
        with open(self.path("poses.txt"), "w", encoding="utf-8") as f:
            f.write("0 0 0 0\n1 1.2 0 0.01\n")
        for extra, message in (
            (["--resume"], "--resume cannot go with --poses"),
            (["--shard", "0/2"], "--shard cannot go with --poses"),
            (["--sweep-period", "0"], "--sweep-period is in seconds, above 0"),
        ):
            self.expect_error(
                f"detect --poses {extra[0]}", "detect", detect + [self.path("poses.txt"), *extra], message
            )
        self.expect_error(
            "detect --poses on one sweep",
            "detect",
            ["--model", model, "--input", os.path.join(folder, "000000.bin"), "--poses", self.path("poses.txt")],
            "--poses needs a folder --input",
        )
        self.expect_error(
            "detect --sweep-period without --poses",
            "detect",
            ["--model", model, "--input", folder, "--output", out, "--sweep-period", "0.1"],
            "--sweep-period needs --poses",
        )
        points.tofile(os.path.join(folder, "last.bin"))
        self.expect_error(
            "detect --poses: a sweep not named by its index", "detect", detect + [self.path("poses.txt")],
            "last.bin: with --poses a sweep's file name is its index",
        )  # fmt: skip
        os.remove(os.path.join(folder, "last.bin"))
        if self.expect_success("detect --poses: a valid file", "detect", detect + [self.path("poses.txt")]):
            tracks = [
                d["track"]
                for stem in ("000000", "000001")
                for d in json.load(open(os.path.join(out, stem + ".json"), encoding="utf-8"))["detections"]
            ]
            self.check("detect --poses: every detection has a track id", all(isinstance(t, int) for t in tracks))
        # The held sweeps are written with their own calib files: each label's location (which the
        # turn leaves alone) is the one the same folder run without --poses writes.
        kitti = ["--format", "kitti", "--calib", self.calibration_per_frame()]
        placed = {}
        for name, extra in (("posed-kitti", ["--poses", self.path("poses.txt")]), ("unposed-kitti", [])):
            target = self.path(name)
            shutil.rmtree(target, ignore_errors=True)
            self.run("detect", "--model", model, "--input", folder, "--output", target, *kitti, *extra)
            placed[name] = [
                [line.split()[11:14] for line in open(os.path.join(target, stem + ".txt"), encoding="utf-8")]
                if os.path.exists(os.path.join(target, stem + ".txt"))
                else None
                for stem in ("000000", "000001")
            ]
        self.check(
            "detect --poses with a calib folder: each sweep placed by its own file",
            placed["posed-kitti"] == placed["unposed-kitti"]
            and all(placed["posed-kitti"])
            and placed["posed-kitti"][0] != placed["posed-kitti"][1],
            f"({placed})",
        )

    def run_all(self):
        np.save(self.path("x.npy"), np.random.default_rng(1).standard_normal((5, 8, 32)).astype(np.float32))
        for case in (
            self.deep_tuple_pickles,
            self.empty_batch,
            self.devices_and_fifos,
            self.full_output,
            self.misspelt_keys,
            self.contradicting_config,
            self.non_finite_weights,
            self.absurd_normalization,
            self.pcd_intensity_ranges,
            self.overlapping_safetensors,
            self.output_over_input,
            self.real_checkpoint_layouts,
            self.pcd_variants,
            self.clear_messages,
            self.quantization,
            self.reconfigured_model,
            self.sweep_folders,
            self.poses_files,
        ):
            case()
        print(f"{self.passed} passed, {len(self.failures)} failed")
        return self.failures


def test_hostile_inputs(bin_dir, work, arch, emulated):
    assert arch in build_arch.ARCHES, f"--arch {arch}: not one of {build_arch.ARCHES}"
    args = SimpleNamespace(
        **{name: tool(bin_dir, f"lasernet-{name}") for name in ("convert", "infer", "detect", "quantize")},
        work=work,
        arch=arch,
        timeout=900.0 if emulated else 60.0,
    )
    os.makedirs(work, exist_ok=True)
    failures = Harness(args).run_all()
    assert not failures, f"{len(failures)} case(s) failed: {failures}"
