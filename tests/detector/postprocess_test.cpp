#include "lasernet/detector/postprocess.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "lasernet/detector/head_decoder.h"

namespace lasernet::detector {
namespace {

Proposal proposal(Box box, float sigma, float score, std::int32_t cls = 0) {
  Proposal p;
  p.cls = cls;
  p.score = score;
  p.decoded.box = box;
  p.decoded.sigma = sigma;
  p.corners = box_corners(box);
  return p;
}

Detection fuse_pair(const Proposal& a, const Proposal& b, ScaleFusion fusion = ScaleFusion::kCorrelated) {
  const Proposal list[2] = {a, b};
  const std::int32_t members[2] = {0, 1};
  return fuse_cluster(list, members, 2, fusion);
}

TEST(Fusion, WeightsByInverseVarianceAndCombinesSigmas) {
  const Proposal a = proposal({0, 0, 0, 4, 2}, 1.0f, 0.9f), b = proposal({1, 0.5f, 0, 4, 2}, 2.0f, 0.5f);
  const Detection d = fuse_pair(a, b);
  // w = 1 and 1/4: every coordinate (a + b / 4) / 1.25; correlated sigma (1 * 1 + 2 / 4) / 1.25.
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(d.corners[i], (a.corners[i] + 0.25f * b.corners[i]) / 1.25f, 1e-5f) << i;
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(d.corner_scales[i], 1.5f / 1.25f, 1e-6f) << i;
  EXPECT_NEAR(d.box.center_x, 0.25f / 1.25f, 1e-5f);
  EXPECT_NEAR(d.score, 0.7f, 1e-6f);
  EXPECT_EQ(d.points, 2);
  // LaserNet's rule for independent errors: sigma^2 = 1 / 1.25.
  const Detection independent = fuse_pair(a, b, ScaleFusion::kIndependent);
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(independent.corner_scales[i], std::sqrt(1.0f / 1.25f), 1e-6f) << i;
  EXPECT_EQ(independent.corners, d.corners);
}

TEST(Fusion, CorrelatedScaleIsExactWhenMembersShareOneStandardError) {
  // Members whose errors are sigma_j z for one z: the fused corner's error is the fused sigma times
  // z, so (fused corner - truth) / fused sigma equals every member's standard score.
  const Box truth{10, 2, 0.3f, 4, 2};
  const Corners t = box_corners(truth);
  const float sigmas[3] = {0.1f, 0.25f, 0.4f};
  const float z = 1.7f;
  Proposal list[3];
  for (int m = 0; m < 3; ++m) {
    list[m] = proposal(truth, sigmas[m], 0.5f);
    for (int i = 0; i < 8; ++i) list[m].corners[i] = t[i] + sigmas[m] * z;
  }
  const std::int32_t members[3] = {0, 1, 2};
  const Detection d = fuse_cluster(list, members, 3, ScaleFusion::kCorrelated);
  const Corners fused = rotate_corner_list(d.corners, closest_corner_rotation(d.corners, t));
  // Float corners 10 m out and a division: a few 1e-6 of relative rounding.
  for (int i = 0; i < 8; ++i) EXPECT_NEAR((fused[i] - t[i]) / d.corner_scales[i], z, 1e-4f) << i;
}

double laplace_sample(std::mt19937_64& rng, double scale) {
  std::exponential_distribution<double> exponential(1.0 / scale);
  return (rng() & 1 ? 1 : -1) * exponential(rng);
}

TEST(CornerRegion, TheRadiusSolvesTheGammaTwoDistribution) {
  for (double mass : {0.1, 0.5, 0.9, 0.99}) {
    const double r = laplace_region_radius(mass);
    // The defining equation, to double's rounding of terms of order 1.
    EXPECT_NEAR(1 - std::exp(-r) * (1 + r), mass, 1e-14) << mass;
  }
  EXPECT_THROW(laplace_region_radius(1.0), std::invalid_argument);
  EXPECT_THROW(laplace_region_radius(0.0), std::invalid_argument);
}

// Samples of a corner from its two Laplaces fall in its region as often as the region's mass says:
// 200,000 samples give a binomial standard error of at most 0.0011, so 0.005 is 4.5 of them.
TEST(CornerRegion, HoldsItsMassOfSampledCorners) {
  Detection d;
  d.box = {6, -2, 0.6f, 4, 2};
  d.corners = box_corners(d.box);
  d.corner_scales = {0.3f, 0.1f, 0.2f, 0.2f, 0.05f, 0.4f, 0.25f, 0.15f};
  std::mt19937_64 rng(5);
  const double ux = std::cos(0.6), uy = std::sin(0.6);
  for (int corner = 0; corner < 4; ++corner)
    for (double mass : {0.5, 0.9}) {
      const auto rhombus = corner_region(d, corner, mass);
      // The rhombus's vertices, in the corner's along/across frame, lie on the axes at the radius.
      const double x = d.corners[2 * corner], y = d.corners[2 * corner + 1];
      const double a0 = (rhombus[0][0] - x) * ux + (rhombus[0][1] - y) * uy;
      const double c1 = -(rhombus[1][0] - x) * uy + (rhombus[1][1] - y) * ux;
      EXPECT_NEAR(a0, laplace_region_radius(mass) * d.corner_scales[2 * corner], 1e-5);
      EXPECT_NEAR(c1, laplace_region_radius(mass) * d.corner_scales[2 * corner + 1], 1e-5);
      int inside = 0;
      constexpr int kSamples = 200000;
      for (int s = 0; s < kSamples; ++s) {
        const double along = laplace_sample(rng, d.corner_scales[2 * corner]);
        const double across = laplace_sample(rng, d.corner_scales[2 * corner + 1]);
        // Inside the rhombus with those vertices: the diamond |along| / a + |across| / c <= 1.
        inside += std::fabs(along) / a0 + std::fabs(across) / c1 <= 1.0;
      }
      EXPECT_NEAR(static_cast<double>(inside) / kSamples, mass, 0.005) << corner << " " << mass;
    }
}

TEST(BoxCovariance, MatchesMonteCarloSamplingOfTheCornerLaplaces) {
  // A box heading 40 deg with a different scale on every corner coordinate, so every cross term
  // of the derivation is exercised.
  const Box box{12, -3, 0.7f, 4.5f, 1.9f};
  const Corners mean = box_corners(box);
  const std::array<float, 8> scales{0.05f, 0.02f, 0.08f, 0.03f, 0.04f, 0.06f, 0.1f, 0.025f};
  const std::array<float, 25> analytic = box_covariance(mean, scales);
  const double along_x = std::cos(box.heading), along_y = std::sin(box.heading);
  std::mt19937_64 rng(11);
  constexpr int kSamples = 400000;
  double sum[5] = {}, products[5][5] = {};
  for (int s = 0; s < kSamples; ++s) {
    Corners c = mean;
    for (int i = 0; i < 4; ++i) {
      const double a = laplace_sample(rng, scales[2 * i]), r = laplace_sample(rng, scales[2 * i + 1]);
      c[2 * i] += static_cast<float>(a * along_x - r * along_y);
      c[2 * i + 1] += static_cast<float>(a * along_y + r * along_x);
    }
    const Box b = box_from_corners(c);
    const double v[5] = {b.center_x, b.center_y, b.heading, b.length, b.width};
    for (int i = 0; i < 5; ++i) {
      sum[i] += v[i];
      for (int j = 0; j < 5; ++j) products[i][j] += v[i] * v[j];
    }
  }
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      const double sampled = products[i][j] / kSamples - sum[i] / kSamples * sum[j] / kSamples;
      const double predicted = analytic[static_cast<std::size_t>(i * 5 + j)];
      // A sample covariance of N draws has a standard error of about sqrt(var_i var_j (1 + rho^2)
      // + fourth-moment excess) / sqrt(N); with Laplace's excess kurtosis 3 this is at most
      // sqrt(5 var_i var_j / N). Five of those, plus the float corners' rounding (1e-6 m on 12 m,
      // squared terms of 1e-12 m^2), bound an exact derivation; a missing factor 2 or a wrong
      // sign of a cross term is many times larger.
      const double scale =
          std::sqrt(analytic[static_cast<std::size_t>(i * 6)] * analytic[static_cast<std::size_t>(j * 6)]);
      EXPECT_NEAR(sampled, predicted, 5 * std::sqrt(5.0 / kSamples) * scale + 1e-9) << i << "," << j;
    }
  // The centre's variance is a sixteenth of the summed corner variances, turned into x and y.
  double trace = 0;
  for (float b : scales) trace += 2.0 * b * b;
  EXPECT_NEAR(analytic[kBoxCenterX * 5 + kBoxCenterX] + analytic[kBoxCenterY * 5 + kBoxCenterY], trace / 16, 1e-9);
}

TEST(BoxCovariance, CalibrationMapsAlongAndAcrossApartAndPoseFollowsRosLayout) {
  const Proposal a = proposal({20, 4, 0.0f, 4, 2}, 0.02f, 0.9f);
  const Proposal list[1] = {a};
  const std::int32_t members[1] = {0};
  Detection d = fuse_cluster(list, members, 1);
  ClassCalibration calibration;
  calibration.along = {3.0, 0.04};
  calibration.across = {2.0, 0.0};
  calibrate_detection(calibration, d);
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(d.corner_scales[2 * c], std::sqrt(0.06 * 0.06 + 0.04 * 0.04), 1e-7);
    EXPECT_NEAR(d.corner_scales[2 * c + 1], 0.04, 1e-7);
  }
  // Heading 0: along is x. Centre variance 4 corners x 2 b^2 / 16 = b^2 / 2 in each axis.
  const double along = d.corner_scales[0], across = d.corner_scales[1];
  EXPECT_NEAR(d.covariance[kBoxCenterX * 5 + kBoxCenterX], along * along / 2, 1e-9);
  EXPECT_NEAR(d.covariance[kBoxCenterY * 5 + kBoxCenterY], across * across / 2, 1e-9);
  // Length (a0 + a1 - a2 - a3) / 2: variance 4 x 2 b^2 / 4 = 2 b^2; heading (r0 + r1 - r2 - r3) / 2L.
  EXPECT_NEAR(d.covariance[kBoxLength * 5 + kBoxLength], 2 * along * along, 1e-9);
  EXPECT_NEAR(d.covariance[kBoxHeading * 5 + kBoxHeading], 2 * across * across / 16, 1e-9);
  const std::array<double, 36> pose = pose_covariance(d, kUnknownPoseVariance);
  EXPECT_EQ(pose[0 * 6 + 0], d.covariance[kBoxCenterX * 5 + kBoxCenterX]);
  EXPECT_EQ(pose[1 * 6 + 1], d.covariance[kBoxCenterY * 5 + kBoxCenterY]);
  EXPECT_EQ(pose[5 * 6 + 5], d.covariance[kBoxHeading * 5 + kBoxHeading]);
  EXPECT_EQ(pose[0 * 6 + 5], d.covariance[kBoxCenterX * 5 + kBoxHeading]);
  for (int k = 2; k <= 4; ++k) EXPECT_EQ(pose[static_cast<std::size_t>(k * 6 + k)], kUnknownPoseVariance);
  EXPECT_EQ(pose[2 * 6 + 0], 0.0);
  // A range offset moves the box along the ray from the sensor to its centre, and no more.
  Detection moved = fuse_cluster(list, members, 1);
  ClassCalibration shift;
  shift.range_offset = 0.5;
  calibrate_detection(shift, moved);
  const double range = std::hypot(20.0, 4.0);
  EXPECT_NEAR(moved.box.center_x, 20 + 0.5 * 20 / range, 1e-5);
  EXPECT_NEAR(moved.box.center_y, 4 + 0.5 * 4 / range, 1e-5);
  EXPECT_NEAR(moved.box.length, 4, 1e-5);
  EXPECT_NEAR(moved.box.heading, 0, 1e-6);
  // An identity map changes nothing.
  Detection same = fuse_cluster(list, members, 1);
  const std::array<float, 8> before = same.corner_scales;
  calibrate_detection(ClassCalibration{}, same);
  EXPECT_EQ(same.corner_scales, before);
}

