#include "lasernet/kernels/batch_norm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_transpose2d.h"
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
  kernels::reference::conv2d(s, x.data(), w.data(), {bias.data(), nullptr, false}, conv_out.data());
  kernels::reference::batch_norm_inference(bn.params(), conv_out.data(), expected.data(), 1, plane);
  kernels::fold_batch_norm(bn.params(), w.data(), 1, s.patch_size(), bias.data());
  std::vector<float> folded(5 * plane);
  kernels::reference::conv2d(s, x.data(), w.data(), {bias.data(), nullptr, false}, folded.data());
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
  kernels::reference::conv_transpose2d(s, x.data(), w.data(), {bias.data(), nullptr, false}, folded.data());
  for (std::int64_t i = 0; i < 3 * plane; ++i) ASSERT_NEAR(folded[i], expected[i], 1e-4) << i;
}

TEST(BatchNorm, RejectsMissingParameters) {
  kernels::BatchNormParams bn;
  bn.channels = 2;
  std::vector<float> x(4);
  EXPECT_THROW(kernels::batch_norm_inference(bn, x.data(), x.data(), 1, 2, 1), std::invalid_argument);
}

}  // namespace
}  // namespace lasernet
