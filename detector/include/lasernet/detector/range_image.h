#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "lasernet/detector/detector_config.h"

namespace lasernet::detector {

struct Point {
  float x, y, z, intensity;
};

// What happened to the points of one sweep.
struct ProjectionStats {
  std::size_t points = 0;
  std::size_t projected = 0;  // landed in a cell (possibly replaced later by a closer point)
  std::size_t cells_filled = 0;
  std::size_t dropped_not_finite = 0;    // NaN or infinite coordinate or intensity
  std::size_t dropped_range = 0;         // closer than min_range or farther than max_range
  std::size_t dropped_outside_view = 0;  // outside the azimuth or elevation field of view
};

// The range image of a sweep: `rows` x `columns` cells, five channels (range, height, azimuth,
// intensity, occupancy) normalised as configured, and for each cell the index of the point it
// holds (-1 when empty). Buffers are sized once; project() allocates nothing.
class RangeImage {
 public:
  explicit RangeImage(const ProjectionConfig& config);

  // The closest point wins a cell. The image is [5, rows, columns], C order.
  ProjectionStats project(const Point* points, std::size_t count);

  const float* image() const { return image_.data(); }
  const std::int32_t* cell_points() const { return cell_point_.data(); }
  // Row and column of a point, or false when it falls outside the field of view.
  bool cell_of(const Point& p, std::int64_t& row, std::int64_t& column) const;
  const ProjectionConfig& config() const { return config_; }

 private:
  std::int64_t row_of(double elevation) const;

  ProjectionConfig config_;
  std::vector<float> image_;
  std::vector<std::int32_t> cell_point_;
  std::vector<float> cell_range_;
  std::vector<double> row_boundaries_;  // elevation table: midpoints between neighbouring lasers
};

}  // namespace lasernet::detector
