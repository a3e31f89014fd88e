"""lasernet-sim then lasernet-label-uncertainty on one seeded sequence, checking what the paper
assumes of the heuristic: labels the simulator annotated worse (larger annotation noise) get a
lower hull IoU, hence a larger label scale.

usage: /usr/bin/python3 -m pytest tests/method/label_uncertainty_on_sim_test.py --bin BUILD/tools [--work DIR]
"""

import glob
import json
import os
import statistics
import subprocess
from types import SimpleNamespace

from lasernet_testing import tool


def test_label_uncertainty_on_sim(bin_dir, work):
    args = SimpleNamespace(
        sim=tool(bin_dir, "lasernet-sim"), tool=tool(bin_dir, "lasernet-label-uncertainty"), work=work
    )
    sequence = os.path.join(args.work, "sequence")
    subprocess.run(
        [args.sim, "--out", sequence, "--sweeps", "12", "--seed", "5", "--azimuth-steps", "1500"], check=True
    )
    subprocess.run([args.tool, "--sequence", sequence, "--histogram", os.path.join(args.work, "iou.svg")], check=True)
    result = json.load(open(os.path.join(sequence, "label_uncertainty.json")))
    noise = {}
    for path in glob.glob(os.path.join(sequence, "labels", "*.json")):
        labels = json.load(open(path))
        for o in labels["objects"]:
            noise[(labels["sweep"], o["track"])] = o["annotation_noise"]
    failures = []
    if len(result) < 100:
        failures.append(f"only {len(result)} labels")
    if any(not 0.0 <= r["iou"] <= 1.0 for r in result):
        failures.append("an IoU outside [0, 1]")
    # b = alpha exp(-beta iou) + gamma is decreasing in the IoU, and b(1) >= 0.01 for every class here.
    by_class = {}
    for r in result:
        by_class.setdefault(r["class"], []).append(r)
    for cls, rows in by_class.items():
        rows.sort(key=lambda r: r["iou"])
        if any(a["label_scale"] < b["label_scale"] - 1e-12 for a, b in zip(rows, rows[1:])):
            failures.append(f"{cls}: label scale not decreasing in the IoU")
        if min(r["label_scale"] for r in rows) < 0.01 - 1e-9:
            failures.append(f"{cls}: a scale below b(1) = 0.01")
    correlation = statistics.correlation([noise[(r["sweep"], r["track"])] for r in result], [r["iou"] for r in result])
    # Measured -0.4 to -0.5 on seeds 3 and 5; a heuristic that ignored annotation quality gives ~0.
    if not correlation < -0.2:
        failures.append(f"IoU vs annotation noise correlation {correlation:.2f}, expected below -0.2")
    print(f"{len(result)} labels; correlation of hull IoU with the simulator's annotation noise: {correlation:.2f}")
    for f in failures:
        print("FAIL", f)
    assert not failures, f"{len(failures)} failure(s): {failures}"
