// lasernet-detect: one sweep (or a folder of them) in, objects with Laplace-distributed corners out
// (JSON or KITTI labels).
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "kitti_labels.h"
#include "lasernet/detector/detector.h"
#include "lasernet/detector/point_cloud_io.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-detect --model M.lnw --input SWEEP.bin|SWEEP.pcd [--output FILE] [--format json|kitti]\n"
    "                       [--threads N] [--precision fp32|bf16|int8] [--profile] [--sensor-height H]\n"
    "                       [--calib CALIB.txt] [--intensity-scale S] [--uncalibrated] [--proposals FILE]\n"
    "       lasernet-detect --model M.lnw --input SWEEP_DIR --output OUT_DIR [--calib CALIB.txt|CALIB_DIR] ...\n"
    "  --input  one sweep (KITTI .bin or PCD), its detections to standard output or --output FILE; or\n"
    "         a folder, every .bin and .pcd in it run through one loaded detector, the detections of\n"
    "         NAME.bin in OUT_DIR/NAME.json (kitti: NAME.txt, KITTI's label_2 layout). A sweep that\n"
    "         cannot be read or run is named on stderr and skipped; the exit status is then 1\n"
    "  json   one object per detection: class, score, centre, heading, length, width, the four corners\n"
    "         (means), each corner's Laplace scales along and across the heading, the 5 x 5 covariance\n"
    "         of (x, y, heading, length, width) and the 6 x 6 pose covariance in ROS's\n"
    "         PoseWithCovariance layout (docs/uncertainty.md), plus the sweep's point counts\n"
    "  --proposals  every pixel's proposal before fusion (class, score, pixel, corners, the network's\n"
    "         scale, the index of the detection it ended in or -1) as JSON to FILE, or in folder mode\n"
    "         to FILE/NAME.json: for diagnosing the post-processing\n"
    "  --uncalibrated  the fused boxes and scales without the model's postprocess.calibration (what\n"
    "         lasernet-calibrate fits it on)\n"
    "  kitti  one KITTI label line per detection, its bottom H m below the LiDAR (--sensor-height,\n"
    "         default 1.73, KITTI's) and of a nominal height per class (LaserNet estimates none).\n"
    "         With --calib (a KITTI object-benchmark calib file: P2, R0_rect, Tr_velo_to_cam) the box\n"
    "         is placed in rectified camera 2 coordinates and its 2-D box is the projection of its\n"
    "         corners; without it, KITTI's nominal LiDAR-to-camera axis permutation and 2-D boxes of -1\n"
    "  --precision  what the network computes in (default fp32); bf16 needs avx512_bf16 (AArch64:\n"
    "             bf16), int8 avx512_vnni (AArch64: dotprod) and a model calibrated by\n"
    "             lasernet-quantize\n"
    "  --calib  in folder mode a file for every sweep or a folder with NAME.txt for each (KITTI's calib)\n"
    "  --profile  print the milliseconds of each stage to stderr\n"
    "  --intensity-scale  divide float intensities in the sweep file by S, e.g. 255 for a driver that\n"
    "         writes 0-255 floats (default: the model's projection.intensity_scale, normally 1; 8- and\n"
    "         16-bit integer PCD intensities are always divided by their type's maximum)\n";

int usage_error(const std::string& message) {
  std::fprintf(stderr, "lasernet-detect: %s\n%s", message.c_str(), kUsage);
  return 2;
}

std::string json_text(const lasernet::detector::Detector& detector, std::size_t without_intensity, bool calibrated) {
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
    j["covariance"] = nlohmann::json::array();
    for (int r = 0; r < lasernet::detector::kBoxParameters; ++r) {
      nlohmann::json row = nlohmann::json::array();
      for (int c = 0; c < lasernet::detector::kBoxParameters; ++c)
        row.push_back(d.covariance[static_cast<std::size_t>(r * lasernet::detector::kBoxParameters + c)]);
      j["covariance"].push_back(row);
    }
    j["pose_covariance"] = lasernet::detector::pose_covariance(d, lasernet::detector::kUnknownPoseVariance);
    out["detections"].push_back(j);
  }
  out["calibrated"] = calibrated;
  const auto& s = detector.stats();
  out["points"] = {{"total", s.points},
                   {"projected", s.projected},
                   {"cells_filled", s.cells_filled},
                   {"dropped_not_finite", s.dropped_not_finite},
                   {"dropped_range", s.dropped_range},
                   {"dropped_outside_view", s.dropped_outside_view},
                   {"without_intensity", without_intensity}};
  return out.dump(2) + "\n";
}

