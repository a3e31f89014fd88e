#pragma once
// lasernet-detect's bag input (--input DRIVE.bag --topic T): every sensor_msgs/PointCloud2 of a
// topic, in the bag's order, as the detector's points. Built only with ROS (LASERNET_ROS); the
// PointCloud2 conversion is the node's (tools/ros/ros_messages.h).

#include <functional>
#include <string>

#include "lasernet/detector/point_fields.h"

namespace lasernet::tools {

// One message of the topic: its header stamp as a file name ("SECONDS.NANOSECONDS", zero-padded
// so names sort as stamps do), its frame, and its points (valid during the call it is passed to).
struct BagCloud {
  std::string stamp_name, frame;
  detector::CloudPoints points;
};

// Calls `each` for every PointCloud2 message on `topic`, in order, its float intensities divided by
// `float_intensity_scale` as the node divides them. A message that cannot be read
// as points (layout_from_fields' and points_from_cloud2's reasons) is passed to `skipped` with its
// stamp and the reason, and the run goes on. Throws std::runtime_error naming the bag when it
// cannot be opened or the topic has no PointCloud2 messages.
void for_each_bag_cloud(const std::string& bag, const std::string& topic, double float_intensity_scale,
                        const std::function<void(BagCloud&)>& each,
                        const std::function<void(const std::string& stamp_name, const std::string& reason)>& skipped);

}  // namespace lasernet::tools
