#include "lasernet/detector/range_image.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

namespace lasernet::detector {
namespace {

constexpr double kDeg = M_PI / 180.0;

ProjectionConfig uniform_config() {
  ProjectionConfig c;
  c.rows = 64;
  c.columns = 512;
  c.elevation_max = 2.0 * kDeg;
  c.elevation_min = -24.9 * kDeg;
  c.azimuth_left = 45 * kDeg;
  c.azimuth_right = -45 * kDeg;
  c.min_range = 0.5;
  c.max_range = 120;
  return c;
}

// A point at range r, azimuth a and elevation e (radians).
Point polar(double r, double a, double e, float intensity = 0.5f) {
  return {static_cast<float>(r * std::cos(e) * std::cos(a)), static_cast<float>(r * std::cos(e) * std::sin(a)),
          static_cast<float>(r * std::sin(e)), intensity};
}

TEST(RangeImage, HandPlacedPointsLandInHandComputedCells) {
  RangeImage image(uniform_config());
  std::int64_t row, column;
  // Azimuth 0, elevation 0: column 0.5 * 512 = 256; row floor(2 / 26.9 * 64) = floor(4.758) = 4.
  ASSERT_TRUE(image.cell_of(polar(10, 0, 0), row, column));
  EXPECT_EQ(row, 4);
  EXPECT_EQ(column, 256);
  // Azimuth +30 deg (left): u = (45 - 30) / 90, column floor(85.33) = 85; elevation -20 deg:
  // row floor(22 / 26.9 * 64) = floor(52.34) = 52.
  ASSERT_TRUE(image.cell_of(polar(10, 30 * kDeg, -20 * kDeg), row, column));
  EXPECT_EQ(row, 52);
  EXPECT_EQ(column, 85);
  EXPECT_FALSE(image.cell_of(polar(10, 50 * kDeg, 0), row, column));   // left of the view
  EXPECT_FALSE(image.cell_of(polar(10, 180 * kDeg, 0), row, column));  // behind
  EXPECT_FALSE(image.cell_of(polar(10, 0, 5 * kDeg), row, column));    // above the top laser
}

TEST(RangeImage, ClosestPointWinsAndChannelsAreNormalised) {
  ProjectionConfig config = uniform_config();
  config.offset = {10, 0, 0, 0, 0};
  config.scale = {2, 1, 1, 100, 1};
  RangeImage image(config);
  const std::vector<Point> points = {polar(20, 0.001, 0.001, 30), polar(14, 0.001, 0.001, 60),
                                     polar(16, 0.001, 0.001, 90)};
  const ProjectionStats stats = image.project(points.data(), points.size());
  EXPECT_EQ(stats.projected, 3u);
  EXPECT_EQ(stats.cells_filled, 1u);
  const std::size_t cells = 64 * 512, cell = 4 * 512 + 255;
  EXPECT_EQ(image.cell_points()[cell], 1);
  EXPECT_NEAR(image.image()[cell], (14.0f - 10.0f) / 2.0f, 1e-5f);
  EXPECT_NEAR(image.image()[cells + cell], points[1].z, 1e-6f);
  EXPECT_NEAR(image.image()[2 * cells + cell], 0.001f, 1e-6f);
  EXPECT_NEAR(image.image()[3 * cells + cell], 0.6f, 1e-6f);
  EXPECT_EQ(image.image()[4 * cells + cell], 1.0f);
  EXPECT_EQ(image.image()[4 * cells + cell + 1], 0.0f);
}

TEST(RangeImage, BadPointsAreDroppedAndCounted) {
  RangeImage image(uniform_config());
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const std::vector<Point> points = {{nan, 0, 0, 0}, {1, inf, 0, 0}, {5, 0, 0, nan}, {0, 0, 0, 1},
                                     {200, 0, 0, 0}, {-5, 0, 0, 0},  {10, 0, 0, 0}};
  const ProjectionStats stats = image.project(points.data(), points.size());
  EXPECT_EQ(stats.dropped_not_finite, 3u);
  EXPECT_EQ(stats.dropped_range, 2u);
  EXPECT_EQ(stats.dropped_outside_view, 1u);
  EXPECT_EQ(stats.cells_filled, 1u);
  for (std::size_t i = 0; i < 5 * 64 * 512; ++i) ASSERT_TRUE(std::isfinite(image.image()[i]));
  EXPECT_EQ(image.project(nullptr, 0).cells_filled, 0u);
}

TEST(RangeImage, ElevationTableRowsFollowTheRealLasers) {
  std::ifstream in(LASERNET_VELODYNE_DIR "/64e_s3-xiesc.json");
  ASSERT_TRUE(in);
  const nlohmann::json table = nlohmann::json::parse(in);
  ProjectionConfig config = uniform_config();
  for (const auto& laser : table["lasers"]) config.laser_elevations.push_back(laser["vert_correction"].get<double>());
  std::vector<double> sorted = config.laser_elevations;
  std::sort(sorted.begin(), sorted.end(), std::greater<double>());
  config.laser_elevations = sorted;
  RangeImage image(config);
  // A point on laser i's own elevation lands in the row of that laser's rank from the top.
  for (std::size_t rank = 0; rank < sorted.size(); ++rank) {
    std::int64_t row, column;
    ASSERT_TRUE(image.cell_of(polar(30, 0.1, sorted[rank]), row, column)) << rank;
    EXPECT_EQ(row, static_cast<std::int64_t>(rank));
  }
  std::int64_t row, column;
  EXPECT_FALSE(image.cell_of(polar(30, 0.1, sorted.front() + 1.0 * kDeg), row, column));
  EXPECT_FALSE(image.cell_of(polar(30, 0.1, sorted.back() - 1.0 * kDeg), row, column));
}

}  // namespace
}  // namespace lasernet::detector
