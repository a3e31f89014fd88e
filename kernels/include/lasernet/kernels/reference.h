#pragma once
// Plain, obviously-correct twins of the optimized kernels: straight loops over the definitions,
// double accumulation, no blocking, no SIMD, no threads. Tests compare every optimized variant
// against these.

#include <cstdint>

#include "lasernet/kernels/batch_norm.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/conv_transpose2d.h"
#include "lasernet/kernels/gemm.h"

namespace lasernet::kernels::reference {

void sgemm(const GemmArgs& args);

// Dense NCHW output (batch stride out_c * out_h * out_w) of the direct convolution sum.
void conv2d(const Conv2dShape& shape, const float* input, const float* weight, const ConvEpilogue& epilogue,
            float* output);

// Dense NCHW output of the transposed convolution by its definition: every input pixel scatters
// weight[ci, co] * x into out[oy * ... ] at oy = iy * stride - pad + ky.
void conv_transpose2d(const ConvTranspose2dShape& shape, const float* input, const float* weight,
                      const ConvEpilogue& epilogue, float* output);

// A convolution or transposed convolution of one NHWC sample with the strides of `tensors`, by
// the gather form of its definition (each output sums the taps that reach it), in double. The
// input and residual hold `activations` elements; the output is tensors.output_dtype, rounded to
// it once (float_to_bf16 of the fp32 sum for bf16). weight is fp32, laid out as
// ConvLayer::weight_floats() says (a bf16 twin passes weights already rounded to bf16); bias may
// be null.
void conv_nhwc(const ConvLayer& layer, DType activations, const float* weight, const float* bias,
               const ConvTensors& tensors);

// Winograd F(4x4, 3x3) (kernels/src/winograd/winograd_f4x3.h) tile by tile in double: a 3x3
// stride-1 convolution of fp32 NHWC tensors, the twin of the winograd_f32_4x4 implementations.
void conv_winograd_f4x3(const ConvLayer& layer, const float* weight, const float* bias, const ConvTensors& tensors);

// Per output element (laid out as tensors.output), the bound on an fp32 Winograd F(4x4, 3x3)'s
// error from the exact result: gamma_(in_channels + 27) times the algorithm on absolute values.
void winograd_f4x3_error_bound(const ConvLayer& layer, const float* weight, const float* bias,
                               const ConvTensors& tensors, double* bound);

// The int8 twin: u8 input, the residual u8 or s8 (tensors.residual_dtype), the output u8, s8 or
// fp32. weight holds integers (quantize_conv_weights), channel_scale what one unit of a channel's
// sum is worth; the residual and output scales are layer.quantization's, per output channel. The
// sum is exact (64-bit integers); the epilogue performs the int8 kernels' roundings in their
// order: the sum to fp32, fma(sum, channel_scale, bias), fma(residual, residual scale, that), the
// ReLU, then kernels::quantize with the output's inverse scale (1 / scale, in fp32).
void conv_nhwc_int8(const ConvLayer& layer, const float* weight, const float* channel_scale, const float* bias,
                    const ConvTensors& tensors);

void batch_norm_inference(const BatchNormParams& bn, const float* input, float* output, std::int64_t batch,
                          std::int64_t plane);

void relu(const float* in, float* out, std::int64_t count);
void add(const float* a, const float* b, float* out, std::int64_t count, bool relu_after);

}  // namespace lasernet::kernels::reference
