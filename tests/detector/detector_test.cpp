#include "lasernet/detector/detector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numeric>

#include "../engine/engine_test_support.h"
#include "synthetic_sweep.h"

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

// A narrow network with a 32 x 256 image over the front 90 degrees.
std::string detector_config_json() {
  return engine::testing::one_block_config_json(32, 256, 8, 16, R"(
    "projection": {"elevation": {"uniform_deg": [2.0, -24.9]}, "azimuth_deg": [45, -45],
                   "normalization": {"range": [20, 20], "height": [-1, 1]}},
    "postprocess": {"score_threshold": 0.2, "max_detections": 50})");
}

std::string write_model(const std::string& name) {
  const std::string path = ::testing::TempDir() + "/" + name + ".lnw";
  const model_io::WeightFile w = engine::testing::random_weights(detector_config_json());
  model_io::write_weight_file(path, detector_config_json(), model_io::tensors_to_write(w));
  return path;
}

TEST(Detector, RunsASweepDeterministicallyWithinItsLimits) {
  Detector detector = Detector::load(write_model("det"), {2});
  const std::vector<Point> sweep = testing::synthetic_sweep(1500);
  ASSERT_TRUE(detector.detect(sweep.data(), sweep.size()).ok);
  const std::vector<Detection> first = detector.detections();
  // Random weights still give foreground pixels at 0.2 (a uniform 4-way softmax gives 0.25).
  EXPECT_GT(first.size(), 0u);
  EXPECT_LE(first.size(), 50u);
  EXPECT_GT(detector.stats().cells_filled, 1000u);
  for (const Detection& d : first) {
    EXPECT_GE(d.score, 0.2f);
    EXPECT_GT(d.corner_scales[0], 0.0f);
    EXPECT_TRUE(std::isfinite(d.box.center_x) && std::isfinite(d.box.center_y));
    EXPECT_LT(d.cls, 3);
  }
  for (std::size_t i = 1; i < first.size(); ++i) EXPECT_GE(first[i - 1].score, first[i].score);
  ASSERT_TRUE(detector.detect(sweep.data(), sweep.size()).ok);
  ASSERT_EQ(detector.detections().size(), first.size());
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(detector.detections()[i].corners, first[i].corners);
  EXPECT_GT(detector.times().network, 0.0);
}

TEST(Detector, ProposalsNameTheDetectionTheyWereFusedInto) {
  Detector detector = Detector::load(write_model("proposals"), {1});
  const std::vector<Point> sweep = testing::synthetic_sweep(1500);
  ASSERT_TRUE(detector.detect(sweep.data(), sweep.size()).ok);
  const std::vector<Detection>& detections = detector.detections();
  ASSERT_GT(detections.size(), 0u);
  const Detector::Proposals view = detector.proposals();
  ASSERT_GT(view.count, 0u);
  // Every detection fused exactly its `points` proposals, all of its class, and its corners are
  // their weighted mean, in some listing of them: its centre is their weighted mean centre.
  std::vector<std::int32_t> members(detections.size(), 0);
  std::vector<double> weight(detections.size(), 0), centre_x(detections.size(), 0);
  std::size_t orphans = 0;
  for (std::size_t i = 0; i < view.count; ++i) {
    const std::int32_t d = view.detection[i];
    ASSERT_GE(d, -1);
    ASSERT_LT(d, static_cast<std::int32_t>(detections.size()));
    if (d < 0) {
      ++orphans;
      continue;
    }
    const Proposal& p = view.proposals[i];
    EXPECT_EQ(p.cls, detections[static_cast<std::size_t>(d)].cls);
    ++members[static_cast<std::size_t>(d)];
    const double w = 1.0 / (static_cast<double>(p.decoded.sigma) * p.decoded.sigma);
    weight[static_cast<std::size_t>(d)] += w;
    centre_x[static_cast<std::size_t>(d)] += w * p.decoded.box.center_x;
  }
  for (std::size_t d = 0; d < detections.size(); ++d) {
    EXPECT_EQ(members[d], detections[d].points) << d;
    // float corners summed in double: a few 1e-6 of metres.
    EXPECT_NEAR(detections[d].box.center_x, centre_x[d] / weight[d], 1e-4) << d;
  }
  // Clusters suppressed by NMS keep their proposals, marked -1: with 50 detections at most of many
  // more clusters there are some.
  EXPECT_EQ(orphans + static_cast<std::size_t>(std::accumulate(members.begin(), members.end(), 0)), view.count);
  const std::vector<Point> nothing;
  ASSERT_TRUE(detector.detect(nothing.data(), 0).ok);
  EXPECT_EQ(detector.proposals().count, 0u);
}

