#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_transpose2d.h"
#include "lasernet/kernels/reference.h"
#include "test_support.h"

namespace lasernet {
namespace {

using kernels::AlignedBuffer;
using kernels::Conv2dShape;
using kernels::ConvEpilogue;
using kernels::ConvOutput;
using kernels::ConvTranspose2dShape;

std::vector<float> absolute(std::vector<float> v) {
  for (float& x : v) x = std::fabs(x);
  return v;
}

// Compares `got` with `expected` element by element, within the dot-product bound of `terms`
// products applied to `abs_sum` (the same computation on absolute values: sum |w| |x| + |bias| + ...).
void expect_within_bound(const std::vector<float>& got, const std::vector<float>& expected,
                         const std::vector<float>& abs_sum, std::int64_t terms, const std::string& what) {
  ASSERT_EQ(got.size(), expected.size()) << what;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_NEAR(got[i], expected[i], test::dot_error_bound(terms, abs_sum[i], 2)) << what << " at " << i;
  }
}

struct ConvCase {
  Conv2dShape shape;
  bool bias, residual, relu;
};

std::string describe(const Conv2dShape& s) {
  return "n" + std::to_string(s.batch) + " c" + std::to_string(s.in_channels) + "->" + std::to_string(s.out_channels) +
         " " + std::to_string(s.in_h) + "x" + std::to_string(s.in_w) + " k" + std::to_string(s.kernel_h) + "x" +
         std::to_string(s.kernel_w) + " s" + std::to_string(s.stride_h) + "," + std::to_string(s.stride_w) + " p" +
         std::to_string(s.pad_h) + "," + std::to_string(s.pad_w);
}

std::vector<ConvCase> conv_cases(std::mt19937& rng) {
  const std::int64_t cin[] = {1, 3, 16, 33}, cout[] = {1, 7, 8, 17}, hs[] = {1, 3, 8}, ws[] = {1, 5, 16, 33};
  const std::int64_t strides[][2] = {{1, 1}, {1, 2}, {2, 2}};
  const std::int64_t kernels_h[] = {1, 2, 3, 5}, kernels_w[] = {1, 3, 4};
  std::uniform_int_distribution<int> four(0, 3), three(0, 2), coin(0, 1);
  std::vector<ConvCase> cases;
  for (int i = 0; i < 60; ++i) {
    Conv2dShape s;
    s.batch = 1 + coin(rng);
    s.in_channels = cin[four(rng)], s.out_channels = cout[four(rng)];
    s.in_h = hs[three(rng)], s.in_w = ws[four(rng)];
    // The first cases are LaserNet's square, symmetric windows; the rest vary every edge the
    // im2col packer handles: rectangular kernels, unequal padding, padding wider than the kernel.
    if (i < 30) {
      s.kernel_h = s.kernel_w = coin(rng) ? 3 : 1;
      s.pad_h = s.pad_w = s.kernel_h == 3 ? coin(rng) : 0;
    } else {
      s.kernel_h = kernels_h[four(rng)], s.kernel_w = kernels_w[three(rng)];
      s.pad_h = three(rng), s.pad_w = three(rng);
    }
    const auto& st = strides[three(rng)];
    s.stride_h = st[0], s.stride_w = st[1];
    if (s.in_h + 2 * s.pad_h < s.kernel_h) s.pad_h = (s.kernel_h - s.in_h + 1) / 2;
    if (s.in_w + 2 * s.pad_w < s.kernel_w) s.pad_w = (s.kernel_w - s.in_w + 1) / 2;
    cases.push_back({s, coin(rng) == 1, coin(rng) == 1, coin(rng) == 1});
  }
  // Several k blocks of the GEMM (630 rows of im2col) across channel boundaries, with stride (1, 2).
  Conv2dShape deep;
  deep.in_channels = 70, deep.out_channels = 9, deep.in_h = 6, deep.in_w = 61, deep.kernel_h = deep.kernel_w = 3;
  deep.pad_h = deep.pad_w = 1, deep.stride_w = 2;
  cases.push_back({deep, true, true, true});
  // More pixels than one column block of the GEMM, and LaserNet's down-sampling projection.
  Conv2dShape wide;
  wide.in_channels = 8, wide.out_channels = 16, wide.in_h = 8, wide.in_w = 500, wide.kernel_h = wide.kernel_w = 3;
  wide.pad_h = wide.pad_w = 1;
  cases.push_back({wide, true, true, true});
  Conv2dShape projection = wide;
  projection.kernel_h = projection.kernel_w = 1, projection.pad_h = projection.pad_w = 0, projection.stride_w = 2;
  cases.push_back({projection, true, false, false});
  // Output rows a whole number of vectors wide (64 pixels), so the im2col GEMM's calls copy each
  // next column block from the image themselves: several column blocks and two k blocks, the
  // second starting mid-window (71 x 9 = 639 rows, k blocks of 320), taps in the padding on every
  // side, with stride (2, 1), whose vectors are one load, and stride (1, 2), gathered tap by tap.
  Conv2dShape copied;
  copied.in_channels = 71, copied.out_channels = 16, copied.in_h = 6, copied.in_w = 64;
  copied.kernel_h = copied.kernel_w = 3, copied.pad_h = copied.pad_w = 1, copied.stride_h = 2;
  cases.push_back({copied, true, true, true});
  Conv2dShape copied_strided = copied;
  copied_strided.in_channels = 20, copied_strided.in_w = 128, copied_strided.stride_h = 1, copied_strided.stride_w = 2;
  cases.push_back({copied_strided, true, false, true});
  // Stride 1 reads shifted rows of a padded copy of the input: two k blocks of taps, the second
  // starting mid-window (70 x 9 = 630), two row blocks of A (136 channels) with an 8-row edge,
  // tiles that cross the padded rows' discarded columns (61 pixels of 63); then a tile spanning
  // many padded rows (5 pixels of 8) with unequal padding.
  Conv2dShape shifted;
  shifted.in_channels = 70, shifted.out_channels = 136, shifted.in_h = 5, shifted.in_w = 61;
  shifted.kernel_h = shifted.kernel_w = 3, shifted.pad_h = shifted.pad_w = 1;
  cases.push_back({shifted, true, true, true});
  Conv2dShape shifted_narrow;
  shifted_narrow.in_channels = 5, shifted_narrow.out_channels = 9, shifted_narrow.in_h = 7, shifted_narrow.in_w = 4;
  shifted_narrow.kernel_h = 2, shifted_narrow.kernel_w = 4, shifted_narrow.pad_h = 1, shifted_narrow.pad_w = 2;
  cases.push_back({shifted_narrow, true, true, false});
  return cases;
}

class ConvIsaTest : public ::testing::TestWithParam<kernels::Isa> {};

TEST_P(ConvIsaTest, Conv2dMatchesDirectReference) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(7);
  for (const ConvCase& c : conv_cases(rng)) {
    const Conv2dShape& s = c.shape;
    const std::int64_t out_count = s.batch * s.out_channels * s.out_h() * s.out_w();
    const std::vector<float> x = test::random_floats(s.batch * s.in_channels * s.in_h * s.in_w, rng);
    const std::vector<float> w = test::random_floats(s.out_channels * s.patch_size(), rng);
    const std::vector<float> b = test::random_floats(s.out_channels, rng);
    const std::vector<float> r = test::random_floats(out_count, rng);
    ConvEpilogue e;
    e.bias = c.bias ? b.data() : nullptr;
    e.residual = c.residual ? r.data() : nullptr;
    e.relu = c.relu;
    std::vector<float> expected(out_count), abs_sum(out_count);
    kernels::reference::conv2d(s, x.data(), w.data(), e, expected.data());
    const std::vector<float> ax = absolute(x), aw = absolute(w), ab = absolute(b), ar = absolute(r);
    ConvEpilogue abs_e{c.bias ? ab.data() : nullptr, c.residual ? ar.data() : nullptr, false};
    kernels::reference::conv2d(s, ax.data(), aw.data(), abs_e, abs_sum.data());
    for (int threads : {1, 2}) {
      std::vector<float> got(out_count, -9.0f);
      AlignedBuffer ws(kernels::conv2d_workspace_floats(s, threads));
      // A workspace of NaNs: any output that reads a float conv2d did not write there is NaN.
      std::fill(ws.data(), ws.data() + ws.size(), std::nanf(""));
      kernels::conv2d(s, x.data(), w.data(), e, ConvOutput{got.data()}, ws.data(), ws.size(), threads);
      expect_within_bound(got, expected, abs_sum, s.patch_size(),
                          describe(s) + " " + test::isa_label(GetParam(), threads));
    }
  }
}

