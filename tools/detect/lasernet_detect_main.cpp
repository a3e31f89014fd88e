// lasernet-detect: one sweep in, objects with Laplace-distributed corners out (JSON or KITTI labels).
#include <cmath>
#include <cstdio>
#include <exception>
#include <nlohmann/json.hpp>
#include <string>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/point_cloud_io.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-detect --model M.lnw --input SWEEP.bin|SWEEP.pcd [--format json|kitti] [--threads N]\n"
    "                       [--profile] [--sensor-height H]\n"
    "  json   one object per detection: class, score, centre, heading, length, width, the four corners\n"
    "         (means) and the Laplace scale of each corner coordinate, plus the sweep's point counts\n"
    "  kitti  one KITTI label line per detection, in camera axes obtained by the fixed LiDAR-to-camera\n"
    "         axis permutation (no calibration file): the box bottom at -H m (default 1.73, KITTI's\n"
    "         sensor height) and a nominal object height per class; 2D boxes are -1\n"
    "  --profile  print the milliseconds of each stage to stderr\n";

int usage_error(const std::string& message) {
  std::fprintf(stderr, "lasernet-detect: %s\n%s", message.c_str(), kUsage);
  return 2;
}

// KITTI's class names and typical heights (metres) for the classes LaserNet is trained on.
const char* kitti_name(const std::string& cls, double& height) {
  if (cls == "vehicle" || cls == "car") {
    height = 1.53;
    return "Car";
  }
  if (cls == "bike" || cls == "cyclist") {
    height = 1.74;
    return "Cyclist";
  }
  if (cls == "pedestrian") {
    height = 1.76;
    return "Pedestrian";
  }
  height = 1.5;
  return cls.c_str();
}

void print_json(const lasernet::detector::Detector& detector) {
  nlohmann::json out;
  out["detections"] = nlohmann::json::array();
  for (const auto& d : detector.detections()) {
    nlohmann::json j;
    j["class"] = detector.class_name(d.cls);
    j["score"] = d.score;
    j["center"] = {d.box.center_x, d.box.center_y};
    j["heading"] = d.box.heading;
    j["length"] = d.box.length;
    j["width"] = d.box.width;
    j["corners"] = nlohmann::json::array();
    j["corner_scales"] = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) {
      j["corners"].push_back({d.corners[2 * c], d.corners[2 * c + 1]});
      j["corner_scales"].push_back({d.corner_scales[2 * c], d.corner_scales[2 * c + 1]});
    }
    j["pixels"] = d.points;
    out["detections"].push_back(j);
  }
  const auto& s = detector.stats();
  out["points"] = {{"total", s.points},
                   {"projected", s.projected},
                   {"cells_filled", s.cells_filled},
                   {"dropped_not_finite", s.dropped_not_finite},
                   {"dropped_range", s.dropped_range},
                   {"dropped_outside_view", s.dropped_outside_view}};
  std::printf("%s\n", out.dump(2).c_str());
}

void print_kitti(const lasernet::detector::Detector& detector, double sensor_height) {
  for (const auto& d : detector.detections()) {
    double height = 0;
    const char* name = kitti_name(detector.class_name(d.cls), height);
    // LiDAR (x fwd, y left, z up) to camera (x right, y down, z fwd); KITTI's location is the
    // bottom centre and rotation_y turns about the camera's y axis.
    const double x = -d.box.center_y, y = sensor_height, z = d.box.center_x;
    double ry = -d.box.heading - M_PI / 2;
    ry = std::atan2(std::sin(ry), std::cos(ry));
    double alpha = ry - std::atan2(x, z);
    alpha = std::atan2(std::sin(alpha), std::cos(alpha));
    std::printf("%s 0.00 0 %.2f -1 -1 -1 -1 %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.4f\n", name, alpha, height, d.box.width,
                d.box.length, x, y, z, ry, d.score);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string model, input, format = "json";
  int threads = 1;
  bool profile = false;
  double sensor_height = 1.73;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    try {
      if (arg == "--help" || arg == "-h") {
        std::fputs(kUsage, stdout);
        return 0;
      } else if (arg == "--model" && has_value) {
        model = argv[++i];
      } else if (arg == "--input" && has_value) {
        input = argv[++i];
      } else if (arg == "--format" && has_value) {
        format = argv[++i];
        if (format != "json" && format != "kitti") return usage_error("--format is json or kitti, not " + format);
      } else if (arg == "--threads" && has_value) {
        threads = std::stoi(argv[++i]);
        if (threads < 1) return usage_error("--threads needs a positive integer");
      } else if (arg == "--sensor-height" && has_value) {
        sensor_height = std::stod(argv[++i]);
      } else if (arg == "--profile") {
        profile = true;
      } else {
        return usage_error("unknown or incomplete argument '" + arg + "'");
      }
    } catch (const std::exception&) {
      return usage_error("bad value for " + arg);
    }
  }
  if (model.empty() || input.empty()) return usage_error("--model and --input are required");
  std::unique_ptr<lasernet::detector::Detector> detector;
  lasernet::detector::Status status = lasernet::detector::Detector::open(model, {threads}, detector);
  if (!status.ok) {
    std::fprintf(stderr, "lasernet-detect: error: %s\n", status.message.c_str());
    return 1;
  }
  std::vector<lasernet::detector::Point> points;
  try {
    points = lasernet::detector::read_point_cloud(input);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-detect: error: %s\n", e.what());
    return 1;
  }
  status = detector->detect(points.data(), points.size());
  if (!status.ok) {
    std::fprintf(stderr, "lasernet-detect: error: %s\n", status.message.c_str());
    return 1;
  }
  if (format == "json")
    print_json(*detector);
  else
    print_kitti(*detector, sensor_height);
  if (profile) {
    const auto& t = detector->times();
    std::fprintf(stderr,
                 "projection %.2f ms, network %.2f ms, decoding %.2f ms, clustering %.2f ms, nms %.2f ms, total %.2f ms "
                 "(%d thread(s))\n",
                 t.projection, t.network, t.decoding, t.clustering, t.nms, t.total(), threads);
  }
  return 0;
}
