#include <algorithm>
#include <cmath>
#include <vector>

#include "lasernet/kernels/reference.h"

namespace lasernet::kernels::reference {
namespace {

float finish(double v, const ConvEpilogue& e, std::int64_t c, const float* residual) {
  if (e.bias != nullptr) v += e.bias[c];
  if (residual != nullptr) v += *residual;
  if (e.relu && v < 0.0) v = 0.0;
  return static_cast<float>(v);
}

}  // namespace

void conv2d(const Conv2dShape& s, const float* input, const float* weight, const ConvEpilogue& e, float* output) {
  validate_conv2d_shape(s);
  const std::int64_t oh = s.out_h(), ow = s.out_w();
  const std::int64_t res_stride = s.out_channels * oh * ow;
  for (std::int64_t n = 0; n < s.batch; ++n) {
    for (std::int64_t co = 0; co < s.out_channels; ++co) {
      for (std::int64_t oy = 0; oy < oh; ++oy) {
        for (std::int64_t ox = 0; ox < ow; ++ox) {
          double sum = 0.0;
          for (std::int64_t ci = 0; ci < s.in_channels; ++ci) {
            for (std::int64_t ky = 0; ky < s.kernel_h; ++ky) {
              for (std::int64_t kx = 0; kx < s.kernel_w; ++kx) {
                const std::int64_t iy = oy * s.stride_h - s.pad_h + ky, ix = ox * s.stride_w - s.pad_w + kx;
                if (iy < 0 || iy >= s.in_h || ix < 0 || ix >= s.in_w) continue;
                sum += static_cast<double>(input[((n * s.in_channels + ci) * s.in_h + iy) * s.in_w + ix]) *
                       weight[((co * s.in_channels + ci) * s.kernel_h + ky) * s.kernel_w + kx];
              }
            }
          }
          const std::int64_t at = (co * oh + oy) * ow + ox;
          const float* res = e.residual != nullptr ? e.residual + n * res_stride + at : nullptr;
          output[n * s.out_channels * oh * ow + at] = finish(sum, e, co, res);
        }
      }
    }
  }
}

void conv_transpose2d(const ConvTranspose2dShape& s, const float* input, const float* weight, const ConvEpilogue& e,
                      float* output) {
  validate_conv_transpose2d_shape(s);
  const std::int64_t oh = s.out_h(), ow = s.out_w();
  std::vector<double> acc(static_cast<std::size_t>(s.out_channels * oh * ow));
  for (std::int64_t n = 0; n < s.batch; ++n) {
    std::fill(acc.begin(), acc.end(), 0.0);
    for (std::int64_t ci = 0; ci < s.in_channels; ++ci) {
      for (std::int64_t iy = 0; iy < s.in_h; ++iy) {
        for (std::int64_t ix = 0; ix < s.in_w; ++ix) {
          const double x = input[((n * s.in_channels + ci) * s.in_h + iy) * s.in_w + ix];
          for (std::int64_t co = 0; co < s.out_channels; ++co) {
            for (std::int64_t ky = 0; ky < s.kernel_h; ++ky) {
              for (std::int64_t kx = 0; kx < s.kernel_w; ++kx) {
                const std::int64_t oy = iy * s.stride_h - s.pad_h + ky, ox = ix * s.stride_w - s.pad_w + kx;
                if (oy < 0 || oy >= oh || ox < 0 || ox >= ow) continue;
                acc[(co * oh + oy) * ow + ox] +=
                    x * weight[((ci * s.out_channels + co) * s.kernel_h + ky) * s.kernel_w + kx];
              }
            }
          }
        }
      }
    }
    for (std::int64_t co = 0; co < s.out_channels; ++co) {
      for (std::int64_t p = 0; p < oh * ow; ++p) {
        output[(n * s.out_channels + co) * oh * ow + p] = finish(acc[co * oh * ow + p], e, co, nullptr);
      }
    }
  }
}

void batch_norm_inference(const BatchNormParams& bn, const float* input, float* output, std::int64_t batch,
                          std::int64_t plane) {
  for (std::int64_t n = 0; n < batch; ++n) {
    for (std::int64_t c = 0; c < bn.channels; ++c) {
      const double inv_std = 1.0 / std::sqrt(static_cast<double>(bn.running_var[c]) + bn.eps);
      for (std::int64_t p = 0; p < plane; ++p) {
        const std::int64_t i = (n * bn.channels + c) * plane + p;
        output[i] = static_cast<float>((input[i] - static_cast<double>(bn.running_mean[c])) * inv_std * bn.gamma[c] +
                                       bn.beta[c]);
      }
    }
  }
}

void relu(const float* in, float* out, std::int64_t count) {
  for (std::int64_t i = 0; i < count; ++i) out[i] = std::isnan(in[i]) ? in[i] : std::fmax(in[i], 0.0f);
}

void add(const float* a, const float* b, float* out, std::int64_t count, bool relu_after) {
  for (std::int64_t i = 0; i < count; ++i) {
    const float v = a[i] + b[i];
    out[i] = relu_after && v < 0.0f ? 0.0f : v;
  }
}

}  // namespace lasernet::kernels::reference