TEST_P(ConvIsaTest, Conv2dWritesIntoAChannelSliceOfAConcatenation) {
  // As the engine concatenates in place: the slice of a one-sample tensor is its first plane.
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(8);
  Conv2dShape s;
  s.in_channels = 5, s.out_channels = 6, s.in_h = 4, s.in_w = 9, s.kernel_h = s.kernel_w = 3;
  s.pad_h = s.pad_w = 1;
  const std::int64_t plane = s.out_h() * s.out_w(), total_channels = 10, offset = 3;
  const std::vector<float> x = test::random_floats(s.in_channels * s.in_h * s.in_w, rng);
  const std::vector<float> w = test::random_floats(s.out_channels * s.patch_size(), rng);
  std::vector<float> expected(s.out_channels * plane);
  kernels::reference::conv2d(s, x.data(), w.data(), {}, expected.data());
  std::vector<float> concat(total_channels * plane, 42.0f);
  AlignedBuffer ws(kernels::conv2d_workspace_floats(s, 2));
  kernels::conv2d(s, x.data(), w.data(), {}, ConvOutput{concat.data() + offset * plane}, ws.data(), ws.size(), 2);
  for (std::int64_t c = 0; c < total_channels; ++c) {
    for (std::int64_t p = 0; p < plane; ++p) {
      const float v = concat[c * plane + p];
      if (c < offset || c >= offset + s.out_channels) {
        ASSERT_EQ(v, 42.0f) << "channel " << c << " outside the slice was written";
      } else {
        ASSERT_NEAR(v, expected[(c - offset) * plane + p], 1e-4);
      }
    }
  }
}

