#include "lasernet/detector/postprocess.h"

#include <gtest/gtest.h>

#include <cmath>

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

Detection fuse_pair(const Proposal& a, const Proposal& b) {
  const Proposal list[2] = {a, b};
  const std::int32_t members[2] = {0, 1};
  return fuse_cluster(list, members, 2);
}

TEST(Fusion, WeightsByInverseVarianceAndCombinesSigmas) {
  const Proposal a = proposal({0, 0, 0, 4, 2}, 1.0f, 0.9f), b = proposal({1, 0.5f, 0, 4, 2}, 2.0f, 0.5f);
  const Detection d = fuse_pair(a, b);
  // w = 1 and 1/4: every coordinate (a + b / 4) / 1.25; sigma^2 = 1 / 1.25.
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(d.corners[i], (a.corners[i] + 0.25f * b.corners[i]) / 1.25f, 1e-5f) << i;
  EXPECT_NEAR(d.corner_scales[3], std::sqrt(1.0f / 1.25f), 1e-6f);
  EXPECT_NEAR(d.box.center_x, 0.25f / 1.25f, 1e-5f);
  EXPECT_NEAR(d.score, 0.7f, 1e-6f);
  EXPECT_EQ(d.points, 2);
}

TEST(Fusion, OppositeHeadingsDescribeTheSameBox) {
  const Proposal a = proposal({5, 5, 0.2f, 4, 2}, 0.5f, 0.9f), b = proposal({5, 5, 0.2f + static_cast<float>(M_PI), 4, 2}, 0.5f, 0.4f);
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
  EXPECT_NEAR(adaptive_nms_threshold(adaptive, detection(left, 0.2f, 0.9f), detection(right, 0.2f, 0.8f)), 1.6f / 14.4f, 1e-6f);
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.2f, 0.9f), detection(right, 0.2f, 0.8f)}).size(), 2u);
  // Sigmas 0.05 + 0.05: 0.4 / 15.6 = 0.026, below the base 0.05, which 0.081 exceeds: one goes.
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.05f, 0.9f), detection(right, 0.05f, 0.8f)}).size(), 1u);
  // Different classes never suppress each other.
  EXPECT_EQ(survivors(adaptive, {detection(left, 0.05f, 0.9f, 0), detection(left, 0.05f, 0.8f, 1)}).size(), 2u);
}

}  // namespace
}  // namespace lasernet::detector