namespace lasernet::kernels::reference {
namespace {

// The input row (or column) that tap k reads for output row (or column) o, or -1 where it reads
// none (padding, or a transposed convolution's stride skipping it).
std::int64_t tap_source(const ConvLayer& layer, std::int64_t o, std::int64_t k, std::int64_t stride, std::int64_t pad,
                        std::int64_t size) {
  std::int64_t i;
  if (layer.transposed) {
    const std::int64_t d = o + pad - k;
    if (d < 0 || d % stride != 0) return -1;
    i = d / stride;
  } else {
    i = o * stride - pad + k;
  }
  return i >= 0 && i < size ? i : -1;
}

// Calls term(input element, weight element) for every product output (oy, ox, co) of an NHWC
// convolution sums, by the gather form of its definition, in one fixed order.
template <typename Term>
void for_each_product(const ConvLayer& layer, std::int64_t input_stride, std::int64_t oy, std::int64_t ox,
                      std::int64_t co, Term&& term) {
  const ConvTranspose2dShape& s = layer.window;
  for (std::int64_t ky = 0; ky < s.kernel_h; ++ky) {
    const std::int64_t iy = tap_source(layer, oy, ky, s.stride_h, s.pad_h, s.in_h);
    if (iy < 0) continue;
    for (std::int64_t kx = 0; kx < s.kernel_w; ++kx) {
      const std::int64_t ix = tap_source(layer, ox, kx, s.stride_w, s.pad_w, s.in_w);
      if (ix < 0) continue;
      const std::int64_t pixel = (iy * s.in_w + ix) * input_stride;
      for (std::int64_t ci = 0; ci < s.in_channels; ++ci) {
        const std::int64_t w = layer.transposed ? ((ci * s.out_channels + co) * s.kernel_h + ky) * s.kernel_w + kx
                                                : ((co * s.in_channels + ci) * s.kernel_h + ky) * s.kernel_w + kx;
        term(pixel + ci, w);
      }
    }
  }
}

}  // namespace

void conv_nhwc(const ConvLayer& layer, DType activations, const float* weight, const float* bias,
               const ConvTensors& t) {
  layer.validate();
  const auto element = [activations](const void* data, std::int64_t i) -> double {
    return activations == DType::kBf16 ? bf16_to_float(static_cast<const Bf16*>(data)[i])
                                       : static_cast<const float*>(data)[i];
  };
  const ConvTranspose2dShape& s = layer.window;
  const std::int64_t oh = layer.out_h(), ow = layer.out_w();
  for (std::int64_t oy = 0; oy < oh; ++oy) {
    for (std::int64_t ox = 0; ox < ow; ++ox) {
      for (std::int64_t co = 0; co < s.out_channels; ++co) {
        double sum = bias != nullptr ? bias[co] : 0.0;
        for_each_product(layer, t.input_stride, oy, ox, co,
                         [&](std::int64_t x, std::int64_t w) { sum += element(t.input, x) * weight[w]; });
        const std::int64_t at = oy * ow + ox;
        if (t.residual != nullptr) sum += element(t.residual, at * t.residual_stride + co);
        if (t.relu && sum < 0.0) sum = 0.0;
        const std::int64_t o = at * t.output_stride + co;
        if (t.output_dtype == DType::kBf16) {
          static_cast<Bf16*>(t.output)[o] = float_to_bf16(static_cast<float>(sum));
        } else {
          static_cast<float*>(t.output)[o] = static_cast<float>(sum);
        }
      }
    }
  }
}

void conv_nhwc_int8(const ConvLayer& layer, const float* weight, const float* channel_scale, const float* bias,
                    const ConvTensors& t) {
  layer.validate();
  const ConvTranspose2dShape& s = layer.window;
  const std::int64_t oh = layer.out_h(), ow = layer.out_w();
  const auto* input = static_cast<const std::uint8_t*>(t.input);
  for (std::int64_t oy = 0; oy < oh; ++oy) {
    for (std::int64_t ox = 0; ox < ow; ++ox) {
      for (std::int64_t co = 0; co < s.out_channels; ++co) {
        std::int64_t sum = 0;
        for_each_product(layer, t.input_stride, oy, ox, co, [&](std::int64_t x, std::int64_t w) {
          sum += static_cast<std::int64_t>(input[x]) * static_cast<std::int64_t>(weight[w]);
        });
        float value = std::fma(static_cast<float>(sum), channel_scale[co], bias != nullptr ? bias[co] : 0.0f);
        const std::int64_t at = oy * ow + ox;
        if (t.residual != nullptr) {
          const std::int64_t r = at * t.residual_stride + co;
          const float q = t.residual_dtype == DType::kS8 ? static_cast<const std::int8_t*>(t.residual)[r]
                                                         : static_cast<const std::uint8_t*>(t.residual)[r];
          value = std::fma(q, layer.quantization.residual[co], value);
        }
        if (t.relu && value < 0.0f) value = 0.0f;
        const std::int64_t o = at * t.output_stride + co;
        switch (t.output_dtype) {
          case DType::kU8:
            static_cast<std::uint8_t*>(t.output)[o] = quantize_u8(value, 1.0f / layer.quantization.output[co]);
            break;
          case DType::kS8:
            static_cast<std::int8_t*>(t.output)[o] = quantize_s8(value, 1.0f / layer.quantization.output[co]);
            break;
          default:
            static_cast<float*>(t.output)[o] = value;
            break;
        }
      }
    }
  }
}

}  // namespace lasernet::kernels::reference
