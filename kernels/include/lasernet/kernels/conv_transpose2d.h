#pragma once

#include <cstddef>
#include <cstdint>

#include "lasernet/kernels/conv2d.h"

namespace lasernet::kernels {

// A 2-D transposed convolution (dilation 1, groups 1) with PyTorch's ConvTranspose2d semantics:
// out = (in - 1) * stride - 2 * pad + kernel + output_pad, weight [in_c, out_c, kh, kw].
struct ConvTranspose2dShape : ConvWindow {
  std::int64_t output_pad_h = 0, output_pad_w = 0;

  std::int64_t out_h() const { return (in_h - 1) * stride_h - 2 * pad_h + kernel_h + output_pad_h; }
  std::int64_t out_w() const { return (in_w - 1) * stride_w - 2 * pad_w + kernel_w + output_pad_w; }
};

// Throws std::invalid_argument naming the field that breaks PyTorch's rules (for example
// output_pad >= stride, or a non-positive output size).
void validate_conv_transpose2d_shape(const ConvTranspose2dShape& shape);

std::size_t conv_transpose2d_workspace_floats(const ConvTranspose2dShape& shape, int num_threads);

// output = relu?(conv_transpose(input, weight) + bias). Computed as one sgemm (weight^T x input,
// giving every input pixel's kh x kw contribution) and a col2im scatter-add that threads split by
// output channel, so the sum order, and the result, is the same for any thread count.
// The residual of the epilogue is not supported (LaserNet never adds one here) and must be null.
void conv_transpose2d(const ConvTranspose2dShape& shape, const float* input, const float* weight,
                      const ConvEpilogue& epilogue, const ConvOutput& output, float* workspace,
                      std::size_t workspace_floats, int num_threads);

}  // namespace lasernet::kernels
