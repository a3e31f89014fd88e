#pragma once
// What the node and the bag reader share: a sensor_msgs/PointCloud2 as the library's
// PointCloud2View, and a sweep's detections as a lasernet_ros/ObjectArray and RViz markers. Only
// the ROS message types are filled here; the geometry (pose covariance, corner regions) is the
// library's.

#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include <string>
#include <vector>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/point_fields.h"
#include "lasernet_ros/ObjectArray.h"

namespace lasernet::ros_node {

// The message's header fields and its data, as the library reads them (no copy of the data).
detector::PointCloud2View cloud_view(const sensor_msgs::PointCloud2& cloud);

// The cloud's points as the detector reads them (detector::cloud2_points: the message's own
// buffer where its records are the detector's points, else converted into `storage`). Throws
// std::invalid_argument naming what is wrong with the cloud.
detector::CloudPoints points_of(const sensor_msgs::PointCloud2& cloud, double float_intensity_scale,
                                std::vector<detector::Point>& storage);

// The detector's last sweep as objects in the cloud's header (stamp and frame).
lasernet_ros::ObjectArray object_array(const detector::Detector& detector, const std_msgs::Header& header,
                                       float processing_ms);

// Boxes coloured by class, each corner's 50% and 90% regions, a label with class and score, and
// a DELETEALL first so that the previous sweep's markers go.
visualization_msgs::MarkerArray markers(const detector::Detector& detector, const std_msgs::Header& header);

}  // namespace lasernet::ros_node
