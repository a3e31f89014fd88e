#!/usr/bin/python3
"""Compares a low-precision network's detections with fp32's, the check that
tests/method/low_precision_accuracy_test.py makes of the shipped model at the bounds below:
lasernet-detect runs models/lasernet-small.lnw over the fixed held-out simulator sweeps (seeds
101-103, 20 each, as the default-model accuracy test) in fp32 and in PRECISION, and

- lasernet-eval scores both against the simulator's true boxes at the paper's IoU (vehicle 0.7,
  bike 0.5, pedestrian 0.5) and a relaxed one (0.5 / 0.3 / 0.3): each AP within MAX_AP_POINTS
  percentage points of fp32's;
- at least MIN_MATCHED of the fp32 detections have a PRECISION detection of the same class in the
  same sweep whose bird's-eye-view box overlaps it with IoU >= 0.5 (the relaxed vehicle threshold:
  the match would score as the same hit there).

The matched share is the strict guard: bf16 matches 99.00% of the shipped model's fp32 detections
(2026-12-22, the 43,200-step model; the issue's 98%), and a wrong rounding or kernel would unmatch
far more. The AP bound cannot be the issue's 0.5 points: on these 60 sweeps fp32's own AP moves by
up to 1.32 points (pedestrian at 0.5; vehicle at 0.7 by 0.63) when every point of the sweeps is
moved by a uniform random offset of at most 1 mm per axis (three draws), a twentieth of the
HDL-64E's 2 cm range accuracy; the models before moved by up to 1.27 and 1.4. Boxes at the IoU
threshold's edge cross it for millimetres. bf16 measured APs within 0.46 points. So the bf16
ctest allows 2.0 points and needs 98% matched.

For int8 the model is first calibrated by lasernet-quantize on simulator sweeps of their own (seed
301, CALIBRATION_SWEEPS of them: neither the training seeds 1-80 nor the held-out ones), with
--method, --percentile and --granularity when given (else lasernet-quantize's defaults: mse, per
channel). int8 moves a corner by 32-36 mm (median; bf16 3.4), thirty times the jitter above, and
boxes near an IoU threshold cross it both ways: over the ten 60-sweep tenths of seeds 901-930 (3
seeds each, 2026-12-22; tools/reference/ap_spread.py on a --seeds 901-930 run), int8's AP minus
fp32's has a standard deviation of 1.35 points for vehicles at 0.7, 2.69 for bikes and 1.01 for
pedestrians at 0.5 (largest 3.13, 6.16, 3.23), while over all 600 sweeps it is +0.33, +0.07 and
+0.83: spread, no bias. So the int8 ctest allows 4.0 points (these 60 sweeps read +2.89 for
vehicles, within 1.62 for the rest) and needs 93% matched (--max-ap-points, --min-matched; measured
93.82%, 93.01% on the 600 sweeps); the issue's 98% is not met (docs/performance.md, "Low
precision: accuracy on the shipped model").

It prints the matched share, the median corner displacement of the matches and the APs, the
figures docs/performance.md quotes, and exits 1 when a bound fails, 77 when the CPU cannot run
PRECISION.

--seeds and --sweeps measure on another held-out set (docs/log/performance.md's 600-sweep study:
seeds 601-630). --jitter-mm X compares fp32 against PRECISION on the same sweeps with every point moved
by a uniform random offset of at most X mm per axis (drawn from --jitter-seed): with --precision
fp32 that is the noise floor of both criteria, what a change far below the sensor's accuracy
does to them. --reuse-reference keeps the fp32 detections an earlier run left in DIR (for a study
of several comparisons on one set; the ctests never pass it, so a changed model or build is
always detected afresh). --model checks another model than the shipped one (a candidate, before
it is shipped).

usage: compare_precisions.py --bin BUILD/tools --work DIR [--precision bf16|int8|fp32]
                              [--max-ap-points 2.0] [--min-matched 0.98] [--method M]
                              [--percentile P] [--granularity tensor|channel]
                              [--seeds 101-103] [--sweeps 20] [--jitter-mm X] [--jitter-seed S]
                              [--reuse-reference] [--model M.lnw]
"""

import argparse
import glob
import json
import os
import subprocess
import sys

import numpy as np

from eval_scores import average_precision
from seed_ranges import seeds_of

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MODEL = os.path.join(ROOT, "models", "lasernet-small.lnw")
THRESHOLDS = {
    "paper": {"vehicle": 0.7, "bike": 0.5, "pedestrian": 0.5},
    "relaxed": {"vehicle": 0.5, "bike": 0.3, "pedestrian": 0.3},
}
MATCH_IOU = 0.5
MIN_MATCHED = 0.98
CALIBRATION_SEED = 301
CALIBRATION_SWEEPS = 32
SKIP = 77


