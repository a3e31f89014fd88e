#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/reference.h"
#include "test_support.h"

namespace lasernet {
namespace {

using kernels::AlignedBuffer;
using kernels::ConvImplementation;
using kernels::ConvLayer;
using kernels::ConvTensors;
using kernels::DType;

constexpr float kFiller = -7.25f;

struct Case {
  ConvLayer layer;
  std::int64_t input_extra = 0, output_extra = 0;
  bool residual = false, relu = false, bias = true;
};

Case case_of(std::int64_t in_c, std::int64_t out_c, std::int64_t h, std::int64_t w, std::int64_t pad) {
  Case c;
  auto& s = c.layer.window;
  s.in_channels = in_c, s.out_channels = out_c, s.in_h = h, s.in_w = w;
  s.kernel_h = s.kernel_w = 3;
  s.pad_h = s.pad_w = pad;
  return c;
}

std::string describe(const Case& c) {
  const auto& s = c.layer.window;
  return std::to_string(s.in_channels) + "->" + std::to_string(s.out_channels) + " " + std::to_string(s.in_h) + "x" +
         std::to_string(s.in_w) + " pad " + std::to_string(s.pad_h) + (c.residual ? " +res" : "") +
         (c.relu ? " relu" : "");
}

std::vector<Case> cases() {
  std::vector<Case> out = {
      // LaserNet's 3x3 stride-1 layers at reduced sizes: whole tiles, and edges of 1-3 pixels.
      case_of(64, 64, 8, 32, 1),
      case_of(48, 48, 7, 19, 1),
      case_of(128, 64, 5, 13, 1),
      // Channel counts that are not whole vectors or blocks, padding 0 and 2, a 1-pixel row.
      case_of(17, 9, 6, 11, 1),
      case_of(5, 70, 4, 9, 0),
      case_of(3, 20, 3, 3, 2),
      case_of(24, 24, 1, 30, 1),
  };
  out[1].residual = true, out[1].relu = true;
  out[3].relu = true, out[3].input_extra = 3, out[3].output_extra = 5;
  out[4].bias = false, out[4].residual = true;
  return out;
}

// Winograd's double twin is the algorithm, exact but for double's roundings: some hundred of them,
// 2^-53 each, along a path, 1e-14 of the magnitude E that the fp32 bound scales by gamma >= 1.7e-6,
// so within 1e-8 of that bound; then each result's one rounding to float (2^-24 relative).
TEST(Winograd, TheDoubleTwinEqualsTheDirectConvolution) {
  std::mt19937 rng(11);
  for (const Case& c : cases()) {
    const auto& s = c.layer.window;
    const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
    const auto x = test::random_floats(static_cast<std::size_t>(s.in_channels * s.in_h * s.in_w), rng);
    const auto weight = test::random_floats(c.layer.weight_floats(), rng);
    const auto bias = test::random_floats(static_cast<std::size_t>(s.out_channels), rng);
    ConvTensors t;
    t.input = x.data(), t.input_stride = s.in_channels;
    t.output_stride = s.out_channels;
    std::vector<float> direct(static_cast<std::size_t>(oh * ow * s.out_channels)), twin(direct.size());
    std::vector<double> bound(direct.size());
    t.output = direct.data();
    kernels::reference::conv_nhwc(c.layer, DType::kF32, weight.data(), bias.data(), t);
    t.output = twin.data();
    kernels::reference::conv_winograd_f4x3(c.layer, weight.data(), bias.data(), t);
    kernels::reference::winograd_f4x3_error_bound(c.layer, weight.data(), bias.data(), t, bound.data());
    for (std::size_t i = 0; i < direct.size(); ++i)
      ASSERT_NEAR(twin[i], direct[i],
                  test::kFloatUnitRoundoff * (std::fabs(twin[i]) + std::fabs(direct[i])) + 1e-8 * bound[i] + 1e-30)
          << describe(c) << " at " << i;
  }
}

// Every Winograd implementation this CPU runs, on every ISA, against the direct reference in
// double, within the error bound of its fp32 arithmetic (winograd_f4x3.h, kPathRoundings), writing
// only its channel slice, and bit-identical on 1 and 2 threads.
TEST(Winograd, EveryImplementationIsWithinItsErrorBoundOnEveryIsa) {
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kWinograd);
  std::mt19937 rng(12);
  int checked = 0;
  for (const Case& c : cases()) {
    const auto& s = c.layer.window;
    const std::int64_t oh = c.layer.out_h(), ow = c.layer.out_w();
    const std::int64_t in_stride = s.in_channels + c.input_extra, out_stride = s.out_channels + c.output_extra;
    const auto x = test::random_floats(static_cast<std::size_t>(s.in_h * s.in_w * in_stride), rng);
    const auto weight = test::random_floats(c.layer.weight_floats(), rng);
    const auto bias = test::random_floats(static_cast<std::size_t>(s.out_channels), rng);
    const auto res = test::random_floats(static_cast<std::size_t>(oh * ow * out_stride), rng);
    ConvTensors t;
    t.input = x.data(), t.input_stride = in_stride;
    if (c.residual) t.residual = res.data(), t.residual_stride = out_stride;
    t.relu = c.relu;
    t.output_stride = out_stride;
    const std::size_t outputs = static_cast<std::size_t>(oh * ow * out_stride);
    std::vector<float> expected(outputs, kFiller);
    std::vector<double> bound(outputs, 0.0);
    t.output = expected.data();
    const float* bias_or_null = c.bias ? bias.data() : nullptr;
    kernels::reference::conv_nhwc(c.layer, DType::kF32, weight.data(), bias_or_null, t);
    kernels::reference::winograd_f4x3_error_bound(c.layer, weight.data(), bias_or_null, t, bound.data());
    for (const ConvImplementation& impl : kernels::conv_implementations()) {
      if (!test::is_winograd(impl)) continue;
      for (kernels::Isa isa : kernels::supported_isas()) {
        test::ScopedIsa cap(isa);
        if (!kernels::usable(impl, c.layer)) continue;
        AlignedBuffer packed(impl.packed_floats(c.layer));
        impl.pack(c.layer, weight.data(), bias_or_null, packed.data());
        std::vector<float> first;
        for (int threads : {1, 2}) {
          const std::string what = describe(c) + " on " + impl.name + " " + test::isa_label(isa, threads);
          AlignedBuffer workspace(impl.workspace_floats(c.layer, threads));
          std::vector<float> y(outputs, kFiller);
          t.output = y.data();
          impl.run(c.layer, packed.data(), t, workspace.data(), workspace.size(), threads);
          for (std::size_t i = 0; i < outputs; ++i) {
            if (static_cast<std::int64_t>(i) % out_stride >= s.out_channels) {
              ASSERT_EQ(y[i], kFiller) << what << ": wrote outside its channel slice at " << i;
              continue;
            }
            ASSERT_NEAR(y[i], expected[i], bound[i] + 1e-30) << what << " at " << i;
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
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kAuto);
  if ((kernels::detected_features() & kernels::kAvx2Features) == kernels::kAvx2Features) {
    EXPECT_GT(checked, 20);
  }
}

TEST(Winograd, TheAlgorithmSettingDecidesWhereItApplies) {
  const ConvLayer layer = case_of(64, 64, 8, 32, 1).layer;
  ConvLayer narrow = case_of(8, 8, 8, 32, 1).layer;
  ConvLayer strided = layer;
  strided.window.stride_w = 2;
  const auto chosen = [](const ConvLayer& l) { return std::string(kernels::choose_conv_implementation(l).name); };
  if (test::best_f32_implementation().rfind("brgemm_", 0) != 0) GTEST_SKIP() << "no SIMD level active";
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kAuto);
  EXPECT_EQ(chosen(layer).rfind("winograd_f32_4x4_", 0), 0u) << chosen(layer);
  EXPECT_EQ(chosen(narrow).rfind("brgemm_", 0), 0u) << "below the cost model's channels: " << chosen(narrow);
  EXPECT_EQ(chosen(strided).rfind("brgemm_", 0), 0u) << "Winograd takes stride 1 only: " << chosen(strided);
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kDirect);
  EXPECT_EQ(chosen(layer).rfind("brgemm_", 0), 0u) << chosen(layer);
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kWinograd);
  EXPECT_EQ(chosen(narrow).rfind("winograd_", 0), 0u) << chosen(narrow);
  kernels::set_conv_algorithm(kernels::ConvAlgorithm::kAuto);
  EXPECT_EQ(kernels::parse_conv_algorithm("winograd"), kernels::ConvAlgorithm::kWinograd);
  EXPECT_THROW(kernels::parse_conv_algorithm("fft"), std::invalid_argument);
}

}  // namespace
}  // namespace lasernet