TEST(Fusion, OppositeHeadingsDescribeTheSameBox) {
  const Proposal a = proposal({5, 5, 0.2f, 4, 2}, 0.5f, 0.9f),
                 b = proposal({5, 5, 0.2f + static_cast<float>(M_PI), 4, 2}, 0.5f, 0.4f);
  const Detection d = fuse_pair(a, b);
  EXPECT_NEAR(d.box.length, 4.0f, 1e-4f);
  EXPECT_NEAR(d.box.width, 2.0f, 1e-4f);
  EXPECT_NEAR(d.box.heading, 0.2f, 1e-4f);
}

TEST(Fusion, QuarterTurnedListingsDescribeTheSameBox) {
  // The best-scoring member lists the 4 x 2 box as 2 x 4 turned by -90 deg; the other lists it as
  // 4 x 2, 0.2 m further along x. Aligned, the fused box is 4 x 2, 0.1 m along x, its length on the
  // 0.3 rad axis (facing either way along it: a listing carries no front).
  const Proposal a = proposal({5, 5, 0.3f - static_cast<float>(M_PI / 2), 2, 4}, 0.5f, 0.9f);
  const Proposal b = proposal({5.2f, 5, 0.3f, 4, 2}, 0.5f, 0.4f);
  const Detection d = fuse_pair(a, b);
  EXPECT_NEAR(d.box.center_x, 5.1f, 1e-4f);
  EXPECT_NEAR(d.box.center_y, 5.0f, 1e-4f);
  EXPECT_NEAR(d.box.length, 4.0f, 1e-4f);
  EXPECT_NEAR(d.box.width, 2.0f, 1e-4f);
  EXPECT_NEAR(std::sin(d.box.heading - 0.3f), 0.0f, 1e-4f);
}

