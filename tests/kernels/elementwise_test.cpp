#include "lasernet/kernels/elementwise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "lasernet/kernels/reference.h"
#include "test_support.h"

namespace lasernet {
namespace {

TEST(Elementwise, ReluAndAddMatchReference) {
  std::mt19937 rng(24);
  const std::int64_t n = 1001;
  std::vector<float> a = test::random_floats(n, rng), b = test::random_floats(n, rng);
  a[17] = std::nanf("");
  std::vector<float> expected(n), got(n);
  for (int threads : {1, 2}) {
    kernels::reference::relu(a.data(), expected.data(), n);
    kernels::relu(a.data(), got.data(), n, threads);
    for (std::int64_t i = 0; i < n; ++i) {
      if (std::isnan(expected[i])) {
        ASSERT_TRUE(std::isnan(got[i])) << i;
      } else {
        ASSERT_EQ(got[i], expected[i]) << i;
      }
    }
    for (bool relu_after : {false, true}) {
      kernels::reference::add(a.data(), b.data(), expected.data(), n, relu_after);
      kernels::add(a.data(), b.data(), got.data(), n, relu_after, threads);
      for (std::int64_t i = 0; i < n; ++i) {
        if (!std::isnan(expected[i])) {
          ASSERT_EQ(got[i], expected[i]) << i;  // one rounding, the same in both
        }
      }
    }
  }
}

TEST(Elementwise, CopyWindowTakesTheTopLeftWindowOfEachPlane) {
  // 2 channels of 2x3, cropped to 1x2: by hand, each plane's first row, first two values.
  const std::vector<float> src = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  std::vector<float> dst(4, 0.0f);
  kernels::copy_window(src.data(), 2, 2, 3, dst.data(), 1, 2, 2);
  EXPECT_EQ(dst, (std::vector<float>{1, 2, 7, 8}));
  EXPECT_THROW(kernels::copy_window(src.data(), 2, 2, 3, dst.data(), 1, 4, 1), std::invalid_argument);
}

}  // namespace
}  // namespace lasernet
