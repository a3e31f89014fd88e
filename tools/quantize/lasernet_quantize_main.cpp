// lasernet-quantize: int8 post-training calibration. Runs the fp32 network over calibration
// sweeps projected as the model's configuration projects them, chooses a scale per quantized
// activation (engine/calibration.h) and writes the model again with those scales recorded
// (weight format version 2), ready for --precision int8.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/detector/range_image.h"
#include "lasernet/engine/calibration.h"
#include "lasernet/engine/network.h"
#include "lasernet/model_io/weight_file.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-quantize --model M.lnw --calibration SWEEPS --output M-int8.lnw\n"
    "                         [--method percentile|mse|max] [--percentile P] [--granularity channel|tensor]\n"
    "                         [--max-sweeps N] [--threads N]\n"
    "  SWEEPS: a folder of sweeps (.bin KITTI or .pcd, read in name order) or one sweep file, projected\n"
    "          with M's projection configuration at its input size\n"
    "  --method      how each activation's clipping threshold is chosen (default mse):\n"
    "                percentile: that percentile of its magnitudes; mse: least squared quantization\n"
    "                error; max: the largest magnitude\n"
    "  --percentile  for --method percentile, in (0, 100] (default 99.99)\n"
    "  --granularity one scale per channel of each activation (default) or one per tensor\n"
    "  --max-sweeps  use at most the first N sweeps (default all)\n"
    "  --threads     OpenMP threads for the fp32 runs (default 1)\n"
    "  The output holds M's configuration and weights unchanged, plus one scale per quantized\n"
    "  activation; lasernet-detect, lasernet-infer and the library then accept --precision int8.\n";

std::vector<std::string> sweep_files(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code error;
  if (!fs::is_directory(path, error)) {
    if (!fs::is_regular_file(path, error)) throw std::invalid_argument(path + ": no such sweep file or folder");
    return {path};
  }
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::directory_iterator(path)) {
    const std::string ext = e.path().extension().string();
    if (e.is_regular_file() && (ext == ".bin" || ext == ".pcd")) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw std::invalid_argument(path + ": holds no .bin or .pcd sweep");
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_path, calibration_path, output_path;
  int threads = 1, max_sweeps = 0;
  lasernet::engine::CalibrationOptions options;
  try {
    for (lasernet::tools::ArgumentReader arg(argc, argv, {}); arg.next();) {
      if (arg.help()) {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (arg.is("--model"))
        model_path = arg.value();
      else if (arg.is("--calibration"))
        calibration_path = arg.value();
      else if (arg.is("--output"))
        output_path = arg.value();
      else if (arg.is("--method"))
        options.method = lasernet::engine::parse_scale_method(arg.value());
      else if (arg.is("--percentile"))
        options.percentile = arg.as_positive_double();
      else if (arg.is("--granularity"))
        options.granularity = lasernet::engine::parse_scale_granularity(arg.value());
      else if (arg.is("--max-sweeps"))
        max_sweeps = arg.as_positive_int();
      else if (arg.is("--threads"))
        threads = arg.as_positive_int();
      else
        arg.reject();
    }
    if (model_path.empty() || calibration_path.empty() || output_path.empty())
      throw std::invalid_argument("--model, --calibration and --output are required");
    if (!(options.percentile > 0.0 && options.percentile <= 100.0))
      throw std::invalid_argument("--percentile must be in (0, 100], got " + std::to_string(options.percentile));

    const lasernet::model_io::WeightFile weights = lasernet::model_io::WeightFile::open(model_path);
    if (!weights.activation_scales().empty())
      std::fprintf(stderr, "lasernet-quantize: %s already has %zu activation scales; they are replaced\n",
                   model_path.c_str(), weights.activation_scales().size());
    const lasernet::detector::DetectorConfig config =
        lasernet::detector::parse_detector_config(weights.config().json, model_path + " (embedded config)");
    lasernet::engine::Network network = lasernet::engine::Network::from_weights(weights);
    network.prepare(network.config().input_height, network.config().input_width, threads);
    lasernet::engine::Calibration calibration(network);
    lasernet::detector::RangeImage image(config.projection);
    lasernet::detector::PointCloudOptions read_options;
    read_options.float_intensity_scale = config.projection.intensity_scale;

    std::vector<std::string> files = sweep_files(calibration_path);
    if (max_sweeps > 0 && files.size() > static_cast<std::size_t>(max_sweeps))
      files.resize(static_cast<std::size_t>(max_sweeps));
    for (const std::string& file : files) {
      const lasernet::detector::PointCloud cloud = lasernet::detector::read_point_cloud(file, read_options);
      const lasernet::detector::ProjectionStats stats = image.project(cloud.points.data(), cloud.points.size());
      if (stats.projected == 0) throw std::invalid_argument(file + ": no point of the sweep lands in the range image");
      calibration.observe(image.image(), threads);
    }
    const std::vector<lasernet::model_io::ActivationScale> scales = calibration.scales(options);

    lasernet::model_io::write_weight_file(output_path, weights.config().json,
                                          lasernet::model_io::tensors_to_write(weights), scales);
    std::printf("%s: scales of %zu activations, one per %s (method %s", output_path.c_str(), scales.size(),
                lasernet::engine::scale_granularity_name(options.granularity),
                lasernet::engine::scale_method_name(options.method));
    if (options.method == lasernet::engine::ScaleMethod::kPercentile) std::printf(" %g", options.percentile);
    std::printf(") from %lld sweeps of %s\n", static_cast<long long>(calibration.samples()), calibration_path.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-quantize: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-quantize");
}
