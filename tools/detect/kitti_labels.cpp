#include "kitti_labels.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "lasernet/model_io/file_bytes.h"

namespace lasernet::tools {
namespace {

struct KittiClass {
  const char* name;
  double height;  // metres, the class's typical height in KITTI's training labels
};

KittiClass kitti_class(const std::string& cls) {
  if (cls == "vehicle" || cls == "car") return {"Car", 1.53};
  if (cls == "bike" || cls == "cyclist") return {"Cyclist", 1.74};
  if (cls == "pedestrian") return {"Pedestrian", 1.76};
  return {cls.c_str(), 1.5};
}

using Vec3 = std::array<double, 3>;

// LiDAR point to rectified camera coordinates: R0_rect (R p + t).
Vec3 to_camera(const KittiCalibration& c, const Vec3& p, bool translate) {
  Vec3 ref{};
  for (int r = 0; r < 3; ++r) {
    ref[r] = c.velo_to_cam[4 * r] * p[0] + c.velo_to_cam[4 * r + 1] * p[1] + c.velo_to_cam[4 * r + 2] * p[2] +
             (translate ? c.velo_to_cam[4 * r + 3] : 0.0);
  }
  Vec3 rect{};
  for (int r = 0; r < 3; ++r)
    rect[r] = c.r0_rect[3 * r] * ref[0] + c.r0_rect[3 * r + 1] * ref[1] + c.r0_rect[3 * r + 2] * ref[2];
  return rect;
}

double wrap(double angle) { return std::atan2(std::sin(angle), std::cos(angle)); }

// Points this far in front of the camera (in P2's homogeneous depth, metres for KITTI's P2) or
// nearer are behind the near plane: their projections would run off to infinity.
constexpr double kNearPlane = 0.01;

}  // namespace

KittiImage parse_kitti_image_size(const std::string& text) {
  const auto x = text.find('x');
  const auto positive = [](const std::string& s) {
    if (s.empty() || s.size() > 6 || s.find_first_not_of("0123456789") != std::string::npos) return 0;
    return std::stoi(s);
  };
  const int width = x == std::string::npos ? 0 : positive(text.substr(0, x));
  const int height = x == std::string::npos ? 0 : positive(text.substr(x + 1));
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("--image-size: '" + text + "' is not WIDTHxHEIGHT in pixels (KITTI's: 1242x375)");
  return {width, height};
}

double kitti_object_height(const std::string& class_name) { return kitti_class(class_name).height; }

std::optional<ImageBox> kitti_image_box(const detector::Box& box, double sensor_height, double object_height,
                                        const KittiCalibration& calibration, const KittiImage& image) {
  const detector::Corners corners = detector::box_corners(box);
  std::array<Vec3, 8> cuboid{};
  std::array<double, 8> depth{};
  const auto& m = calibration.p2;
  for (int c = 0; c < 8; ++c) {
    const double z = c < 4 ? -sensor_height : -sensor_height + object_height;
    cuboid[c] = to_camera(calibration, {corners[2 * (c % 4)], corners[2 * (c % 4) + 1], z}, true);
    depth[c] = m[8] * cuboid[c][0] + m[9] * cuboid[c][1] + m[10] * cuboid[c][2] + m[11];
  }
  std::vector<Vec3> visible;
  for (int c = 0; c < 8; ++c)
    if (depth[c] > kNearPlane) visible.push_back(cuboid[c]);
  static constexpr int kEdges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                        {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (const auto& edge : kEdges) {
    const double a = depth[edge[0]], b = depth[edge[1]];
    if ((a > kNearPlane) == (b > kNearPlane)) continue;
    // Depth is linear along the edge: where it crosses the near plane.
    const double t = (kNearPlane - a) / (b - a);
    Vec3 p{};
    for (int i = 0; i < 3; ++i) p[i] = cuboid[edge[0]][i] + t * (cuboid[edge[1]][i] - cuboid[edge[0]][i]);
    visible.push_back(p);
  }
  if (visible.empty()) return std::nullopt;
  double left = INFINITY, top = INFINITY, right = -INFINITY, bottom = -INFINITY;
  for (const Vec3& p : visible) {
    const double w = std::fmax(m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11], kNearPlane);
    const double u = (m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3]) / w;
    const double v = (m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7]) / w;
    left = std::fmin(left, u), right = std::fmax(right, u);
    top = std::fmin(top, v), bottom = std::fmax(bottom, v);
  }
  // KITTI's pixel rectangle runs from 0 to width - 1 and height - 1 (OpenPCDet clips the same).
  const double max_u = image.width - 1, max_v = image.height - 1;
  if (right < 0 || bottom < 0 || left > max_u || top > max_v) return std::nullopt;
  return ImageBox{std::fmax(left, 0.0), std::fmax(top, 0.0), std::fmin(right, max_u), std::fmin(bottom, max_v)};
}

