#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/batch_norm.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_transpose2d.h"
#include "lasernet/kernels/elementwise.h"
#include "lasernet/kernels/reference.h"
#include "test_support.h"

namespace lasernet {
namespace {

struct BatchNormData {
  std::vector<float> gamma, beta, mean, var;
  kernels::BatchNormParams params() const {
    return {gamma.data(), beta.data(), mean.data(), var.data(), static_cast<std::int64_t>(gamma.size()), 1e-5f};
  }
};

BatchNormData random_batch_norm(std::int64_t channels, std::mt19937& rng) {
  // Non-trivial statistics, as a trained network has: means away from 0, variances far from 1.
  return {test::random_floats(channels, rng, 0.5f, 2.0f), test::random_floats(channels, rng, -1.0f, 1.0f),
          test::random_floats(channels, rng, -0.5f, 0.5f), test::random_floats(channels, rng, 0.05f, 4.0f)};
}

TEST(BatchNorm, InferenceMatchesReferenceAtEveryThreadCount) {
  std::mt19937 rng(21);
  const BatchNormData bn = random_batch_norm(7, rng);
  const std::int64_t batch = 2, plane = 37;
  const std::vector<float> x = test::random_floats(batch * 7 * plane, rng, -3.0f, 3.0f);
  std::vector<float> expected(x.size());
  kernels::reference::batch_norm_inference(bn.params(), x.data(), expected.data(), batch, plane);
  for (int threads : {1, 2}) {
    std::vector<float> got = x;  // in place
    kernels::batch_norm_inference(bn.params(), got.data(), got.data(), batch, plane, threads);
    // x * scale + shift rounds ~3 times against the double reference; |y| <= ~20 here, so a few ulps
    // of 20 (20 * 2^-23 * 4 ~ 1e-5) bound the difference.
    for (std::size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(got[i], expected[i], 1e-5) << i;
  }
}

TEST(BatchNorm, FoldingIntoConv2dEqualsConvThenBatchNorm) {
  std::mt19937 rng(22);
  kernels::Conv2dShape s;
  s.in_channels = 6, s.out_channels = 5, s.in_h = 4, s.in_w = 11, s.kernel_h = s.kernel_w = 3;
  s.pad_h = s.pad_w = 1;
  const BatchNormData bn = random_batch_norm(5, rng);
  const std::vector<float> x = test::random_floats(s.in_channels * s.in_h * s.in_w, rng);
  std::vector<float> w = test::random_floats(s.out_channels * s.patch_size(), rng);
  std::vector<float> bias = test::random_floats(5, rng);
  const std::int64_t plane = s.out_h() * s.out_w();
  std::vector<float> conv_out(5 * plane), expected(5 * plane);
  kernels::reference::conv2d(s, x.data(), w.data(), {bias.data(), nullptr, 0, false}, conv_out.data());
  kernels::reference::batch_norm_inference(bn.params(), conv_out.data(), expected.data(), 1, plane);
  kernels::fold_batch_norm(bn.params(), w.data(), 1, s.patch_size(), bias.data());
  std::vector<float> folded(5 * plane);
  kernels::reference::conv2d(s, x.data(), w.data(), {bias.data(), nullptr, 0, false}, folded.data());
  // Both paths see the same products; folding adds one float rounding per weight and bias
  // (relative 2^-24) and the conv sums 54 terms of |w x| <= ~4, so 1e-4 covers it with margin.
  for (std::int64_t i = 0; i < 5 * plane; ++i) ASSERT_NEAR(folded[i], expected[i], 1e-4) << i;
}

TEST(BatchNorm, FoldingIntoConvTranspose2dScalesTheOutputChannelAxis) {
  std::mt19937 rng(23);
  kernels::ConvTranspose2dShape s;
  s.in_channels = 4, s.out_channels = 3, s.in_h = 2, s.in_w = 5, s.kernel_h = 1, s.kernel_w = 4;
  s.stride_w = 2, s.pad_w = 1;
  const BatchNormData bn = random_batch_norm(3, rng);
  const std::vector<float> x = test::random_floats(4 * 2 * 5, rng);
  std::vector<float> w = test::random_floats(4 * 3 * 4, rng);
  std::vector<float> bias(3, 0.0f);
  const std::int64_t plane = s.out_h() * s.out_w();
  std::vector<float> raw(3 * plane), expected(3 * plane), folded(3 * plane);
  kernels::reference::conv_transpose2d(s, x.data(), w.data(), {}, raw.data());
  kernels::reference::batch_norm_inference(bn.params(), raw.data(), expected.data(), 1, plane);
  kernels::fold_batch_norm(bn.params(), w.data(), s.in_channels, s.kernel_h * s.kernel_w, bias.data());
  kernels::reference::conv_transpose2d(s, x.data(), w.data(), {bias.data(), nullptr, 0, false}, folded.data());
  for (std::int64_t i = 0; i < 3 * plane; ++i) ASSERT_NEAR(folded[i], expected[i], 1e-4) << i;
}

TEST(BatchNorm, RejectsMissingParameters) {
  kernels::BatchNormParams bn;
  bn.channels = 2;
  std::vector<float> x(4);
  EXPECT_THROW(kernels::batch_norm_inference(bn, x.data(), x.data(), 1, 2, 1), std::invalid_argument);
}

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

TEST(Elementwise, CopyIntoChannelsPlacesTheSliceAndRejectsOverflow) {
  const std::vector<float> src = {1, 2, 3, 4, 5, 6, 7, 8};  // batch 2, 2 channels, plane 2
  std::vector<float> dst(2 * 3 * 2, 0.0f);
  kernels::copy_into_channels(src.data(), 2, 2, 2, dst.data(), 3, 1, 2);
  const std::vector<float> expected = {0, 0, 1, 2, 3, 4, 0, 0, 5, 6, 7, 8};
  EXPECT_EQ(dst, expected);
  EXPECT_THROW(kernels::copy_into_channels(src.data(), 2, 2, 2, dst.data(), 3, 2, 1), std::invalid_argument);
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
