"""The ablation report's arithmetic on a hand-made ledger: the mean and sample standard deviation per
row, the paired differences and their 95% t interval, computed here by hand, and a reliability
diagram per row whose legend's gap is the mean distance of the averaged curve from the diagonal.

usage: /usr/bin/python3 -m pytest tests/method/ablation_report_test.py
"""

import json
import math
import os
import re

import ablation_report

LEVELS = [(i + 1) / 100 for i in range(99)]


def scores(row, seed, mean_ap, vehicle_gap, shift):
    """A run's scores.json with the figures the report reads; its vehicle curve lies `shift` above
    the diagonal (clipped to [0, 1])."""
    curve = {"expected": LEVELS, "observed": [min(1.0, e + shift) for e in LEVELS]}
    classes = {
        cls: {
            "average_precision": mean_ap,
            "all_gap": vehicle_gap if cls == "vehicle" else None,
            "all_coverage_50": 0.5,
            "all_coverage_90": 0.9,
            "calibration_curve": curve if cls == "vehicle" else None,
        }
        for cls in ablation_report.CLASSES
    }
    part = {"mean_average_precision": mean_ap, "classes": classes}
    return {"row": row, "seed": seed, "against_true_boxes": part, "against_labels": part}


def write_ledger(folder, runs):
    for s in runs:
        run = os.path.join(folder, f"{s['row']}-seed{s['seed']}")
        os.makedirs(run)
        json.dump(s, open(os.path.join(run, "scores.json"), "w"))
        open(os.path.join(run, "model.lnw"), "w").write("")
    # A run in progress (a checkpoint, no scores) is not counted.
    os.makedirs(os.path.join(folder, "nll-seed9"))


def test_table_and_intervals(tmp_path):
    nll = [0.40, 0.38, 0.45]
    heuristic = [0.42, 0.41, 0.44]
    write_ledger(
        str(tmp_path),
        [scores("nll", i + 1, ap, 0.05, 0.02) for i, ap in enumerate(nll)]
        + [scores("kl-heuristic", i + 1, ap, 0.03, 0.01) for i, ap in enumerate(heuristic)],
    )
    runs = ablation_report.finished_runs(str(tmp_path))
    assert sorted(runs) == ["kl-heuristic", "nll"] and sorted(runs["nll"]) == [1, 2, 3]
    text = ablation_report.markdown(runs, ["nll", "kl-0.01", "kl-heuristic"])

    # nll: mean 41.00, sample sd sqrt(((-1)^2 + (-3)^2 + 4^2) / 2) = sqrt(13) = 3.61 (percent).
    nll_row = next(line for line in text.splitlines() if line.startswith("| nll |"))
    assert "| 1, 2, 3 | 41.00 +- 3.61 |" in nll_row, nll_row
    assert "| 0.050 +- 0.000 |" in nll_row, nll_row
    # A row without runs has no line.
    assert "| kl-0.01 |" not in text
    # heuristic - nll per seed: +2, +3, -1 points; mean 4/3, sd sqrt(((2/3)^2 + (5/3)^2 + (7/3)^2) / 2)
    # = sqrt(13/3); half width t(0.975, 2) sqrt(13/3) / sqrt(3) with t = 4.303 (Student's table).
    half = 4.303 * math.sqrt(13 / 3) / math.sqrt(3)
    expected = f"+1.33 ({4 / 3 - half:+.2f}, {4 / 3 + half:+.2f})"
    pair_row = next(line for line in text.splitlines() if line.startswith("| kl-heuristic - nll |"))
    assert f"| 1, 2, 3 | {expected} |" in pair_row, pair_row
    # The vehicle gap difference is -0.02 on every seed: a zero-width interval.
    assert "-0.020 (-0.020, -0.020)" in pair_row, pair_row
    # Pairs without common seeds have no line.
    assert "kl-data" not in text


def test_reliability_diagram(tmp_path):
    runs = {1: scores("nll", 1, 0.4, 0.05, 0.02), 2: scores("nll", 2, 0.4, 0.05, 0.04)}
    svg = ablation_report.reliability_svg("nll", runs)
    assert svg.startswith("<svg") and svg.rstrip().endswith("</svg>")
    # Only the vehicle class has a curve: one polyline of 99 points.
    polylines = re.findall(r'<polyline points="([^"]*)"', svg)
    assert len(polylines) == 1 and len(polylines[0].split()) == 99
    # The averaged curve lies 0.03 above the diagonal up to level 0.96; at 0.97 one run is clipped
    # to 1 (0.995, 0.025 above), at 0.98 and 0.99 both (0.02 and 0.01 above): its gap is
    # (96 * 0.03 + 0.025 + 0.02 + 0.01) / 99, computed here by hand.
    gap = (96 * 0.03 + 0.025 + 0.02 + 0.01) / 99
    assert f"vehicle (gap {gap:.3f}, 2 runs)" in svg, svg
