#!/usr/bin/python3
"""Detect the objects of one sweep and draw its bird's-eye view: points, boxes, and each corner's
90% interval along and across the heading.

usage: PYTHONPATH=build/python detect_and_plot.py [SWEEP.bin [MODEL.lnw [OUT.png]]]
(needs python3-matplotlib)
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import lasernet  # noqa: E402

sweep = sys.argv[1] if len(sys.argv) > 1 else "models/sample/000000.bin"
model = sys.argv[2] if len(sys.argv) > 2 else "models/lasernet-small.lnw"
out = sys.argv[3] if len(sys.argv) > 3 else "bev.png"

points = lasernet.read_kitti_bin(sweep)
detections = lasernet.Detector(model, threads=2).detect(points)
print(f"{len(detections)} detections in {detections.times['total']:.1f} ms")

fig, ax = plt.subplots(figsize=(8, 8))
ahead = (points[:, 0] > 0) & (np.abs(points[:, 1]) < points[:, 0]) & (points[:, 2] > -1.5)
ax.scatter(points[ahead, 1], points[ahead, 0], s=0.2, c="0.6")
for i in range(len(detections)):
    corners = detections.corners[i]
    loop = np.vstack([corners, corners[:1]])
    ax.plot(loop[:, 1], loop[:, 0], "r-", lw=1)
    heading = detections.headings[i]
    along = np.array([np.cos(heading), np.sin(heading)])
    across = np.array([-along[1], along[0]])
    for c in range(4):
        # The central 90% interval of a Laplace of scale b is +-b ln 10.
        a, b = detections.corner_scales[i, c] * np.log(10)
        for direction, half in ((along, a), (across, b)):
            ends = np.array([corners[c] - half * direction, corners[c] + half * direction])
            ax.plot(ends[:, 1], ends[:, 0], "b-", lw=0.6)
    ax.annotate(
        f"{detections.class_names[i]} {detections.scores[i]:.2f}",
        (detections.centers[i, 1], detections.centers[i, 0]),
        fontsize=6,
    )
ax.set_xlabel("y (m, left)")
ax.set_ylabel("x (m, forward)")
ax.invert_xaxis()
ax.set_aspect("equal")
fig.savefig(out, dpi=150)
print(f"wrote {out}")