// Every pixel's proposal of the last sweep, before fusion: what a diagnosis of the post-processing
// reads (lasernet-detect --proposals).
std::string proposals_text(const lasernet::detector::Detector& detector) {
  nlohmann::json out;
  out["proposals"] = nlohmann::json::array();
  const auto view = detector.proposals();
  const std::int64_t columns = detector.config().projection.columns;
  for (std::size_t i = 0; i < view.count; ++i) {
    const lasernet::detector::Proposal& p = view.proposals[i];
    nlohmann::json j;
    j["class"] = detector.class_name(p.cls);
    j["score"] = p.score;
    j["pixel"] = {p.cell / columns, p.cell % columns};
    j["corners"] = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) j["corners"].push_back({p.corners[2 * c], p.corners[2 * c + 1]});
    j["scale"] = p.decoded.sigma;
    j["detection"] = view.detection[i];
    out["proposals"].push_back(j);
  }
  return out.dump(1) + "\n";
}

std::string kitti_text(const lasernet::detector::Detector& detector, double sensor_height,
                       const lasernet::tools::KittiCalibration* calibration) {
  std::string text;
  for (const auto& d : detector.detections())
    text += lasernet::tools::kitti_label_line(detector.class_name(d.cls), d.score, d.box, sensor_height, calibration) +
            "\n";
  return text;
}

struct Options {
  std::string model, input, output, format = "json", calibration_path, proposals;
  bool input_is_folder = false;
  int threads = 1;
  lasernet::engine::Precision precision = lasernet::engine::Precision::kFp32;
  bool profile = false;
  bool calibrated = true;
  double sensor_height = 1.73;
  double intensity_scale = 0.0;  // 0: the model's
};

// False when --help was asked for (and printed). Throws std::invalid_argument naming the problem.
bool parse_options(int argc, char** argv, Options& o) {
  for (lasernet::tools::ArgumentReader arg(argc, argv, {"--profile", "--uncalibrated"}); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--model")) {
      o.model = arg.value();
    } else if (arg.is("--input")) {
      o.input = arg.value();
    } else if (arg.is("--output")) {
      o.output = arg.value();
    } else if (arg.is("--format")) {
      o.format = arg.value();
      if (o.format != "json" && o.format != "kitti")
        throw std::invalid_argument("--format is json or kitti, not " + o.format);
    } else if (arg.is("--threads")) {
      o.threads = arg.as_positive_int();
    } else if (arg.is("--precision")) {
      o.precision = lasernet::engine::parse_precision(arg.value());
    } else if (arg.is("--sensor-height")) {
      o.sensor_height = arg.as_double();
    } else if (arg.is("--intensity-scale")) {
      o.intensity_scale = arg.as_double();
      if (!(o.intensity_scale >= 1e-6 && o.intensity_scale <= 1e6))
        throw std::invalid_argument("--intensity-scale must be in [1e-6, 1e6], found " + arg.value());
    } else if (arg.is("--calib")) {
      o.calibration_path = arg.value();
    } else if (arg.is("--profile")) {
      o.profile = true;
    } else if (arg.is("--proposals")) {
      o.proposals = arg.value();
    } else if (arg.is("--uncalibrated")) {
      o.calibrated = false;
    } else {
      arg.reject();
    }
  }
  if (o.model.empty() || o.input.empty()) throw std::invalid_argument("--model and --input are required");
  if (!o.calibration_path.empty() && o.format != "kitti") throw std::invalid_argument("--calib needs --format kitti");
  std::error_code ec;
  o.input_is_folder = std::filesystem::is_directory(o.input, ec);
  if (o.input_is_folder) {
    if (o.output.empty())
      throw std::invalid_argument("--input " + o.input +
                                  " is a folder: name the folder for the detections with --output");
  } else if (!o.calibration_path.empty() && std::filesystem::is_directory(o.calibration_path, ec)) {
    throw std::invalid_argument("--calib " + o.calibration_path + " is a folder, which only a folder --input takes");
  }
  return true;
}

// The sweeps of a folder --input, sorted by name so runs list them alike.
std::vector<std::filesystem::path> sweeps_in(const std::string& folder) {
  std::vector<std::filesystem::path> sweeps;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    const std::string extension = entry.path().extension().string();
    if ((extension == ".bin" || extension == ".pcd") && entry.is_regular_file()) sweeps.push_back(entry.path());
  }
  std::sort(sweeps.begin(), sweeps.end());
  if (sweeps.empty()) throw std::runtime_error(folder + ": no .bin or .pcd sweeps in this folder");
  return sweeps;
}

class SweepRunner {
 public:
  explicit SweepRunner(const Options& o) : options_(o) {
    lasernet::detector::DetectorOptions detector_options;
    detector_options.threads = o.threads;
    detector_options.precision = o.precision;
    detector_options.calibrated = o.calibrated;
    const lasernet::detector::Status status = lasernet::detector::Detector::open(o.model, detector_options, detector_);
    if (!status.ok) throw std::runtime_error(status.message);
    read_options_.float_intensity_scale =
        o.intensity_scale > 0.0 ? o.intensity_scale : detector_->config().projection.intensity_scale;
  }

