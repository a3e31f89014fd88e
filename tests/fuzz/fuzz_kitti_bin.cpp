// A KITTI .bin through the reader and the range-image projection: any float bits, any size.
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/detector/range_image.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  static lasernet::detector::RangeImage image([] {
    lasernet::detector::ProjectionConfig c;
    c.rows = 16, c.columns = 64, c.elevation_max = 0.05, c.elevation_min = -0.45;
    c.azimuth_left = 0.8, c.azimuth_right = -0.8, c.min_range = 0.5, c.max_range = 120;
    return c;
  }());
  try {
    const auto points = lasernet::detector::parse_kitti_bin(reinterpret_cast<const char*>(data), size, "fuzz");
    image.project(points.data(), points.size());
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
