"""The ROS node on a real ROS master (issue 44): its own roscore on a free loopback port, two bags of
simulator sweeps in two drivers' layouts played into lasernet_ros_node, its output recorded, and
malformed clouds published at it.

usage: /usr/bin/python3 -m pytest tests/ros/ros_node_test.py --bin BUILD/tools [--work DIR]

- Velodyne's layout (velodyne_pointcloud: x y z float32, intensity float32 at 16, ring uint16 at 20,
  time float32 at 24, 32-byte points, unorganized) and Ouster's (x y z float32, t uint32 at 16,
  reflectivity uint16 at 20, ring uint8 at 22, 32-byte points, organized as 2 rows, a NaN point
  padding an odd count), and the detector's own records (x y z intensity float32, 16 bytes: read
  in the message's buffer). Each bag's 20 sweeps at 10 Hz.
- Every sweep answered: as many ObjectArray messages as clouds, each with its cloud's stamp and
  frame. Its objects equal lasernet-detect's JSON for the same points (the Ouster sweeps written
  with the intensity the node reads, reflectivity / 65535): same count and classes, every value
  within 1e-5 (both run the library's detector on the same floats; 1e-5 leaves room for the
  message's float32 and JSON's printed digits, while a wrong field, frame or sweep is off by
  centimetres at least).
- Keeping up: the node's processing_time for each sweep, and each sweep's latency as a second
  subscriber sees it (the cloud's arrival there to its answer's; the node may have had the cloud
  earlier), below the 100 ms between 10 Hz sweeps on 2 threads with the shipped model (the rate of
  answers, medians and largest are printed).
- `lasernet-detect --input BAG --topic /points` writes, per message stamp, the node's objects.
- Malformed clouds (point_step smaller than its fields, data shorter than height x row_step, no z
  field) are skipped with their reason in the node's log; a cloud with NaN points is answered with
  the NaNs dropped and counted in the log, and a good cloud after them is answered.
"""

import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from lasernet_testing import SHIPPED_MODEL, Checks, fresh_folder, tool

rosbag = pytest.importorskip("rosbag")
rospy = pytest.importorskip("rospy")
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

SWEEPS = 20
TOLERANCE = 1e-5


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cloud(points, stamp, frame, layout):
    """A PointCloud2 of float32 [N, 4] points (x y z intensity) in a driver's layout."""
    n = len(points)
    if layout == "points":
        # The detector's own records (x y z intensity float32): the node reads the message's buffer.
        fields = [(name, 4 * k, PointField.FLOAT32) for k, name in enumerate(("x", "y", "z", "intensity"))]
        record = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
        record["intensity"] = points[:, 3]
        height, width = 1, n
    elif layout == "velodyne":
        fields = [("x", 0, PointField.FLOAT32), ("y", 4, PointField.FLOAT32), ("z", 8, PointField.FLOAT32)]
        fields += [
            ("intensity", 16, PointField.FLOAT32),
            ("ring", 20, PointField.UINT16),
            ("time", 24, PointField.FLOAT32),
        ]
        record = np.zeros(
            n,
            dtype=[
                ("x", "<f4"),
                ("y", "<f4"),
                ("z", "<f4"),
                ("pad", "<f4"),
                ("intensity", "<f4"),
                ("ring", "<u2"),
                ("pad2", "<u2"),
                ("time", "<f4"),
                ("pad3", "<f4"),
            ],
        )
        record["intensity"] = points[:, 3]
        record["ring"] = np.arange(n) % 64
        record["time"] = np.linspace(0.0, 0.1, n, dtype=np.float32)
        height, width = 1, n
    else:
        fields = [("x", 0, PointField.FLOAT32), ("y", 4, PointField.FLOAT32), ("z", 8, PointField.FLOAT32)]
        fields += [
            ("t", 16, PointField.UINT32),
            ("reflectivity", 20, PointField.UINT16),
            ("ring", 22, PointField.UINT8),
        ]
        padded = n + (n % 2)
        record = np.zeros(
            padded,
            dtype=[
                ("x", "<f4"),
                ("y", "<f4"),
                ("z", "<f4"),
                ("pad", "<f4"),
                ("t", "<u4"),
                ("reflectivity", "<u2"),
                ("ring", "u1"),
                ("pad2", "u1"),
                ("pad3", "<f8"),
            ],
        )
        record["t"][:n] = np.arange(n) * 1000
        record["reflectivity"][:n] = np.round(points[:, 3].clip(0, 1) * 65535).astype(np.uint16)
        record["ring"][:n] = np.arange(n) % 64
        if padded > n:
            record["x"][n:] = record["y"][n:] = record["z"][n:] = np.nan
        height, width = 2, padded // 2
    record["x"][:n], record["y"][:n], record["z"][:n] = points[:, 0], points[:, 1], points[:, 2]
    msg = PointCloud2()
    msg.header = Header(stamp=stamp, frame_id=frame)
    msg.height, msg.width = height, width
    msg.fields = [PointField(name=name, offset=offset, datatype=kind, count=1) for name, offset, kind in fields]
    msg.is_bigendian = False
    msg.point_step = record.dtype.itemsize
    msg.row_step = msg.point_step * width
    msg.data = record.tobytes()
    msg.is_dense = layout != "ouster"
    return msg


