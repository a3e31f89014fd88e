#include "lasernet/detector/mean_shift.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace lasernet::detector {
namespace {

TEST(MeanShift, MatchesTheBruteForceDefinition) {
  MeanShiftConfig config;
  std::mt19937 rng(3);
  for (int trial = 0; trial < 30; ++trial) {
    // A few objects, each a blob of centres of 0.2 to 1 m spread, plus scattered noise.
    std::vector<float> x, y;
    std::normal_distribution<float> noise(0.0f, 0.2f + 0.05f * static_cast<float>(trial % 16));
    std::uniform_real_distribution<float> where(-30.0f, 30.0f);
    for (int object = 0; object < 1 + trial % 6; ++object) {
      const float cx = where(rng), cy = where(rng);
      for (int i = 0; i < 5 + static_cast<int>(rng() % 60); ++i) {
        x.push_back(cx + noise(rng));
        y.push_back(cy + noise(rng));
      }
    }
    for (int i = 0; i < 20; ++i) {
      x.push_back(where(rng));
      y.push_back(where(rng));
    }
    MeanShift fast(x.size());
    std::vector<std::int32_t> got(x.size()), expected(x.size());
    const std::size_t clusters = fast.cluster(config, x.data(), y.data(), x.size(), got.data());
    EXPECT_EQ(clusters, mean_shift_reference(config, x.data(), y.data(), x.size(), expected.data())) << trial;
    EXPECT_EQ(got, expected) << trial;
  }
}

TEST(MeanShift, OneTightBlobIsOneClusterAndFarBlobsStayApart) {
  MeanShiftConfig config;
  const std::vector<float> x = {1.0f, 1.3f, 1.6f, 1.2f, 20.0f, 20.2f}, y = {1.0f, 1.2f, 0.8f, 1.4f, 5.0f, 5.1f};
  MeanShift ms(x.size());
  std::vector<std::int32_t> ids(x.size());
  EXPECT_EQ(ms.cluster(config, x.data(), y.data(), x.size(), ids.data()), 2u);
  EXPECT_EQ(ids, (std::vector<std::int32_t>{0, 0, 0, 0, 1, 1}));
}

}  // namespace
}  // namespace lasernet::detector
