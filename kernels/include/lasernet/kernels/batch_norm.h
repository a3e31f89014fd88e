#pragma once

#include <cstdint>

namespace lasernet::kernels {

// Inference-time batch norm of `channels` channels: y = (x - mean) / sqrt(var + eps) * gamma + beta.
struct BatchNormParams {
  const float* gamma = nullptr;
  const float* beta = nullptr;
  const float* running_mean = nullptr;
  const float* running_var = nullptr;
  std::int64_t channels = 0;
  float eps = 1e-5f;
};

// Applies batch norm to an NCHW tensor of `batch` samples with `plane` = H * W pixels per channel;
// `output` may equal `input`. Throws std::invalid_argument on a null parameter or a negative size.
void batch_norm_inference(const BatchNormParams& bn, const float* input, float* output, std::int64_t batch,
                          std::int64_t plane, int num_threads);

// The same over one NHWC sample of `pixels` pixels, channels `*_stride` floats apart per pixel.
void batch_norm_nhwc(const BatchNormParams& bn, const float* input, std::int64_t input_stride, float* output,
                     std::int64_t output_stride, std::int64_t pixels, int num_threads);

// Folds batch norm into the producer before it: a weight viewed as [outer, channels, inner] (a
// Conv2d weight: outer 1, inner in_c * kh * kw; a ConvTranspose2d weight: outer in_c, inner kh * kw)
// and its bias (channels values, zero-initialised by the caller where the layer had none) become
// w * s and (b - mean) * s + beta with s = gamma / sqrt(var + eps), in double before rounding.
void fold_batch_norm(const BatchNormParams& bn, float* weight, std::int64_t outer, std::int64_t inner, float* bias);

}  // namespace lasernet::kernels
