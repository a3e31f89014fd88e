"""lasernet-calibrate on detections whose errors are known: a seeded lasernet-sim sequence's true
boxes, moved 0.1 m towards the sensor, each corner then offset by independent Laplace noise of
scale 0.05 m along the heading and 0.02 m across it, and every detection claiming 0.4 times those
scales. The fit must find the range offset (0.1 m), a map along and across that brings the claimed
scales back to the real ones (k of 2.5 or an equivalent floor), and those maps applied to the
detections (here, independently of the detector) must be calibrated by lasernet-eval's measure.
Detections marked as calibrated are refused by name.

usage: /usr/bin/python3 -m pytest tests/method/calibrate_on_sim_test.py --bin BUILD/tools [--work DIR]
"""

import glob
import json
import math
import os
import random
import subprocess
from types import SimpleNamespace

from lasernet_testing import SHIPPED_MODEL, Checks, tool


TRUE_ALONG, TRUE_ACROSS, CLAIMED, SHORTFALL = 0.05, 0.02, 0.4, 0.1


def laplace(rng, scale):
    return rng.expovariate(1 / scale) * (1 if rng.random() < 0.5 else -1)


def corner_list(box):
    (x, y), h, l, w = box["center"], box["heading"], box["length"], box["width"]
    c, s = math.cos(h), math.sin(h)
    return [
        [x + c * a - s * b, y + s * a + c * b]
        for a, b in ((l / 2, w / 2), (l / 2, -w / 2), (-l / 2, -w / 2), (-l / 2, w / 2))
    ]


def detection(box, cls, score, rng, maps=None):
    """The box moved short along its ray, with Laplace corner noise in its frame; `maps` (class ->
    calibration entry) applied as the detector applies postprocess.calibration."""
    (x, y) = box["center"]
    r = math.hypot(x, y)
    moved = dict(box, center=[x - SHORTFALL * x / r, y - SHORTFALL * y / r])
    h = box["heading"]
    along, across = (math.cos(h), math.sin(h)), (-math.sin(h), math.cos(h))
    corners = []
    for cx, cy in corner_list(moved):
        a, b = laplace(rng, TRUE_ALONG), laplace(rng, TRUE_ACROSS)
        corners.append([cx + a * along[0] + b * across[0], cy + a * along[1] + b * across[1]])
    scales = [CLAIMED * TRUE_ALONG, CLAIMED * TRUE_ACROSS]
    if maps is not None:
        m = maps[cls]
        ox, oy = m["range_offset"] * x / r, m["range_offset"] * y / r
        corners = [[cx + ox, cy + oy] for cx, cy in corners]
        scales = [
            math.hypot(m["along"][0] * scales[0], m["along"][1]),
            math.hypot(m["across"][0] * scales[1], m["across"][1]),
        ]
    centre = [sum(c[0] for c in corners) / 4, sum(c[1] for c in corners) / 4]
    return {
        "class": cls,
        "score": score,
        "center": centre,
        "heading": h,
        "length": box["length"],
        "width": box["width"],
        "corners": corners,
        "corner_scales": [scales] * 4,
    }


def write_detections(sequence, out, maps=None, calibrated=False):
    rng = random.Random(5)
    os.makedirs(out, exist_ok=True)
    for path in sorted(glob.glob(os.path.join(sequence, "labels", "*.json"))):
        labels = json.load(open(path))
        detections = [
            detection(o["true_sensor"], o["class"], 0.5 + 0.5 / (1 + o["track"]), rng, maps) for o in labels["objects"]
        ]
        json.dump(
            {"detections": detections, "calibrated": calibrated}, open(os.path.join(out, os.path.basename(path)), "w")
        )


