#include "lasernet/kernels/conv_implementations.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/reference.h"
#include "lasernet/kernels/reorder.h"
#include "test_support.h"

namespace lasernet {
namespace {

using kernels::AlignedBuffer;
using kernels::Bf16;
using kernels::ConvImplementation;
using kernels::ConvLayer;
using kernels::ConvTensors;
using kernels::DType;
using kernels::Layout;

struct Case {
  ConvLayer layer;
  bool bias, residual, relu;
  // Extra channels around the tensors' own, as a slice of a concatenation has.
  std::int64_t input_extra, output_extra;
};

std::string describe(const Case& c) {
  const kernels::ConvTranspose2dShape& s = c.layer.window;
  return std::string(c.layer.transposed ? "transposed " : "") + "c" + std::to_string(s.in_channels) + "->" +
         std::to_string(s.out_channels) + " " + std::to_string(s.in_h) + "x" + std::to_string(s.in_w) + " k" +
         std::to_string(s.kernel_h) + "x" + std::to_string(s.kernel_w) + " s" + std::to_string(s.stride_h) + "," +
         std::to_string(s.stride_w) + " p" + std::to_string(s.pad_h) + "," + std::to_string(s.pad_w) +
         (c.bias ? " bias" : "") + (c.residual ? " residual" : "") + (c.relu ? " relu" : "") + " strides +" +
         std::to_string(c.input_extra) + "/+" + std::to_string(c.output_extra);
}

Case conv_case(std::int64_t cin, std::int64_t cout, std::int64_t h, std::int64_t w, std::int64_t k,
               std::int64_t stride_w, bool residual) {
  Case c{};
  c.layer.window.in_channels = cin, c.layer.window.out_channels = cout;
  c.layer.window.in_h = h, c.layer.window.in_w = w;
  c.layer.window.kernel_h = c.layer.window.kernel_w = k;
  c.layer.window.pad_h = c.layer.window.pad_w = k / 2;
  c.layer.window.stride_w = stride_w;
  c.bias = true, c.residual = residual, c.relu = true;
  return c;
}

// The case reading and writing channel slices of wider tensors, as a concatenation's are.
Case sliced(Case c, std::int64_t input_extra, std::int64_t output_extra) {
  c.input_extra = input_extra, c.output_extra = output_extra;
  return c;
}

// LaserNet's up-sampling: kernel (1, 2s), stride (1, s), padding as network_spec sets it.
Case upsample_case(std::int64_t cin, std::int64_t cout, std::int64_t h, std::int64_t w, std::int64_t kernel_w,
                   std::int64_t stride_w) {
  Case c{};
  c.layer.transposed = true;
  c.layer.window.in_channels = cin, c.layer.window.out_channels = cout;
  c.layer.window.in_h = h, c.layer.window.in_w = w;
  c.layer.window.kernel_w = kernel_w, c.layer.window.stride_w = stride_w;
  const std::int64_t excess = kernel_w - stride_w;
  c.layer.window.pad_w = (excess + 1) / 2;
  c.layer.window.output_pad_w = 2 * c.layer.window.pad_w - excess;
  c.bias = true, c.relu = true;
  return c;
}

std::vector<Case> cases() {
  std::vector<Case> out = {
      // Each of LaserNet's kinds of convolution, at a reduced width, with channel counts that are
      // and are not whole vectors (8 on AVX2, 16 on AVX-512) and blocks (32 / 64).
      conv_case(64, 64, 3, 37, 3, 1, true),
      conv_case(64, 128, 2, 40, 3, 2, false),
      conv_case(192, 128, 2, 19, 3, 1, false),
      conv_case(64, 128, 3, 21, 1, 2, false),
      conv_case(5, 64, 4, 23, 3, 1, false),
      conv_case(128, 43, 2, 30, 1, 1, false),
      conv_case(17, 9, 3, 11, 3, 1, true),
      conv_case(3, 70, 5, 7, 5, 2, true),
      conv_case(1, 1, 1, 1, 3, 1, false),
      upsample_case(128, 64, 2, 15, 4, 2),
      // 1x1 layers without padding run as one row of every pixel; those of 6 channels or fewer
      // keep their weights in registers on AVX-512 (the first layer's projection is 5 -> 64).
      conv_case(5, 64, 4, 23, 1, 1, true),
      sliced(conv_case(6, 70, 3, 9, 1, 1, false), 3, 5),
      sliced(conv_case(3, 44, 2, 13, 1, 1, true), 2, 1),
      conv_case(7, 40, 3, 22, 1, 2, true),
      upsample_case(64, 128, 2, 9, 8, 4),
      upsample_case(13, 21, 3, 5, 3, 2),
      // A window of 81 taps, more than a table on the stack would hold: the tap tables are the
      // caller's workspace, sized by the window.
      conv_case(6, 20, 10, 14, 9, 1, true),
  };
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coin(0, 1), small(1, 40), extra(0, 5);
  for (int i = 0; i < 40; ++i) {
    Case c{};
    auto& s = c.layer.window;
    c.layer.transposed = i % 4 == 3;
    s.in_channels = small(rng), s.out_channels = small(rng);
    s.in_h = 1 + coin(rng) * 3, s.in_w = 1 + small(rng) % 20;
    s.kernel_h = 1 + small(rng) % 3, s.kernel_w = 1 + small(rng) % 4;
    s.stride_h = 1 + coin(rng), s.stride_w = 1 + small(rng) % 3;
    s.pad_h = small(rng) % s.kernel_h, s.pad_w = small(rng) % s.kernel_w;
    if (c.layer.transposed) {
      s.output_pad_h = s.stride_h > 1 ? coin(rng) : 0, s.output_pad_w = s.stride_w > 1 ? coin(rng) : 0;
      if (s.output_pad_h >= s.stride_h) s.output_pad_h = 0;
      if (s.output_pad_w >= s.stride_w) s.output_pad_w = 0;
    }
    if (s.in_h + 2 * s.pad_h < s.kernel_h) s.pad_h = (s.kernel_h - s.in_h + 1) / 2;
    if (s.in_w + 2 * s.pad_w < s.kernel_w) s.pad_w = (s.kernel_w - s.in_w + 1) / 2;
    if (c.layer.out_h() <= 0 || c.layer.out_w() <= 0) continue;
    // No exporter or pass fuses a residual into a transposed convolution; the GEMM one refuses it.
    c.bias = coin(rng), c.residual = !c.layer.transposed && coin(rng), c.relu = coin(rng);
    c.input_extra = extra(rng), c.output_extra = extra(rng);
    out.push_back(c);
  }
  return out;
}

// The layout an implementation reads, written from a dense NCHW sample by plain loops.
std::vector<float> to_layout(const std::vector<float>& nchw, std::int64_t c, std::int64_t h, std::int64_t w,
                             Layout layout, std::int64_t stride, float filler) {
  if (layout == Layout::kNchw) return nchw;
  std::vector<float> out(static_cast<std::size_t>(h * w * stride), filler);
  for (std::int64_t ch = 0; ch < c; ++ch)
    for (std::int64_t p = 0; p < h * w; ++p) out[p * stride + ch] = nchw[ch * h * w + p];
  return out;
}

struct Result {
  std::vector<float> nchw;  // the output read back as a dense NCHW sample
  bool fillers_intact = true;
};

constexpr float kFiller = 1234.5f;

Result run(const ConvImplementation& impl, const Case& c, const std::vector<float>& x_nchw,
           const std::vector<float>& weight, const std::vector<float>& bias, const std::vector<float>& res_nchw,
           int threads) {
  const auto& s = c.layer.window;
  const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
  const bool nhwc = impl.layout == Layout::kNhwc;
  const std::int64_t in_stride = s.in_channels + (nhwc ? c.input_extra : 0);
  const std::int64_t out_stride = s.out_channels + (nhwc ? c.output_extra : 0);
  const std::vector<float> x = to_layout(x_nchw, s.in_channels, s.in_h, s.in_w, impl.layout, in_stride, kFiller);
  const std::vector<float> res = to_layout(res_nchw, s.out_channels, oh, ow, impl.layout, out_stride, kFiller);
  AlignedBuffer packed(impl.packed_floats(c.layer));
  impl.pack(c.layer, weight.data(), c.bias ? bias.data() : nullptr, packed.data());
  AlignedBuffer workspace(impl.workspace_floats(c.layer, threads));
  std::vector<float> y(static_cast<std::size_t>(nhwc ? oh * ow * out_stride : s.out_channels * oh * ow), kFiller);
  ConvTensors t;
  t.input = x.data(), t.input_stride = in_stride;
  if (c.residual) t.residual = res.data(), t.residual_stride = out_stride;
  t.relu = c.relu;
  t.output = y.data(), t.output_stride = out_stride;
  impl.run(c.layer, packed.data(), t, workspace.data(), workspace.size(), threads);
  Result r;
  r.nchw.resize(static_cast<std::size_t>(s.out_channels * oh * ow));
  for (std::int64_t ch = 0; ch < s.out_channels; ++ch)
    for (std::int64_t p = 0; p < oh * ow; ++p)
      r.nchw[ch * oh * ow + p] = nhwc ? y[p * out_stride + ch] : y[ch * oh * ow + p];
  if (nhwc)
    for (std::int64_t p = 0; p < oh * ow; ++p)
      for (std::int64_t ch = s.out_channels; ch < out_stride; ++ch)
        r.fillers_intact = r.fillers_intact && y[p * out_stride + ch] == kFiller;
  return r;
}

// The NCHW reference of conv_reference.cpp, independent of every implementation's code.
std::vector<float> reference_output(const Case& c, const std::vector<float>& x, const std::vector<float>& weight,
                                    const std::vector<float>& bias, const std::vector<float>& res) {
  kernels::ConvEpilogue e;
  e.bias = c.bias ? bias.data() : nullptr;
  e.residual = c.residual ? res.data() : nullptr;
  e.relu = false;
  std::vector<float> y(static_cast<std::size_t>(c.layer.window.out_channels * c.layer.out_h() * c.layer.out_w()));
  if (c.layer.transposed) {
    kernels::reference::conv_transpose2d(c.layer.window, x.data(), weight.data(), e, y.data());
  } else {
    kernels::reference::conv2d(c.layer.conv_shape(), x.data(), weight.data(), e, y.data());
  }
  return y;
}

std::vector<float> absolute(std::vector<float> v) {
  for (float& x : v) x = std::fabs(x);
  return v;
}

// Every direct implementation on every ISA that runs it, at 1 and 2 threads, against the NCHW
// reference: the results may differ only by float rounding in another summation order, so each
// element is held to the forward error bound of its dot product (in_c * taps products, plus bias
// and residual) applied to the same computation on absolute values. Winograd's transforms round
// more, and winograd_test.cpp holds it to their bound.
TEST(ConvImplementations, MatchTheReferenceOnEveryIsaAndThreadCount) {
  std::mt19937 rng(11);
  int checked = 0;
  for (const Case& c : cases()) {
    const auto& s = c.layer.window;
    const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
    const auto x = test::random_floats(static_cast<std::size_t>(s.in_channels * s.in_h * s.in_w), rng);
    const auto weight = test::random_floats(c.layer.weight_floats(), rng);
    const auto bias = test::random_floats(static_cast<std::size_t>(s.out_channels), rng);
    const auto res = test::random_floats(static_cast<std::size_t>(s.out_channels * oh * ow), rng);
    const std::vector<float> pre_relu = reference_output(c, x, weight, bias, res);
    const std::vector<float> bound_basis =
        reference_output(c, absolute(x), absolute(weight), absolute(bias), absolute(res));
    const std::int64_t terms = s.in_channels * s.kernel_h * s.kernel_w;
    for (const ConvImplementation& impl : kernels::conv_implementations()) {
      if (impl.activations != DType::kF32 || test::is_winograd(impl)) continue;
      for (kernels::Isa isa : kernels::supported_isas()) {
        test::ScopedIsa cap(isa);
        if (!kernels::usable(impl, c.layer)) continue;
        std::vector<float> first;
        for (int threads : {1, 2}) {
          const std::string what = describe(c) + " on " + impl.name + " " + test::isa_label(isa, threads);
          const Result r = run(impl, c, x, weight, bias, res, threads);
          ASSERT_TRUE(r.fillers_intact) << what << ": wrote outside its channel slice";
          for (std::size_t i = 0; i < r.nchw.size(); ++i) {
            const float expected = c.relu && pre_relu[i] < 0.0f ? 0.0f : pre_relu[i];
            ASSERT_NEAR(r.nchw[i], expected, test::dot_error_bound(terms, bound_basis[i], 2)) << what << " at " << i;
          }
          if (first.empty()) {
            first = r.nchw;
          } else {
            ASSERT_EQ(first, r.nchw) << what << ": differs from 1 thread";
          }
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 200);
}

// XNNPACK's naming: algorithm, activation type, tile (pixels x channels) and ISA, or the layout
// for the generic ones; unique, so a profile line names one variant.
TEST(ConvImplementations, EveryEntryIsNamedByItsTypeTileAndIsa) {
  const std::map<DType, std::string> type_token = {{DType::kF32, "f32"}, {DType::kBf16, "bf16"}, {DType::kU8, "u8s8"}};
  std::set<std::string> names;
  for (const ConvImplementation& impl : kernels::conv_implementations()) {
    const std::string name = impl.name;
    EXPECT_TRUE(names.insert(name).second) << name << " is listed twice";
    const std::string token = "_" + type_token.at(impl.activations) + "_";
    EXPECT_NE(name.find(token), std::string::npos) << name << " does not state " << token;
    if (name.rfind("brgemm_", 0) == 0 || test::is_winograd(impl)) {
      // A tile (a batch-reduce GEMM's pixels x channels, Winograd's output tile) and the ISA it
      // needs: the name ends with the level its features reach.
      EXPECT_THAT(name, ::testing::ContainsRegex("_[0-9]+x[0-9]+_[a-z0-9_]+$")) << name;
      EXPECT_NE(impl.features, 0u) << name;
    } else {
      EXPECT_EQ(impl.features, 0u) << name << " needs features but is not a tile";
      EXPECT_THAT(name, ::testing::EndsWith(std::string("_") + kernels::layout_name(impl.layout)));
    }
  }
  EXPECT_GE(names.size(), 3u);
}

// The list's order decides, and the ISA limit and feature mask decide what is in reach: under each
// level the choice is the first entry whose features are all active, and it needs that level's
// features (not a higher one's). Asked of the list rather than by name, so a new variant placed
// first is what the CPU gets.
TEST(ConvImplementations, TheBestUsableComesFirstAndTheIsaLimitSelectsTheOthers) {
  ConvLayer layer = conv_case(64, 64, 4, 16, 3, 1, false).layer;
  const auto first_usable = [&](const Layout* layout) {
    for (const ConvImplementation& impl : kernels::conv_implementations())
      if (impl.activations == DType::kF32 && (layout == nullptr || impl.layout == *layout) &&
          kernels::usable(impl, layer))
        return std::string(impl.name);
    return std::string("none");
  };
  const auto chosen = [&](const Layout* layout = nullptr) {
    return kernels::choose_conv_implementation(layer, DType::kF32, layout);
  };
  const Layout nhwc = Layout::kNhwc, nchw = Layout::kNchw;
  for (kernels::Isa isa : kernels::supported_isas()) {
    test::ScopedIsa cap(isa);
    for (const Layout* layout : {static_cast<const Layout*>(nullptr), &nhwc, &nchw}) {
      EXPECT_EQ(chosen(layout).name, first_usable(layout)) << kernels::isa_name(isa);
      EXPECT_EQ(chosen(layout).features & ~kernels::active_features(), 0u) << chosen(layout).name;
    }
  }
  {
    // No SIMD level: the generic NCHW GEMM, and over NHWC the reference, both needing nothing.
    test::ScopedIsa cap(kernels::Isa::kScalar);
    EXPECT_EQ(chosen().features, 0u) << chosen().name;
    EXPECT_EQ(chosen().layout, Layout::kNchw) << chosen().name;
    EXPECT_STREQ(chosen(&nhwc).name, kernels::conv_implementations().back().name);
  }
#if defined(__aarch64__)
  // NEON is every AArch64 CPU's; withholding it leaves what needs no feature.
  EXPECT_NE(chosen().features & kernels::kFeatureAsimd, 0u) << chosen().name;
  {
    test::ScopedFeatureMask mask(kernels::kFeatureAsimd);
    EXPECT_EQ(chosen().features, 0u) << chosen().name;
  }
#else
  if (kernels::detected_isa() >= kernels::Isa::kAvx2) {
    test::ScopedIsa cap(kernels::Isa::kAvx2);
    EXPECT_EQ(chosen().features, kernels::kAvx2Features) << chosen().name;
    EXPECT_EQ(chosen(&nchw).layout, Layout::kNchw) << chosen(&nchw).name;
  }
  if (kernels::detected_isa() >= kernels::Isa::kAvx512) {
    EXPECT_EQ(chosen().features, kernels::kAvx512Features) << chosen().name;
  }
  if (kernels::detected_isa() >= kernels::Isa::kAvx2) {
    // Withholding one feature of a level withholds the implementations that need it.
    test::ScopedFeatureMask mask(kernels::kFeatureFma);
    EXPECT_EQ(chosen().features, 0u) << chosen().name;
  }
#endif
  // The last entry takes any one-sample layer on any CPU.
  EXPECT_EQ(kernels::conv_implementations().back().features, 0u);
  EXPECT_EQ(kernels::conv_implementations().back().layout, Layout::kNhwc);
  layer.window.batch = 2;
  EXPECT_THROW(kernels::choose_conv_implementation(layer), std::invalid_argument);
}

TEST(ConvImplementations, Bf16IsChosenOnlyWhereItsDotProductIsActiveAndOtherwiseRefusedByName) {
  const ConvLayer layer = conv_case(64, 64, 4, 16, 3, 1, false).layer;
  if ((kernels::detected_features() & kernels::kBf16DotFeature) != 0) {
    EXPECT_EQ(kernels::choose_conv_implementation(layer, DType::kBf16).name, test::bf16_implementation());
    // fp32 never picks a bf16 implementation, even where one is listed first.
    EXPECT_EQ(kernels::choose_conv_implementation(layer, DType::kF32).name, test::best_f32_implementation(layer));
  }
  test::ScopedFeatureMask mask(kernels::kBf16DotFeature);
  try {
    kernels::choose_conv_implementation(layer, DType::kBf16);
    ADD_FAILURE() << "a bf16 implementation was chosen with " << kernels::feature_name(kernels::kBf16DotFeature)
                  << " withheld";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(test::needs(test::bf16_implementation(), kernels::kBf16DotFeature)),
              std::string::npos)
        << e.what();
  }
  const Layout nchw = Layout::kNchw;
  EXPECT_THROW(kernels::choose_conv_implementation(layer, DType::kBf16, &nchw), std::invalid_argument);
}

std::vector<Bf16> to_bf16(const std::vector<float>& v) {
  std::vector<Bf16> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = kernels::float_to_bf16(v[i]);
  return out;
}

std::vector<float> rounded_to_bf16(std::vector<float> v) {
  for (float& x : v) x = kernels::round_to_bf16(x);
  return v;
}

// A bf16 NHWC copy of a dense NCHW sample, with `filler` in the channels past `c`.
std::vector<Bf16> to_bf16_nhwc(const std::vector<float>& nchw, std::int64_t c, std::int64_t h, std::int64_t w,
                               std::int64_t stride, float filler) {
  return to_bf16(to_layout(nchw, c, h, w, Layout::kNhwc, stride, filler));
}

// The bf16 implementations against their reference twin (reference::conv_nhwc over the same bf16
// input, residual and bf16-rounded weights, in double), writing fp32 and bf16. The products of
// two bf16 values are exact in fp32, so an fp32 output may differ only by the accumulation's
// rounding: the same bound as the fp32 kernels'. A bf16 output is that value rounded once more,
// so it may also be off by half a bf16 unit in the last place, 2^-8 of its magnitude (8
// significant bits; the bound is taken at the larger magnitude the first error allows).
TEST(ConvImplementations, Bf16MatchesItsReferenceTwinOnBothOutputTypesAndThreadCounts) {
  if (!test::bf16_runs()) GTEST_SKIP() << "this CPU lacks bf16 dot products (or they are withheld)";
  std::mt19937 rng(13);
  int checked = 0;
  for (const Case& c : cases()) {
    const auto& s = c.layer.window;
    const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
    const std::int64_t in_stride = s.in_channels + c.input_extra, out_stride = s.out_channels + c.output_extra;
    const auto x = rounded_to_bf16(test::random_floats(static_cast<std::size_t>(s.in_channels * s.in_h * s.in_w), rng));
    const auto weight = rounded_to_bf16(test::random_floats(c.layer.weight_floats(), rng));
    const auto bias = test::random_floats(static_cast<std::size_t>(s.out_channels), rng);
    const auto res = rounded_to_bf16(test::random_floats(static_cast<std::size_t>(s.out_channels * oh * ow), rng));
    const std::vector<Bf16> x_nhwc = to_bf16_nhwc(x, s.in_channels, s.in_h, s.in_w, in_stride, kFiller);
    const std::vector<Bf16> res_nhwc = to_bf16_nhwc(res, s.out_channels, oh, ow, out_stride, kFiller);
    const std::vector<float> bound_basis =
        reference_output(c, absolute(x), absolute(weight), absolute(bias), absolute(res));
    const std::int64_t terms = s.in_channels * s.kernel_h * s.kernel_w;
    const std::size_t outputs = static_cast<std::size_t>(oh * ow * out_stride);

    ConvTensors t;
    t.input = x_nhwc.data(), t.input_stride = in_stride;
    if (c.residual) t.residual = res_nhwc.data(), t.residual_stride = out_stride;
    t.relu = c.relu;
    t.output_stride = out_stride;
    std::vector<float> expected(outputs, kFiller);
    t.output = expected.data();
    kernels::reference::conv_nhwc(c.layer, DType::kBf16, weight.data(), c.bias ? bias.data() : nullptr, t);

    for (const ConvImplementation& impl : kernels::conv_implementations()) {
      if (impl.activations != DType::kBf16 || !kernels::usable(impl, c.layer)) continue;
      AlignedBuffer packed(impl.packed_floats(c.layer));
      impl.pack(c.layer, weight.data(), c.bias ? bias.data() : nullptr, packed.data());
      for (DType output : {DType::kF32, DType::kBf16}) {
        std::vector<float> first;
        for (int threads : {1, 2}) {
          const std::string what = describe(c) + " on " + impl.name + " writing " + kernels::dtype_name(output) +
                                   " threads:" + std::to_string(threads);
          std::vector<float> y(outputs, kFiller);
          std::vector<Bf16> y_bf16(outputs, kernels::float_to_bf16(kFiller));
          t.output_dtype = output;
          t.output = output == DType::kF32 ? static_cast<void*>(y.data()) : static_cast<void*>(y_bf16.data());
          AlignedBuffer workspace(impl.workspace_floats(c.layer, threads));
          impl.run(c.layer, packed.data(), t, workspace.data(), workspace.size(), threads);
          if (output == DType::kBf16)
            for (std::size_t i = 0; i < outputs; ++i) y[i] = kernels::bf16_to_float(y_bf16[i]);
          for (std::int64_t p = 0; p < oh * ow; ++p) {
            for (std::int64_t ch = 0; ch < out_stride; ++ch) {
              const std::size_t i = static_cast<std::size_t>(p * out_stride + ch);
              if (ch >= s.out_channels) {
                ASSERT_EQ(y[i], output == DType::kF32 ? kFiller : kernels::round_to_bf16(kFiller))
                    << what << ": wrote outside its channel slice";
                continue;
              }
              const double accumulation = test::dot_error_bound(terms, bound_basis[ch * oh * ow + p], 2);
              const double tolerance =
                  accumulation + (output == DType::kBf16 ? std::ldexp(std::fabs(expected[i]) + accumulation, -8) : 0.0);
              ASSERT_NEAR(y[i], expected[i], tolerance) << what << " at pixel " << p << " channel " << ch;
            }
          }
          if (first.empty()) {
            first = y;
          } else {
            ASSERT_EQ(first, y) << what << ": differs from 1 thread";
          }
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 150);
}

TEST(ConvImplementations, Int8IsChosenOnlyWhereItsDotProductIsActiveAndOtherwiseRefusedByName) {
  const ConvLayer layer = conv_case(64, 64, 4, 16, 3, 1, false).layer;
  if ((kernels::detected_features() & kernels::kInt8DotFeature) != 0) {
    EXPECT_EQ(kernels::choose_conv_implementation(layer, DType::kU8).name, test::int8_implementation());
    EXPECT_NE(kernels::choose_conv_implementation(layer).name, test::int8_implementation());
  }
#if defined(__aarch64__)
  // Without I8MM's USMMLA, DotProd's SDOT (with its flipped activations) takes the layer.
  if ((kernels::detected_features() & kernels::kFeatureDotProd) != 0) {
    test::ScopedFeatureMask no_i8mm(kernels::kFeatureI8mm);
    EXPECT_STREQ(kernels::choose_conv_implementation(layer, DType::kU8).name, "brgemm_u8s8_4x16_neon_dotprod");
  }
#endif
  test::ScopedFeatureMask mask(kernels::kInt8DotFeature);
  try {
    kernels::choose_conv_implementation(layer, DType::kU8);
    ADD_FAILURE() << "an int8 implementation was chosen with " << kernels::feature_name(kernels::kInt8DotFeature)
                  << " withheld";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(test::needs(test::int8_implementation(), kernels::kInt8DotFeature)),
              std::string::npos)
        << e.what();
  }
}

// Per output channel, the largest weight maps to +-127 and every weight to the nearest multiple
// of the scale, by hand on a 2-channel layer; an input channel's scale multiplies its weights
// first.
TEST(ConvImplementations, QuantizeConvWeightsIsSymmetricPerOutputChannel) {
  ConvLayer layer;
  layer.window.in_channels = 2, layer.window.out_channels = 2;
  layer.window.in_h = layer.window.in_w = 1;
  const std::vector<float> weight = {0.5f, -1.27f, 0.0f, 0.0f};  // [out][in]: channel 1 is all zeros
  std::vector<float> integers(4), scales(2);
  kernels::quantize_conv_weights(layer, weight.data(), nullptr, integers.data(), scales.data());
  EXPECT_FLOAT_EQ(scales[0], 0.01f);
  EXPECT_EQ(integers[0], 50.0f);
  EXPECT_EQ(integers[1], -127.0f);
  EXPECT_EQ(scales[1], 1.0f);
  EXPECT_EQ(integers[2], 0.0f);
  // Input channel 0 worth 4 units: its weight 0.5 becomes 2.0, now the largest of the row.
  const std::vector<float> input_scales = {4.0f, 1.0f};
  kernels::quantize_conv_weights(layer, weight.data(), input_scales.data(), integers.data(), scales.data());
  EXPECT_FLOAT_EQ(scales[0], 2.0f / 127.0f);
  EXPECT_EQ(integers[0], 127.0f);
  EXPECT_EQ(integers[1], -81.0f);  // -1.27 / (2 / 127) = -80.6
  // Transposed weights are [in][out]: the scale follows the output channel, the second index.
  layer.transposed = true;
  const std::vector<float> transposed = {0.5f, 0.0f, -1.27f, 2.54f};
  kernels::quantize_conv_weights(layer, transposed.data(), nullptr, integers.data(), scales.data());
  EXPECT_FLOAT_EQ(scales[0], 0.01f);
  EXPECT_FLOAT_EQ(scales[1], 0.02f);
  EXPECT_EQ(integers[2], -127.0f);
  EXPECT_EQ(integers[3], 127.0f);
}

template <typename T>
std::vector<T> random_integers(std::size_t n, int lo, int hi, std::mt19937& rng) {
  std::uniform_int_distribution<int> dist(lo, hi);
  std::vector<T> v(n);
  for (T& x : v) x = static_cast<T>(dist(rng));
  return v;
}

// An NHWC copy of a dense NCHW sample of integers, with `filler` in the channels past `c`.
template <typename T>
std::vector<T> integers_nhwc(const std::vector<T>& nchw, std::int64_t c, std::int64_t h, std::int64_t w,
                             std::int64_t stride, T filler) {
  std::vector<T> out(static_cast<std::size_t>(h * w * stride), filler);
  for (std::int64_t ch = 0; ch < c; ++ch)
    for (std::int64_t p = 0; p < h * w; ++p) out[p * stride + ch] = nchw[ch * h * w + p];
  return out;
}

// The int8 implementation against its twin, reference::conv_nhwc_int8, writing u8, s8 and fp32
// with u8 and s8 residuals and per-channel scales: the sums are exact integers in both and the
// epilogues perform the same fp32 operations, so the outputs must be equal, bit for bit. The twin
// itself is checked against the fp32 definition (reference::conv_nhwc in double over the input's
// integers, the dequantized weights, integers x channel scale, and the dequantized residual): its
// fp32 output differs from that only by the epilogue's roundings, the sum to fp32, two FMAs and
// the dequantized weights' and residual's own rounding, each at most 2^-24 of the magnitude
// reached (4 units in all, doubled for the magnitudes the absolute-value basis adds).
TEST(ConvImplementations, Int8MatchesItsReferenceTwinExactlyAndTheFp32DefinitionWithinItsRoundings) {
  const bool runs_int8 = test::int8_runs();
  std::mt19937 rng(17);
  int checked = 0;
  for (Case c : cases()) {
    const auto& s = c.layer.window;
    const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
    const std::int64_t in_stride = s.in_channels + c.input_extra, out_stride = s.out_channels + c.output_extra;
    const std::size_t outputs = static_cast<std::size_t>(oh * ow * out_stride);
    // Scales of a few orders of magnitude apart, per channel.
    const auto input_scale = test::random_floats(static_cast<std::size_t>(s.in_channels), rng, 0.002f, 0.2f);
    const auto residual_scale = test::random_floats(static_cast<std::size_t>(s.out_channels), rng, 0.002f, 0.2f);
    const auto output_scale = test::random_floats(static_cast<std::size_t>(s.out_channels), rng, 0.005f, 0.05f);
    c.layer.quantization = {input_scale.data(), residual_scale.data(), output_scale.data()};
    const auto x =
        random_integers<std::uint8_t>(static_cast<std::size_t>(s.in_channels * s.in_h * s.in_w), 0, 255, rng);
    const auto weight = test::random_floats(c.layer.weight_floats(), rng);
    const auto bias = test::random_floats(static_cast<std::size_t>(s.out_channels), rng);
    std::vector<float> integers(weight.size()), channel_scale(static_cast<std::size_t>(s.out_channels));
    kernels::quantize_conv_weights(c.layer, weight.data(), input_scale.data(), integers.data(), channel_scale.data());
    const std::vector<std::uint8_t> x_nhwc =
        integers_nhwc(x, s.in_channels, s.in_h, s.in_w, in_stride, std::uint8_t{77});

    for (DType residual_type : {DType::kU8, DType::kS8}) {
      if (!c.residual && residual_type == DType::kS8) continue;
      const int lo = residual_type == DType::kS8 ? -128 : 0, hi = residual_type == DType::kS8 ? 127 : 255;
      const auto res = random_integers<std::int16_t>(static_cast<std::size_t>(s.out_channels * oh * ow), lo, hi, rng);
      std::vector<std::uint8_t> res_nhwc(static_cast<std::size_t>(oh * ow * out_stride), 91);
      for (std::int64_t ch = 0; ch < s.out_channels; ++ch)
        for (std::int64_t p = 0; p < oh * ow; ++p)
          res_nhwc[p * out_stride + ch] = static_cast<std::uint8_t>(res[ch * oh * ow + p]);  // s8 as its bits

      ConvTensors t;
      t.input = x_nhwc.data(), t.input_stride = in_stride;
      if (c.residual) t.residual = res_nhwc.data(), t.residual_stride = out_stride, t.residual_dtype = residual_type;
      t.relu = c.relu;
      t.output_stride = out_stride;
      const float* bias_or_null = c.bias ? bias.data() : nullptr;

      // The twin against the fp32 definition.
      std::vector<float> twin(outputs, kFiller);
      t.output = twin.data(), t.output_dtype = DType::kF32;
      kernels::reference::conv_nhwc_int8(c.layer, integers.data(), channel_scale.data(), bias_or_null, t);
      {
        std::vector<float> x_real(x_nhwc.size()), res_real(res_nhwc.size(), 0.0f), w_real(weight.size());
        for (std::size_t i = 0; i < x_nhwc.size(); ++i) x_real[i] = x_nhwc[i];
        for (std::size_t i = 0; i < res_nhwc.size(); ++i) {
          const std::int64_t ch = static_cast<std::int64_t>(i) % out_stride;
          res_real[i] = (residual_type == DType::kS8 ? static_cast<float>(static_cast<std::int8_t>(res_nhwc[i]))
                                                     : static_cast<float>(res_nhwc[i])) *
                        (ch < s.out_channels ? residual_scale[ch] : 0.0f);
        }
        const std::int64_t per_channel =
            static_cast<std::int64_t>(weight.size()) / std::max<std::int64_t>(s.out_channels, 1);
        for (std::size_t i = 0; i < weight.size(); ++i) {
          const std::int64_t co = c.layer.transposed
                                      ? (static_cast<std::int64_t>(i) / (s.kernel_h * s.kernel_w)) % s.out_channels
                                      : static_cast<std::int64_t>(i) / per_channel;
          w_real[i] = static_cast<float>(static_cast<double>(integers[i]) * channel_scale[co]);
        }
        ConvTensors d = t;
        d.input = x_real.data();
        if (c.residual) d.residual = res_real.data();
        std::vector<float> definition(outputs, kFiller), magnitude(outputs, kFiller);
        d.output = definition.data();
        kernels::reference::conv_nhwc(c.layer, DType::kF32, w_real.data(), bias_or_null, d);
        std::vector<float> bias_abs(bias.size());
        for (std::size_t i = 0; i < bias.size(); ++i) bias_abs[i] = std::fabs(bias[i]);
        for (float& v : w_real) v = std::fabs(v);
        for (float& v : res_real) v = std::fabs(v);
        d.residual = c.residual ? res_real.data() : nullptr;
        d.relu = false;
        d.output = magnitude.data();
        kernels::reference::conv_nhwc(c.layer, DType::kF32, w_real.data(), c.bias ? bias_abs.data() : nullptr, d);
        for (std::size_t i = 0; i < outputs; ++i) {
          if (static_cast<std::int64_t>(i) % out_stride >= s.out_channels) {
            ASSERT_EQ(twin[i], kFiller) << describe(c) << ": the twin wrote outside its channel slice";
            continue;
          }
          ASSERT_NEAR(twin[i], definition[i], 8.0 * test::kFloatUnitRoundoff * magnitude[i] + 1e-30)
              << describe(c) << " twin against the definition at " << i;
        }
      }
      if (!runs_int8) continue;
      const ConvImplementation& impl = kernels::choose_conv_implementation(c.layer, DType::kU8);
      AlignedBuffer packed(impl.packed_floats(c.layer));
      impl.pack(c.layer, weight.data(), bias_or_null, packed.data());
      for (DType output : {DType::kU8, DType::kS8, DType::kF32}) {
        std::vector<std::uint8_t> expected_bytes(outputs * 4, 0xA5), first;
        t.output_dtype = output;
        t.output = expected_bytes.data();
        kernels::reference::conv_nhwc_int8(c.layer, integers.data(), channel_scale.data(), bias_or_null, t);
        for (int threads : {1, 2}) {
          const std::string what = describe(c) + " residual " + kernels::dtype_name(residual_type) + " writing " +
                                   kernels::dtype_name(output) + " threads:" + std::to_string(threads);
          std::vector<std::uint8_t> y(outputs * 4, 0xA5);
          t.output = y.data();
          AlignedBuffer workspace(impl.workspace_floats(c.layer, threads));
          impl.run(c.layer, packed.data(), t, workspace.data(), workspace.size(), threads);
          // Bytes past the output, and each pixel's channels past the slice, keep the filler.
          ASSERT_EQ(y, expected_bytes) << what;
          ++checked;
        }
      }
    }
  }
  if (runs_int8) {
    EXPECT_GT(checked, 250);
  }
}

TEST(ConvImplementations, RefuseStridesNarrowerThanTheChannels) {
  Case c = conv_case(8, 8, 2, 4, 3, 1, false);
  const std::vector<float> scales(8, 0.5f);
  c.layer.quantization = {scales.data(), scales.data(), scales.data()};  // what the int8 implementation packs
  for (const ConvImplementation& impl : kernels::conv_implementations()) {
    if (impl.layout != Layout::kNhwc || !kernels::usable(impl, c.layer)) continue;
    AlignedBuffer packed(impl.packed_floats(c.layer)), x(64), y(64);
    const std::vector<float> weight(c.layer.weight_floats(), 0.5f);
    impl.pack(c.layer, weight.data(), nullptr, packed.data());
    ConvTensors t;
    t.input = x.data(), t.input_stride = 7;
    t.output = y.data(), t.output_stride = 8;
    try {
      impl.run(c.layer, packed.data(), t, nullptr, 0, 1);
      ADD_FAILURE() << impl.name << " took an input stride of 7 for 8 channels";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("input 7"), std::string::npos) << e.what();
    }
  }
}

TEST(Reorder, LayoutChangesAreExactInverses) {
  std::mt19937 rng(3);
  const std::int64_t c = 5, h = 3, w = 7, stride = 9;
  const auto x = test::random_floats(static_cast<std::size_t>(c * h * w), rng);
  std::vector<float> nhwc(static_cast<std::size_t>(h * w * stride), kFiller), back(x.size());
  kernels::reorder(x.data(), {Layout::kNchw, DType::kF32, 0}, nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, c, h,
                   w, 2);
  EXPECT_EQ(nhwc, to_layout(x, c, h, w, Layout::kNhwc, stride, kFiller));
  kernels::reorder(nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, back.data(), {Layout::kNchw, DType::kF32, 0}, c,
                   h, w, 2);
  EXPECT_EQ(back, x);
  EXPECT_THROW(kernels::reorder(x.data(), {Layout::kNchw, DType::kF32, 0}, nhwc.data(),
                                {Layout::kNhwc, DType::kF32, c - 1}, c, h, w, 1),
               std::invalid_argument);
}

// To bf16 each element is float_to_bf16 of its value (checked bit for bit against the
// instruction by Bf16.TheKernelsStoreRoundsExactlyAsFloatToBf16); back to fp32 it is exact.
TEST(Reorder, ConvertsToBf16ByRoundingAndBackExactly) {
  std::mt19937 rng(5);
  const std::int64_t c = 6, h = 2, w = 5, stride = 8;
  auto x = test::random_floats(static_cast<std::size_t>(c * h * w), rng, -300.0f, 300.0f);
  x[0] = std::nanf("");
  std::vector<Bf16> nhwc(static_cast<std::size_t>(h * w * stride), 7);
  kernels::reorder(x.data(), {Layout::kNchw, DType::kF32, 0}, nhwc.data(), {Layout::kNhwc, DType::kBf16, stride}, c, h,
                   w, 2);
  std::vector<float> back(x.size());
  kernels::reorder(nhwc.data(), {Layout::kNhwc, DType::kBf16, stride}, back.data(), {Layout::kNchw, DType::kF32, 0}, c,
                   h, w, 2);
  EXPECT_TRUE(std::isnan(back[0]));
  for (std::int64_t ch = 0; ch < c; ++ch)
    for (std::int64_t p = 0; p < h * w; ++p) {
      const std::size_t i = static_cast<std::size_t>(ch * h * w + p);
      if (i == 0) continue;
      ASSERT_EQ(nhwc[p * stride + ch], kernels::float_to_bf16(x[i]));
      // Round to nearest: within half a unit in the last of 8 significant bits.
      ASSERT_LE(std::fabs(back[i] - x[i]), std::ldexp(std::fabs(x[i]), -8)) << i;
    }
  for (std::int64_t p = 0; p < h * w; ++p)
    for (std::int64_t ch = c; ch < stride; ++ch) ASSERT_EQ(nhwc[p * stride + ch], 7) << "wrote past the channels";
}

// To u8 and s8 each element is kernels::quantize of it with 1 / its channel's scale (the same
// function the references use), NaN, halfway cases and out-of-range values included, on the
// vectorized NHWC path (16 channels at a time and a tail) and the plain one (to NCHW); back to
// fp32 it is q * scale exactly.
TEST(Reorder, QuantizesPerChannelExactlyAsQuantizeAndDequantizesExactly) {
  const std::int64_t c = 37, h = 2, w = 5, stride = 40;
  std::mt19937 rng(23);
  std::vector<float> scales = test::random_floats(static_cast<std::size_t>(c), rng, 0.01f, 0.5f);
  std::vector<float> x = test::random_floats(static_cast<std::size_t>(c * h * w), rng, -150.0f, 150.0f);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  x[3] = nan;
  x[4] = std::numeric_limits<float>::infinity();
  x[5] = -std::numeric_limits<float>::infinity();
  // Halfway between two steps of channel 6 and of channel 7: round to even.
  x[6 * h * w] = 2.5f * scales[6];
  x[7 * h * w + 1] = -3.5f * scales[7];
  const std::vector<float> x_nhwc = to_layout(x, c, h, w, Layout::kNhwc, stride, 0.0f);
  for (DType type : {DType::kU8, DType::kS8}) {
    std::vector<std::uint8_t> q(static_cast<std::size_t>(h * w * stride), 0xA5),
        q_nchw(static_cast<std::size_t>(c * h * w));
    kernels::reorder(x_nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, q.data(),
                     {Layout::kNhwc, type, stride, scales.data()}, c, h, w, 2);
    kernels::reorder(x_nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, q_nchw.data(),
                     {Layout::kNchw, type, 0, scales.data()}, c, h, w, 1);
    for (std::int64_t ch = 0; ch < c; ++ch) {
      for (std::int64_t p = 0; p < h * w; ++p) {
        const float v = x[ch * h * w + p];
        const float expected = kernels::quantize(v, 1.0f / scales[ch], type);
        const auto as_value = [&](std::uint8_t bits) {
          return type == DType::kS8 ? static_cast<float>(static_cast<std::int8_t>(bits)) : static_cast<float>(bits);
        };
        ASSERT_EQ(as_value(q[p * stride + ch]), expected) << dtype_name(type) << " channel " << ch << " pixel " << p;
        ASSERT_EQ(as_value(q_nchw[ch * h * w + p]), expected) << "to NCHW";
      }
    }
    for (std::int64_t p = 0; p < h * w; ++p)
      for (std::int64_t ch = c; ch < stride; ++ch) ASSERT_EQ(q[p * stride + ch], 0xA5) << "wrote outside the slice";
    EXPECT_EQ(kernels::quantize(nan, 1.0f, type), type == DType::kU8 ? 0.0f : -128.0f);
    EXPECT_EQ(kernels::quantize(2.5f, 1.0f, type), 2.0f);
    EXPECT_EQ(kernels::quantize(3.5f, 1.0f, type), 4.0f);
    EXPECT_EQ(kernels::quantize(1e30f, 1.0f, type), type == DType::kU8 ? 255.0f : 127.0f);
    std::vector<float> back(static_cast<std::size_t>(c * h * w));
    kernels::reorder(q.data(), {Layout::kNhwc, type, stride, scales.data()}, back.data(),
                     {Layout::kNchw, DType::kF32, 0}, c, h, w, 2);
    for (std::int64_t ch = 0; ch < c; ++ch)
      for (std::int64_t p = 0; p < h * w; ++p) {
        const std::uint8_t bits = q[p * stride + ch];
        const float value =
            type == DType::kS8 ? static_cast<float>(static_cast<std::int8_t>(bits)) : static_cast<float>(bits);
        ASSERT_EQ(back[ch * h * w + p], value * scales[ch]);
      }
  }
  std::vector<float> bad(scales);
  bad[2] = 0.0f;
  std::vector<std::uint8_t> q(static_cast<std::size_t>(h * w * stride));
  EXPECT_THROW(kernels::reorder(x_nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, q.data(),
                                {Layout::kNhwc, DType::kU8, stride, bad.data()}, c, h, w, 1),
               std::invalid_argument);
  EXPECT_THROW(kernels::reorder(x_nhwc.data(), {Layout::kNhwc, DType::kF32, stride}, q.data(),
                                {Layout::kNhwc, DType::kU8, stride, nullptr}, c, h, w, 1),
               std::invalid_argument);
}

// A 1x1 convolution of a zero input writes its fp32 bias through the kernel's bf16 store
// (vcvtneps2bf16): every lane must equal float_to_bf16, ties, denormals and NaNs included, which
// is what lets the references round with float_to_bf16.
TEST(Bf16, TheKernelsStoreRoundsExactlyAsFloatToBf16) {
  if (!test::bf16_runs()) GTEST_SKIP() << "this CPU lacks bf16 dot products (or they are withheld)";
  std::mt19937 rng(17);
  std::uniform_int_distribution<std::uint32_t> any_bits;
  constexpr std::int64_t kChannels = 64 * 16;
  std::vector<float> bias(kChannels);
  for (std::size_t i = 0; i < bias.size(); ++i) {
    std::uint32_t b = any_bits(rng);
    if (i % 4 == 1) b = (b & 0xffff0000u) | 0x8000u;  // an exact tie
    if (i % 16 == 2) b &= 0x807fffffu;                // a denormal
    std::memcpy(&bias[i], &b, sizeof b);
  }
  ConvLayer layer;
  layer.window.in_channels = 2, layer.window.out_channels = kChannels;
  layer.window.in_h = 1, layer.window.in_w = 1;
  const std::vector<float> weight(layer.weight_floats(), 1.0f);
  const std::vector<Bf16> x(2, 0);
  const ConvImplementation& impl = kernels::choose_conv_implementation(layer, DType::kBf16);
  AlignedBuffer packed(impl.packed_floats(layer));
  impl.pack(layer, weight.data(), bias.data(), packed.data());
  std::vector<Bf16> y(kChannels);
  ConvTensors t;
  t.input = x.data(), t.input_stride = 2;
  t.output = y.data(), t.output_stride = kChannels, t.output_dtype = DType::kBf16;
  AlignedBuffer workspace(impl.workspace_floats(layer, 1));
  impl.run(layer, packed.data(), t, workspace.data(), workspace.size(), 1);
  for (std::int64_t i = 0; i < kChannels; ++i) {
    if (std::isnan(bias[i])) {
      ASSERT_TRUE(std::isnan(kernels::bf16_to_float(y[i]))) << i;
    } else {
      ASSERT_EQ(y[i], kernels::float_to_bf16(bias[i])) << "bias " << bias[i] << " at " << i;
    }
  }
}

// float_to_bf16 against hand-worked bit patterns: ties go to the even neighbour, NaN stays NaN,
// denormals flush to a signed zero, overflow rounds to infinity.
TEST(Bf16, RoundsToNearestEvenLikeTheInstruction) {
  const auto bits = [](std::uint32_t b) {
    float f;
    std::memcpy(&f, &b, sizeof f);
    return kernels::float_to_bf16(f);
  };
  EXPECT_EQ(bits(0x3f800000u), 0x3f80);           // 1.0
  EXPECT_EQ(bits(0x3f808000u), 0x3f80);           // a tie, to even (down)
  EXPECT_EQ(bits(0x3f818000u), 0x3f82);           // a tie, to even (up)
  EXPECT_EQ(bits(0x3f808001u), 0x3f81);           // above the tie
  EXPECT_EQ(bits(0x3f807fffu), 0x3f80);           // below the tie
  EXPECT_EQ(bits(0x7f7fffffu), 0x7f80);           // the largest float rounds to infinity
  EXPECT_EQ(bits(0x00400000u), 0x0000);           // a denormal flushes to zero
  EXPECT_EQ(bits(0x80400000u), 0x8000);           // with its sign
  EXPECT_EQ(bits(0x7f800001u) & 0x7fc0, 0x7fc0);  // a signalling NaN comes out quiet
  EXPECT_EQ(kernels::bf16_to_float(0xc0a0), -5.0f);
}

}  // namespace
}  // namespace lasernet
