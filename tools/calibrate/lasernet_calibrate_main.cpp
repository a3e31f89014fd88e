// lasernet-calibrate: fits each class's range offset and corner-scale maps (postprocess.calibration)
// on calibration sweeps and writes the model's configuration with them, for lasernet-convert
// --model M.lnw --config C.json to put into the model.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/postprocess.h"
#include "lasernet/evaluation/calibration.h"
#include "lasernet/model_io/config_keys.h"
#include "lasernet/model_io/weight_file.h"
#include "scored_sequence.h"

namespace {

namespace ev = lasernet::evaluation;

constexpr const char* kUsage =
    "usage: lasernet-calibrate --model M.lnw --labels SEQUENCE_DIR --detections DIR --output CONFIG.json\n"
    "                          [--truth label|true] [--objective gap|nll] [--iou CLASS=T]... [--max-range M]\n"
    "                          [--fov-deg D]\n"
    "  DIR holds lasernet-detect --uncalibrated JSON of M on the sweeps of SEQUENCE_DIR (calibration\n"
    "  sweeps, not the ones the model is evaluated on). For each class, over its detections matched as\n"
    "  lasernet-eval matches them (IoU 0.7 vehicle, 0.5 others): the range offset, the median distance\n"
    "  along the ray from the sensor by which the boxes stand short of the truth; then, with the boxes so\n"
    "  moved, for the corner coordinates along and across the heading apart, the map\n"
    "  b' = sqrt((k b)^2 + c^2) of the scales that minimises the calibration gap (--objective nll: the\n"
    "  mean negative log-likelihood, sharper scales at some cost in calibration). CONFIG.json is M's\n"
    "  configuration with postprocess.calibration set to the fit; then\n"
    "  lasernet-convert --model M.lnw --config CONFIG.json --output M2.lnw.\n"
    "  --truth: fit against the annotated labels (default, what a data set has) or the simulator's\n"
    "  true boxes. A class without matches keeps the model's calibration.\n";

struct Options {
  std::string model, labels_dir, detections_dir, output, truth = "label";
  ev::FitObjective objective = ev::FitObjective::kGap;
  lasernet::tools::Matching matching;
};

bool parse_options(int argc, char** argv, Options& o) {
  for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--model")) {
      o.model = arg.value();
    } else if (arg.is("--labels")) {
      o.labels_dir = arg.value();
    } else if (arg.is("--detections")) {
      o.detections_dir = arg.value();
    } else if (arg.is("--output")) {
      o.output = arg.value();
    } else if (arg.is("--truth")) {
      o.truth = arg.value();
    } else if (arg.is("--objective")) {
      const std::string& v = arg.value();
      if (v != "gap" && v != "nll") throw std::invalid_argument("--objective is gap or nll, not " + v);
      o.objective = v == "gap" ? ev::FitObjective::kGap : ev::FitObjective::kNll;
    } else if (!o.matching.read(arg)) {
      arg.reject();
    }
  }
  if (o.model.empty() || o.labels_dir.empty() || o.detections_dir.empty() || o.output.empty())
    throw std::invalid_argument("--model, --labels, --detections and --output are required");
  if (o.truth != "label" && o.truth != "true") throw std::invalid_argument("--truth is label or true");
  return true;
}

// The median over the matched pairs `pr` of truth - detection along the ray from the sensor to the
// truth's centre: how far short of its objects the class's boxes stand.
double fit_range_offset(const lasernet::tools::Sequence& s, const ev::PrecisionRecall& pr) {
  std::vector<double> shortfall;
  for (const auto& [g, d] : pr.matches) {
    const lasernet::detector::Box& t = s.gt[g].box;
    const double range = std::hypot(static_cast<double>(t.center_x), static_cast<double>(t.center_y));
    if (range <= 0) continue;
    shortfall.push_back(
        ((t.center_x - s.dets[d].box.center_x) * t.center_x + (t.center_y - s.dets[d].box.center_y) * t.center_y) /
        range);
  }
  if (shortfall.empty()) return 0.0;
  const auto middle = shortfall.begin() + static_cast<std::ptrdiff_t>(shortfall.size() / 2);
  std::nth_element(shortfall.begin(), middle, shortfall.end());
  return *middle;
}

