// lasernet-project: the detector's own range-image projection as a command, so a trainer sees
// exactly the inputs the engine will see.
//   lasernet-project --config MODEL.json|MODEL.lnw --sweeps DIR --out DIR
// For every DIR/NNNNNN.bin writes OUT/NNNNNN.image.npy ([5, H, W] float32: the five normalised
// channels) and OUT/NNNNNN.points.npy ([4, H, W]: x, y, z and intensity of each cell's point, 0
// where empty; the occupancy channel tells which).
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
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/npy.h"
#include "lasernet/model_io/weight_file.h"

int main(int argc, char** argv) {
  constexpr const char* kUsage = "usage: lasernet-project --config MODEL.json|MODEL.lnw --sweeps DIR --out DIR\n";
  std::string config_path, sweeps, out;
  try {
    for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
      if (arg.help()) {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (arg.is("--config"))
        config_path = arg.value();
      else if (arg.is("--sweeps"))
        sweeps = arg.value();
      else if (arg.is("--out"))
        out = arg.value();
      else
        arg.reject();
    }
    if (config_path.empty() || sweeps.empty() || out.empty())
      throw std::invalid_argument("--config, --sweeps and --out are required");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-project: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    std::string json;
    if (config_path.size() > 4 && config_path.compare(config_path.size() - 4, 4, ".lnw") == 0) {
      json = lasernet::model_io::WeightFile::open(config_path).config().json;
    } else {
      json = lasernet::model_io::read_text_file(config_path);
    }
    const auto config = lasernet::detector::parse_detector_config(json, config_path);
    lasernet::detector::RangeImage image(config.projection);
    std::filesystem::create_directories(out);
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(sweeps))
      if (entry.path().extension() == ".bin") names.push_back(entry.path().stem().string());
    std::sort(names.begin(), names.end());
    const std::int64_t rows = config.projection.rows, columns = config.projection.columns, cells = rows * columns;
    std::vector<float> cell_points(static_cast<std::size_t>(4 * cells));
    for (const std::string& name : names) {
      const auto points = lasernet::detector::read_kitti_bin(sweeps + "/" + name + ".bin");
      image.project(points.data(), points.size());
      std::fill(cell_points.begin(), cell_points.end(), 0.0f);
      for (std::int64_t c = 0; c < cells; ++c) {
        const std::int32_t index = image.cell_points()[c];
        if (index < 0) continue;
        const auto& p = points[static_cast<std::size_t>(index)];
        cell_points[static_cast<std::size_t>(c)] = p.x;
        cell_points[static_cast<std::size_t>(cells + c)] = p.y;
        cell_points[static_cast<std::size_t>(2 * cells + c)] = p.z;
        cell_points[static_cast<std::size_t>(3 * cells + c)] = p.intensity;
      }
      lasernet::model_io::write_npy(out + "/" + name + ".image.npy", {5, rows, columns}, image.image());
      lasernet::model_io::write_npy(out + "/" + name + ".points.npy", {4, rows, columns}, cell_points.data());
    }
    std::printf("projected %zu sweeps to %lld x %lld images in %s\n", names.size(), static_cast<long long>(rows),
                static_cast<long long>(columns), out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-project: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-project");
}