def polygon_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def clip(subject, a, b):
    """The part of polygon `subject` left of the directed edge a -> b (Sutherland-Hodgman)."""

    def side(p):
        return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])

    out = []
    for i in range(len(subject)):
        p, q = subject[i], subject[(i + 1) % len(subject)]
        sp, sq = side(p), side(q)
        if sp >= 0:
            out.append(p)
        if (sp >= 0) != (sq >= 0):
            t = sp / (sp - sq)
            out.append(p + t * (q - p))
    return out


def counter_clockwise(p):
    x, y = p[:, 0], p[:, 1]
    return p if float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) >= 0 else p[::-1]


def bev_iou(a, b):
    a, b = counter_clockwise(np.asarray(a, float)), counter_clockwise(np.asarray(b, float))
    inter = list(a)
    for i in range(len(b)):
        if not inter:
            return 0.0
        inter = clip(inter, b[i], b[(i + 1) % len(b)])
    if len(inter) < 3:
        return 0.0
    i = polygon_area(np.array(inter))
    union = polygon_area(a) + polygon_area(b) - i
    return i / union if union > 0 else 0.0


def self_check():
    """The overlap measure on boxes worked by hand, so a broken clip cannot pass as a match."""
    square = [[0, 0], [2, 0], [2, 2], [0, 2]]
    assert abs(bev_iou(square, square) - 1.0) < 1e-12
    assert abs(bev_iou(square, [[1, 0], [3, 0], [3, 2], [1, 2]]) - 1.0 / 3.0) < 1e-12
    assert bev_iou(square, [[5, 5], [6, 5], [6, 6], [5, 6]]) == 0.0
    diamond = [[1, -1], [3, 1], [1, 3], [-1, 1]]  # the square turned 45 degrees, area 8
    assert abs(bev_iou(square, diamond) - 4.0 / 8.0) < 1e-12


def calibrated_model(args):
    """The model with int8 activation scales from simulator sweeps of their own."""
    sweeps = os.path.join(args.work, "calibration")
    if not os.path.isdir(os.path.join(sweeps, "sweeps")):
        subprocess.run(
            [
                os.path.join(args.bin, "sim", "lasernet-sim"),
                "--out",
                sweeps,
                "--sweeps",
                str(CALIBRATION_SWEEPS),
                "--seed",
                str(CALIBRATION_SEED),
            ],
            check=True,
            capture_output=True,
        )
    model = os.path.join(args.work, "lasernet-small-int8.lnw")
    command = [
        os.path.join(args.bin, "quantize", "lasernet-quantize"),
        "--model",
        args.model,
        "--calibration",
        os.path.join(sweeps, "sweeps"),
        "--output",
        model,
        "--threads",
        "2",
    ]
    if args.method:
        command += ["--method", args.method]
    if args.percentile:
        command += ["--percentile", args.percentile]
    if args.granularity:
        command += ["--granularity", args.granularity]
    result = subprocess.run(command, check=True, capture_output=True, text=True)
    print(result.stdout.strip())
    return model


def jitter_tag(args):
    return f"jitter{args.jitter_mm:g}mm-{args.jitter_seed}"


def jittered_copy(args, data):
    """DATA's sequences with every point moved by at most --jitter-mm per axis; labels shared."""
    out = os.path.join(args.work, f"heldout-{jitter_tag(args)}")
    rng = np.random.default_rng(args.jitter_seed)
    for seed in seeds_of(args.seeds):
        sequence = os.path.join(data, f"seq{seed:03d}")
        target = os.path.join(out, os.path.basename(sequence))
        os.makedirs(os.path.join(target, "sweeps"), exist_ok=True)
        if not os.path.exists(os.path.join(target, "labels")):
            os.symlink(os.path.abspath(os.path.join(sequence, "labels")), os.path.join(target, "labels"))
        for sweep in sorted(glob.glob(os.path.join(sequence, "sweeps", "*.bin"))):
            points = np.fromfile(sweep, dtype=np.float32).reshape(-1, 4)
            points[:, :3] += rng.uniform(-1e-3 * args.jitter_mm, 1e-3 * args.jitter_mm, (len(points), 3)).astype(
                np.float32
            )
            points.tofile(os.path.join(target, "sweeps", os.path.basename(sweep)))
    return out


