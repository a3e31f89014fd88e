"""lasernet-detect's KITTI output as KITTI's tools read it, against its own JSON output of the same
sweeps: simulated sweeps, a calibration of a KITTI drive (P2, R0_rect and Tr_velo_to_cam of the
object benchmark's format), and a KITTI label reader written here from KITTI's devkit layout
(type truncated occluded alpha left top right bottom h w l x y z rotation_y score).

Independently of the C++ (numpy, from the JSON's box and the calibration): each detection's
cuboid (bottom 1.73 m below the LiDAR, the label's height) is cut at the camera's near plane and
projected with P2; the detections with no part in the 1242 x 375 image must be left out, the rest
written in order with that projection clipped to the image, and rotation_y must give back the
JSON's heading, front included (the sweeps are run with their poses, so the headings are those the
motion turned). --keep-outside-image keeps every detection. Values are printed
to 0.01 (angles and pixels): a tolerance of 0.006 on each and 0.01 rad on the heading brought back
through the calibration, whose camera axes tilt from the LiDAR's by 0.015 rad.

usage: /usr/bin/python3 -m pytest tests/tools/kitti_output_test.py --bin BUILD/tools [--work DIR]
"""

import json
import math
import os
import subprocess

import numpy as np

from lasernet_testing import SHIPPED_MODEL, fresh_folder, tool

# Drive 2011_09_26 of KITTI's raw data, as its object benchmark's calib files give it.
P2 = np.array([[721.5377, 0, 609.5593, 44.85728], [0, 721.5377, 172.854, 0.2163791], [0, 0, 1, 0.002745884]])
R0_RECT = np.array([[0.9999239, 0.00983776, -0.007445048], [-0.009869795, 0.9999421, -0.004278459],
                    [0.007402527, 0.004351614, 0.9999631]])  # fmt: skip
VELO_TO_CAM = np.array([[7.533745e-03, -9.999714e-01, -6.166020e-04, -4.069766e-03],
                        [1.480249e-02, 7.280733e-04, -9.998902e-01, -7.631618e-02],
                        [9.998621e-01, 7.523790e-03, 1.480755e-02, -2.717806e-01]])  # fmt: skip
WIDTH, HEIGHT = 1242, 375
SENSOR_HEIGHT = 1.73
NEAR_PLANE = 0.01
PRINTED = 0.006


def write_calibration(path):
    rows = {"P0": P2, "P1": P2, "P2": P2, "P3": P2, "R0_rect": R0_RECT, "Tr_velo_to_cam": VELO_TO_CAM}
    with open(path, "w") as f:
        for key, matrix in rows.items():
            f.write(f"{key}: {' '.join(f'{v:.9e}' for v in matrix.ravel())}\n")
        f.write(f"Tr_imu_to_velo: {' '.join(['0'] * 12)}\n")


def read_kitti_labels(path):
    """KITTI's label_2 layout, one object per line: 15 fields, and a 16th, the score, for results."""
    objects = []
    for number, line in enumerate(open(path).read().splitlines(), 1):
        fields = line.split()
        assert len(fields) == 16, f"{path}:{number}: {len(fields)} fields, a result line has 16"
        values = [float(v) for v in fields[1:]]
        objects.append(
            {
                "type": fields[0],
                "truncated": values[0],
                "occluded": values[1],
                "alpha": values[2],
                "bbox": values[3:7],
                "dimensions": values[7:10],  # height, width, length
                "location": values[10:13],
                "rotation_y": values[13],
                "score": values[14],
            }
        )
    return objects


def box_corners(detection):
    """The box's bird's-eye corners as detector/box.h defines them: centre + 1/2 R(heading) times
    (l, w), (l, -w), (-l, -w), (-l, w)."""
    (x, y), h = detection["center"], detection["heading"]
    half_l, half_w = detection["length"] / 2, detection["width"] / 2
    c, s = math.cos(h), math.sin(h)
    return [
        [x + c * a - s * b, y + s * a + c * b]
        for a, b in ((half_l, half_w), (half_l, -half_w), (-half_l, -half_w), (-half_l, half_w))
    ]


def to_camera(points):
    """LiDAR points (N x 3) in rectified camera coordinates."""
    homogeneous = np.hstack([points, np.ones((len(points), 1))])
    return (R0_RECT @ (VELO_TO_CAM @ homogeneous.T)).T


def expected_image_box(corners, height):
    """The clipped projection of the cuboid's part in front of the camera, or None."""
    bottom = np.hstack([np.array(corners), np.full((4, 1), -SENSOR_HEIGHT)])
    cuboid = to_camera(np.vstack([bottom, bottom + [0, 0, height]]))
    depth = np.hstack([cuboid, np.ones((8, 1))]) @ P2[2]
    points = [cuboid[c] for c in range(8) if depth[c] > NEAR_PLANE]
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    for a, b in edges:
        if (depth[a] > NEAR_PLANE) != (depth[b] > NEAR_PLANE):
            t = (NEAR_PLANE - depth[a]) / (depth[b] - depth[a])
            points.append(cuboid[a] + t * (cuboid[b] - cuboid[a]))
    if not points:
        return None
    projected = np.hstack([np.array(points), np.ones((len(points), 1))]) @ P2.T
    u = projected[:, 0] / np.maximum(projected[:, 2], NEAR_PLANE)
    v = projected[:, 1] / np.maximum(projected[:, 2], NEAR_PLANE)
    left, top, right, bottom_edge = u.min(), v.min(), u.max(), v.max()
    if right < 0 or bottom_edge < 0 or left > WIDTH - 1 or top > HEIGHT - 1:
        return None
    return [max(left, 0), max(top, 0), min(right, WIDTH - 1), min(bottom_edge, HEIGHT - 1)]