std::string describe(const ConvTranspose2dShape& s) {
  return "c" + std::to_string(s.in_channels) + "->" + std::to_string(s.out_channels) + " " + std::to_string(s.in_h) +
         "x" + std::to_string(s.in_w) + " k" + std::to_string(s.kernel_h) + "x" + std::to_string(s.kernel_w) + " s" +
         std::to_string(s.stride_h) + "," + std::to_string(s.stride_w) + " p" + std::to_string(s.pad_h) + "," +
         std::to_string(s.pad_w) + " op" + std::to_string(s.output_pad_h) + "," + std::to_string(s.output_pad_w);
}

TEST_P(ConvIsaTest, ConvTranspose2dMatchesScatterReference) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(11);
  const std::int64_t strides[][2] = {{1, 2}, {2, 2}};
  int checked = 0;
  for (std::int64_t k : {2, 3, 4}) {
    for (const auto& st : strides) {
      for (std::int64_t pad : {0, 1}) {
        for (std::int64_t out_pad : {0, 1}) {
          ConvTranspose2dShape s;
          s.batch = 2, s.in_channels = 9, s.out_channels = 5, s.in_h = 3, s.in_w = 7;
          s.kernel_h = k, s.kernel_w = k, s.stride_h = st[0], s.stride_w = st[1];
          s.pad_h = s.pad_w = pad;
          s.output_pad_w = out_pad;
          s.output_pad_h = st[0] > 1 ? out_pad : 0;
          const std::int64_t out_count = s.batch * s.out_channels * s.out_h() * s.out_w();
          const std::vector<float> x = test::random_floats(s.batch * s.in_channels * s.in_h * s.in_w, rng);
          const std::vector<float> w = test::random_floats(s.in_channels * s.out_channels * k * k, rng);
          const std::vector<float> b = test::random_floats(s.out_channels, rng);
          const ConvEpilogue e{b.data(), nullptr, (k + pad) % 2 == 0};
          std::vector<float> expected(out_count), abs_sum(out_count);
          kernels::reference::conv_transpose2d(s, x.data(), w.data(), e, expected.data());
          const std::vector<float> ax = absolute(x), aw = absolute(w), ab = absolute(b);
          kernels::reference::conv_transpose2d(s, ax.data(), aw.data(), {ab.data(), nullptr, false}, abs_sum.data());
          for (int threads : {1, 2}) {
            std::vector<float> got(out_count, -9.0f);
            AlignedBuffer ws(kernels::conv_transpose2d_workspace_floats(s, threads));
            kernels::conv_transpose2d(s, x.data(), w.data(), e, ConvOutput{got.data()}, ws.data(), ws.size(), threads);
            // Each output sums at most in_c * kh * kw products.
            expect_within_bound(got, expected, abs_sum, s.in_channels * k * k,
                                describe(s) + " " + test::isa_label(GetParam(), threads));
          }
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 24);
}

INSTANTIATE_TEST_SUITE_P(AllSupportedIsas, ConvIsaTest, ::testing::ValuesIn(kernels::supported_isas()),
                         [](const auto& info) { return std::string(kernels::isa_name(info.param)); });

TEST(ConvShapes, OutputSizesFollowPyTorch) {
  // Hand-computed from PyTorch's formulas: floor((in + 2p - k) / s) + 1 and (in - 1) s - 2p + k + op.
  Conv2dShape c;
  c.in_h = 64, c.in_w = 512, c.kernel_h = c.kernel_w = 3, c.stride_w = 2, c.pad_h = c.pad_w = 1;
  EXPECT_EQ(c.out_h(), 64);
  EXPECT_EQ(c.out_w(), 256);
  c.in_w = 511;
  EXPECT_EQ(c.out_w(), 256);
  ConvTranspose2dShape t;
  t.in_h = 64, t.in_w = 128, t.kernel_h = 1, t.kernel_w = 4, t.stride_w = 2, t.pad_w = 1;
  EXPECT_EQ(t.out_h(), 64);
  EXPECT_EQ(t.out_w(), 256);
  t.kernel_w = 3, t.output_pad_w = 1;
  EXPECT_EQ(t.out_w(), 256);
}

TEST(ConvShapes, EmptyDimensionsAreHandled) {
  std::mt19937 rng(3);
  // No input channels: the output is just the epilogue of zero.
  Conv2dShape s;
  s.in_channels = 0, s.out_channels = 3, s.in_h = 2, s.in_w = 2;
  const std::vector<float> b = {1.0f, -2.0f, 3.0f};
  std::vector<float> out(12, -9.0f);
  AlignedBuffer ws(kernels::conv2d_workspace_floats(s, 2));
  kernels::conv2d(s, nullptr, nullptr, {b.data(), nullptr, true}, {out.data()}, ws.data(), ws.size(), 2);
  for (int c = 0; c < 3; ++c) {
    for (int p = 0; p < 4; ++p) EXPECT_EQ(out[c * 4 + p], std::max(0.0f, b[c]));
  }
  // An empty batch writes nothing.
  s.batch = 0;
  std::vector<float> untouched(4, 5.0f);
  EXPECT_NO_THROW(kernels::conv2d(s, nullptr, nullptr, {}, {untouched.data()}, ws.data(), ws.size(), 1));
  EXPECT_EQ(untouched[0], 5.0f);
}

TEST(ConvShapes, RejectsImpossibleShapesAndSmallWorkspaces) {
  Conv2dShape s;
  s.in_channels = 2, s.out_channels = 2, s.in_h = 2, s.in_w = 2, s.kernel_h = s.kernel_w = 3;
  EXPECT_THROW(kernels::conv2d_workspace_floats(s, 1), std::invalid_argument);
  s.pad_h = s.pad_w = 1;
  s.stride_w = 0;
  EXPECT_THROW(kernels::conv2d_workspace_floats(s, 1), std::invalid_argument);
  s.stride_w = 1;
  std::vector<float> x(8), w(36), out(8);
  AlignedBuffer ws(kernels::conv2d_workspace_floats(s, 1));
  EXPECT_THROW(kernels::conv2d(s, x.data(), w.data(), {}, {out.data()}, ws.data(), ws.size() - 1, 1),
               std::invalid_argument);
  ConvTranspose2dShape t;
  t.in_channels = 1, t.out_channels = 1, t.in_h = 2, t.in_w = 2, t.kernel_h = t.kernel_w = 2, t.stride_w = 2;
  t.output_pad_w = 2;  // PyTorch requires output_padding < stride
  try {
    kernels::conv_transpose2d_workspace_floats(t, 1);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("output_padding"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lasernet
