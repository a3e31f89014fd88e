// lasernet-view: a sweep (or a folder or simulator sequence of them) with its detections, their
// corner distributions, and true boxes and labels where given, as one HTML page that works offline.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/detector.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/model_io/file_bytes.h"
#include "viewer_page.h"

namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: lasernet-view --input SWEEP|SWEEP_DIR|SEQUENCE_DIR --output PAGE.html\n"
    "                     [--model M.lnw [--threads N] [--precision fp32|bf16|int8] [--uncalibrated]]\n"
    "                     [--detections FILE.json|DIR] [--labels FILE.json|DIR] [--max-sweeps N]\n"
    "                     [--orbit] [--sensor-height H] [--title TEXT]\n"
    "  --input  one sweep (KITTI .bin or PCD), a folder of them (sorted by name: n / p step through\n"
    "         them), or a lasernet-sim sequence (its sweeps/, with labels/ as --labels)\n"
    "  --model  run the detector on each sweep; its projection draws the range-image strip\n"
    "  --detections  lasernet-detect's JSON for one sweep, or a folder of NAME.json (instead of --model)\n"
    "  --labels  simulator labels (docs/sequence-format.md): true boxes (white) and labels (grey)\n"
    "  --max-sweeps  at most this many sweeps in the page, from the first (default 50)\n"
    "  --orbit  open in the orbit camera instead of top-down; --sensor-height where the ground is\n"
    "         (default 1.73 m below the sensor)\n"
    "The page is self-contained (three.js inside, no network); docs/viewer-format.md has its data.\n";

struct Options {
  std::string input, output, model, detections, labels, title;
  int threads = 1, max_sweeps = 50;
  lasernet::engine::Precision precision = lasernet::engine::Precision::kFp32;
  bool calibrated = true, orbit = false;
  double sensor_height = 1.73;
};

bool parse_options(int argc, char** argv, Options& o) {
  for (lasernet::tools::ArgumentReader arg(argc, argv, {"--uncalibrated", "--orbit"}); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--input")) {
      o.input = arg.value();
    } else if (arg.is("--output")) {
      o.output = arg.value();
    } else if (arg.is("--model")) {
      o.model = arg.value();
    } else if (arg.is("--detections")) {
      o.detections = arg.value();
    } else if (arg.is("--labels")) {
      o.labels = arg.value();
    } else if (arg.is("--title")) {
      o.title = arg.value();
    } else if (arg.is("--threads")) {
      o.threads = arg.as_positive_int();
    } else if (arg.is("--max-sweeps")) {
      o.max_sweeps = arg.as_positive_int();
    } else if (arg.is("--precision")) {
      o.precision = lasernet::engine::parse_precision(arg.value());
    } else if (arg.is("--sensor-height")) {
      o.sensor_height = arg.as_double();
      if (!(o.sensor_height > -10.0 && o.sensor_height < 10.0))
        throw std::invalid_argument("--sensor-height must be within 10 m, found " + arg.value());
    } else if (arg.is("--uncalibrated")) {
      o.calibrated = false;
    } else if (arg.is("--orbit")) {
      o.orbit = true;
    } else {
      arg.reject();
    }
  }
  if (o.input.empty() || o.output.empty()) throw std::invalid_argument("--input and --output are required");
  if (!o.model.empty() && !o.detections.empty())
    throw std::invalid_argument("--model and --detections are two sources of detections: give one");
  if (!o.calibrated && o.model.empty()) throw std::invalid_argument("--uncalibrated needs --model");
  return true;
}

