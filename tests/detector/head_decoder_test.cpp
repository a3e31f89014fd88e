#include "lasernet/detector/head_decoder.h"

#include <gtest/gtest.h>

#include <cmath>

namespace lasernet::detector {
namespace {

TEST(Decode, MatchesAHandComputation) {
  // A point at (10, 10): theta = 45 deg. dx = 2, dy = 0 moves the centre 2 m along theta;
  // (cos, sin) = (0, 1) turns the heading 90 deg further; log-scale ln 0.5 gives sigma 0.5.
  const float values[8] = {2, 0, 0, 1, -4, 2, std::log(0.5f), 0};
  const DecodedBox d = decode_component(10, 10, values);
  EXPECT_NEAR(d.box.center_x, 10 + std::sqrt(2.0f), 1e-5f);
  EXPECT_NEAR(d.box.center_y, 10 + std::sqrt(2.0f), 1e-5f);
  EXPECT_NEAR(d.box.heading, 3 * M_PI / 4, 1e-6);
  EXPECT_EQ(d.box.length, 4.0f);
  EXPECT_EQ(d.box.width, 2.0f);
  EXPECT_NEAR(d.sigma, 0.5f, 1e-6f);
}

}  // namespace
}  // namespace lasernet::detector
