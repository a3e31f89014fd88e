#include "lasernet/detector/detector_config.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "lasernet/model_io/config_keys.h"
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/model_config.h"

namespace lasernet::detector {
namespace {

using model_io::FormatError;
using nlohmann::json;

constexpr double kDegree = M_PI / 180.0;
constexpr double kMinNormalizationScale = 1e-6;
constexpr double kMaxNormalizationMagnitude = 1e6;

class Fields {
 public:
  Fields(const json& object, std::string path, const std::string& source)
      : object_(object), path_(std::move(path)), source_(source) {
    if (!object_.is_object()) fail("", "must be an object");
  }

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    const std::string field = path_.empty() ? key : key.empty() ? path_ : path_ + "." + key;
    throw FormatError(source_ + ": model config field '" + field + "' " + problem);
  }

  bool has(const char* key) const { return object_.contains(key); }

  void only(const std::vector<std::string>& known) const {
    for (const auto& [key, value] : object_.items())
      if (std::find(known.begin(), known.end(), key) == known.end())
        fail(key, model_io::unknown_field_problem(key, known));
  }

  double number(const char* key, double fallback, double low, double high) const {
    if (!has(key)) return fallback;
    const json& v = object_[key];
    if (!v.is_number()) fail(key, "must be a number, found " + v.dump());
    const double d = v.get<double>();
    if (!(d >= low && d <= high))
      fail(key, "must be in [" + std::to_string(low) + ", " + std::to_string(high) + "], found " + v.dump());
    return d;
  }

  std::array<double, 2> pair(const char* key, std::array<double, 2> fallback) const {
    if (!has(key)) return fallback;
    const json& v = object_[key];
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
      fail(key, "must be an array of two numbers, found " + v.dump());
    return {v[0].get<double>(), v[1].get<double>()};
  }

  Fields child(const char* key) const {
    static const json empty = json::object();
    return Fields(has(key) ? object_[key] : empty, path_.empty() ? std::string(key) : path_ + "." + key, source_);
  }

  const json& raw(const char* key) const { return object_[key]; }