TEST(Detector, EmptyAndPoisonedSweepsGiveNoDetectionsAndNoCrash) {
  Detector detector = Detector::load(write_model("det-empty"));
  ASSERT_TRUE(detector.detect(nullptr, 0).ok);
  EXPECT_TRUE(detector.detections().empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Point> poisoned(1000, Point{nan, 1, 1, 1});
  ASSERT_TRUE(detector.detect(poisoned.data(), poisoned.size()).ok);
  EXPECT_TRUE(detector.detections().empty());
  EXPECT_EQ(detector.stats().dropped_not_finite, 1000u);
  const Status status = detector.detect(nullptr, 5);
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("points is null but count is 5"));
}

TEST(Detector, EnormousFiniteIntensitiesGiveNoImplausibleBoxes) {
  // Found by fuzz_c_api_points: an intensity of 1e30 drove the head to box centres of 1e30 m (1e20 here does so with
  // these weights), whose mean-shift bin index overflowed (undefined behaviour, flagged by UBSan). Such boxes are now
  // dropped at decoding; every detection left is finite and within reach.
  Detector detector = Detector::load(write_model("det-huge"));
  std::vector<Point> points = testing::synthetic_sweep(1500);
  for (std::size_t i = 0; i < points.size(); ++i) points[i].intensity = (i % 2 ? 1 : -1) * 1e20f;
  ASSERT_TRUE(detector.detect(points.data(), points.size()).ok);
  for (const Detection& d : detector.detections()) {
    EXPECT_LE(std::fabs(d.box.center_x), kMaxBoxReach);
    EXPECT_LE(std::fabs(d.box.center_y), kMaxBoxReach);
    for (float c : d.corner_scales) EXPECT_TRUE(std::isfinite(c));
  }
}

TEST(Detector, DegenerateSweepsAreHandled) {
  DetectorOptions options;
  options.max_points = 100000;
  Detector detector = Detector::load(write_model("det-degenerate"), options);
  // Every point the same: one cell, one proposal at most.
  const std::vector<Point> duplicates(50000, Point{10, 1, -1, 0.5f});
  ASSERT_TRUE(detector.detect(duplicates.data(), duplicates.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 1u);
  EXPECT_LE(detector.detections().size(), 1u);
  // Many distinct points in one cell: the closest wins.
  std::vector<Point> one_cell;
  for (int i = 0; i < 1000; ++i) one_cell.push_back({20.0f - 0.001f * static_cast<float>(i), 0.001f, -0.5f, 0.1f});
  ASSERT_TRUE(detector.detect(one_cell.data(), one_cell.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 1u);
  // Everything behind the sensor is outside the front view.
  std::vector<Point> behind = testing::synthetic_sweep(300);
  for (Point& p : behind) p.x = -std::fabs(p.x) - 1.0f;
  ASSERT_TRUE(detector.detect(behind.data(), behind.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 0u);
  EXPECT_TRUE(detector.detections().empty());
  // Beyond the configured maximum: a clear status, and no stale detections.
  const std::vector<Point> too_many(100001, Point{10, 0, 0, 0});
  const Status status = detector.detect(too_many.data(), too_many.size());
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("100001 points, more than the configured maximum of 100000"));
  EXPECT_TRUE(detector.detections().empty());
}

TEST(Detector, OpenReportsABadModelInsteadOfThrowing) {
  std::unique_ptr<Detector> detector;
  const Status status = Detector::open("/nonexistent.lnw", {}, detector);
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("/nonexistent.lnw: cannot open"));
  EXPECT_EQ(detector, nullptr);
}

}  // namespace
}  // namespace lasernet::detector
