#include "ros_messages.h"

#include <geometry_msgs/Point.h>
#include <geometry_msgs/Point32.h>

#include <array>
#include <cmath>
#include <cstdio>

#include "lasernet/detector/postprocess.h"

namespace lasernet::ros_node {
namespace {

// Class colours of the viewer (tools/view/viewer.js): vehicles blue, bikes orange, pedestrians
// green; further classes grey.
std_msgs::ColorRGBA class_colour(std::int32_t cls, float alpha) {
  static const std::array<std::array<float, 3>, 3> colours = {
      {{0.26f, 0.52f, 0.96f}, {1.0f, 0.6f, 0.1f}, {0.2f, 0.8f, 0.3f}}};
  std_msgs::ColorRGBA c;
  const auto& rgb =
      cls >= 0 && cls < 3 ? colours[static_cast<std::size_t>(cls)] : std::array<float, 3>{0.7f, 0.7f, 0.7f};
  c.r = rgb[0], c.g = rgb[1], c.b = rgb[2], c.a = alpha;
  return c;
}

geometry_msgs::Point point(double x, double y, double z) {
  geometry_msgs::Point p;
  p.x = x, p.y = y, p.z = z;
  return p;
}

visualization_msgs::Marker marker(const std_msgs::Header& header, const char* ns, int id, int type) {
  visualization_msgs::Marker m;
  m.header = header;
  m.ns = ns;
  m.id = id;
  m.type = type;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.orientation.w = 1.0;
  m.scale.x = 0.12;
  return m;
}

// A closed polygon at height z as a LINE_LIST's segments.
template <typename Vertices>
void add_loop(visualization_msgs::Marker& m, const Vertices& v, double z) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& a = v[i];
    const auto& b = v[(i + 1) % v.size()];
    m.points.push_back(point(a[0], a[1], z));
    m.points.push_back(point(b[0], b[1], z));
  }
}

}  // namespace

detector::PointCloud2View cloud_view(const sensor_msgs::PointCloud2& cloud) {
  detector::PointCloud2View view;
  view.height = cloud.height;
  view.width = cloud.width;
  view.is_bigendian = cloud.is_bigendian != 0;
  view.point_step = cloud.point_step;
  view.row_step = cloud.row_step;
  view.data = cloud.data.data();
  view.data_size = cloud.data.size();
  for (const sensor_msgs::PointField& f : cloud.fields) {
    // sensor_msgs/PointField numbers its datatypes as detector::FieldType does (INT8 = 1 ...
    // FLOAT64 = 8); any other number is carried as it is and refused by name if it is a field the
    // detector reads.
    view.fields.push_back({f.name, f.offset, static_cast<detector::FieldType>(f.datatype)});
  }
  return view;
}

detector::CloudPoints points_of(const sensor_msgs::PointCloud2& cloud, double float_intensity_scale,
                                std::vector<detector::Point>& storage) {
  return detector::cloud2_points(cloud_view(cloud), float_intensity_scale, storage);
}

lasernet_ros::ObjectArray object_array(const detector::Detector& detector, const std_msgs::Header& header,
                                       float processing_ms) {
  lasernet_ros::ObjectArray out;
  out.header = header;
  out.processing_ms = processing_ms;
  for (const detector::Detection& d : detector.detections()) {
    lasernet_ros::Object o;
    o.label = detector.class_name(d.cls);
    o.class_index = d.cls;
    o.score = d.score;
    o.pose.pose.position.x = d.box.center_x;
    o.pose.pose.position.y = d.box.center_y;
    o.pose.pose.orientation.z = std::sin(0.5 * d.box.heading);
    o.pose.pose.orientation.w = std::cos(0.5 * d.box.heading);
    const std::array<double, 36> pose = detector::pose_covariance(d, detector::kUnknownPoseVariance);
    for (std::size_t i = 0; i < pose.size(); ++i) o.pose.covariance[i] = pose[i];
    o.length = d.box.length;
    o.width = d.box.width;
    for (int c = 0; c < 4; ++c) {
      o.corners[static_cast<std::size_t>(c)].x = d.corners[static_cast<std::size_t>(2 * c)];
      o.corners[static_cast<std::size_t>(c)].y = d.corners[static_cast<std::size_t>(2 * c + 1)];
    }
    for (std::size_t i = 0; i < 8; ++i) o.corner_scales[i] = d.corner_scales[i];
    for (std::size_t i = 0; i < 25; ++i) o.box_covariance[i] = d.covariance[i];
    o.pixels = d.points;
    out.objects.push_back(o);
  }
  return out;
}

visualization_msgs::MarkerArray markers(const detector::Detector& detector, const std_msgs::Header& header) {
  visualization_msgs::MarkerArray out;
  visualization_msgs::Marker clear;
  clear.header = header;
  clear.action = visualization_msgs::Marker::DELETEALL;
  out.markers.push_back(clear);
  int id = 0;
  for (const detector::Detection& d : detector.detections()) {
    // The box's outline at the ground under the sensor (KITTI's 1.73 m) and its heading.
    visualization_msgs::Marker box = marker(header, "boxes", id, visualization_msgs::Marker::LINE_LIST);
    box.color = class_colour(d.cls, 1.0f);
    std::array<std::array<float, 2>, 4> corners;
    for (int c = 0; c < 4; ++c) corners[static_cast<std::size_t>(c)] = {d.corners[2 * c], d.corners[2 * c + 1]};
    add_loop(box, corners, -1.73);
    box.points.push_back(point(d.box.center_x, d.box.center_y, -1.73));
    box.points.push_back(point(0.5 * (d.corners[0] + d.corners[2]), 0.5 * (d.corners[1] + d.corners[3]), -1.73));
    out.markers.push_back(box);
    // Each corner's 50% (opaque) and 90% (faint) region.
    visualization_msgs::Marker regions = marker(header, "corner_regions", id, visualization_msgs::Marker::LINE_LIST);
    regions.scale.x = 0.04;
    regions.color = class_colour(d.cls, 0.9f);
    for (int c = 0; c < 4; ++c)
      for (double mass : {0.5, 0.9}) add_loop(regions, detector::corner_region(d, c, mass), -1.72);
    out.markers.push_back(regions);
    visualization_msgs::Marker label = marker(header, "labels", id, visualization_msgs::Marker::TEXT_VIEW_FACING);
    label.pose.position = point(d.box.center_x, d.box.center_y, 0.5);
    label.scale.z = 1.1;
    label.color = class_colour(d.cls, 1.0f);
    char text[96];
    std::snprintf(text, sizeof text, "%s %.2f", detector.class_name(d.cls).c_str(), d.score);
    label.text = text;
    out.markers.push_back(label);
    ++id;
  }
  return out;
}

}  // namespace lasernet::ros_node