 private:
  const json& object_;
  std::string path_;
  const std::string& source_;
};

void parse_projection(const Fields& f, const model_io::ModelConfig& model, ProjectionConfig& p) {
  p.rows = model.input_height;
  p.columns = model.input_width;
  f.only({"elevation", "azimuth_deg", "min_range", "max_range", "normalization", "intensity_scale"});
  const Fields elevation = f.child("elevation");
  elevation.only({"uniform_deg", "table_deg", "table_rad"});
  if (elevation.has("table_deg") && elevation.has("table_rad"))
    elevation.fail("table_rad", "and table_deg are two tables for the same rows: give one");
  if (elevation.has("table_deg") || elevation.has("table_rad")) {
    const bool degrees = elevation.has("table_deg");
    const json& table = elevation.raw(degrees ? "table_deg" : "table_rad");
    if (!table.is_array() || static_cast<std::int64_t>(table.size()) != p.rows)
      elevation.fail(degrees ? "table_deg" : "table_rad", "must list one elevation per image row (" +
                                                              std::to_string(p.rows) + "), found " +
                                                              std::to_string(table.is_array() ? table.size() : 0));
    for (const json& v : table) {
      if (!v.is_number() || !(std::fabs(v.get<double>() * (degrees ? kDegree : 1.0)) <= M_PI / 2))
        elevation.fail(degrees ? "table_deg" : "table_rad",
                       "holds " + v.dump() + ", not an elevation within +-90 degrees");
      p.laser_elevations.push_back(v.get<double>() * (degrees ? kDegree : 1.0));
    }
    std::sort(p.laser_elevations.begin(), p.laser_elevations.end(), std::greater<double>());
    for (std::size_t i = 1; i < p.laser_elevations.size(); ++i)
      if (p.laser_elevations[i] == p.laser_elevations[i - 1])
        elevation.fail("table", "has two lasers at the same elevation");
  } else {
    const auto fov = elevation.pair("uniform_deg", {2.0, -24.9});
    if (!(fov[0] > fov[1]) || fov[0] > 90.0 || fov[1] < -90.0)
      elevation.fail("uniform_deg", "must be [top, bottom] with 90 >= top > bottom >= -90");
    p.elevation_max = fov[0] * kDegree;
    p.elevation_min = fov[1] * kDegree;
  }
  const auto azimuth = f.pair("azimuth_deg", {45.0, -45.0});
  if (!(azimuth[0] > azimuth[1]) || azimuth[0] - azimuth[1] > 360.0)
    f.fail("azimuth_deg", "must be [left, right] with left > right, at most 360 degrees apart");
  p.azimuth_left = azimuth[0] * kDegree;
  p.azimuth_right = azimuth[1] * kDegree;
  p.min_range = f.number("min_range", 0.5, 0.0, 1e4);
  p.max_range = f.number("max_range", 120.0, p.min_range, 1e4);
  p.intensity_scale = f.number("intensity_scale", 1.0, 1e-6, 1e6);
  const Fields norm = f.child("normalization");
  norm.only({"range", "height", "azimuth", "intensity", "occupancy"});
  const char* channels[5] = {"range", "height", "azimuth", "intensity", "occupancy"};
  for (int c = 0; c < 5; ++c) {
    const auto v = norm.pair(channels[c], {0.0, 1.0});
    // Bounded so that (value - offset) / scale stays a normal float for any value in range: a scale
    // of 1e-40 (a float subnormal) or an offset of 1e300 (infinite as a float) would fill the image
    // with infinities and zero the detections without a word.
    if (!(std::fabs(v[1]) >= kMinNormalizationScale && std::fabs(v[1]) <= kMaxNormalizationMagnitude) ||
        !(std::fabs(v[0]) <= kMaxNormalizationMagnitude))
      norm.fail(channels[c], "must be [offset, scale] with |offset| <= 1e6 and 1e-6 <= |scale| <= 1e6, found [" +
                                 std::to_string(v[0]) + ", " + std::to_string(v[1]) + "]");
    p.offset[c] = static_cast<float>(v[0]);
    p.scale[c] = static_cast<float>(v[1]);
  }
}

MeanShiftConfig parse_mean_shift(const Fields& f, const MeanShiftConfig& base, bool section) {
  std::vector<std::string> known = {"bin_size", "bandwidth", "iterations", "merge_distance"};
  if (section) known.push_back("classes");
  f.only(known);
  MeanShiftConfig m;
  m.bin_size = f.number("bin_size", base.bin_size, 0.01, 100.0);
  // A class that sets bin_size without bandwidth or merge_distance gets the ones that size implies
  // (the size and half of it), as the section does, not the section's, which suit its own size.
  const bool sized = f.has("bin_size");
  m.bandwidth = f.number("bandwidth", sized ? m.bin_size : base.bandwidth, 0.01, 100.0);
  m.iterations = static_cast<int>(f.number("iterations", base.iterations, 0, 100));
  m.merge_distance = f.number("merge_distance", sized ? 0.5 * m.bin_size : base.merge_distance, 0.0, 100.0);
  return m;
}

void parse_postprocess(const Fields& f, const std::vector<std::string>& classes, PostprocessConfig& p) {
  f.only({"score_threshold", "min_detection_score", "max_detections", "mean_shift", "nms", "fusion", "calibration"});
  p.score_threshold = f.number("score_threshold", p.score_threshold, 0.0, 1.0);
  p.min_detection_score = f.number("min_detection_score", p.min_detection_score, 0.0, 1.0);
  p.max_detections = static_cast<std::int64_t>(f.number("max_detections", 200, 1, 100000));
  const Fields ms = f.child("mean_shift");
  p.mean_shift = parse_mean_shift(ms, MeanShiftConfig{}, true);
  const Fields per_class = ms.child("classes");
  per_class.only(classes);
  p.class_mean_shift.clear();
  for (const std::string& name : classes) {
    const bool overridden = per_class.has(name.c_str());
    p.class_mean_shift.push_back(overridden ? parse_mean_shift(per_class.child(name.c_str()), p.mean_shift, false)
                                            : p.mean_shift);
  }
  const Fields nms = f.child("nms");
  nms.only({"iou_threshold", "adaptive"});
  p.nms.iou_threshold = nms.number("iou_threshold", 0.1, 0.0, 1.0);
  if (nms.has("adaptive")) {
    if (!nms.raw("adaptive").is_boolean()) nms.fail("adaptive", "must be true or false");
    p.nms.adaptive = nms.raw("adaptive").get<bool>();
  }
  const Fields fusion = f.child("fusion");
  fusion.only({"scale"});
  if (fusion.has("scale")) {
    const json& v = fusion.raw("scale");
    if (v == "correlated")
      p.scale_fusion = ScaleFusion::kCorrelated;
    else if (v == "independent")
      p.scale_fusion = ScaleFusion::kIndependent;
    else
      fusion.fail("scale", "must be \"correlated\" or \"independent\", found " + v.dump());
  }
  const Fields calibration = f.child("calibration");
  calibration.only(classes);
  p.class_calibration.assign(classes.size(), ClassCalibration{});
  for (std::size_t c = 0; c < classes.size(); ++c) {
    if (!calibration.has(classes[c].c_str())) continue;
    p.has_calibration = true;
    const Fields maps = calibration.child(classes[c].c_str());
    maps.only({"range_offset", "along", "across"});
    // Beyond 5 m a fit has matched the wrong objects: no detector worth calibrating is that far off.
    p.class_calibration[c].range_offset = maps.number("range_offset", 0.0, -5.0, 5.0);
    ScaleMap* targets[2] = {&p.class_calibration[c].along, &p.class_calibration[c].across};
    const char* axes[2] = {"along", "across"};
    for (int a = 0; a < 2; ++a) {
      const auto kc = maps.pair(axes[a], {1.0, 0.0});
      // Bounded so that a scale stays finite and positive: k = 0 with c = 0 would state a certainty
      // no detector has, and k or c beyond 1e3 (a kilometre of floor) is a fit gone wrong.
      if (!(kc[0] > 0.0 && kc[0] <= 1e3 && kc[1] >= 0.0 && kc[1] <= 1e3))
        maps.fail(axes[a], "must be [k, c] with 0 < k <= 1000 and 0 <= c <= 1000, found [" + std::to_string(kc[0]) +
                               ", " + std::to_string(kc[1]) + "]");
      *targets[a] = {kc[0], kc[1]};
    }
  }
}

}  // namespace

DetectorConfig parse_detector_config(const std::string& json_text, const std::string& source) {
  const model_io::ModelConfig model = model_io::parse_model_config(json_text, source);
  const json root = json::parse(json_text);
  DetectorConfig config;
  config.classes = model.classes;
  config.components = model.components;
  const Fields top(root, "", source);
  parse_projection(top.child(model_io::kProjectionSection), model, config.projection);
  parse_postprocess(top.child(model_io::kPostprocessSection), config.classes, config.postprocess);
  return config;
}

}  // namespace lasernet::detector