def as_read(points, layout):
    """The points the node reads from a layout: Ouster's intensity is its 16-bit reflectivity."""
    if layout != "ouster":
        return points
    read = points.copy()
    read[:, 3] = np.round(points[:, 3].clip(0, 1) * 65535).astype(np.uint16) / np.float32(65535)
    return read


def header_stamp(raw):
    """The stamp of a message received as rospy.AnyMsg (not deserialized: a listener that keeps up
    with 10 Hz clouds) whose first field is a std_msgs/Header: seq, stamp seconds, nanoseconds."""
    _, secs, nsecs = struct.unpack_from("<III", raw._buff)
    return rospy.Time(secs, nsecs)


def wait_for(condition, seconds, what):
    deadline = time.time() + seconds
    while time.time() < deadline:
        if condition():
            return
        time.sleep(0.1)
    pytest.fail(f"timed out after {seconds} s waiting for {what}")


def subscribed(env, topic):
    info = subprocess.run(["rostopic", "info", topic], capture_output=True, text=True, env=env)
    return info.returncode == 0 and "Subscribers:" in info.stdout and "None" not in info.stdout.split("Subscribers:")[1]


def objects_equal(message, detections):
    """The differences between an ObjectArray and lasernet-detect's JSON detections, or []."""
    problems = []
    if len(message.objects) != len(detections):
        return [f"{len(message.objects)} objects, lasernet-detect {len(detections)}"]
    for k, (o, d) in enumerate(zip(message.objects, detections)):
        if o.label != d["class"]:
            problems.append(f"object {k}: {o.label}, lasernet-detect {d['class']}")
            continue
        yaw = 2 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w)
        ours = [o.score, o.pose.pose.position.x, o.pose.pose.position.y, o.length, o.width]
        theirs = [d["score"], d["center"][0], d["center"][1], d["length"], d["width"]]
        ours += [c for p in o.corners for c in (p.x, p.y)] + list(o.corner_scales)
        theirs += [c for p in d["corners"] for c in p] + [s for p in d["corner_scales"] for s in p]
        ours += list(o.pose.covariance)
        theirs += list(np.asarray(d["pose_covariance"], dtype=float).ravel())
        worst = max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(ours, theirs))
        heading = abs(math.remainder(yaw - d["heading"], 2 * math.pi))
        if worst > TOLERANCE or heading > TOLERANCE:
            problems.append(f"object {k}: values differ by {worst:.2e} (heading {heading:.2e})")
    return problems


