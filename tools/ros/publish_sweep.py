#!/usr/bin/python3
"""Publishes KITTI .bin sweeps as sensor_msgs/PointCloud2 (x y z intensity float32, the layout the
node reads without a copy), to try lasernet_ros_node without a LiDAR or a bag.

usage: /usr/bin/python3 tools/ros/publish_sweep.py SWEEP.bin [SWEEP.bin ...] [--topic /points]
           [--frame velodyne] [--rate 10] [--seconds S]

The sweeps go out in turn at --rate Hz, stamped with the time of publishing, for --seconds (default:
until interrupted). A file whose size is not a whole number of 16-byte points is refused by name.
"""

import argparse
import os
import sys

import numpy as np
import rospy
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header


def read_kitti_bin(path):
    size = os.path.getsize(path)
    if size % 16:
        sys.exit(
            f"publish_sweep: {path}: {size} bytes is not a whole number of 16-byte points (x y z intensity float32)"
        )
    return np.fromfile(path, dtype="<f4").reshape(-1, 4)


def cloud_of(points, frame):
    message = PointCloud2()
    message.header = Header(frame_id=frame)
    message.height, message.width = 1, len(points)
    message.fields = [
        PointField(name=name, offset=4 * k, datatype=PointField.FLOAT32, count=1)
        for k, name in enumerate(("x", "y", "z", "intensity"))
    ]
    message.is_bigendian = False
    message.point_step, message.row_step = 16, 16 * len(points)
    message.data = points.astype("<f4").tobytes()
    message.is_dense = bool(np.isfinite(points).all())
    return message


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweeps", nargs="+")
    parser.add_argument("--topic", default="/points")
    parser.add_argument("--frame", default="velodyne")
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--seconds", type=float)
    args = parser.parse_args()
    clouds = [cloud_of(read_kitti_bin(path), args.frame) for path in args.sweeps]
    rospy.init_node("publish_sweep", anonymous=True)
    publisher = rospy.Publisher(args.topic, PointCloud2, queue_size=2)
    rate = rospy.Rate(args.rate)
    start = rospy.get_time()
    k = 0
    while not rospy.is_shutdown() and (args.seconds is None or rospy.get_time() - start < args.seconds):
        message = clouds[k % len(clouds)]
        message.header.stamp = rospy.Time.now()
        publisher.publish(message)
        k += 1
        rate.sleep()


if __name__ == "__main__":
    main()
