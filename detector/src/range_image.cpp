#include "lasernet/detector/range_image.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace lasernet::detector {

RangeImage::RangeImage(const ProjectionConfig& config) : config_(config) {
  const std::size_t cells = static_cast<std::size_t>(config.rows * config.columns);
  if (cells == 0 || cells > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("range image: " + std::to_string(config.rows) + " x " + std::to_string(config.columns) +
                                " cells is not a usable size");
  image_.assign(5 * cells, 0.0f);
  cell_point_.assign(cells, -1);
  cell_range_.assign(cells, 0.0f);
  const std::vector<double>& e = config.laser_elevations;
  if (!e.empty()) {
    // A point belongs to the laser nearest in elevation; beyond the outermost lasers it may be off
    // by half the spacing to their neighbour, as inside.
    row_boundaries_.push_back(e.size() > 1 ? e[0] + 0.5 * (e[0] - e[1]) : e[0] + 1e-3);
    for (std::size_t i = 1; i < e.size(); ++i) row_boundaries_.push_back(0.5 * (e[i - 1] + e[i]));
    const std::size_t n = e.size();
    row_boundaries_.push_back(n > 1 ? e[n - 1] - 0.5 * (e[n - 2] - e[n - 1]) : e[0] - 1e-3);
  }
}

std::int64_t RangeImage::row_of(double elevation) const {
  if (row_boundaries_.empty()) {
    const double t = (config_.elevation_max - elevation) / (config_.elevation_max - config_.elevation_min);
    if (!(t >= 0.0 && t < 1.0)) return -1;
    return std::min<std::int64_t>(static_cast<std::int64_t>(t * static_cast<double>(config_.rows)), config_.rows - 1);
  }
  // Boundaries descend; row r spans (boundaries[r + 1], boundaries[r]].
  if (elevation > row_boundaries_.front() || elevation <= row_boundaries_.back()) return -1;
  std::int64_t lo = 0, hi = static_cast<std::int64_t>(row_boundaries_.size()) - 1;
  while (hi - lo > 1) {
    const std::int64_t mid = (lo + hi) / 2;
    if (elevation > row_boundaries_[static_cast<std::size_t>(mid)])
      hi = mid;
    else
      lo = mid;
  }
  return lo;
}

bool RangeImage::cell_of(const Point& p, std::int64_t& row, std::int64_t& column) const {
  const double azimuth = std::atan2(static_cast<double>(p.y), static_cast<double>(p.x));
  const double u = (config_.azimuth_left - azimuth) / (config_.azimuth_left - config_.azimuth_right);
  if (!(u >= 0.0 && u < 1.0)) return false;
  column =
      std::min<std::int64_t>(static_cast<std::int64_t>(u * static_cast<double>(config_.columns)), config_.columns - 1);
  const double ground = std::hypot(static_cast<double>(p.x), static_cast<double>(p.y));
  row = row_of(std::atan2(static_cast<double>(p.z), ground));
  return row >= 0;
}

ProjectionStats RangeImage::project(const Point* points, std::size_t count) {
  if (count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("range image: a sweep of " + std::to_string(count) + " points is more than 2^31 - 1");
  ProjectionStats stats;
  stats.points = count;
  const std::size_t cells = cell_point_.size();
  std::fill(cell_point_.begin(), cell_point_.end(), -1);
  for (std::size_t i = 0; i < count; ++i) {
    const Point& p = points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !std::isfinite(p.intensity)) {
      ++stats.dropped_not_finite;
      continue;
    }
    const double range =
        std::sqrt(static_cast<double>(p.x) * p.x + static_cast<double>(p.y) * p.y + static_cast<double>(p.z) * p.z);
    if (!(range >= config_.min_range && range <= config_.max_range) || range == 0.0) {
      ++stats.dropped_range;
      continue;
    }
    std::int64_t row, column;
    if (!cell_of(p, row, column)) {
      ++stats.dropped_outside_view;
      continue;
    }
    ++stats.projected;
    const std::size_t cell = static_cast<std::size_t>(row * config_.columns + column);
    if (cell_point_[cell] >= 0 && cell_range_[cell] <= static_cast<float>(range)) continue;
    cell_point_[cell] = static_cast<std::int32_t>(i);
    cell_range_[cell] = static_cast<float>(range);
  }
  float* range_ch = image_.data();
  float* height_ch = range_ch + cells;
  float* azimuth_ch = height_ch + cells;
  float* intensity_ch = azimuth_ch + cells;
  float* occupancy_ch = intensity_ch + cells;
  const auto& o = config_.offset;
  const auto& s = config_.scale;
  for (std::size_t cell = 0; cell < cells; ++cell) {
    const std::int32_t index = cell_point_[cell];
    if (index < 0) {
      range_ch[cell] = height_ch[cell] = azimuth_ch[cell] = intensity_ch[cell] = occupancy_ch[cell] = 0.0f;
      continue;
    }
    ++stats.cells_filled;
    const Point& p = points[index];
    range_ch[cell] = (cell_range_[cell] - o[0]) / s[0];
    height_ch[cell] = (p.z - o[1]) / s[1];
    azimuth_ch[cell] =
        (static_cast<float>(std::atan2(static_cast<double>(p.y), static_cast<double>(p.x))) - o[2]) / s[2];
    intensity_ch[cell] = (p.intensity - o[3]) / s[3];
    occupancy_ch[cell] = (1.0f - o[4]) / s[4];
  }
  return stats;
}

}  // namespace lasernet::detector