// The class's detections moved as the detector moves them (detector::calibrate_detection).
void apply_range_offset(lasernet::tools::Sequence& s, std::int32_t cls, double offset) {
  lasernet::detector::ClassCalibration shift;
  shift.range_offset = offset;
  for (std::size_t i = 0; i < s.dets.size(); ++i) {
    if (s.dets[i].cls != cls) continue;
    lasernet::detector::Detection d;
    d.corners = s.det_corners[i];
    d.box = s.dets[i].box;
    d.corner_scales = s.det_scales[i];
    lasernet::detector::calibrate_detection(shift, d);
    s.det_corners[i] = d.corners;
    s.dets[i].box = d.box;
  }
}

nlohmann::json fitted_config(const Options& o, lasernet::tools::Sequence& s, const std::string& model_json) {
  nlohmann::json config = nlohmann::json::parse(model_json);
  nlohmann::json& postprocess = config[lasernet::model_io::kPostprocessSection];
  nlohmann::json calibration =
      postprocess.contains("calibration") ? postprocess["calibration"] : nlohmann::json::object();
  const std::vector<std::string> head_classes = config.at("head").at("classes").get<std::vector<std::string>>();
  std::printf(
      "| class | range offset (m) | coordinates | matched corners | k | c (m) | gap before | gap after | "
      "50%% holds | 90%% holds |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (const std::string& name : head_classes) {
    const auto at = std::find(s.classes.begin(), s.classes.end(), name);
    if (at == s.classes.end()) continue;
    const auto cls = static_cast<std::int32_t>(at - s.classes.begin());
    const double iou = o.matching.iou_of(name);
    ev::PrecisionRecall matched;
    const std::vector<ev::CornerResidual> before =
        lasernet::tools::matched_residuals(s, cls, iou, o.matching.region, 40, &matched);
    if (before.empty()) {
      std::printf("| %s | kept | - | 0 | kept | kept | | | | |\n", name.c_str());
      continue;
    }
    const double offset = fit_range_offset(s, matched);
    apply_range_offset(s, cls, offset);
    const std::vector<ev::CornerResidual> residuals =
        lasernet::tools::matched_residuals(s, cls, iou, o.matching.region, 40, nullptr);
    nlohmann::json maps = {{"range_offset", offset}};
    for (const auto& [axis_name, axis] :
         {std::pair{"along", ev::CornerAxis::kAlong}, std::pair{"across", ev::CornerAxis::kAcross}}) {
      const std::vector<ev::CornerResidual> chosen = ev::of_axis(residuals, axis);
      const ev::ScaleMapFit fit = ev::fit_scale_map(chosen, o.objective);
      const ev::CalibrationFigures unshifted = ev::calibration_figures(ev::of_axis(before, axis));
      const ev::CalibrationFigures after = ev::calibration_figures(ev::mapped(chosen, fit.map));
      std::printf("| %s | %.4f | %s | %zu | %.4f | %.4f | %.3f | %.3f | %.3f | %.3f |\n", name.c_str(), offset,
                  axis_name, chosen.size(), fit.map.k, fit.map.c, unshifted.gap, after.gap, after.coverage_50,
                  after.coverage_90);
      maps[axis_name] = {fit.map.k, fit.map.c};
    }
    calibration[name] = maps;
  }
  postprocess["calibration"] = calibration;
  return config;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-calibrate: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    const lasernet::model_io::WeightFile model = lasernet::model_io::WeightFile::open(options.model);
    lasernet::tools::Sequence sequence =
        lasernet::tools::load_sequence(options.labels_dir, options.detections_dir, options.truth);
    if (sequence.any_calibrated)
      throw std::runtime_error(options.detections_dir +
                               ": detections that went through a model's calibration; fit on lasernet-detect "
                               "--uncalibrated output, or the fit would be of a calibration on top of another");
    const nlohmann::json config = fitted_config(options, sequence, model.config().json);
    lasernet::tools::write_text_file(options.output, config.dump(2) + "\n");
    std::printf("wrote %s: lasernet-convert --model %s --config %s --output MODEL.lnw puts it into a model\n",
                options.output.c_str(), options.model.c_str(), options.output.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-calibrate: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-calibrate");
}