// The sweeps to show, sorted by name; a sequence folder's labels become the default --labels.
std::vector<fs::path> sweeps_of(Options& o) {
  std::error_code ec;
  if (!fs::is_directory(o.input, ec)) {
    if (!fs::exists(o.input, ec)) throw std::runtime_error(o.input + ": no such sweep or folder");
    return {fs::path(o.input)};
  }
  fs::path folder(o.input);
  if (fs::is_directory(folder / "sweeps", ec)) {
    if (o.labels.empty() && fs::is_directory(folder / "labels", ec)) o.labels = (folder / "labels").string();
    folder /= "sweeps";
  }
  std::vector<fs::path> sweeps;
  for (const auto& entry : fs::directory_iterator(folder)) {
    const std::string extension = entry.path().extension().string();
    if ((extension == ".bin" || extension == ".pcd") && entry.is_regular_file()) sweeps.push_back(entry.path());
  }
  std::sort(sweeps.begin(), sweeps.end());
  if (sweeps.empty()) throw std::runtime_error(folder.string() + ": no .bin or .pcd sweeps in this folder");
  if (sweeps.size() > static_cast<std::size_t>(o.max_sweeps)) sweeps.resize(static_cast<std::size_t>(o.max_sweeps));
  return sweeps;
}

// A file given for one sweep, or FOLDER/NAME.json for each.
std::string per_sweep(const std::string& given, const fs::path& sweep) {
  std::error_code ec;
  if (fs::is_directory(given, ec)) return (fs::path(given) / (sweep.stem().string() + ".json")).string();
  return given;
}

void run(Options& o) {
  const std::vector<fs::path> sweeps = sweeps_of(o);
  std::error_code ec;
  for (const std::string* given : {&o.detections, &o.labels})
    if (!given->empty() && sweeps.size() > 1 && !fs::is_directory(*given, ec))
      throw std::invalid_argument(*given + ": a folder --input needs a folder here, with NAME.json for each sweep");
  std::unique_ptr<lasernet::detector::Detector> detector;
  lasernet::detector::PointCloudOptions read_options;
  lasernet::detector::ProjectionConfig projection = lasernet::tools::default_strip_projection();
  if (!o.model.empty()) {
    lasernet::detector::DetectorOptions detector_options;
    detector_options.threads = o.threads;
    detector_options.precision = o.precision;
    detector_options.calibrated = o.calibrated;
    const lasernet::detector::Status status = lasernet::detector::Detector::open(o.model, detector_options, detector);
    if (!status.ok) throw std::runtime_error(status.message);
    projection = detector->config().projection;
    read_options.float_intensity_scale = projection.intensity_scale;
  }
  std::vector<lasernet::tools::ViewerSweep> pages;
  for (const fs::path& path : sweeps) {
    lasernet::tools::ViewerSweep sweep;
    sweep.name = path.stem().string();
    sweep.points = lasernet::detector::read_point_cloud(path.string(), read_options).points;
    lasernet::tools::project_strip(sweep, projection);
    if (detector) {
      const lasernet::detector::Status status = detector->detect(sweep.points.data(), sweep.points.size());
      if (!status.ok) throw std::runtime_error(path.string() + ": " + status.message);
      sweep.detections = lasernet::tools::boxes_from_detector(*detector);
      sweep.calibrated = o.calibrated && detector->config().postprocess.has_calibration ? 1 : 0;
    } else if (!o.detections.empty()) {
      const std::string file = per_sweep(o.detections, path);
      sweep.detections =
          lasernet::tools::boxes_from_detection_json(lasernet::model_io::read_text_file(file), file, sweep.calibrated);
    }
    if (!o.labels.empty()) lasernet::tools::read_sequence_labels(per_sweep(o.labels, path), sweep);
    pages.push_back(std::move(sweep));
  }
  lasernet::tools::ViewerPageOptions page_options;
  page_options.title = o.title.empty() ? "lasernet-view: " + o.input : o.title;
  page_options.sensor_height = o.sensor_height;
  page_options.start_mode = o.orbit ? "orbit" : "top";
  lasernet::tools::write_text_file(o.output, lasernet::tools::viewer_page_html(pages, page_options));
  std::size_t boxes = 0;
  for (const auto& p : pages) boxes += p.detections.size();
  std::printf("wrote %s: %zu sweep(s), %zu detection(s)\n", o.output.c_str(), pages.size(), boxes);
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-view: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-view: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-view");
}
