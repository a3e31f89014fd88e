// The int8 plan and its calibration: scales chosen from observed values, the plan that reads
// them, and the refusals when they are missing or do not fit the model.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "../kernels/test_support.h"
#include "engine_test_support.h"
#include "lasernet/engine/calibration.h"
#include "lasernet/engine/network.h"
#include "lasernet/kernels/isa.h"

namespace lasernet::engine {
namespace {

using ::testing::HasSubstr;
using testing::relative_rms;
using testing::run_once;

using test::int8_runs;

// `weights` again with the scales a calibration over `samples` random inputs of h x w chose.
model_io::WeightFile calibrated(const model_io::WeightFile& weights, std::int64_t h, std::int64_t w, int samples,
                                const CalibrationOptions& options = {}) {
  Network fp32 = Network::from_weights(weights);
  fp32.prepare(h, w, 2);
  Calibration calibration(fp32);
  for (int s = 0; s < samples; ++s)
    calibration.observe(testing::random_input(static_cast<std::size_t>(5 * h * w), 100 + s).data(), 2);
  const std::vector<std::uint8_t> bytes = model_io::serialize_weight_file(
      weights.config().json, model_io::tensors_to_write(weights), calibration.scales(options));
  return model_io::WeightFile::from_bytes(bytes.data(), bytes.size(), "calibrated");
}

GraphOptions int8_options() {
  GraphOptions options;
  options.precision = Precision::kInt8;
  return options;
}

// A value passes about 15 quantizations from the first layer to the head here, each of u8 (MSE
// threshold, 255 steps) or s8, a relative error of order 0.1-1% apiece: the 0.6% relative RMS
// measured (2026-12-17, both granularities) is held to 5%, while a wrong scale, a slice of the
// wrong channels or a dequantization left out is O(1) (a dead channel's scale poisoning the
// weights it was folded into measured 72%).
TEST(Int8, AgreesWithFp32WithinItsQuantizationAndRunsEveryLayerButTheFirstAndTheHeadInInt8) {
  if (!int8_runs()) GTEST_SKIP() << "this CPU lacks int8 dot products (or they are withheld)";
  const std::string config = testing::small_config_json("[1, 2]", "[1, 4]");
  const model_io::WeightFile weights = testing::random_weights(config);
  const auto input = testing::random_input(5 * 16 * 37, 1);
  Network fp32 = Network::from_weights(testing::random_weights(config));
  fp32.prepare(16, 37, 2);
  const auto expected = run_once(fp32, input, 2);
  for (ScaleGranularity granularity : {ScaleGranularity::kTensor, ScaleGranularity::kChannel}) {
    CalibrationOptions calibration;
    calibration.granularity = granularity;
    Network net = Network::from_weights(calibrated(weights, 16, 37, 4, calibration), int8_options());
    net.prepare(16, 37, 2);
    const auto got = run_once(net, input, 2);
    for (float v : got) ASSERT_TRUE(std::isfinite(v));
    EXPECT_LT(relative_rms(got, expected), 5e-2) << scale_granularity_name(granularity);
    EXPECT_EQ(run_once(net, input, 1), got) << "1 and 2 threads differ";
    int int8_convolutions = 0, reorders = 0;
    for (const std::string& step : net.describe_steps()) {
      reorders += step.rfind("reorder", 0) == 0;
      if (step.rfind("conv", 0) != 0) continue;
      if (step.find("extract_1a.blocks.0.conv1") != std::string::npos ||
          step.find("extract_1a.blocks.0.skip_conv") != std::string::npos) {
        // The raw range image's channels can be negative: the first layer reads it in fp32.
        EXPECT_THAT(step, HasSubstr(" nhwc f32 " + test::best_f32_implementation())) << step;
        continue;
      }
      if (step.rfind("conv head", 0) == 0) {
        // The head keeps fp32 weights and reads its u8 input dequantized.
        EXPECT_THAT(step, HasSubstr(" nhwc f32 " + test::best_f32_implementation())) << step;
        continue;
      }
      EXPECT_THAT(step, HasSubstr(test::int8_implementation())) << step;
      ++int8_convolutions;
    }
    EXPECT_GT(int8_convolutions, 10);
    // The input's and the output's layout changes, the first layer's two quantizations and the
    // head input's dequantization; the concatenations are written in place, without requantizing.
    EXPECT_EQ(reorders, 5);
  }
}

TEST(Int8, IsRefusedByNameWithoutScalesWithoutVnniOrWithScalesThatDoNotFit) {
  const std::string config = testing::small_config_json();
  const model_io::WeightFile weights = testing::random_weights(config);
  const auto refusal = [](const model_io::WeightFile& w, const GraphOptions& options) {
    try {
      Network::from_weights(w, options);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("loaded");
  };
  EXPECT_THAT(refusal(weights, int8_options()), HasSubstr("precision int8: random weights has no activation scales: "
                                                          "calibrate it with lasernet-quantize first"));
  const model_io::WeightFile with_scales = calibrated(weights, 16, 64, 1);
  {
    test::ScopedFeatureMask mask(kernels::kInt8DotFeature);
    EXPECT_THAT(refusal(with_scales, int8_options()),
                HasSubstr(test::needs(test::int8_implementation(), kernels::kInt8DotFeature)));
  }
  // Scales calibrated on the rewritten graph name values that an unrewritten one does not have.
  GraphOptions unfused = int8_options();
  unfused.fuse_epilogue = false;
  if (int8_runs()) {
    EXPECT_THAT(refusal(with_scales, unfused), HasSubstr("names no value of this model's graph"));
  }

  const std::vector<model_io::TensorToWrite> tensors = model_io::tensors_to_write(with_scales);
  const auto with = [&](std::vector<model_io::ActivationScale> scales) {
    const std::vector<std::uint8_t> bytes = model_io::serialize_weight_file(config, tensors, scales);
    return model_io::WeightFile::from_bytes(bytes.data(), bytes.size(), "edited");
  };
  std::vector<model_io::ActivationScale> scales = with_scales.activation_scales();
  ASSERT_FALSE(scales.empty());
  if (!int8_runs()) return;
  auto missing = scales;
  const std::string dropped = missing.back().value;
  missing.pop_back();
  EXPECT_THAT(refusal(with(missing), int8_options()), HasSubstr("value '" + dropped + "' has no activation scale"));
  auto miscounted = scales;
  miscounted[0].scales = {1.0f, 2.0f};
  EXPECT_THAT(refusal(with(miscounted), int8_options()), HasSubstr("has 2 scales, the value has"));
  auto mistyped = scales;
  for (auto& s : mistyped)
    if (s.type == model_io::QuantizedType::kS8) s.type = model_io::QuantizedType::kU8;
  EXPECT_THAT(refusal(with(mistyped), int8_options()), HasSubstr("is recorded as u8, but the value can be negative"));
  auto stranger = scales;
  stranger.push_back({"no.such.value", model_io::QuantizedType::kU8, {1.0f}});
  EXPECT_THAT(refusal(with(stranger), int8_options()), HasSubstr("activation scale 'no.such.value' names no value"));
  EXPECT_EQ(parse_precision("int8"), Precision::kInt8);
  EXPECT_STREQ(precision_name(Precision::kInt8), "int8");
}

// Thresholds worked by hand on known distributions.
TEST(Calibration, TheThresholdMethodsOnKnownDistributions) {
  MagnitudeHistogram h;
  // 9,990 zeros, 9 values of 1 and one of 100 (negative: magnitudes are what count).
  for (int i = 0; i < 9990; ++i) h.add(0.0f);
  for (int i = 0; i < 9; ++i) h.add(1.0f);
  h.add(-100.0f);
  CalibrationOptions max;
  max.method = ScaleMethod::kMax;
  EXPECT_EQ(h.threshold(max, 255), 100.0);
  // 99.99% of the 10,000 lie at or below 1: the threshold is the top of 1's bin, 1/16 wide (the
  // bins split each octave evenly).
  CalibrationOptions percentile;
  percentile.method = ScaleMethod::kPercentile;
  percentile.percentile = 99.99;
  EXPECT_NEAR(h.threshold(percentile, 255), 1.0, 1.0 / 16);
  percentile.percentile = 100.0;
  EXPECT_EQ(h.threshold(percentile, 255), 100.0);
  // MSE: clipping the outlier at T near 1 costs (100 - T)^2 once; covering it costs 9 values of 1
  // a rounding error of (100 / 255)^2 / 12 each (1.15e-2 in all), far less: the outlier is kept.
  CalibrationOptions mse;
  mse.method = ScaleMethod::kMse;
  EXPECT_NEAR(h.threshold(mse, 255), 100.0, 64.0 / 16);
  // N values of 0.5 and one of 1000. Covering 1000 (a step of 3.9) rounds each 0.5 to 0, N / 4
  // in all; clipping the outlier costs up to 999.5^2 = 1e6 once. A thousand halves cost 250:
  // 1000 is kept. Five million cost 1.25e6: the outlier is clipped, at a threshold that still
  // covers the halves.
  for (int n : {1000, 5000000}) {
    MagnitudeHistogram halves;
    for (int i = 0; i < n; ++i) halves.add(0.5f);
    halves.add(1000.0f);
    if (n == 1000) {
      EXPECT_EQ(halves.threshold(mse, 255), 1000.0);
    } else {
      EXPECT_LT(halves.threshold(mse, 255), 900.0);
      EXPECT_GT(halves.threshold(mse, 255), 0.5);
    }
    EXPECT_EQ(halves.threshold(max, 255), 1000.0);
  }
  MagnitudeHistogram zeros;
  zeros.add(0.0f);
  EXPECT_EQ(zeros.threshold(mse, 255), 0.0);
  EXPECT_EQ(parse_scale_method("mse"), ScaleMethod::kMse);
  EXPECT_THROW(parse_scale_method("kl"), std::invalid_argument);
  EXPECT_EQ(parse_scale_granularity("channel"), ScaleGranularity::kChannel);
  EXPECT_THROW(parse_scale_granularity("row"), std::invalid_argument);
}

TEST(Calibration, RecordsEveryQuantizedValueAtItsGranularityAndRefusesMisuse) {
  const std::string config = testing::small_config_json();
  Network fp32 = Network::from_weights(testing::random_weights(config));
  fp32.prepare(16, 64, 1);
  Calibration calibration(fp32);
  EXPECT_THROW(calibration.scales({}), std::logic_error);
  calibration.observe(testing::random_input(5 * 16 * 64).data(), 1);
  CalibrationOptions per_channel;
  per_channel.granularity = ScaleGranularity::kChannel;
  CalibrationOptions per_tensor;
  per_tensor.granularity = ScaleGranularity::kTensor;
  const auto channel_scales = calibration.scales(per_channel);
  const auto tensor_scales = calibration.scales(per_tensor);
  const std::vector<QuantizableValue> values = fp32.quantizable_values();
  ASSERT_EQ(channel_scales.size(), values.size());
  ASSERT_EQ(tensor_scales.size(), values.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    EXPECT_EQ(channel_scales[i].value, values[i].name);
    EXPECT_EQ(channel_scales[i].scales.size(), static_cast<std::size_t>(values[i].channels));
    EXPECT_EQ(tensor_scales[i].scales.size(), 1u);
    EXPECT_EQ(channel_scales[i].type,
              values[i].never_negative ? model_io::QuantizedType::kU8 : model_io::QuantizedType::kS8);
    // Nothing is zero, NaN or infinite.
    for (float s : channel_scales[i].scales) EXPECT_TRUE(std::isfinite(s) && s > 0.0f);
    EXPECT_TRUE(std::isfinite(tensor_scales[i].scales[0]) && tensor_scales[i].scales[0] > 0.0f);
  }
  CalibrationOptions bad;
  bad.method = ScaleMethod::kPercentile;
  bad.percentile = 0.0;
  EXPECT_THROW(calibration.scales(bad), std::invalid_argument);
  GraphOptions bf16;
  bf16.precision = Precision::kBf16;
  if (test::bf16_runs()) {
    Network low = Network::from_weights(testing::random_weights(config), bf16);
    low.prepare(16, 64, 1);
    Calibration wrong(low);
    EXPECT_THROW(wrong.observe(testing::random_input(5 * 16 * 64).data(), 1), std::logic_error);
  }
}

}  // namespace
}  // namespace lasernet::engine
