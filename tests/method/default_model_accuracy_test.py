"""The shipped model still reaches at least 90% of its documented held-out AP (docs/results.md,
models/lasernet-small-accuracy.json), against the annotated labels and against the simulator's
true boxes, through the C++ pipeline: lasernet-sim regenerates the fixed
held-out sequences (deterministic seeds), lasernet-detect runs the model, lasernet-eval scores it.
A regression anywhere in projection, engine, decoding or post-processing shows up here.

The corner distributions are held too: against the true boxes, each class's calibration gap and
coverage of the central 50% and 90% intervals (lasernet-eval's, all corner coordinates) must lie
within the bootstrap 95% interval over sweeps that the accuracy file's "calibration_true" records
for these sweeps: the spread a resampling of the same 60 sweeps gives, which is what these sweeps
can tell apart (docs/results.md has the 600-sweep figures and the targets they meet).

test_default_model_accuracy_subset holds the model instead to the figures of the accuracy file's "subset": 3 sweeps of one
held-out seed, measured with the x86-64 build. A cross build runs its tools under an emulator,
some 370 times slower than natively (23 s a sweep), where the 60 sweeps would take 23 minutes:
the AArch64 build must reach 90% of what the x86-64 build reaches on the same sweeps, and the
x86-64 build is held to its own figures there too.

usage: /usr/bin/python3 -m pytest tests/method/default_model_accuracy_test.py[::test_default_model_accuracy_subset]
       --bin BUILD/tools --work DIR
"""

import json
import os
import subprocess
import sys
from types import SimpleNamespace

from lasernet_testing import ROOT


def held_to_documented(bin_dir, work, subset):
    args = SimpleNamespace(bin=bin_dir, work=work, subset=subset)
    reference = json.load(open(os.path.join(ROOT, "models", "lasernet-small-accuracy.json")))
    if args.subset:
        reference = reference["subset"]
    subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "tools", "reference", "evaluate_model.py"),
            "--model",
            os.path.join(ROOT, "models", "lasernet-small.lnw"),
            "--bin",
            args.bin,
            "--work",
            args.work,
            "--seeds",
            reference["seeds"],
            "--sweeps",
            str(reference["sweeps"]),
            "--detect-only",
        ],
        check=True,
        capture_output=True,
    )
    merged = os.path.join(args.work, "merged")
    failures = []
    for truth, block in (("label", "average_precision"), ("true", "average_precision_true")):
        for key, expected in reference[block].items():
            cls, threshold = key.split("@")
            summary = os.path.join(args.work, f"{truth}-{cls}-{threshold}.json")
            subprocess.run(
                [
                    os.path.join(args.bin, "eval", "lasernet-eval"),
                    "--labels",
                    merged,
                    "--detections",
                    os.path.join(merged, "detections"),
                    "--truth",
                    truth,
                    "--iou",
                    f"{cls}={threshold}",
                    "--json",
                    summary,
                ],
                check=True,
                capture_output=True,
            )
            ap = json.load(open(summary))["classes"][cls]["average_precision"]
            ok = ap >= 0.9 * expected
            print(
                f"{'ok  ' if ok else 'FAIL'}  {cls} at IoU {threshold} against {truth} boxes: AP {100 * ap:.2f} % "
                f"(documented {100 * expected:.2f} %, floor 90% of it)"
            )
            failures += [] if ok else [f"{truth}:{key}"]
    if "calibration_true" in reference:
        summary = os.path.join(args.work, "calibration-true.json")
        subprocess.run(
            [
                os.path.join(args.bin, "eval", "lasernet-eval"),
                "--labels",
                merged,
                "--detections",
                os.path.join(merged, "detections"),
                "--truth",
                "true",
                "--json",
                summary,
            ],
            check=True,
            capture_output=True,
        )
        classes = json.load(open(summary))["classes"]
        for cls, figures in reference["calibration_true"].items():
            measured = classes[cls]["calibration"]["all"]
            for name, (low, high) in figures.items():
                value = measured[name]["value"]
                ok = low <= value <= high
                print(
                    f"{'ok  ' if ok else 'FAIL'}  {cls} {name} against true boxes: {value:.4f} "
                    f"(documented interval {low:.4f}-{high:.4f})"
                )
                failures += [] if ok else [f"calibration:{cls}:{name}"]
    assert not failures, f"{len(failures)} failure(s): {failures}"


def test_default_model_accuracy(bin_dir, work):
    held_to_documented(bin_dir, work, subset=False)


def test_default_model_accuracy_subset(bin_dir, work):
    held_to_documented(bin_dir, work, subset=True)
