#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "argument_reader.h"
#include "lasernet/detector/box.h"
#include "lasernet/evaluation/average_precision.h"
#include "lasernet/evaluation/calibration.h"
#include "sequence_json.h"

namespace lasernet::tools {

// Every sweep's truth and detections, frames numbered by the sorted label file names.
struct Sequence {
  std::vector<std::string> names, classes{"vehicle", "bike", "pedestrian"};
  std::vector<evaluation::ScoredBox> gt, dets;
  // The simulator's true boxes as detections of score 1, scored against the labels: what the
  // annotation noise alone costs. Labels from elsewhere may have no true boxes, and then no ceiling.
  std::vector<evaluation::ScoredBox> true_boxes;
  bool every_label_has_a_true_box = true;
  std::vector<std::array<float, 8>> det_scales;
  std::vector<lasernet::detector::Corners> det_corners;

  std::int32_t class_index(const std::string& name) {
    const auto it = std::find(classes.begin(), classes.end(), name);
    if (it != classes.end()) return static_cast<std::int32_t>(it - classes.begin());
    classes.push_back(name);
    return static_cast<std::int32_t>(classes.size() - 1);
  }

  // Whether any detection file says its boxes went through a model's postprocess.calibration
  // (lasernet-detect's "calibrated"); files written before lasernet-detect said so are not.
  bool any_calibrated = false;

  void add_detections(std::int64_t frame, const nlohmann::json& detections) {
    if (detections.contains("calibrated") && detections.at("calibrated").get<bool>()) any_calibrated = true;
    for (const auto& d : detections.at("detections")) {
      std::array<float, 8> scales{};
      lasernet::detector::Corners corners{};
      for (int c = 0; c < 4; ++c)
        for (int k = 0; k < 2; ++k) {
          scales[2 * c + k] = d.at("corner_scales")[c][k].get<float>();
          corners[2 * c + k] = d.at("corners")[c][k].get<float>();
        }
      dets.push_back({frame,
                      class_index(d.at("class").get<std::string>()),
                      d.at("score").get<float>(),
                      {d.at("center")[0].get<float>(), d.at("center")[1].get<float>(), d.at("heading").get<float>(),
                       d.at("length").get<float>(), d.at("width").get<float>()},
                      dets.size()});
      det_scales.push_back(scales);
      det_corners.push_back(corners);
    }
  }
};

inline Sequence load_sequence(const std::string& labels_dir, const std::string& detections_dir,
                              const std::string& truth) {
  Sequence s;
  for (const auto& entry : std::filesystem::directory_iterator(labels_dir + "/labels"))
    if (entry.path().extension() == ".json") s.names.push_back(entry.path().stem().string());
  std::sort(s.names.begin(), s.names.end());
  if (s.names.empty()) throw std::runtime_error(labels_dir + "/labels: no label files");
  for (std::size_t f = 0; f < s.names.size(); ++f) {
    const auto frame = static_cast<std::int64_t>(f);
    const nlohmann::json labels = read_json_file(labels_dir + "/labels/" + s.names[f] + ".json");
    for (const auto& obj : labels.at("objects")) {
      const std::int32_t cls = s.class_index(obj.at("class").get<std::string>());
      s.gt.push_back(
          {frame, cls, 1.0f, box_from_json(obj.at(truth == "label" ? "label_sensor" : "true_sensor")), s.gt.size()});
      if (!obj.contains("true_sensor"))
        s.every_label_has_a_true_box = false;
      else if (truth == "label")
        s.true_boxes.push_back({frame, cls, 1.0f, box_from_json(obj.at("true_sensor")), s.true_boxes.size()});
    }
    const std::string det_path = detections_dir + "/" + s.names[f] + ".json";
    if (std::filesystem::exists(det_path)) s.add_detections(frame, read_json_file(det_path));
  }
  return s;
}

// Which detections count as matches: the BEV IoU per class (KITTI's: 0.7 for vehicles, 0.5 for
// other classes) and the region scored. lasernet-eval and lasernet-calibrate take the same options.
struct Matching {
  std::map<std::string, double> thresholds = {{"vehicle", 0.7}, {"bike", 0.5}, {"pedestrian", 0.5}};
  evaluation::EvaluationRegion region;

  double iou_of(const std::string& cls) const {
    const auto found = thresholds.find(cls);
    return found != thresholds.end() ? found->second : 0.5;
  }

  // Takes --iou CLASS=T, --max-range M and --fov-deg D; false for any other option. Throws
  // std::invalid_argument naming a malformed value.
  bool read(ArgumentReader& arg) {
    if (arg.is("--max-range")) {
      region.max_range = arg.as_double();
    } else if (arg.is("--fov-deg")) {
      region.azimuth_left = -(region.azimuth_right = -arg.as_double() / 2 * M_PI / 180);
    } else if (arg.is("--iou")) {
      const std::string& v = arg.value();
      const auto eq = v.find('=');
      double t = 0;
      if (eq == std::string::npos || std::sscanf(v.c_str() + eq + 1, "%lf", &t) != 1)
        throw std::invalid_argument("--iou is CLASS=T, got '" + v + "'");
      thresholds[v.substr(0, eq)] = t;
    } else {
      return false;
    }
    return true;
  }
};

// The corner residuals of class `cls`'s detections matched to its ground truths at `iou` (the
// average-precision matching), with that class's precision-recall.
inline std::vector<evaluation::CornerResidual> matched_residuals(const Sequence& s, std::int32_t cls, double iou,
                                                                 const evaluation::EvaluationRegion& region,
                                                                 int recall_points,
                                                                 evaluation::PrecisionRecall* pr_out) {
  const evaluation::PrecisionRecall pr = evaluation::average_precision(s.dets, s.gt, cls, iou, region, recall_points);
  std::vector<evaluation::CornerResidual> residuals;
  for (const auto& [g, d] : pr.matches)
    evaluation::corner_residuals(s.gt[g].box, s.det_corners[d], s.det_scales[d].data(), s.dets[d].frame, residuals);
  if (pr_out != nullptr) *pr_out = pr;
  return residuals;
}

}  // namespace lasernet::tools