Detection detection(Box box, float sigma, float score, std::int32_t cls = 0) {
  Detection d;
  d.cls = cls;
  d.box = box;
  d.corners = box_corners(box);
  d.corner_scales.fill(sigma);
  d.score = score;
  return d;
}

std::vector<std::int32_t> survivors(const NmsConfig& config, const std::vector<Detection>& dets) {
  std::vector<std::int32_t> order(dets.size()), kept(dets.size());
  kept.resize(adaptive_nms(config, dets.data(), dets.size(), 100, order.data(), kept.data()));
  return kept;
}

TEST(AdaptiveNms, KnownAnswers) {
  NmsConfig fixed{0.05, false}, adaptive{0.05, true};
  // Disjoint: both stay, best first.
  EXPECT_EQ(survivors(fixed, {detection({0, 0, 0, 4, 2}, 0.1f, 0.5f), detection({10, 0, 0, 4, 2}, 0.1f, 0.9f)}),
            (std::vector<std::int32_t>{1, 0}));
  // Nested: a 1 x 1 inside a 4 x 2 has IoU 1/8 > 0.05 and goes.
  EXPECT_EQ(survivors(adaptive, {detection({0, 0, 0, 4, 2}, 0.1f, 0.9f), detection({0.5f, 0, 0, 1, 1}, 0.01f, 0.8f)}),
            (std::vector<std::int32_t>{0}));
  // Side by side, overlapping by 0.3 m: IoU 4 * 0.3 / (8 + 8 - 1.2) = 0.081.
  const Box left{0, 0, 0, 4, 2}, right{0, 1.7f, 0, 4, 2};
  EXPECT_NEAR(box_iou(box_corners(left), box_corners(right)), 1.2f / 14.8f, 1e-5f);
  EXPECT_EQ(survivors(fixed, {detection(left, 0.2f, 0.9f), detection(right, 0.2f, 0.8f)}).size(), 1u);
  // Sigmas 0.2 + 0.2: adjacent boxes may overlap 0.4 m, IoU 1.6 / 14.4 = 0.111 > 0.081: both stay.
  EXPECT_NEAR(adaptive_nms_threshold(adaptive, detection(left, 0.2f, 0.9f), detection(right, 0.2f, 0.8f)), 1.6f / 14.4f,
              1e-6f);
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.2f, 0.9f), detection(right, 0.2f, 0.8f)}).size(), 2u);
  // Sigmas 0.05 + 0.05: 0.4 / 15.6 = 0.026, below the base 0.05, which 0.081 exceeds: one goes.
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.05f, 0.9f), detection(right, 0.05f, 0.8f)}).size(), 1u);
  // Different classes never suppress each other.
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.05f, 0.9f, 0), detection(left, 0.05f, 0.8f, 1)}).size(), 2u);
}

}  // namespace
}  // namespace lasernet::detector
