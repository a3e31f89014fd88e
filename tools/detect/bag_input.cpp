#include "bag_input.h"

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/PointCloud2.h>

#include <cstdio>
#include <stdexcept>
#include <vector>

#include "ros_messages.h"

namespace lasernet::tools {

void for_each_bag_cloud(const std::string& path, const std::string& topic, double float_intensity_scale,
                        const std::function<void(BagCloud&)>& each,
                        const std::function<void(const std::string&, const std::string&)>& skipped) {
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path + ": not a readable ROS bag: " + e.what());
  }
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  if (view.size() == 0) throw std::runtime_error(path + ": no messages on topic " + topic);
  BagCloud cloud;
  std::vector<detector::Point> storage;
  for (const rosbag::MessageInstance& m : view) {
    const sensor_msgs::PointCloud2::ConstPtr message = m.instantiate<sensor_msgs::PointCloud2>();
    if (message == nullptr)
      throw std::runtime_error(path + ": topic " + topic + " carries " + m.getDataType() +
                               ", not sensor_msgs/PointCloud2");
    char name[32];
    std::snprintf(name, sizeof name, "%010u.%09u", message->header.stamp.sec, message->header.stamp.nsec);
    cloud.stamp_name = name;
    cloud.frame = message->header.frame_id;
    try {
      cloud.points = ros_node::points_of(*message, float_intensity_scale, storage);
    } catch (const std::exception& e) {
      skipped(cloud.stamp_name, e.what());
      continue;
    }
    each(cloud);
  }
}

}  // namespace lasernet::tools