def heading_from_rotation_y(rotation_y):
    """The LiDAR heading whose direction the camera's rotation_y describes: (cos ry, 0, -sin ry) in
    rectified camera coordinates, back through R0_rect and the rotation of Tr_velo_to_cam."""
    direction = VELO_TO_CAM[:, :3].T @ (R0_RECT.T @ np.array([math.cos(rotation_y), 0, -math.sin(rotation_y)]))
    return math.atan2(direction[1], direction[0])


def angle_between(a, b):
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def test_kitti_output_is_clipped_leaves_out_what_the_camera_cannot_see_and_keeps_the_heading(bin_dir, work):
    work = fresh_folder(work)
    sequence, calib = os.path.join(work, "sim"), os.path.join(work, "calib.txt")
    subprocess.run(
        [tool(bin_dir, "lasernet-sim"), "--out", sequence, "--sweeps", "10", "--seed", "4701"],
        check=True,
        capture_output=True,
    )
    write_calibration(calib)
    sweeps = os.path.join(sequence, "sweeps")
    # With the sequence's poses, so that the headings that travel through rotation_y are the ones
    # the motion turned (front included), not only the network's.
    detect = [tool(bin_dir, "lasernet-detect"), "--model", SHIPPED_MODEL, "--input", sweeps]
    detect += ["--poses", os.path.join(sequence, "poses.txt")]
    subprocess.run(detect + ["--output", os.path.join(work, "json")], check=True, capture_output=True)
    for folder, extra in (("kitti", []), ("kitti-all", ["--keep-outside-image"])):
        subprocess.run(
            detect + ["--output", os.path.join(work, folder), "--format", "kitti", "--calib", calib, *extra],
            check=True,
            capture_output=True,
        )

    written = left_out = clipped = oriented = 0
    for name in sorted(n[: -len(".bin")] for n in os.listdir(sweeps)):
        detections = json.load(open(os.path.join(work, "json", name + ".json")))["detections"]
        labels = read_kitti_labels(os.path.join(work, "kitti", name + ".txt"))
        every = read_kitti_labels(os.path.join(work, "kitti-all", name + ".txt"))
        assert len(every) == len(detections), f"{name}: --keep-outside-image wrote {len(every)} of {len(detections)}"
        kept = iter(labels)
        for detection, label_kept in zip(detections, every):
            height = label_kept["dimensions"][0]
            expected = expected_image_box(box_corners(detection), height)
            if expected is None:
                left_out += 1
                assert label_kept["bbox"] == [-1, -1, -1, -1], f"{name}: {label_kept['bbox']} for a box out of view"
                continue
            label = next(kept, None)
            assert label is not None, f"{name}: a detection in view is missing from the label file"
            written += 1
            box = label["bbox"]
            assert np.allclose(box, expected, atol=PRINTED), f"{name}: 2-D box {box}, expected {expected}"
            assert 0 <= box[0] <= box[2] <= WIDTH - 1 and 0 <= box[1] <= box[3] <= HEIGHT - 1, f"{name}: {box}"
            clipped += box[0] == 0 or box[1] == 0 or box[2] == WIDTH - 1 or box[3] == HEIGHT - 1
            assert (
                label["type"] == {"vehicle": "Car", "bike": "Cyclist", "pedestrian": "Pedestrian"}[detection["class"]]
            )
            assert abs(label["score"] - detection["score"]) <= 1e-4
            oriented += detection["direction_probability"] > 0.5
            heading = heading_from_rotation_y(label["rotation_y"])
            assert (
                angle_between(heading, detection["heading"]) <= 0.01
            ), f"{name}: rotation_y {label['rotation_y']} is heading {heading:.3f}, the JSON's {detection['heading']:.3f}"
            location = to_camera(np.array([[*detection["center"], -SENSOR_HEIGHT]]))[0]
            assert np.allclose(label["location"], location, atol=PRINTED), f"{name}: {label['location']}, {location}"
        assert next(kept, None) is None, f"{name}: the label file has more lines than detections in view"
    print(
        f"{written} detections written, {clipped} of them clipped at the image's edge, {left_out} left out, "
        f"{oriented} of those written facing the way they move"
    )
    # The simulated sweeps have objects beside the car, out of the camera's 81-degree view, and near
    # ones reaching over the image's edges: both rules are exercised; and moving objects in view.
    assert written > 0 and left_out > 0 and clipped > 0 and oriented > 0


def test_image_options_need_a_calibration(bin_dir, work):
    for option in (["--image-size", "1242x375"], ["--keep-outside-image"]):
        result = subprocess.run(
            [
                tool(bin_dir, "lasernet-detect"),
                "--model",
                SHIPPED_MODEL,
                "--input",
                "x.bin",
                "--format",
                "kitti",
                *option,
            ],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 2 and "needs --calib" in result.stderr, result.stderr
    result = subprocess.run(
        [tool(bin_dir, "lasernet-detect"), "--model", SHIPPED_MODEL, "--input", "x.bin", "--format", "kitti"]
        + ["--calib", "c.txt", "--image-size", "1242by375"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "'1242by375'" in result.stderr, result.stderr