  // The detections of one sweep as the chosen format's text (KITTI boxes placed by `calibration`
  // where given); throws naming the problem.
  std::string detect(const std::string& sweep, const lasernet::tools::KittiCalibration* calibration) {
    const lasernet::detector::PointCloud cloud = lasernet::detector::read_point_cloud(sweep, read_options_);
    const lasernet::detector::Status status = detector_->detect(cloud.points.data(), cloud.points.size());
    if (!status.ok) throw std::runtime_error(sweep + ": " + status.message);
    if (options_.profile) {
      const auto& t = detector_->times();
      std::fprintf(stderr,
                   "%s%sprojection %.2f ms, network %.2f ms, decoding %.2f ms, clustering %.2f ms, nms %.2f ms, "
                   "total %.2f ms (%d thread(s))\n",
                   // A folder's profile lines say which sweep they time.
                   options_.input_is_folder ? sweep.c_str() : "", options_.input_is_folder ? ": " : "", t.projection,
                   t.network, t.decoding, t.clustering, t.nms, t.total(), options_.threads);
    }
    if (options_.format == "json")
      return json_text(*detector_, cloud.without_intensity,
                       options_.calibrated && detector_->config().postprocess.has_calibration);
    return kitti_text(*detector_, options_.sensor_height, calibration);
  }

  std::string proposals() const { return proposals_text(*detector_); }

 private:
  const Options& options_;
  std::unique_ptr<lasernet::detector::Detector> detector_;
  lasernet::detector::PointCloudOptions read_options_;
};

// One sweep: its detections to standard output or --output. Throws the message to show.
void detect_one(const Options& o) {
  lasernet::tools::KittiCalibration calibration;
  if (!o.calibration_path.empty()) calibration = lasernet::tools::read_kitti_calibration(o.calibration_path);
  SweepRunner runner(o);
  const std::string text = runner.detect(o.input, o.calibration_path.empty() ? nullptr : &calibration);
  if (o.output.empty())
    std::fputs(text.c_str(), stdout);
  else
    lasernet::tools::write_text_file(o.output, text);
  if (!o.proposals.empty()) lasernet::tools::write_text_file(o.proposals, runner.proposals());
}

// Every sweep of a folder through one detector (loaded and planned once, which is most of a single
// sweep's time); a sweep that fails is reported and skipped. Returns how many failed.
int detect_folder(const Options& o) {
  const std::vector<std::filesystem::path> sweeps = sweeps_in(o.input);
  std::filesystem::create_directories(o.output);
  if (!o.proposals.empty()) std::filesystem::create_directories(o.proposals);
  const bool calibration_per_sweep = !o.calibration_path.empty() && std::filesystem::is_directory(o.calibration_path);
  // One calibration file for every sweep is read once.
  lasernet::tools::KittiCalibration shared_calibration;
  if (!o.calibration_path.empty() && !calibration_per_sweep)
    shared_calibration = lasernet::tools::read_kitti_calibration(o.calibration_path);
  SweepRunner runner(o);
  const char* extension = o.format == "json" ? ".json" : ".txt";
  int failed = 0;
  for (const auto& sweep : sweeps) {
    const std::string stem = sweep.stem().string();
    try {
      lasernet::tools::KittiCalibration own_calibration;
      const lasernet::tools::KittiCalibration* calibration = o.calibration_path.empty() ? nullptr : &shared_calibration;
      if (calibration_per_sweep) {
        const std::filesystem::path own_path = std::filesystem::path(o.calibration_path) / (stem + ".txt");
        own_calibration = lasernet::tools::read_kitti_calibration(own_path.string());
        calibration = &own_calibration;
      }
      const std::string text = runner.detect(sweep.string(), calibration);
      lasernet::tools::write_text_file((std::filesystem::path(o.output) / (stem + extension)).string(), text);
      if (!o.proposals.empty())
        lasernet::tools::write_text_file((std::filesystem::path(o.proposals) / (stem + ".json")).string(),
                                         runner.proposals());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "lasernet-detect: error: %s\n", e.what());
      ++failed;
    }
  }
  if (failed > 0)
    std::fprintf(stderr, "lasernet-detect: %d of %zu sweeps in %s failed; the others' detections are in %s\n", failed,
                 sweeps.size(), o.input.c_str(), o.output.c_str());
  return failed;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    return usage_error(e.what());
  }
  try {
    if (options.input_is_folder) return detect_folder(options) > 0 ? 1 : 0;
    detect_one(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-detect: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-detect");
}