def test_ros_node(bin_dir, work):
    checks = Checks()
    python_messages = os.path.join(bin_dir, "ros", "python")
    sys.path.insert(0, python_messages)
    from lasernet_ros.msg import ObjectArray

    fresh_folder(work)
    port = free_port()
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": os.path.join(work, "ros_home"),
        "ROS_LOG_DIR": os.path.join(work, "ros_log"),
    }
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME", "ROS_LOG_DIR")})
    sim = os.path.join(work, "sim")
    subprocess.run([tool(bin_dir, "lasernet-sim"), "--out", sim, "--sweeps", str(SWEEPS), "--seed", "4950"], check=True)
    names = sorted(f for f in os.listdir(os.path.join(sim, "sweeps")) if f.endswith(".bin"))
    sweeps = [np.fromfile(os.path.join(sim, "sweeps", f), dtype=np.float32).reshape(-1, 4) for f in names]
    processes = []
    try:
        roscore = subprocess.Popen(
            ["roscore", "-p", str(port)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        processes.append(roscore)
        wait_for(
            lambda: subprocess.run(["rostopic", "list"], env=env, capture_output=True).returncode == 0, 30, "roscore"
        )
        node_log = open(os.path.join(work, "node.log"), "w")
        node = subprocess.Popen(
            [
                os.path.join(bin_dir, "ros", "lasernet_ros_node"),
                f"_model:={SHIPPED_MODEL}",
                "_threads:=2",
                "points:=/points",
            ],
            env=env,
            stdout=node_log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        processes.append(node)
        wait_for(lambda: subscribed(env, "/points"), 30, "the node to subscribe /points")
        rospy.init_node("lasernet_test", anonymous=True, disable_signals=True)
        for layout, frame in (("velodyne", "velodyne"), ("ouster", "os_sensor"), ("points", "lidar")):
            bag_path = os.path.join(work, f"{layout}.bag")
            start = rospy.Time(1_700_000_000)
            stamps = [start + rospy.Duration(0.1 * i) for i in range(SWEEPS)]
            with rosbag.Bag(bag_path, "w") as bag:
                for points, stamp in zip(sweeps, stamps):
                    bag.write("/points", cloud(points, stamp, frame, layout), stamp)
            # What lasernet-detect reads: the same floats the node reads.
            read_dir = fresh_folder(os.path.join(work, f"{layout}-sweeps"))
            for name, points in zip(names, sweeps):
                as_read(points, layout).astype(np.float32).tofile(os.path.join(read_dir, name))
            expected_dir = os.path.join(work, f"{layout}-detect")
            subprocess.run(
                [
                    tool(bin_dir, "lasernet-detect"),
                    "--model",
                    SHIPPED_MODEL,
                    "--input",
                    read_dir,
                    "--output",
                    expected_dir,
                    "--threads",
                    "2",
                ],
                check=True,
                capture_output=True,
            )
            out_bag = os.path.join(work, f"{layout}-out.bag")
            record = subprocess.Popen(
                ["rosbag", "record", "--quiet", "-O", out_bag, "/objects", "/processing_time"],
                env=env,
                start_new_session=True,
            )
            processes.append(record)
            wait_for(
                lambda: subscribed(env, "/objects") and subscribed(env, "/processing_time"),
                30,
                "rosbag record to subscribe",
            )
            # Arrival times of each stamp's cloud and answer, for the rate and the latency.
            arrivals = {"/points": {}, "/objects": {}}
            listeners = [
                rospy.Subscriber(
                    topic,
                    rospy.AnyMsg,
                    lambda raw, topic=topic: arrivals[topic].update({header_stamp(raw): time.monotonic()}),
                )
                for topic in arrivals
            ]
            subprocess.run(["rosbag", "play", "--quiet", bag_path], env=env, check=True)
            time.sleep(2.0)
            for listener in listeners:
                listener.unregister()
            os.killpg(record.pid, signal.SIGINT)
            record.wait(timeout=30)
            processes.remove(record)
            # rosbag's recorder, a child of the script, closes the bag (renames OUT.bag.active) after
            # the script has returned.
            wait_for(lambda: os.path.exists(out_bag) and not os.path.exists(out_bag + ".active"), 30, "the bag closed")
            answered, times = [], []
            with rosbag.Bag(out_bag) as bag:
                for topic, message, _ in bag.read_messages():
                    (answered if topic == "/objects" else times).append(message)
            checks(f"{layout}: every sweep answered", len(answered) == SWEEPS, f"{len(answered)} of {SWEEPS}")
            checks(f"{layout}: stamps carried over", [m.header.stamp for m in answered] == stamps[: len(answered)])
            checks(f"{layout}: frames carried over", all(m.header.frame_id == frame for m in answered))
            for message, name in zip(answered, names):
                with open(os.path.join(expected_dir, name.replace(".bin", ".json"))) as f:
                    detections = json.load(f)["detections"]
                problems = objects_equal(message, detections)
                checks(f"{layout} {name}: {len(detections)} objects as lasernet-detect's", not problems, problems[:3])
            # lasernet-detect reading the same bag gives the node's objects, file by stamp.
            from_bag = os.path.join(work, f"{layout}-from-bag")
            subprocess.run(
                [
                    tool(bin_dir, "lasernet-detect"),
                    "--model",
                    SHIPPED_MODEL,
                    "--input",
                    bag_path,
                    "--topic",
                    "/points",
                    "--output",
                    from_bag,
                    "--threads",
                    "2",
                ],
                check=True,
                capture_output=True,
            )
            for message in answered:
                stamp = f"{message.header.stamp.secs:010d}.{message.header.stamp.nsecs:09d}"
                path = os.path.join(from_bag, stamp + ".json")
                detections = json.load(open(path))["detections"] if os.path.exists(path) else []
                problems = objects_equal(message, detections) if os.path.exists(path) else [f"no {path}"]
                checks(
                    f"{layout} bag {stamp}: lasernet-detect --input BAG gives the node's objects",
                    not problems,
                    problems[:3],
                )
            ms = sorted(t.data for t in times)
            latencies = sorted(
                arrivals["/objects"][stamp] - arrived
                for stamp, arrived in arrivals["/points"].items()
                if stamp in arrivals["/objects"]
            )
            answers_at = sorted(arrivals["/objects"].values())
            rate = (len(answers_at) - 1) / (answers_at[-1] - answers_at[0]) if len(answers_at) > 1 else 0.0
            if ms and latencies:
                print(
                    f"{layout}: {rate:.2f} answers/s; processing {np.median(ms):.1f} ms median, {ms[-1]:.1f} ms"
                    f" largest; latency (a second subscriber: the cloud in to the objects out) {1000 * np.median(latencies):.1f} ms median,"
                    f" {1000 * latencies[-1]:.1f} ms largest"
                )
            checks(f"{layout}: keeps up with 10 Hz", bool(ms) and ms[-1] < 100.0, ms[-3:])
            checks(
                f"{layout}: answers within the 100 ms between sweeps",
                len(latencies) == SWEEPS and latencies[-1] < 0.1,
                latencies[-3:],
            )
        # Malformed clouds, then a good one.
        publisher = rospy.Publisher("/points", PointCloud2, queue_size=10)
        answers = []
        subscriber = rospy.Subscriber("/objects", ObjectArray, lambda message: answers.append(message.header.stamp))
        # rostopic reads the generated Python messages (the README's way to look at the output).
        echo = subprocess.Popen(
            ["rostopic", "echo", "-n", "1", "/objects"],
            env={**env, "PYTHONPATH": python_messages + os.pathsep + env.get("PYTHONPATH", "")},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        processes.append(echo)
        wait_for(lambda: subscribed(env, "/objects") and echo.poll() is None, 30, "rostopic echo to subscribe")
        wait_for(lambda: publisher.get_num_connections() > 0, 10, "the node to connect to the test's publisher")
        good = cloud(sweeps[0], rospy.Time(1_800_000_000), "velodyne", "velodyne")
        with_nan = sweeps[0].copy()
        with_nan[::50, 0] = np.nan
        nan_points = cloud(with_nan, rospy.Time(1_800_000_004), "velodyne", "velodyne")
        short_step = cloud(sweeps[0], rospy.Time(1_800_000_001), "velodyne", "velodyne")
        short_step.point_step = 10
        short_data = cloud(sweeps[0], rospy.Time(1_800_000_002), "velodyne", "velodyne")
        short_data.data = short_data.data[:-1]
        no_z = cloud(sweeps[0], rospy.Time(1_800_000_003), "velodyne", "velodyne")
        no_z.fields = [f for f in no_z.fields if f.name != "z"]
        for message in (short_step, short_data, no_z, nan_points, good):
            publisher.publish(message)
            time.sleep(0.3)
        wait_for(lambda: len(answers) >= 2, 10, "the node's answers to the good clouds")
        subscriber.unregister()
        node_log.flush()
        log = open(os.path.join(work, "node.log")).read()
        for what, reason in (
            ("point_step smaller than its fields", "does not fit in a 10-byte record"),
            ("data shorter than its rows", "needs"),
            ("no z field", "points have no field 'z'"),
        ):
            checks(f"malformed cloud ({what}) skipped with its reason", reason in log, log[-500:])
        nan_count = int(np.isnan(with_nan[:, 0]).sum())
        checks(
            "a cloud with NaN points answered, the NaNs dropped and said",
            f"has {nan_count} NaN or infinite points of {len(with_nan)}" in log,
            log[-500:],
        )
        checks(
            "the node answered the good clouds after them",
            answers == [nan_points.header.stamp, good.header.stamp],
            answers,
        )
        checks("the node is alive", node.poll() is None)
        echoed, _ = echo.communicate(timeout=30)
        checks(
            "rostopic echo prints the objects",
            "corner_scales:" in echoed and 'frame_id: "velodyne"' in echoed,
            echoed[-500:],
        )
    finally:
        for p in reversed(processes):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
    checks.verify()
