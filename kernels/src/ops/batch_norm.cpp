#include "lasernet/kernels/batch_norm.h"

#include <cmath>
#include <stdexcept>
#include <vector>

#include "cpu/parallel.h"
#include "cpu/require.h"

namespace lasernet::kernels {
namespace {

void validate(const BatchNormParams& bn) {
  detail::require(bn.channels >= 0, "batch_norm", "negative channel count");
  detail::require(bn.channels == 0 || (bn.gamma != nullptr && bn.beta != nullptr && bn.running_mean != nullptr &&
                                       bn.running_var != nullptr),
                  "batch_norm", "gamma, beta, running_mean and running_var are all required");
  detail::require(bn.eps >= 0.0f, "batch_norm", "eps must be a non-negative number");
}

double scale_of(const BatchNormParams& bn, std::int64_t c) {
  return static_cast<double>(bn.gamma[c]) / std::sqrt(static_cast<double>(bn.running_var[c]) + bn.eps);
}

}  // namespace

void batch_norm_inference(const BatchNormParams& bn, const float* input, float* output, std::int64_t batch,
                          std::int64_t plane, int num_threads) {
  validate(bn);
  detail::require(batch >= 0 && plane >= 0, "batch_norm", "negative batch or plane size");
  const std::int64_t planes = batch * bn.channels;
  detail::parallel_for(num_threads, planes, [&](std::int64_t i) {
    const std::int64_t c = i % bn.channels;
    const double s = scale_of(bn, c);
    const float scale = static_cast<float>(s);
    const float shift = static_cast<float>(bn.beta[c] - bn.running_mean[c] * s);
    const float* in = input + i * plane;
    float* out = output + i * plane;
    for (std::int64_t p = 0; p < plane; ++p) out[p] = in[p] * scale + shift;
  });
}

void batch_norm_nhwc(const BatchNormParams& bn, const float* input, std::int64_t input_stride, float* output,
                     std::int64_t output_stride, std::int64_t pixels, int num_threads) {
  validate(bn);
  detail::require(pixels >= 0 && input_stride >= bn.channels && output_stride >= bn.channels, "batch_norm",
                  "negative pixel count, or a pixel stride smaller than the channels");
  // By channel, so each channel's scale is computed once without a buffer for all of them.
  detail::parallel_for(num_threads, bn.channels, [&](std::int64_t c) {
    const double s = scale_of(bn, c);
    const float scale = static_cast<float>(s);
    const float shift = static_cast<float>(bn.beta[c] - bn.running_mean[c] * s);
    for (std::int64_t p = 0; p < pixels; ++p)
      output[p * output_stride + c] = input[p * input_stride + c] * scale + shift;
  });
}

void fold_batch_norm(const BatchNormParams& bn, float* weight, std::int64_t outer, std::int64_t inner, float* bias) {
  validate(bn);
  detail::require(outer >= 0 && inner >= 0, "fold_batch_norm", "negative weight dimension");
  detail::require(bias != nullptr, "fold_batch_norm", "bias is required");
  for (std::int64_t c = 0; c < bn.channels; ++c) {
    const double s = scale_of(bn, c);
    for (std::int64_t o = 0; o < outer; ++o) {
      float* w = weight + (o * bn.channels + c) * inner;
      for (std::int64_t i = 0; i < inner; ++i) w[i] = static_cast<float>(w[i] * s);
    }
    bias[c] = static_cast<float>((static_cast<double>(bias[c]) - bn.running_mean[c]) * s + bn.beta[c]);
  }
}

}  // namespace lasernet::kernels