def test_calibrate_on_sim(bin_dir, work):
    args = SimpleNamespace(
        sim=tool(bin_dir, "lasernet-sim"),
        calibrate=tool(bin_dir, "lasernet-calibrate"),
        eval=tool(bin_dir, "lasernet-eval"),
        model=SHIPPED_MODEL,
        work=work,
    )
    sequence = os.path.join(args.work, "sequence")
    if not os.path.exists(os.path.join(sequence, "labels")):
        subprocess.run([args.sim, "--out", sequence, "--sweeps", "30", "--seed", "77"], check=True, capture_output=True)
    raw = os.path.join(args.work, "raw")
    write_detections(sequence, raw)
    fitted = os.path.join(args.work, "fitted.json")
    result = subprocess.run(
        [
            args.calibrate,
            "--model",
            args.model,
            "--labels",
            sequence,
            "--detections",
            raw,
            "--truth",
            "true",
            "--output",
            fitted,
        ],
        capture_output=True,
        text=True,
    )
    print(result.stdout, result.stderr)
    check = Checks()

    check("lasernet-calibrate succeeds", result.returncode == 0)
    if result.returncode != 0:
        check.verify()
    maps = json.load(open(fitted))["postprocess"]["calibration"]
    for cls in ("vehicle", "pedestrian"):
        m = maps[cls]
        # The median of a centre error that is the mean of four corners' Laplace noise (scale
        # 0.05 m or less along the ray): its standard error over hundreds of boxes is below 3 mm.
        check(
            f"{cls}: range offset {m['range_offset']:.4f} within 0.01 of {SHORTFALL}",
            abs(m["range_offset"] - SHORTFALL) < 0.01,
        )
        for axis, claimed in (("along", CLAIMED * TRUE_ALONG), ("across", CLAIMED * TRUE_ACROSS)):
            k, c = m[axis]
            # The map must give back the true scale; matching at the class IoU drops some of the
            # largest errors, so within 15% rather than the fit's own grid step.
            mapped = math.hypot(k * claimed, c) / (claimed / CLAIMED)
            check(
                f"{cls} {axis}: mapped scale {mapped:.3f} of the true one (k {k:.3f}, c {c:.4f})",
                abs(mapped - 1) < 0.15,
            )
    calibrated = os.path.join(args.work, "calibrated")
    write_detections(sequence, calibrated, maps)
    summary = os.path.join(args.work, "summary.json")
    subprocess.run(
        [args.eval, "--labels", sequence, "--detections", calibrated, "--truth", "true", "--json", summary],
        check=True,
        capture_output=True,
    )
    for cls in ("vehicle", "pedestrian"):
        cal = json.load(open(summary))["classes"][cls]["calibration"]["all"]
        # The along and across scales each right: the pooled scores follow one standard Laplace, so
        # the gap is sampling error (a few thousand scores: about 0.01) and each coverage within
        # 0.05 of its level; the claimed scales alone give a gap above 0.15.
        check(f"{cls}: calibrated gap {cal['gap']['value']:.3f} below 0.03", cal["gap"]["value"] < 0.03)
        check(f"{cls}: 90% coverage {cal['coverage_90']['value']:.3f}", abs(cal["coverage_90"]["value"] - 0.9) < 0.05)
    marked = os.path.join(args.work, "marked")
    write_detections(sequence, marked, calibrated=True)
    refused = subprocess.run(
        [
            args.calibrate,
            "--model",
            args.model,
            "--labels",
            sequence,
            "--detections",
            marked,
            "--output",
            os.path.join(args.work, "never.json"),
        ],
        capture_output=True,
        text=True,
    )
    check(
        "calibrated detections are refused by name",
        refused.returncode == 1
        and "went through a model's calibration" in refused.stderr
        and not os.path.exists(os.path.join(args.work, "never.json")),
    )
    missing = subprocess.run(
        [args.calibrate, "--labels", sequence, "--detections", raw, "--output", fitted], capture_output=True, text=True
    )
    check("a missing --model is a usage error", missing.returncode == 2 and "--model" in missing.stderr)
    check.verify()