def detect_all(args, precision, data, model=None, name=None):
    model = model or args.model
    work = os.path.join(args.work, name or precision)
    result = subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "tools", "reference", "evaluate_model.py"),
            "--model",
            model,
            "--bin",
            args.bin,
            "--work",
            work,
            "--data",
            data,
            "--seeds",
            args.seeds,
            "--sweeps",
            str(args.sweeps),
            "--precision",
            precision,
            "--detect-only",
        ],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise RuntimeError(f"{precision}: {result.stderr.strip()}")
    return os.path.join(work, "merged")


def parse_options(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bin", required=True)
    parser.add_argument("--work", required=True)
    parser.add_argument("--precision", default="bf16")
    parser.add_argument("--max-ap-points", type=float, default=2.0)
    parser.add_argument("--min-matched", type=float, default=MIN_MATCHED)
    parser.add_argument("--method", default="")
    parser.add_argument("--percentile", default="")
    parser.add_argument("--granularity", default="")
    parser.add_argument("--seeds", default="101-103")
    parser.add_argument("--sweeps", type=int, default=20)
    parser.add_argument("--jitter-mm", type=float, default=0.0)
    parser.add_argument("--jitter-seed", type=int, default=1)
    parser.add_argument("--reuse-reference", action="store_true")
    parser.add_argument("--model", default=MODEL)
    return parser.parse_args(argv)


def compare(args):
    """The comparison: the names of the bounds that failed, or None (having said why) where the CPU
    cannot run args.precision."""
    self_check()
    data = os.path.join(args.work, "heldout")
    reference = os.path.join(args.work, "fp32", "merged")
    finished = [p for p in glob.glob(os.path.join(reference, "detections", "*.json")) if os.path.getsize(p) > 0]
    if not (args.reuse_reference and len(finished) == len(seeds_of(args.seeds)) * args.sweeps):
        reference = detect_all(args, "fp32", data)
    model = calibrated_model(args) if args.precision == "int8" else args.model
    probe = subprocess.run(
        [
            os.path.join(args.bin, "detect", "lasernet-detect"),
            "--model",
            model,
            "--input",
            os.path.join(ROOT, "models", "sample", "000000.bin"),
            "--precision",
            args.precision,
        ],
        capture_output=True,
        text=True,
    )
    if probe.returncode != 0 and "needs" in probe.stderr:
        print(f"skipped: {probe.stderr.strip()}")
        return None
    if args.jitter_mm > 0:
        low = detect_all(args, args.precision, jittered_copy(args, data), model, f"{args.precision}-{jitter_tag(args)}")
    else:
        low = detect_all(args, args.precision, data, model)

    compared = args.precision + (f" (points moved <= {args.jitter_mm:g} mm)" if args.jitter_mm > 0 else "")
    failures = []
    for name, thresholds in THRESHOLDS.items():
        for cls, threshold in thresholds.items():
            a = average_precision(args.bin, reference, cls, threshold)
            b = average_precision(args.bin, low, cls, threshold)
            ok = abs(a - b) * 100 <= args.max_ap_points
            print(
                f"{'ok  ' if ok else 'FAIL'}  {cls} at IoU {threshold} ({name}): AP fp32 {100 * a:.2f} %, "
                f"{compared} {100 * b:.2f} % (allowed {args.max_ap_points} points)"
            )
            failures += [] if ok else [f"{cls}@{threshold}"]

    total = matched = 0
    displacements = []
    for path in sorted(glob.glob(os.path.join(reference, "detections", "*.json"))):
        ours = json.load(open(path))["detections"]
        theirs = json.load(open(os.path.join(low, "detections", os.path.basename(path))))["detections"]
        for d in ours:
            total += 1
            best, best_iou = None, 0.0
            for e in theirs:
                if e["class"] == d["class"]:
                    iou = bev_iou(d["corners"], e["corners"])
                    if iou > best_iou:
                        best, best_iou = e, iou
            if best is not None and best_iou >= MATCH_IOU:
                matched += 1
                displacements.append(float(np.linalg.norm(np.subtract(d["corners"], best["corners"]), axis=1).mean()))
    share = matched / total if total else 1.0
    ok = share >= args.min_matched
    print(
        f"{'ok  ' if ok else 'FAIL'}  {matched} of {total} fp32 detections ({100 * share:.2f} %) matched by a "
        f"{compared} one of the same class at BEV IoU >= {MATCH_IOU} (need {100 * args.min_matched:.0f} %, "
        f"the issue asks 98 %); "
        f"median corner displacement {1000 * float(np.median(displacements)) if displacements else 0:.1f} mm"
    )
    failures += [] if ok else ["matched"]
    return failures


if __name__ == "__main__":
    outcome = compare(parse_options())
    sys.exit(SKIP if outcome is None else 1 if outcome else 0)
