"""A folder's detections scored by lasernet-eval, as the held-out accuracy scripts score them."""

import json
import os
import subprocess


def average_precision(bin_dir, folder, cls, iou):
    """lasernet-eval's average precision (0 to 1) of class `cls` at bird's-eye-view IoU `iou`
    against the true boxes, for FOLDER/labels and FOLDER/detections; its summary stays in
    FOLDER/CLS-IOU.json."""
    summary = os.path.join(folder, f"{cls}-{iou}.json")
    subprocess.run(
        [
            os.path.join(bin_dir, "eval", "lasernet-eval"),
            "--labels",
            folder,
            "--detections",
            os.path.join(folder, "detections"),
            "--truth",
            "true",
            "--iou",
            f"{cls}={iou}",
            "--json",
            summary,
        ],
        check=True,
        capture_output=True,
    )
    with open(summary) as f:
        return json.load(f)["classes"][cls]["average_precision"]
