"""lasernet-eval on a seeded lasernet-sim sequence with detections made from the simulator's own
boxes, where the answers are known: the true boxes as detections score AP 1 against the true
boxes; against the noisy annotations, detections whose scale is the annotation noise are far
better calibrated than the same detections claiming a tenth of it; and the true-box ceiling that
lasernet-eval reports beside any AP against the labels is the AP of the true boxes at score 1
scored as detections against the labels (below 1 where the annotation noise moves a label by more
than the IoU threshold allows), and absent, with the APs unchanged, for labels that carry no true
boxes (a data set's).

usage: /usr/bin/python3 -m pytest tests/method/eval_on_sim_test.py --bin BUILD/tools [--work DIR]
"""

import glob
import json
import math
import os
import subprocess
from types import SimpleNamespace

from lasernet_testing import tool


def corners(box):
    (x, y), h, l, w = box["center"], box["heading"], box["length"], box["width"]
    c, s = math.cos(h), math.sin(h)
    return [
        [x + c * a - s * b, y + s * a + c * b]
        for a, b in ((l / 2, w / 2), (l / 2, -w / 2), (-l / 2, -w / 2), (-l / 2, w / 2))
    ]


def write_detections(sequence, out, scale_factor, constant_score=None):
    os.makedirs(out, exist_ok=True)
    for path in glob.glob(os.path.join(sequence, "labels", "*.json")):
        labels = json.load(open(path))
        detections = []
        for o in labels["objects"]:
            box = o["true_sensor"]
            sigma = o["annotation_noise"] * scale_factor
            score = constant_score if constant_score is not None else 0.5 + 0.5 / (1 + o["track"])
            detections.append(
                {
                    "class": o["class"],
                    "score": score,
                    "center": box["center"],
                    "heading": box["heading"],
                    "length": box["length"],
                    "width": box["width"],
                    "corners": corners(box),
                    "corner_scales": [[sigma, sigma]] * 4,
                }
            )
        json.dump({"detections": detections}, open(os.path.join(out, os.path.basename(path)), "w"))


def evaluate(args, detections, truth, name, plots=None, sequence="sequence"):
    summary = os.path.join(args.work, name + ".json")
    command = [
        args.eval,
        "--labels",
        os.path.join(args.work, sequence),
        "--detections",
        detections,
        "--truth",
        truth,
        "--json",
        summary,
    ]
    if plots:
        command += ["--plots", plots]
    print(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    return json.load(open(summary))


def test_eval_on_sim(bin_dir, work):
    args = SimpleNamespace(sim=tool(bin_dir, "lasernet-sim"), eval=tool(bin_dir, "lasernet-eval"), work=work)
    sequence = os.path.join(args.work, "sequence")
    subprocess.run(
        [args.sim, "--out", sequence, "--sweeps", "6", "--seed", "2", "--azimuth-steps", "1000"],
        check=True,
        capture_output=True,
    )
    write_detections(sequence, os.path.join(args.work, "honest"), 1.0)
    write_detections(sequence, os.path.join(args.work, "overconfident"), 0.1)
    write_detections(sequence, os.path.join(args.work, "score-one"), 1.0, constant_score=1.0)
    failures = []
    perfect = evaluate(args, os.path.join(args.work, "honest"), "true", "perfect", os.path.join(args.work, "plots"))
    for cls, r in perfect["classes"].items():
        if r["ground_truths"] and abs(r["average_precision"] - 1.0) > 1e-12:
            failures.append(f"{cls}: AP {r['average_precision']} for the true boxes themselves")
    honest = evaluate(args, os.path.join(args.work, "honest"), "label", "honest")
    overconfident = evaluate(args, os.path.join(args.work, "overconfident"), "label", "overconfident")
    score_one = evaluate(args, os.path.join(args.work, "score-one"), "label", "score-one")
    for cls, r in honest["classes"].items():
        if abs(r["true_box_ceiling"] - score_one["classes"][cls]["average_precision"]) > 1e-12:
            failures.append(
                f"{cls}: true-box ceiling {r['true_box_ceiling']} against the true boxes' AP "
                f"{score_one['classes'][cls]['average_precision']} as detections"
            )
    if not 0 < honest["classes"]["pedestrian"]["true_box_ceiling"] < 1:
        failures.append(
            f"pedestrian ceiling {honest['classes']['pedestrian']['true_box_ceiling']}: the annotation "
            "noise should leave the true boxes short of AP 1 against the labels"
        )
    if any("true_box_ceiling" in r for r in perfect["classes"].values()):
        failures.append("a ceiling is reported against the true boxes, where it is 1 by definition")
    os.makedirs(os.path.join(args.work, "labels-only", "labels"), exist_ok=True)
    for path in glob.glob(os.path.join(sequence, "labels", "*.json")):
        labels = json.load(open(path))
        for o in labels["objects"]:
            del o["true_sensor"]
        json.dump(labels, open(os.path.join(args.work, "labels-only", "labels", os.path.basename(path)), "w"))
    labels_only = evaluate(args, os.path.join(args.work, "honest"), "label", "labels-only", sequence="labels-only")
    for cls, r in honest["classes"].items():
        if (
            "true_box_ceiling" in labels_only["classes"][cls]
            or labels_only["classes"][cls]["average_precision"] != r["average_precision"]
        ):
            failures.append(f"{cls}: labels without true boxes give {labels_only['classes'][cls]}")
    gap_honest = honest["classes"]["vehicle"]["calibration_gap"]
    gap_over = overconfident["classes"]["vehicle"]["calibration_gap"]
    print(f"vehicle calibration gap: scale = annotation noise {gap_honest:.3f}, a tenth of it {gap_over:.3f}")
    if not gap_over > gap_honest + 0.1:
        failures.append("over-confident scales are not clearly worse calibrated")
    # The reliability curve the report carries is the one the gap summarises: its mean absolute
    # difference from the diagonal, over 99 levels 1/100 apart (sums of 99 doubles: 1e-12).
    for report_name, report in (("honest", honest), ("over-confident", overconfident)):
        curve = report["classes"]["vehicle"]["calibration_curve"]
        levels = [(i + 1) / 100 for i in range(99)]
        mean_gap = sum(abs(o - e) for e, o in zip(curve["expected"], curve["observed"])) / len(curve["expected"])
        if (
            len(curve["expected"]) != 99
            or max(abs(e - level) for e, level in zip(curve["expected"], levels)) > 1e-12
            or abs(mean_gap - report["classes"]["vehicle"]["calibration_gap"]) > 1e-12
        ):
            failures.append(f"{report_name}: the calibration curve does not give its gap")
    for name in ("calibration.svg", "precision_recall.svg", "bev_000000.svg"):
        if not open(os.path.join(args.work, "plots", name)).read().startswith("<svg"):
            failures.append(f"{name} is not an SVG")
    for f in failures:
        print("FAIL", f)
    assert not failures, f"{len(failures)} failure(s): {failures}"