KittiCalibration read_kitti_calibration(const std::string& path) {
  std::istringstream in(model_io::read_text_file(path));
  std::map<std::string, std::vector<double>> values;
  std::map<std::string, int> lines;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, colon);
    std::istringstream fields(line.substr(colon + 1));
    std::vector<double> v;
    std::string word;
    while (fields >> word) {
      char* end = nullptr;
      const double x = std::strtod(word.c_str(), &end);
      if (end == word.c_str() || *end != '\0' || !std::isfinite(x)) {
        throw std::runtime_error(path + ":" + std::to_string(number) + ": " + key + ": '" + word + "' is not a number");
      }
      v.push_back(x);
    }
    values[key] = v;
    lines[key] = number;
  }
  const auto take = [&](const char* key, auto& out) {
    const auto it = values.find(key);
    if (it == values.end()) throw std::runtime_error(path + ": no " + key + " line");
    if (it->second.size() != out.size()) {
      throw std::runtime_error(path + ":" + std::to_string(lines[key]) + ": " + key + " has " +
                               std::to_string(it->second.size()) + " values, expected " + std::to_string(out.size()));
    }
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = it->second[i];
  };
  KittiCalibration c;
  take("P2", c.p2);
  take("R0_rect", c.r0_rect);
  take("Tr_velo_to_cam", c.velo_to_cam);
  return c;
}

std::string kitti_label_line(const std::string& class_name, float score, const detector::Box& box, double sensor_height,
                             const KittiCalibration* calibration, const KittiImage& image) {
  const KittiClass k = kitti_class(class_name);
  Vec3 location{}, heading{};
  double left = -1, top = -1, right = -1, bottom = -1;
  if (calibration == nullptr) {
    // LiDAR (x forward, y left, z up) to camera (x right, y down, z forward).
    location = {-box.center_y, sensor_height, box.center_x};
    heading = {-std::sin(box.heading), 0.0, std::cos(box.heading)};
  } else {
    location = to_camera(*calibration, {box.center_x, box.center_y, -sensor_height}, true);
    heading = to_camera(*calibration, {std::cos(box.heading), std::sin(box.heading), 0.0}, false);
    if (const auto seen = kitti_image_box(box, sensor_height, k.height, *calibration, image)) {
      left = (*seen)[0], top = (*seen)[1], right = (*seen)[2], bottom = (*seen)[3];
    }
  }
  // rotation_y turns the object's x axis (its heading) about the camera's y axis: (cos ry, 0, -sin ry).
  const double ry = wrap(std::atan2(-heading[2], heading[0]));
  const double alpha = wrap(ry - std::atan2(location[0], location[2]));
  char out[256];
  std::snprintf(out, sizeof(out), "%s 0.00 0 %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.4f", k.name,
                alpha, left, top, right, bottom, k.height, box.width, box.length, location[0], location[1], location[2],
                ry, score);
  return out;
}

}  // namespace lasernet::tools
