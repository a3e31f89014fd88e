"""tools/reference/box_errors.py on hand-placed boxes, whose errors are known by construction.

One sweep, four bikes and a vehicle:
- bike A at (10, 1), 1.8 x 0.6, heading 0.2, labelled 1.7 x 0.6 at heading 0.25. Two bike
  detections lie within 1 m: the higher-scoring one is listed short side first (0.6 x 1.5 at
  0.2 + pi/2) and 0.3 m along x from the centre, so long side first it is 1.5 x 0.6 at heading
  0.2 + pi, which is the true axis: errors -0.3 m, 0 m, 0 deg, 0.3 m. The other, scored lower, is
  far off in size and must be ignored.
- bike B at (30, -2), 1.8 x 0.6, heading 0: its only detection is 1.2 m away (outside the radius)
  and another at 0.5 m is a vehicle, so B counts as an object without a detection.
- bike C behind the sensor (-10, 0) and bike D at 80 m lie outside the evaluated region.
- the vehicle is not a bike.
So: 2 objects, 1 found; the label's errors for A -0.1 m, 0 m, 0.05 rad, 0 m. Exact up to float
round-off of the JSON values (1e-9).

--confusion on the same sweep: of the 2 bikes in the region A is found as a bike and B only as a
vehicle (the bike detection 1.2 m off is outside the radius); the vehicle at (20, 5) has no
detection within 1 m. Counts, so exact.
"""

import json
import math
import os
import tempfile

from box_errors import collect, confusion
from lasernet_testing import ROOT, Checks


def box(x, y, heading, length, width):
    return {"center": [x, y], "heading": heading, "length": length, "width": width}


def bike(x, y, heading, length, width, label=None, cls="bike"):
    truth = box(x, y, heading, length, width)
    return {"class": cls, "points": 40, "track": 0, "true_sensor": truth, "label_sensor": label or truth}


def detection(cls, x, y, heading, length, width, score):
    return dict(box(x, y, heading, length, width), **{"class": cls, "score": score})


def test_box_errors():
    with tempfile.TemporaryDirectory() as work:
        labels = os.path.join(work, "heldout", "seq101", "labels")
        detections = os.path.join(work, "detections")
        os.makedirs(labels)
        os.makedirs(detections)
        objects = [
            bike(10, 1, 0.2, 1.8, 0.6, label=box(10, 1, 0.25, 1.7, 0.6)),
            bike(30, -2, 0.0, 1.8, 0.6),
            bike(-10, 0, 0.0, 1.8, 0.6),
            bike(80, 0, 0.0, 1.8, 0.6),
            bike(20, 5, 0.0, 4.0, 1.8, cls="vehicle"),
        ]
        json.dump({"objects": objects}, open(os.path.join(labels, "000000.json"), "w"))
        found = [
            detection("bike", 10.3, 1, 0.2 + math.pi / 2, 0.6, 1.5, 0.6),
            detection("bike", 10.1, 1, 0.2, 3.0, 2.0, 0.4),
            detection("bike", 31.2, -2, 0.0, 1.8, 0.6, 0.9),
            detection("vehicle", 30.5, -2, 0.0, 1.8, 0.6, 0.9),
        ]
        json.dump({"detections": found}, open(os.path.join(detections, "s101_000000.json"), "w"))
        sweeps, labelled, matched, points = collect(detections, os.path.join(work, "heldout"), "bike", 1.0)
        table, confusion_sweeps = confusion(detections, os.path.join(work, "heldout"), 1.0)

    check = Checks()

    close = lambda a, b: all(abs(x - y) < 1e-9 for x, y in zip(a, b))  # noqa: E731
    check(f"one sweep read: {sweeps}", sweeps == 1)
    check(f"two bikes in the region: {len(labelled)}", len(labelled) == 2)
    check(f"one found within 1 m: {len(matched)}", len(matched) == 1)
    check(
        f"bike A's detection errors, long side first: {matched[0] if matched else None}",
        bool(matched) and close(matched[0], (-0.3, 0.0, 0.0, 0.3)),
    )
    check(f"bike A's label errors: {labelled[0]}", close(labelled[0], (-0.1, 0.0, 0.05, 0.0)))
    check(f"bike B's label is exact: {labelled[1]}", close(labelled[1], (0.0, 0.0, 0.0, 0.0)))
    check(f"points carried: {points}", points == [40])
    check(f"confusion read one sweep: {confusion_sweeps}", confusion_sweeps == 1)
    check(
        f"confusion of the bikes: {table.get('bike')}",
        table.get("bike") == {"objects": 2, "own": 1, "none": 0, "only": {"vehicle": 1}},
    )
    check(
        f"confusion of the vehicle: {table.get('vehicle')}",
        table.get("vehicle") == {"objects": 1, "own": 0, "none": 1, "only": {}},
    )
    try:
        collect(os.path.join(ROOT, "no-such-folder"), ROOT, "bike", 1.0)
        check("a folder without detections is an error", False)
    except ValueError as error:
        check(f"a folder without detections is an error naming it: {error}", "no-such-folder" in str(error))
    check.verify()
